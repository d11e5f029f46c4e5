//! The deterministic schedule (`run.schedule = "deterministic"`) of a run whose roles share
//! one process (`garla train`): the episode tickets the rollout actors take, and the policy
//! and classifier each ticket must be played with.
//!
//! Episode `i` (from 0) is played with the weights *at count* `k(i) = i − lag` (0 below
//! that): the policy once the learner has stored episodes `0 .. k` and made every update the
//! rate limiter allows after them, and the classifier once it has learned from their grasp
//! outcomes with that policy's critics. Its seeds are split from the run seed by `i`. So an
//! episode's content is a function of the seed and its index, whichever actor plays it and
//! whenever: the replay stores episodes in index order ([`crate::replay_actor`]), and the
//! learner alternates "store the next episode, make its updates, publish the weights at the
//! new count" ([`crate::learner_actor`]).

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tokio::sync::watch;

use crate::RuntimeError;
use crate::feeds::VersionedBytes;
use crate::logs::LossWindow;
use crate::replay_actor::Advanced;
use crate::run_config::actor_seed;

/// Weights the schedule holds, as a checkpoint keeps them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldWeights {
    /// The count they were published at.
    pub count: u64,
    /// Their version.
    pub version: u64,
    /// The incarnation of the learner that made them.
    pub incarnation: u64,
    /// The serialized network.
    pub bytes: Vec<u8>,
}

impl HeldWeights {
    fn of(count: u64, weights: &VersionedBytes) -> Self {
        Self {
            count,
            version: weights.version,
            incarnation: weights.incarnation,
            bytes: weights.bytes.clone(),
        }
    }

    fn into_weights(self) -> Arc<VersionedBytes> {
        Arc::new(VersionedBytes {
            version: self.version,
            incarnation: self.incarnation,
            bytes: self.bytes,
        })
    }
}

/// What a deterministic run's checkpoint keeps beyond the asynchronous one
/// (`checkpoint/schedule.bin`): the weights the next tickets are played with, the episode
/// whose updates were under way, and the losses since the last `learner.csv` row, so that
/// the resumed run continues exactly as the uninterrupted one would have.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScheduleCheckpoint {
    /// The policies held, by count.
    pub policies: Vec<HeldWeights>,
    /// The classifiers held, by count (`None`: still untrained at that count).
    pub classifiers: Vec<(u64, Option<HeldWeights>)>,
    /// The episode stored last whose updates were not all made yet.
    pub learning_from: Option<Advanced>,
    /// The loss sums since the last `learner.csv` row.
    pub losses: LossWindow,
}

impl ScheduleCheckpoint {
    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        bincode::serde::encode_to_vec(self, bincode::config::standard())
            .expect("plain data encodes")
    }

    /// Reads the file's bytes; `path` names it in the error.
    pub fn from_bytes(bytes: &[u8], path: &str) -> Result<Self, RuntimeError> {
        let (state, used) =
            bincode::serde::decode_from_slice::<Self, _>(bytes, bincode::config::standard())
                .map_err(|e| RuntimeError::BadRunFolder {
                    path: path.into(),
                    problem: format!("is not a deterministic schedule's state: {e}"),
                })?;
        if used != bytes.len() {
            return Err(RuntimeError::BadRunFolder {
                path: path.into(),
                problem: format!("has {} bytes after its state", bytes.len() - used),
            });
        }
        Ok(state)
    }
}

/// The weights an episode is played with.
#[derive(Debug, Clone)]
pub struct TicketWeights {
    /// The count they were published at (episodes learned from).
    pub count: u64,
    /// The policy (with its critics).
    pub policy: Arc<VersionedBytes>,
    /// The classifier, `None` while it has never been trained.
    pub classifier: Option<Arc<VersionedBytes>>,
}

/// The shared state of one run's deterministic schedule.
#[derive(Debug)]
pub struct DeterministicSchedule {
    seed: u64,
    lag: u64,
    /// Tickets at or above this are never handed out (0: no limit).
    episodes_target: u64,
    inner: Mutex<Inner>,
    /// Set once the classifier has learned from the last episode of the target.
    finished: watch::Sender<bool>,
}

#[derive(Debug, Default)]
struct Inner {
    next_ticket: u64,
    /// Tickets whose actor failed before sending the episode: handed out again first.
    returned: BTreeSet<u64>,
    policies: BTreeMap<u64, Arc<VersionedBytes>>,
    classifiers: BTreeMap<u64, Option<Arc<VersionedBytes>>>,
    /// Episodes the learner has stored (the highest policy count published).
    stored: u64,
    /// Tickets handed to actor processes over zenoh and not stored yet: who asked last, and
    /// when.
    granted: BTreeMap<u64, (String, Instant)>,
}

