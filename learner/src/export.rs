//! A policy export taken apart in two: [`Td3::policy_snapshot`] copies what the export needs
//! (cheap: burn modules are shared, a native engine's weights are one copy), and
//! [`PolicySnapshot::export`] builds and checks the bytes, on whichever thread has time, so
//! the learner can go on updating meanwhile.

use burn::module::Module;
use garla_nets::{EnsembleMlp3, Mlp3, NamedTensor};

use crate::LearnerError;
use crate::policy::Policy;
use crate::td3::Td3;

/// The actor and critics of a [`Td3`] at one moment, to be exported as [`Policy`] bytes.
pub struct PolicySnapshot {
    actor: Mlp3,
    qf: EnsembleMlp3,
    /// A native engine's weights of the actor and the critics (the modules above then only
    /// lend their parameter ids and shapes).
    native: Option<[Vec<NamedTensor>; 2]>,
    obs_dim: usize,
    action_dim: usize,
    hidden: [usize; 2],
    exploration_noise: f32,
    version: u64,
    updates: u64,
}

impl std::fmt::Debug for PolicySnapshot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicySnapshot")
            .field("version", &self.version)
            .field("native", &self.native.is_some())
            .finish_non_exhaustive()
    }
}

impl Td3 {
    /// The current policy, copied for [`PolicySnapshot::export`].
    pub fn policy_snapshot(&self) -> PolicySnapshot {
        PolicySnapshot {
            actor: self.actor.clone(),
            qf: self.qf.clone(),
            native: self
                .native
                .as_ref()
                .map(|n| [n.network_parameters("actor"), n.network_parameters("qf")]),
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            hidden: self.config.hidden,
            exploration_noise: self.config.exploration_noise,
            version: self.actor_updates,
            updates: self.updates,
        }
    }
}

impl PolicySnapshot {
    /// The policy version it will carry.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The actor's and critics' weights as bytes, for the rollout actors and the classifier
    /// ([`Policy::from_bytes`] reads them); refused if any weight is NaN or infinite.
    pub fn export(self) -> Result<Vec<u8>, LearnerError> {
        let diverged = || LearnerError::Diverged {
            update: self.updates,
            what: "a policy or critic parameter is NaN or infinite".into(),
        };
        let (actor, qf) = match &self.native {
            None => (self.actor, self.qf),
            Some([actor, qf]) => {
                // CRUCIAL: checked before the bytes are built, as burn's would be below.
                let finite =
                    |t: &[NamedTensor]| t.iter().all(|t| t.values.iter().all(|v| v.is_finite()));
                if !(finite(actor) && finite(qf)) {
                    return Err(diverged());
                }
                let fits = "native weights fit the networks they were copied from";
                (
                    self.actor.with_values(actor, "actor").expect(fits),
                    self.qf.with_values(qf, "qf").expect(fits),
                )
            }
        };
        let policy = Policy {
            actor: actor.valid(),
            qf: qf.valid(),
            obs_dim: self.obs_dim,
            action_dim: self.action_dim,
            hidden: self.hidden,
            exploration_noise: self.exploration_noise,
            version: self.version,
        };
        // CRUCIAL: a NaN in the actor or the critics would spread to every rollout actor and
        // to the classifier's verdicts; refuse to export it.
        if self.native.is_none() && !policy.parameters_finite() {
            return Err(diverged());
        }
        policy.to_bytes()
    }
}
