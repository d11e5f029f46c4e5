//! The fixed grasp candidate set a run chooses from, as every role needs it: ids, the TOGC's
//! object-frame pose input, and the world pose the grasp controller executes.

use garla_envs::osc::Pose;
use garla_learner::{LearnerError, Togc, TogcInput};

/// One feasible grasp candidate.
#[derive(Debug, Clone)]
pub struct GraspEntry {
    /// The candidate's stable id (GEN's).
    pub id: u32,
    /// Position and canonical quaternion in the object frame, and the stability prior when the
    /// run's classifier reads one (the TOGC's input).
    pub togc_input: TogcInput,
    /// The grasp pose in the world, for the grasp controller.
    pub world_pose: Pose,
}

/// The candidate set, in a fixed order.
#[derive(Debug, Clone)]
pub struct GraspTable {
    entries: Vec<GraspEntry>,
    ids: Vec<u64>,
    inputs: Vec<TogcInput>,
}

impl GraspTable {
    /// A table of `entries` (their order is the selector's).
    pub fn new(entries: Vec<GraspEntry>) -> Self {
        let ids = entries.iter().map(|e| u64::from(e.id)).collect();
        let inputs = entries.iter().map(|e| e.togc_input).collect();
        Self {
            entries,
            ids,
            inputs,
        }
    }

    /// The run fingerprint of this candidate set for `task`: its size and a digest of every
    /// candidate's id and TOGC input (the pose, and the stability prior where there is one), in
    /// table order, so processes whose classifiers read different inputs do not join one run.
    pub fn fingerprint(&self, task: &str) -> garla_protocol::RunFingerprint {
        let mut digest = garla_support::hash::Fnv1a::default();
        for (id, input) in self.ids.iter().zip(&self.inputs) {
            digest.write(&id.to_le_bytes());
            for v in input.pose.iter().chain(&input.stability) {
                digest.write(&v.to_bits().to_le_bytes());
            }
        }
        garla_protocol::RunFingerprint {
            task: task.to_string(),
            candidates: self.entries.len() as u32,
            candidates_digest: digest.finish(),
        }
    }

    /// Every candidate id, in table order.
    pub fn ids(&self) -> &[u64] {
        &self.ids
    }

    /// Every candidate's TOGC input, in table order.
    pub fn inputs(&self) -> &[TogcInput] {
        &self.inputs
    }

    /// Refuses a table whose inputs do not fit `togc` (a stability prior it does not read, or
    /// lacks one it reads), naming the first grasp that does not: checked when an actor
    /// starts, so an unfit table is a supervised start failure, not a lost outcome later.
    pub fn check_fits(&self, togc: &Togc) -> Result<(), LearnerError> {
        for (id, input) in self.ids.iter().zip(&self.inputs) {
            togc.check_input(input, &format!("grasp {id} of the candidate table"))?;
        }
        Ok(())
    }

    /// The candidate with `id`.
    pub fn get(&self, id: u64) -> Option<&GraspEntry> {
        self.ids
            .iter()
            .position(|&i| i == id)
            .map(|k| &self.entries[k])
    }

    /// Number of candidates.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}