impl DeterministicSchedule {
    /// A fresh run's schedule: tickets from 0, no weights yet (the learner publishes count
    /// 0's policy as it starts; the classifier's count 0 is "untrained").
    pub fn new(seed: u64, lag: u64, episodes_target: u64) -> Arc<Self> {
        let mut inner = Inner::default();
        inner.classifiers.insert(0, None);
        Arc::new(Self {
            seed,
            lag,
            episodes_target,
            inner: Mutex::new(inner),
            finished: watch::channel(false).0,
        })
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic elsewhere cannot leave these maps half-written: each method changes them
        // in one statement.
        self.inner
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The count of the weights episode `ticket` is played with.
    pub fn count_for(&self, ticket: u64) -> u64 {
        ticket.saturating_sub(self.lag)
    }

    /// The seed of episode `ticket`'s grasp choice, grasp execution and exploration noise:
    /// the same for every agent of an experiment that shares the run seed.
    pub fn episode_seed(&self, ticket: u64) -> u64 {
        actor_seed(self.seed ^ 0xE915_0DE5, ticket)
    }

    /// The next episode to play (a returned one first); `None` once the target's episodes
    /// are all handed out.
    pub fn take_ticket(&self) -> Option<u64> {
        let mut inner = self.lock();
        if let Some(ticket) = inner.returned.pop_first() {
            return Some(ticket);
        }
        let ticket = inner.next_ticket;
        if self.episodes_target > 0 && ticket >= self.episodes_target {
            return None;
        }
        inner.next_ticket += 1;
        Some(ticket)
    }

    /// The ticket of an actor process (`sender`, over zenoh): the one it says it holds
    /// (`held`) if that was handed out and is not stored yet; else one whose holder has not
    /// asked for `reissue_after` (it may have died; its episode is the same whoever plays it,
    /// and the replay keeps one copy); else the next. `None` once the target's episodes are
    /// all handed out.
    pub fn grant(
        &self,
        sender: &str,
        held: Option<u64>,
        now: Instant,
        reissue_after: Duration,
    ) -> Option<u64> {
        let mut inner = self.lock();
        let ticket = held
            .filter(|&t| t >= inner.stored && t < inner.next_ticket)
            .or_else(|| {
                inner
                    .granted
                    .iter()
                    .find(|(_, (_, at))| now.saturating_duration_since(*at) >= reissue_after)
                    .map(|(&t, _)| t)
            });
        let ticket = match ticket {
            Some(t) => t,
            None => {
                drop(inner);
                let t = self.take_ticket()?;
                inner = self.lock();
                t
            }
        };
        inner.granted.insert(ticket, (sender.to_string(), now));
        Some(ticket)
    }

    /// Gives back a ticket whose episode was not sent (its actor failed): another actor
    /// plays it, with the same seeds and weights, so the run is as if nothing had failed.
    pub fn return_ticket(&self, ticket: u64) {
        self.lock().returned.insert(ticket);
    }

    /// The weights of episode `ticket`, once both are published.
    pub fn weights_for(&self, ticket: u64) -> Option<TicketWeights> {
        let count = self.count_for(ticket);
        let inner = self.lock();
        let policy = inner.policies.get(&count)?.clone();
        let classifier = inner.classifiers.get(&count)?.clone();
        Some(TicketWeights {
            count,
            policy,
            classifier,
        })
    }

    /// The learner's policy after it learned from `count` episodes. Policies no ticket can
    /// need any more (below `count − lag`: every episode not yet stored is at `count` or
    /// above) are dropped.
    pub fn publish_policy(&self, count: u64, policy: Arc<VersionedBytes>) {
        let keep_from = count.saturating_sub(self.lag);
        let mut inner = self.lock();
        inner.policies.insert(count, policy);
        inner.policies = inner.policies.split_off(&keep_from);
        inner.stored = inner.stored.max(count);
        inner.granted = inner.granted.split_off(&count);
    }

    /// The classifier after it learned from `count` episodes' outcomes (`None`: still
    /// untrained). The count that completes the episode target ends the run.
    pub fn publish_classifier(&self, count: u64, classifier: Option<Arc<VersionedBytes>>) {
        let keep_from = count.saturating_sub(self.lag);
        {
            let mut inner = self.lock();
            inner.classifiers.insert(count, classifier);
            inner.classifiers = inner.classifiers.split_off(&keep_from);
        }
        if self.episodes_target > 0 && count >= self.episodes_target {
            self.finished.send_replace(true);
        }
    }

    /// Becomes true once the run's last episode has been learned from by the learner and
    /// the classifier: the run's files are then complete, whatever the timing.
    pub fn finished(&self) -> watch::Receiver<bool> {
        self.finished.subscribe()
    }

    /// The weights held, for a checkpoint.
    pub fn held_weights(&self) -> (Vec<HeldWeights>, Vec<(u64, Option<HeldWeights>)>) {
        let inner = self.lock();
        let policies = inner
            .policies
            .iter()
            .map(|(&count, w)| HeldWeights::of(count, w))
            .collect();
        let classifiers = inner
            .classifiers
            .iter()
            .map(|(&count, w)| (count, w.as_deref().map(|w| HeldWeights::of(count, w))))
            .collect();
        (policies, classifiers)
    }

    /// A resumed run's schedule: tickets from `next_ticket` (the episodes its checkpoint
    /// stored) and the weights the checkpoint held.
    pub fn restore(&self, next_ticket: u64, state: &ScheduleCheckpoint) {
        let mut inner = self.lock();
        inner.next_ticket = next_ticket;
        inner.stored = next_ticket;
        inner.returned.clear();
        inner.granted.clear();
        inner.policies = state
            .policies
            .iter()
            .map(|w| (w.count, w.clone().into_weights()))
            .collect();
        inner.classifiers = state
            .classifiers
            .iter()
            .map(|(count, w)| (*count, w.clone().map(HeldWeights::into_weights)))
            .collect();
    }

    /// How many weights are held (policies, classifiers), for tests of the pruning.
    pub fn held(&self) -> (usize, usize) {
        let inner = self.lock();
        (inner.policies.len(), inner.classifiers.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(version: u64) -> Arc<VersionedBytes> {
        Arc::new(VersionedBytes {
            version,
            incarnation: 0,
            bytes: vec![version as u8],
        })
    }

    #[test]
    fn tickets_wait_for_the_weights_of_their_count_and_returned_ones_come_first() {
        let s = DeterministicSchedule::new(7, 2, 5);
        let tickets: Vec<u64> = (0..3).map(|_| s.take_ticket().unwrap()).collect();
        assert_eq!(tickets, [0, 1, 2]);
        assert!(s.weights_for(0).is_none(), "no policy published yet");
        s.publish_policy(0, weights(0));
        for t in 0..=2 {
            let w = s.weights_for(t).expect("count 0 serves tickets 0..=2");
            assert_eq!((w.count, w.policy.version), (0, 0));
            assert!(w.classifier.is_none());
        }
        assert!(s.weights_for(3).is_none(), "ticket 3 needs count 1");
        s.publish_policy(1, weights(5));
        assert!(s.weights_for(3).is_none(), "and the classifier of count 1");
        s.publish_classifier(1, Some(weights(1)));
        assert_eq!(s.weights_for(3).unwrap().policy.version, 5);
        s.return_ticket(1);
        assert_eq!(s.take_ticket(), Some(1), "a returned ticket first");
        assert_eq!(s.take_ticket(), Some(3));
        assert_eq!(s.take_ticket(), Some(4));
        assert_eq!(s.take_ticket(), None, "the target is 5 episodes");
    }

    #[test]
    fn old_weights_are_dropped_and_the_last_count_finishes_the_run() {
        let s = DeterministicSchedule::new(0, 1, 3);
        let finished = s.finished();
        for count in 0..=3 {
            s.publish_policy(count, weights(count));
            s.publish_classifier(count, Some(weights(count)));
            assert_eq!(*finished.borrow(), count == 3, "count {count}");
        }
        assert_eq!(s.held(), (2, 2), "counts 2 and 3 (lag 1)");
        assert!(s.weights_for(3).is_some(), "ticket 3 plays count 2");
        assert!(s.weights_for(1).is_none(), "count 0 is gone");
    }

    #[test]
    fn actor_processes_keep_their_tickets_and_a_silent_ones_go_to_another() {
        let s = DeterministicSchedule::new(0, 1, 10);
        let (t0, minute) = (Instant::now(), Duration::from_secs(60));
        assert_eq!(s.grant("a", None, t0, minute), Some(0));
        assert_eq!(s.grant("b", None, t0, minute), Some(1));
        assert_eq!(
            s.grant("a", Some(0), t0, minute),
            Some(0),
            "a keeps its ticket"
        );
        assert_eq!(
            s.grant("c", Some(7), t0, minute),
            Some(2),
            "a ticket never handed out is not taken on the asker's word"
        );
        let later = t0 + minute;
        assert_eq!(s.grant("b", Some(1), later, minute), Some(1));
        assert_eq!(
            s.grant("d", None, later, minute),
            Some(0),
            "a's ticket, silent for a minute, goes to d"
        );
        s.publish_policy(1, weights(1));
        assert_eq!(
            s.grant("a", Some(0), later, minute),
            Some(2),
            "ticket 0 is stored: a gets c's, silent for a minute"
        );
        assert_eq!(s.grant("c", None, later, minute), Some(3));
        let much_later = later + minute;
        assert_eq!(
            s.grant("e", None, much_later, minute),
            Some(1),
            "b went silent"
        );
    }

    #[test]
    fn episode_seeds_depend_on_the_run_seed_and_the_ticket_only() {
        let a = DeterministicSchedule::new(11, 2, 0);
        let b = DeterministicSchedule::new(11, 0, 9);
        let c = DeterministicSchedule::new(12, 2, 0);
        assert_eq!(a.episode_seed(4), b.episode_seed(4));
        assert_ne!(a.episode_seed(4), a.episode_seed(5));
        assert_ne!(a.episode_seed(4), c.episode_seed(4));
    }
}
