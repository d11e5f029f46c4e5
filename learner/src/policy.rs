//! A frozen, versioned snapshot of the TD3 actor and critics: what rollout actors act with and
//! what the classifier needs for WeightGrasp. It round-trips through bytes for broadcasting.

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::LearnerError;
use crate::codec::{Reader, Writer};
use garla_nets::{EnsembleMlp3, Mlp3, matrix, to_vec};

const MAGIC: &[u8; 8] = b"GARLAPO1";

/// Largest layer width, input or action size a snapshot may declare. Sizes are read before
/// any tensor is built, so a forged header cannot make a reader allocate without bound
/// (the seed's networks are 256 wide; a 4,096 × 4,096 layer is 64 MiB).
pub const MAX_LAYER_WIDTH: usize = 4096;

/// The sizes of a run's policy: weights of any other shape are refused before a tensor is
/// built ([`Policy::from_bytes_expecting`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PolicyShape {
    /// Policy input width (observation + goal).
    pub obs_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// The two hidden layers' widths.
    pub hidden: [usize; 2],
}

/// Whether every parameter of `module` is finite.
pub(crate) fn all_finite<M: Module>(module: &M) -> bool {
    struct Finite(bool);
    impl burn::module::ModuleVisitor for Finite {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            if self.0 {
                self.0 = to_vec(param.val()).iter().all(|v| v.is_finite());
            }
        }
    }
    let mut visitor = Finite(true);
    module.visit(&mut visitor);
    visitor.0
}

/// Actor `π` and twin critics `[Q1, Q2]` without autodiff.
#[derive(Debug, Clone)]
pub struct Policy {
    pub(crate) actor: Mlp3,
    pub(crate) qf: EnsembleMlp3,
    pub(crate) obs_dim: usize,
    pub(crate) action_dim: usize,
    pub(crate) hidden: [usize; 2],
    pub(crate) exploration_noise: f32,
    pub(crate) version: u64,
}

pub(crate) fn record_bytes<M: Module>(module: M) -> Result<Vec<u8>, LearnerError> {
    let bytes = module
        .into_record()
        .into_bytes()
        .map_err(|e| LearnerError::Record(e.to_string()))?;
    Ok(bytes.to_vec())
}

/// Refuses a burn record (a module's or an optimizer's, both burnpack containers) that burn
/// 0.22 would panic on instead of returning an error, both found by the fuzz targets: a tensor
/// of another dtype than `f32` (`from_data`: "Expected float dtype, got I32"), and an
/// optimizer tensor naming no parameter (`ModuleOptimizer::load_record`'s `expect`), and an
/// optimizer state of a rank burn-optim has no code for (`state_unflatten`: "Unsupported
/// tensor rank for optimizer state: 18"). Every tensor of garla's networks and of their Adam
/// state is `f32`, names its parameter and has rank 1 to [`MAX_RECORD_RANK`]. Only the
/// container's index is read (`bytes` is a copy of the record).
pub(crate) fn check_record(bytes: Bytes, what: &str) -> Result<Vec<RecordTensor>, LearnerError> {
    let refused = |problem: String| Err(LearnerError::Record(format!("{what}: {problem}")));
    let reader = burn_pack::Reader::from_bytes(bytes)
        .map_err(|e| LearnerError::Record(format!("{what}: {e}")))?;
    for (key, value) in reader.scalars() {
        // What burn-optim reads a parameter's state rank from (`<param id>.__rank`).
        if key.ends_with(".__rank")
            && let Ok(rank) = usize::try_from(*value)
            && !(1..=MAX_RECORD_RANK).contains(&rank)
        {
            return refused(format!("{key} is {rank}, not 1..={MAX_RECORD_RANK}"));
        }
    }
    let tensors = reader
        .into_tensors()
        .map_err(|e| LearnerError::Record(format!("{what}: {e}")))?;
    for t in &tensors {
        let rank = t.shape.num_dims();
        if !(1..=MAX_RECORD_RANK).contains(&rank) {
            return refused(format!("tensor {:?} has rank {rank}", t.name));
        }
        if t.dtype != burn::tensor::DType::F32 {
            return Err(LearnerError::Record(format!(
                "{what}: tensor {:?} is {:?}, not f32",
                t.name, t.dtype
            )));
        }
        if t.param_id.is_none() {
            return Err(LearnerError::Record(format!(
                "{what}: tensor {:?} names no parameter",
                t.name
            )));
        }
    }
    Ok(tensors
        .into_iter()
        .map(|t| RecordTensor {
            name: t.name,
            shape: t.shape.to_vec(),
        })
        .collect())
}

/// One tensor of a record, as its container's index names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct RecordTensor {
    /// The parameter's path in the module (`layers.0.weight`).
    name: String,
    /// Its dimensions.
    shape: Vec<usize>,
}

