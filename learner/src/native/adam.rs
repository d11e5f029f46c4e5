//! Adam as burn-optim 0.22 computes it (`AdaptiveMomentum::transform`, no weight decay), on
//! the host buffers of an [`Mlp`]: same moments, same bias corrections, same ε placement, so
//! that [`super::NativeTd3`]'s steps equal [`crate::Td3`]'s.

use burn::module::ParamId;

use super::mlp::{Grads, Mlp};
use crate::LearnerError;

const BETA_1: f32 = 0.9;
const BETA_2: f32 = 0.999;
const EPSILON: f32 = 1e-8;

/// First and second moments of every parameter of one [`Mlp`], and the step count.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Adam {
    /// Moments per parameter tensor, in the order `w1, b1, w2, b2, w3, b3`.
    moment_1: Vec<Vec<f32>>,
    moment_2: Vec<Vec<f32>>,
    time: i32,
}

impl Adam {
    /// Zero moments for `net`'s shapes (burn's state before a parameter's first step).
    pub(crate) fn new(net: &Mlp) -> Self {
        let zeros: Vec<Vec<f32>> = net
            .layers
            .iter()
            .flat_map(|l| [vec![0.0; l.w.len()], vec![0.0; l.b.len()]])
            .collect();
        Self {
            moment_1: zeros.clone(),
            moment_2: zeros,
            time: 0,
        }
    }

    /// Steps done.
    pub(crate) fn time(&self) -> i32 {
        self.time
    }

    /// One step `θ ← θ − lr · m̂ / (√v̂ + ε)` in burn's form:
    /// `θ ← θ − lr · m · (√(1 − β₂ᵗ) / (1 − β₁ᵗ)) / (√v + ε √(1 − β₂ᵗ))`.
    pub(crate) fn step(&mut self, net: &mut Mlp, grads: &Grads, lr: f64) {
        self.time += 1;
        let bias_correction2_sqrt = (1.0 - BETA_2.powi(self.time)).sqrt();
        let combined_factor = bias_correction2_sqrt / (1.0 - BETA_1.powi(self.time));
        let eps = EPSILON * bias_correction2_sqrt;
        let lr = lr as f32;
        let params = net
            .layers
            .iter_mut()
            .flat_map(|l| [&mut l.w, &mut l.b])
            .zip(grads.w.iter().zip(&grads.b).flat_map(|(w, b)| [w, b]));
        for ((param, grad), (m1, m2)) in
            params.zip(self.moment_1.iter_mut().zip(&mut self.moment_2))
        {
            for (((p, g), m), v) in param
                .iter_mut()
                .zip(grad)
                .zip(m1.iter_mut())
                .zip(m2.iter_mut())
            {
                // burn's first step sets m = (1 − β₁)g, v = (1 − β₂)g²: the same as from zero.
                *m = *m * BETA_1 + g * (1.0 - BETA_1);
                *v = *v * BETA_2 + g * g * (1.0 - BETA_2);
                *p -= (*m * combined_factor / (v.sqrt() + eps)) * lr;
            }
        }
    }
}

/// burn-optim 0.22's record of one module's Adam states, as burnpack bytes that
/// `ModuleOptimizer::from_bytes` loads: per parameter `{id}.momentum.moment_1` and
/// `moment_2` (f32, the parameter's shape), scalars `{id}.__rank` and `{id}.momentum.time`,
/// and metadata `{id}` = the parameter's field name. `members` are stacked along a leading
/// axis when there are several (the twin critics' `[2, in, out]`).
pub(crate) fn burn_record(
    members: &[&Adam],
    params: &[(&'static str, ParamId); 6],
    shapes: &[Vec<usize>],
) -> Result<Vec<u8>, LearnerError> {
    let time = members[0].time;
    let mut tensors = Vec::new();
    let mut scalars = Vec::new();
    for (k, ((field, id), shape)) in params.iter().zip(shapes).enumerate() {
        let id = id.val();
        for (name, moments) in [("moment_1", 0), ("moment_2", 1)] {
            let mut bytes = Vec::new();
            for adam in members {
                let m = if moments == 0 {
                    &adam.moment_1
                } else {
                    &adam.moment_2
                };
                bytes.extend(m[k].iter().flat_map(|v| v.to_le_bytes()));
            }
            tensors.push(burn_pack::Tensor::new(
                format!("{id}.momentum.{name}"),
                burn_pack::DType::F32,
                shape.clone(),
                Some(id),
                burn_pack::Bytes::from_bytes_vec(bytes),
            ));
        }
        scalars.push((format!("{id}.__rank"), shape.len() as u64, *field, id));
        scalars.push((format!("{id}.momentum.time"), time as u64, *field, id));
    }
    tensors.sort_by(|a, b| a.name.cmp(&b.name));
    let mut writer = burn_pack::Writer::new(tensors);
    for (key, value, field, id) in &scalars {
        writer = writer
            .with_scalar(key, burn_pack::Scalar::UInt(*value))
            .with_metadata(&id.to_string(), field);
    }
    let bytes = writer
        .into_bytes()
        .map_err(|e| LearnerError::Record(format!("native Adam state: {e}")))?;
    Ok(bytes.to_vec())
}

/// Member `member`'s Adam state from a [`burn_record`]-shaped record of burn-optim's (the
/// inverse, for resuming a native learner from a checkpoint).
pub(crate) fn from_burn_record(
    bytes: &[u8],
    params: &[(&'static str, ParamId); 6],
    member: usize,
    like: &Mlp,
) -> Result<Adam, LearnerError> {
    let bad = |problem: String| {
        LearnerError::Record(format!("Adam state for a native learner: {problem}"))
    };
    let reader = burn_pack::Reader::from_bytes(burn_pack::Bytes::from_bytes_vec(bytes.to_vec()))
        .map_err(|e| bad(e.to_string()))?;
    let scalars = reader.scalars().clone();
    let mut found = std::collections::BTreeMap::new();
    for t in reader.into_tensors().map_err(|e| bad(e.to_string()))? {
        let name = t.name.clone();
        let bytes = t.into_bytes().map_err(|e| bad(e.to_string()))?;
        let values: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        found.insert(name, values);
    }
    let mut adam = Adam::new(like);
    let mut time = None;
    for (k, (field, id)) in params.iter().enumerate() {
        let id = id.val();
        let t = scalars
            .get(&format!("{id}.momentum.time"))
            .and_then(|s| u64::try_from(*s).ok())
            .ok_or_else(|| bad(format!("no step count for {field}")))?;
        if *time.get_or_insert(t) != t {
            return Err(bad(format!(
                "{field} was stepped {t} times, another parameter {time:?}"
            )));
        }
        let len = adam.moment_1[k].len();
        for (name, target) in [
            ("moment_1", &mut adam.moment_1[k]),
            ("moment_2", &mut adam.moment_2[k]),
        ] {
            let all = found
                .get(&format!("{id}.momentum.{name}"))
                .ok_or_else(|| bad(format!("no {name} for {field}")))?;
            let part = all
                .get(member * len..(member + 1) * len)
                .ok_or_else(|| bad(format!("{name} of {field} holds {} values", all.len())))?;
            target.copy_from_slice(part);
        }
    }
    adam.time =
        i32::try_from(time.unwrap_or(0)).map_err(|_| bad("step count out of range".into()))?;
    Ok(adam)
}
