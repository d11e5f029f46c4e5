//! One clutter-clearing trial's rules (§3.5; issue 25 item 7), apart from the physics: the
//! world proposes ranked grasps, says which are reachable and executes one; this module
//! decides what to try and when to stop. A decision takes the first reachable grasp of the
//! top 25 ([`TOP_K`]); where none is, the candidates are generated again with twice as many
//! samples, up to two more times. The seed's stop rules end a trial: the same failure on the
//! same object with the same type three times in a row; three decisions in a row without a
//! reachable grasp; the table clear. garla adds a cap on attempts (named in the result), so a
//! world that never clears cannot loop for ever.

use serde::{Deserialize, Serialize};

use crate::MmgpdError;
use crate::grasp_type::GraspType;

/// How many of the ranked grasps the motion planner is asked for before regenerating (§3.5).
pub const TOP_K: usize = 25;
/// Regenerations with twice the samples after the first generation finds nothing reachable.
pub const REGENERATIONS: usize = 2;
/// The seed's streak that ends a trial (identical failures; decisions without a reachable
/// grasp).
pub const STREAK: usize = 3;

/// A grasp the world proposes.
#[derive(Debug, Clone, PartialEq)]
pub struct Proposal {
    /// The candidate's index in the world's current decision.
    pub candidate: usize,
    /// The type.
    pub grasp_type: GraspType,
    /// The detector's success probability.
    pub probability: f32,
}

/// Why a grasp failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    /// More than one object was lifted or disturbed at once (the seed's common failure).
    SeveralObjects,
    /// The object slipped out on the way to the bin.
    Slip,
    /// A heavy object would not come up (it stayed or fell at the lift).
    HeavyObject,
    /// The fingers closed without touching the target.
    Missed,
    /// The closing fingers touched the target and pushed it out of the hand: nothing came up
    /// and the hand held nothing at the end of the close. (Until cache format 4 these counted
    /// as [`FailureCause::Missed`]: in the second run's piles 0–3, 25 of the 26 so counted
    /// had been touched during the close and pushed 12–208 mm.)
    PushedAway,
}

/// What a failed grasp did, as [`FailureCause::of`] reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FailedGrasp {
    /// Objects that came up at the lift.
    pub lifted: usize,
    /// Whether the hand touched the target at any moment of the close.
    pub touched_in_close: bool,
    /// Whether it still touched it when the fingers had stopped.
    pub held_at_close: bool,
    /// Whether the target weighs `robot.heavy_mass` or more.
    pub heavy: bool,
}

impl FailureCause {
    /// The cause of a failed grasp: several objects lifted, then one lifted and lost (a
    /// slip), then nothing lifted: never touched (missed), touched and pushed out by the
    /// close, held but too heavy, or held and not lifted (a slip at the lift).
    pub fn of(grasp: &FailedGrasp) -> FailureCause {
        match grasp {
            g if g.lifted >= 2 => FailureCause::SeveralObjects,
            g if g.lifted == 1 => FailureCause::Slip,
            g if !g.touched_in_close => FailureCause::Missed,
            g if !g.held_at_close => FailureCause::PushedAway,
            g if g.heavy => FailureCause::HeavyObject,
            _ => FailureCause::Slip,
        }
    }
}

/// What executing one grasp did.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum GraspResult {
    /// One or more objects reached the bin (their indices).
    Success {
        /// The objects carried off.
        objects: Vec<usize>,
    },
    /// It failed, on `object` (the one the grasp was aimed at, if any).
    Failure {
        /// The object aimed at.
        object: Option<usize>,
        /// Why.
        cause: FailureCause,
    },
}

/// The world a trial runs in: a scene, a detector and a robot.
pub trait ClutterWorld {
    /// Objects still on the table.
    fn objects_left(&self) -> usize;
    /// Objects carried off to the bin so far (an object knocked off the table is neither
    /// left nor removed).
    fn objects_removed(&self) -> usize;
    /// Views the scene, generates candidates from `samples` GEN samples and returns the
    /// (candidate, type) pairs of the system's types, most probable first.
    fn propose(&mut self, samples: usize) -> Result<Vec<Proposal>, MmgpdError>;
    /// Whether the arm can reach `proposal` (pre-grasp and grasp, within limits, collision
    /// free).
    fn reachable(&mut self, proposal: &Proposal) -> Result<bool, MmgpdError>;
    /// Executes `proposal`: approach, close, lift, carry to the bin, open.
    fn execute(&mut self, proposal: &Proposal) -> Result<GraspResult, MmgpdError>;
}