/// Refuses weights whose tensors are not, by name and shape, those of the network `module`
/// they are for: checked on the record's index, before burn decodes any tensor (a peer's
/// weights for a wider network, or a checkpoint of another config, are named with what
/// differs instead of being allocated first).
fn check_shapes<M: Module>(module: &M, given: &[RecordTensor]) -> Result<(), LearnerError> {
    let own = Bytes::from_bytes_vec(record_bytes(module.clone())?);
    let expected = check_record(own, "the network's own record")?;
    let refused =
        |problem: String| Err(LearnerError::Record(format!("network weights: {problem}")));
    if given.len() != expected.len() {
        return refused(format!(
            "{} tensors where the network has {}",
            given.len(),
            expected.len()
        ));
    }
    for tensor in given {
        match expected.iter().find(|e| e.name == tensor.name) {
            None => {
                return refused(format!(
                    "tensor {:?} is not one of the network's",
                    tensor.name
                ));
            }
            Some(e) if e.shape != tensor.shape => {
                return refused(format!(
                    "tensor {:?} has shape {:?} where the network's has {:?} (weights of \
                     another config?)",
                    tensor.name, tensor.shape, e.shape
                ));
            }
            Some(_) => {}
        }
    }
    Ok(())
}

/// The largest tensor rank in garla's records: biases 1, weights 2, a critic ensemble's 3.
const MAX_RECORD_RANK: usize = 3;

pub(crate) fn load_bytes<M: Module>(module: M, bytes: &[u8]) -> Result<M, LearnerError> {
    let bytes = Bytes::from_bytes_vec(bytes.to_vec());
    let given = check_record(bytes.clone(), "network weights")?;
    check_shapes(&module, &given)?;
    let record =
        ModuleRecord::from_bytes(bytes).map_err(|e| LearnerError::Record(e.to_string()))?;
    module
        .try_load_record(record)
        .map_err(|e| LearnerError::Record(e.to_string()))
}

impl Policy {
    /// Whether every parameter of the actor and the critics is finite.
    pub fn parameters_finite(&self) -> bool {
        all_finite(&self.actor) && all_finite(&self.qf)
    }

    /// The policy version (actor updates of the learner that made it).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Policy input width (observation + goal).
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn check(&self, what: &'static str, got: usize, expected: usize) -> Result<(), LearnerError> {
        if got == expected {
            Ok(())
        } else {
            Err(LearnerError::Dimension {
                what,
                expected,
                got,
                hint: "pass `GoalObs::policy_input()` (observation ++ desired goal)",
            })
        }
    }

    fn device(&self) -> Device {
        self.actor
            .devices()
            .first()
            .cloned()
            .unwrap_or_else(Device::flex)
    }

    /// `π(s)`, plus Gaussian exploration noise clipped to `[-1, 1]` when `explore` is set.
    pub fn act(
        &self,
        obs_input: &[f32],
        explore: bool,
        rng: &mut impl Rng,
    ) -> Result<Vec<f32>, LearnerError> {
        self.check("obs_input", obs_input.len(), self.obs_dim)?;
        let x = matrix(obs_input.to_vec(), 1, obs_input.len(), &self.device());
        let mut action = to_vec(self.actor.forward(x).tanh());
        // `clip(π(s) + N(0, noise), −1, 1)`.
        if explore && self.exploration_noise > 0.0 {
            let normal = Normal::new(0.0, self.exploration_noise).expect("std validated ≥ 0");
            for a in &mut action {
                *a = (*a + normal.sample(rng)).clamp(-1.0, 1.0);
            }
        }
        Ok(action)
    }

    fn stack(
        &self,
        rows: &[Vec<f32>],
        width: usize,
        what: &'static str,
    ) -> Result<Tensor<2>, LearnerError> {
        let mut flat = Vec::with_capacity(rows.len() * width);
        for row in rows {
            self.check(what, row.len(), width)?;
            flat.extend_from_slice(row);
        }
        Ok(matrix(flat, rows.len(), width, &self.device()))
    }

    /// `[Q1(s, a), Q2(s, a)]` for each pair.
    pub fn q_values(
        &self,
        states: &[Vec<f32>],
        actions: &[Vec<f32>],
    ) -> Result<Vec<Vec<f32>>, LearnerError> {
        self.check("actions (count)", actions.len(), states.len())?;
        if states.is_empty() {
            return Ok(Vec::new());
        }
        let s = self.stack(states, self.obs_dim, "state")?;
        let a = self.stack(actions, self.action_dim, "action")?;
        Ok(self.q_of(s, a, states.len()))
    }

    fn q_of(&self, s: Tensor<2>, a: Tensor<2>, n: usize) -> Vec<Vec<f32>> {
        let q = to_vec(self.qf.forward(Tensor::cat(vec![s, a], 1)));
        // q is [2, n, 1]: member-major.
        (0..n).map(|i| vec![q[i], q[n + i]]).collect()
    }

