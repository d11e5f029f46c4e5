//! The fixed grasp candidate set a run chooses from, as every role needs it: ids, the TOGC's
//! object-frame pose input, and the world pose the grasp controller executes.

use garla_envs::osc::Pose;
use garla_learner::POSE_DIM;

/// One feasible grasp candidate.
#[derive(Debug, Clone)]
pub struct GraspEntry {
    /// The candidate's stable id (GEN's).
    pub id: u32,
    /// Position and canonical quaternion in the object frame (the TOGC's input).
    pub togc_pose: [f32; POSE_DIM],
    /// The grasp pose in the world, for the grasp controller.
    pub world_pose: Pose,
}

/// The candidate set, in a fixed order.
#[derive(Debug, Clone)]
pub struct GraspTable {
    entries: Vec<GraspEntry>,
    ids: Vec<u64>,
    poses: Vec<[f32; POSE_DIM]>,
}

impl GraspTable {
    /// A table of `entries` (their order is the selector's).
    pub fn new(entries: Vec<GraspEntry>) -> Self {
        let ids = entries.iter().map(|e| u64::from(e.id)).collect();
        let poses = entries.iter().map(|e| e.togc_pose).collect();
        Self {
            entries,
            ids,
            poses,
        }
    }

    /// The run fingerprint of this candidate set for `task`: its size and a digest of every
    /// candidate's id and TOGC pose, in table order.
    pub fn fingerprint(&self, task: &str) -> garla_protocol::RunFingerprint {
        let mut digest = garla_protocol::Fnv1a::default();
        for (id, pose) in self.ids.iter().zip(&self.poses) {
            digest.write(&id.to_le_bytes());
            for v in pose {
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

    /// Every candidate's TOGC pose, in table order.
    pub fn poses(&self) -> &[[f32; POSE_DIM]] {
        &self.poses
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