/// Why a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Every object was removed.
    TableClear,
    /// The same failure on the same object with the same type, [`STREAK`] times in a row.
    RepeatedFailure,
    /// [`STREAK`] decisions in a row found no reachable grasp.
    NoReachableGrasp,
    /// garla's cap on attempts was reached.
    AttemptLimit,
}

/// One executed grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AttemptRecord {
    /// The type used.
    pub grasp_type: GraspType,
    /// The detector's probability of it.
    pub probability: f32,
    /// What it did.
    pub result: GraspResult,
    /// Generations it took to find it (1: the first; up to 1 + [`REGENERATIONS`]).
    pub generations: usize,
}

/// A finished trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// Objects on the table at the start.
    pub initial_objects: usize,
    /// Objects on the table at the end.
    pub objects_left: usize,
    /// Objects carried to the bin.
    pub objects_removed: usize,
    /// Every executed grasp, in order.
    pub attempts: Vec<AttemptRecord>,
    /// Decisions that found no reachable grasp.
    pub unreachable_decisions: usize,
    /// Why it ended.
    pub stop: StopReason,
}

impl TrialResult {
    /// Successful grasps over attempted ones (the seed's grasp success rate; 0 with none).
    pub fn success_rate(&self) -> f64 {
        let successes = self
            .attempts
            .iter()
            .filter(|a| matches!(a.result, GraspResult::Success { .. }))
            .count();
        successes as f64 / self.attempts.len().max(1) as f64
    }

    /// Objects carried to the bin over objects at the start (the seed's removal rate).
    pub fn removal_rate(&self) -> f64 {
        self.objects_removed as f64 / self.initial_objects.max(1) as f64
    }

    /// Executed grasps per type, in the seed's order (its type-usage histogram).
    pub fn type_usage(&self) -> [usize; 5] {
        let mut usage = [0; 5];
        for a in &self.attempts {
            usage[a.grasp_type.index()] += 1;
        }
        usage
    }
}

/// How a trial is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialRules {
    /// GEN's samples at the first generation (doubled at each regeneration).
    pub samples: usize,
    /// The most grasps executed before the trial is stopped (garla's cap).
    pub max_attempts: usize,
}

/// Runs one trial in `world` by the seed's rules.
pub fn run_trial(
    world: &mut dyn ClutterWorld,
    rules: &TrialRules,
) -> Result<TrialResult, MmgpdError> {
    let initial_objects = world.objects_left();
    let mut attempts: Vec<AttemptRecord> = Vec::new();
    let mut unreachable_decisions = 0;
    let mut unreachable_streak = 0;
    let mut failure_streak = 0;
    let stop = loop {
        if world.objects_left() == 0 {
            break StopReason::TableClear;
        }
        if attempts.len() >= rules.max_attempts {
            break StopReason::AttemptLimit;
        }
        let mut chosen = None;
        let mut samples = rules.samples;
        for generation in 1..=1 + REGENERATIONS {
            for proposal in world.propose(samples)?.into_iter().take(TOP_K) {
                if world.reachable(&proposal)? {
                    chosen = Some((proposal, generation));
                    break;
                }
            }
            if chosen.is_some() {
                break;
            }
            samples *= 2;
        }
        let Some((proposal, generations)) = chosen else {
            unreachable_decisions += 1;
            unreachable_streak += 1;
            if unreachable_streak == STREAK {
                break StopReason::NoReachableGrasp;
            }
            continue;
        };
        unreachable_streak = 0;
        let result = world.execute(&proposal)?;
        let same_as_last = attempts.last().is_some_and(|last| {
            last.grasp_type == proposal.grasp_type
                && matches!(last.result, GraspResult::Failure { .. })
                && last.result == result
        });
        failure_streak = match result {
            GraspResult::Success { .. } => 0,
            GraspResult::Failure { .. } if same_as_last => failure_streak + 1,
            GraspResult::Failure { .. } => 1,
        };
        attempts.push(AttemptRecord {
            grasp_type: proposal.grasp_type,
            probability: proposal.probability,
            result,
            generations,
        });
        if failure_streak == STREAK {
            break StopReason::RepeatedFailure;
        }
    };
    Ok(TrialResult {
        initial_objects,
        objects_left: world.objects_left(),
        objects_removed: world.objects_removed(),
        attempts,
        unreachable_decisions,
        stop,
    })
}

#[cfg(test)]
#[path = "clutter_trial_tests.rs"]
mod tests;