    /// WeightGrasp's `q_g = [Q1(s_g, π(s_g)), Q2(s_g, π(s_g))]` for each state (eqs. 5.12–5.13).
    pub fn q_values_of_policy(&self, states: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, LearnerError> {
        if states.is_empty() {
            return Ok(Vec::new());
        }
        let s = self.stack(states, self.obs_dim, "state")?;
        let a = self.actor.forward(s.clone()).tanh();
        Ok(self.q_of(s, a, states.len()))
    }

    /// Serialises the snapshot (sizes, version, actor and critic records).
    pub fn to_bytes(&self) -> Result<Vec<u8>, LearnerError> {
        let mut w = Writer::new(MAGIC);
        w.u64(self.version);
        w.u64(self.obs_dim as u64);
        w.u64(self.action_dim as u64);
        w.u64(self.hidden[0] as u64);
        w.u64(self.hidden[1] as u64);
        w.f32(self.exploration_noise);
        w.bytes(&record_bytes(self.actor.clone())?);
        w.bytes(&record_bytes(self.qf.clone())?);
        Ok(w.finish())
    }

    /// Reads a snapshot written by [`Policy::to_bytes`] onto `device` (e.g. `Device::flex()`).
    /// Sizes above [`MAX_LAYER_WIDTH`], a non-finite or negative exploration noise and
    /// non-finite parameters are refused.
    pub fn from_bytes(bytes: &[u8], device: &Device) -> Result<Self, LearnerError> {
        Self::read(bytes, device, None)
    }

    /// [`Policy::from_bytes`] that also refuses, before building any tensor, a snapshot of
    /// another shape than `shape` (what a receiver of untrusted bytes calls).
    pub fn from_bytes_expecting(
        bytes: &[u8],
        device: &Device,
        shape: &PolicyShape,
    ) -> Result<Self, LearnerError> {
        Self::read(bytes, device, Some(shape))
    }

    fn read(
        bytes: &[u8],
        device: &Device,
        expected: Option<&PolicyShape>,
    ) -> Result<Self, LearnerError> {
        let mut r = Reader::new(bytes, MAGIC).map_err(LearnerError::Record)?;
        let version = r.u64().map_err(LearnerError::Record)?;
        let mut dim = || {
            let v = r.u64().map_err(LearnerError::Record)?;
            usize::try_from(v)
                .ok()
                .filter(|&d| (1..=MAX_LAYER_WIDTH).contains(&d))
                .ok_or_else(|| {
                    LearnerError::Record(format!(
                        "declared size {v} is outside 1..={MAX_LAYER_WIDTH}"
                    ))
                })
        };
        let (obs_dim, action_dim, h1, h2) = (dim()?, dim()?, dim()?, dim()?);
        let found = PolicyShape {
            obs_dim,
            action_dim,
            hidden: [h1, h2],
        };
        if let Some(expected) = expected
            && found != *expected
        {
            return Err(LearnerError::Record(format!(
                "a policy of shape {found:?}, this run's is {expected:?}"
            )));
        }
        let exploration_noise = r.f32().map_err(LearnerError::Record)?;
        if !(exploration_noise.is_finite() && exploration_noise >= 0.0) {
            return Err(LearnerError::Record(format!(
                "exploration noise {exploration_noise} is not a finite value ≥ 0"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let device = device.clone().inner();
        let actor = Mlp3::new(obs_dim, [h1, h2], action_dim, &mut rng, &device);
        let qf = EnsembleMlp3::new(2, obs_dim + action_dim, [h1, h2], 1, &mut rng, &device);
        let actor = load_bytes(actor, r.bytes().map_err(LearnerError::Record)?)?;
        let qf = load_bytes(qf, r.bytes().map_err(LearnerError::Record)?)?;
        if !(all_finite(&actor) && all_finite(&qf)) {
            // Checked before the `Policy` is built, so a bad snapshot never becomes one.
            return Err(LearnerError::Record(
                "a parameter is NaN or infinite (the sender's learner diverged)".into(),
            ));
        }
        Ok(Self {
            actor,
            qf,
            obs_dim,
            action_dim,
            hidden: [h1, h2],
            exploration_noise,
            version,
        })
    }
}

#[cfg(test)]
impl Policy {
    /// `π(s)` for many states, row by row, without noise (the tests' view of the actor).
    pub(crate) fn act_batch(&self, states: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, LearnerError> {
        let x = self.stack(states, self.obs_dim, "state")?;
        let a = to_vec(self.actor.forward(x).tanh());
        Ok(a.chunks(self.action_dim).map(<[f32]>::to_vec).collect())
    }
}
