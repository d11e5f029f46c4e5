//! The classifier actor: holds the grasp dataset (each grasp's latest `s_g` and label),
//! recomputes WeightGrasp's flipping-mass weights with the newest policy and critics, retrains
//! the TOGC after new outcomes and broadcasts it. Outcomes that arrive while it trains are
//! all learned from in the next single training. Every training appends a row to the run
//! folder's `weights.csv` (see [`crate::logs::WeightsRow`]).

use std::sync::Arc;

use garla_learner::{Device, Policy, Togc, WeightGraspConfig, classifier_bytes, weigh_grasps};
use garla_protocol::{ClassifierWeights, GraspOutcome, Message, MessageKind};
use ractor::{Actor, ActorProcessingErr, ActorRef, RpcReplyPort};

use crate::feeds::{VersionedBytes, WeightsWatch};
use crate::logs::{WeightsLog, WeightsRow};
use crate::schedule::DeterministicSchedule;
use crate::{GraspTable, LatestValue, Metrics, Transport};

/// Everything the classifier actor is built from.
pub struct ClassifierArgs {
    /// The TOGC (fresh, or restored with its dataset).
    pub togc: Togc,
    /// Its version so far (trainings; 0 when fresh).
    pub version: u64,
    /// Flipping-mass or unweighted.
    pub weighting: WeightGraspConfig,
    /// The candidate set (the TOGC's pose input by grasp id).
    pub table: Arc<GraspTable>,
    /// The newest policy and critics, for WeightGrasp.
    pub policy: WeightsWatch,
    /// The process's zenoh session.
    pub transport: Arc<Transport>,
    /// The run's metrics.
    pub metrics: Metrics,
    /// `weights.csv` of the run folder.
    pub log: WeightsLog,
    /// Episodes stored so far (the checkpoint's count on resume).
    pub episodes: u64,
    /// The learner process's incarnation (its run's resumes so far), sent with the weights.
    pub incarnation: u64,
    /// The deterministic schedule, when the run uses it: outcomes then come from the learner
    /// ([`ClassifierMsg::Scheduled`]), each trained on at once, and every count's classifier
    /// is published to it.
    pub schedule: Option<Arc<DeterministicSchedule>>,
}

/// What the classifier reports about itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifierStatus {
    /// Trainings so far.
    pub version: u64,
    /// Grasps in the dataset.
    pub dataset: usize,
    /// Positive and negative labels.
    pub positives: usize,
    /// Negative labels.
    pub negatives: usize,
}

/// The classifier actor's messages.
#[derive(Debug)]
pub enum ClassifierMsg {
    /// A grasp outcome: stored (overwriting the grasp's previous one), then a training is
    /// scheduled unless one is already pending.
    Outcome {
        /// The outcome.
        outcome: GraspOutcome,
        /// Its episode's number in the run.
        episode: u64,
    },
    /// Train once on the dataset as it is now.
    Train,
    /// Under the deterministic schedule: the outcome of the episode that made the learner's
    /// count `count`, with the policy published at that count. It is stored and trained on at
    /// once with that policy's critics (not the newest), and the classifier of count `count`
    /// published to the schedule, trained or not.
    Scheduled {
        /// The outcome.
        outcome: GraspOutcome,
        /// Its episode's number in the run.
        episode: u64,
        /// Episodes the learner has learned from, this one included.
        count: u64,
        /// The policy (and critics) at that count.
        policy: Arc<VersionedBytes>,
    },
    /// The TOGC's checkpoint bytes and its version.
    Snapshot(RpcReplyPort<Result<(Vec<u8>, u64), String>>),
    /// The dataset's size and the version.
    Status(RpcReplyPort<ClassifierStatus>),
}

/// The classifier actor.
#[derive(Debug, Default, Clone, Copy)]
pub struct ClassifierActor;

/// The classifier actor's state.
pub struct ClassifierState {
    args: ClassifierArgs,
    latest: LatestValue,
    train_pending: bool,
    policy: Option<Policy>,
    device: Device,
    /// The weights last published (`None` before the first training).
    published: Option<Arc<VersionedBytes>>,
}

impl ClassifierState {
    /// Stores a grasp outcome in the dataset; `false` (counted, logged) for a grasp that is
    /// not a candidate of this run.
    fn record(&mut self, outcome: GraspOutcome, episode: u64) -> Result<bool, ActorProcessingErr> {
        self.args.episodes = self.args.episodes.max(episode);
        let id = u64::from(outcome.grasp_id);
        let Some(entry) = self.args.table.get(id) else {
            tracing::warn!(
                grasp_id = id,
                "outcome for a grasp that is not a candidate of this run; dropped"
            );
            self.args.metrics.record_drop("unknown_grasp");
            return Ok(false);
        };
        self.args
            .togc
            .record(id, entry.togc_input, outcome.s_g, outcome.label)?; // fits: checked in pre_start
        self.args
            .metrics
            .grasp_dataset_size
            .set(self.args.togc.dataset().len() as i64);
        Ok(true)
    }

    /// One training with the held policy's critics, its `weights.csv` row, and the new
    /// weights published.
    async fn train_and_publish(&mut self) -> Result<(), ActorProcessingErr> {
        let row = tokio::task::block_in_place(|| self.train())?;
        self.args.log.append(&row)?;
        self.args.version += 1;
        let weights = VersionedBytes {
            version: self.args.version,
            incarnation: self.args.incarnation,
            bytes: self.args.togc.weights_bytes()?,
        };
        let message = Message::ClassifierWeights(weights.classifier_weights());
        self.latest.publish(&self.args.transport, &message).await?;
        self.published = Some(Arc::new(weights));
        let m = &self.args.metrics;
        m.classifier_trainings.inc();
        m.grasp_weight_mean.set(f64::from(row.weight_mean));
        Ok(())
    }

    fn refresh_policy(&mut self) -> Result<(), ActorProcessingErr> {
        let newest = self.args.policy.borrow_and_update().clone();
        if let Some(w) = newest
            && self.policy.as_ref().is_none_or(|p| w.version > p.version())
        {
            self.policy = Some(Policy::from_bytes(&w.bytes, &self.device)?);
        }
        Ok(())
    }

    /// WeightGrasp weights and one training of `epochs`; the row for `weights.csv` (its
    /// classifier version is the one this training will make).
    fn train(&mut self) -> Result<WeightsRow, ActorProcessingErr> {
        let (states, labels) = self.args.togc.states_and_labels();
        let (weights, critic, policy_version) = match &self.policy {
            Some(policy) => {
                let w = crate::role_span!("weightgrasp")
                    .in_scope(|| weigh_grasps(policy, &states, &labels, &self.args.weighting))?;
                let critic = (w.threshold, w.critic_agreement);
                (w.weights, Some(critic), policy.version())
            }
            // Before the first policy arrives there are no critics to weigh with.
            None => (vec![1.0; labels.len()], None, 0),
        };
        let epochs = self.args.togc.config().epochs;
        let loss = crate::role_span!("classifier_train")
            .in_scope(|| self.args.togc.train_epochs(epochs, &weights))?;
        let n = weights.len().max(1) as f32;
        Ok(WeightsRow {
            episode: self.args.episodes,
            classifier_version: self.args.version + 1,
            policy_version,
            dataset: labels.len(),
            positives: labels.iter().filter(|&&l| l).count(),
            threshold: critic.map(|(threshold, _)| threshold),
            weight_mean: weights.iter().sum::<f32>() / n,
            weight_min: weights.iter().copied().fold(f32::INFINITY, f32::min),
            weight_max: weights.iter().copied().fold(f32::NEG_INFINITY, f32::max),
            critic_agreement: critic.map(|(_, agreement)| agreement),
            loss,
        })
    }
}

impl Actor for ClassifierActor {
    type Msg = ClassifierMsg;
    type State = ClassifierState;
    type Arguments = ClassifierArgs;

    async fn pre_start(
        &self,
        _myself: ActorRef<Self::Msg>,
        args: ClassifierArgs,
    ) -> Result<Self::State, ActorProcessingErr> {
        args.table.check_fits(&args.togc)?;
        let latest = args
            .transport
            .serve_latest(MessageKind::ClassifierWeights)
            .await?;
        let mut published = None;
        if args.version > 0 {
            // A resumed classifier serves its weights at once.
            let weights = VersionedBytes {
                version: args.version,
                incarnation: args.incarnation,
                bytes: args.togc.weights_bytes()?,
            };
            let message = Message::ClassifierWeights(ClassifierWeights {
                version: weights.version,
                incarnation: weights.incarnation,
                bytes: weights.bytes.clone(),
            });
            latest.publish(&args.transport, &message).await?;
            published = Some(Arc::new(weights));
        }
        args.metrics
            .grasp_dataset_size
            .set(args.togc.dataset().len() as i64);
        Ok(ClassifierState {
            args,
            latest,
            train_pending: false,
            policy: None,
            device: Device::flex(),
            published,
        })
    }

    async fn handle(
        &self,
        myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match message {
            ClassifierMsg::Outcome { outcome, episode } => {
                let recorded = state.record(outcome, episode)?;
                if recorded && !state.train_pending && state.args.togc.ready() {
                    state.train_pending = true;
                    myself.cast(ClassifierMsg::Train)?;
                }
            }
            ClassifierMsg::Train => {
                state.train_pending = false;
                // CRUCIAL: before the first training (or always, with the `every_training`
                // gate), outcomes that arrived since this training was scheduled may have
                // overwritten positives with negatives (or the reverse), so the dataset can
                // fall below min_per_class again; the selector then keeps the last weights.
                if !state.args.togc.ready() {
                    let (positives, negatives) = state.args.togc.class_counts();
                    tracing::debug!(
                        positives,
                        negatives,
                        "classifier training skipped: too few of one class since it was scheduled"
                    );
                    return Ok(());
                }
                state.refresh_policy()?;
                state.train_and_publish().await?;
            }
            ClassifierMsg::Scheduled {
                outcome,
                episode,
                count,
                policy,
            } => {
                let recorded = state.record(outcome, episode)?;
                if recorded && state.args.togc.ready() {
                    // CRUCIAL: the critics of the policy at this count, not the newest: the
                    // learner may already be further on.
                    state.policy = Some(Policy::from_bytes(&policy.bytes, &state.device)?);
                    state.train_and_publish().await?;
                }
                if let Some(schedule) = &state.args.schedule {
                    schedule.publish_classifier(count, state.published.clone());
                }
            }
            ClassifierMsg::Snapshot(reply) => {
                let bytes = classifier_bytes(&state.args.togc)
                    .map(|b| (b, state.args.version))
                    .map_err(|e| e.to_string());
                let _ = reply.send(bytes);
            }
            ClassifierMsg::Status(reply) => {
                let (positives, negatives) = state.args.togc.class_counts();
                let _ = reply.send(ClassifierStatus {
                    version: state.args.version,
                    dataset: state.args.togc.dataset().len(),
                    positives,
                    negatives,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;
    use std::time::Duration;

    use garla_envs::osc::Pose;
    use garla_learner::{Td3, Td3Config, TogcConfig};
    use garla_types::POSE_DIM;
    use nalgebra::{Rotation3, Vector3};
    use ractor::call;
    use tokio::task::JoinHandle;

    use super::*;
    use crate::feeds::VersionedBytes;
    use crate::logs::{CsvLog, WEIGHTS_CSV_HEADER};
    use crate::{GraspEntry, TransportConfig};

    fn outcome(grasp_id: u32, label: bool, episode: u64) -> ClassifierMsg {
        ClassifierMsg::Outcome {
            outcome: GraspOutcome {
                grasp_id,
                s_g: vec![0.0; 4],
                label,
            },
            episode,
        }
    }

    /// A TOGC (min_per_class 2) holding grasps 0, 1 positive and 2, 3 negative, each with its
    /// own `s_g`.
    fn ready_togc() -> Togc {
        let config = TogcConfig {
            min_per_class: 2,
            ..TogcConfig::default()
        };
        let mut togc = Togc::new(config, &Device::flex()).unwrap();
        for (id, label) in [(0, true), (1, true), (2, false), (3, false)] {
            togc.record(id, [id as f32; POSE_DIM], vec![id as f32 * 0.3; 4], label)
                .unwrap();
        }
        assert!(togc.ready());
        togc
    }

    /// The classifier actor over a 4-grasp table, logging into `dir/weights.csv`.
    async fn spawn_classifier(
        togc: Togc,
        policy: WeightsWatch,
        dir: &Path,
    ) -> (ActorRef<ClassifierMsg>, JoinHandle<()>) {
        let entries = (0..4)
            .map(|id| GraspEntry {
                id,
                togc_input: [id as f32; POSE_DIM].into(),
                world_pose: Pose {
                    position: Vector3::zeros(),
                    rotation: Rotation3::identity(),
                },
            })
            .collect();
        let transport = Transport::open(&TransportConfig::default(), "classifier-test", "t")
            .await
            .unwrap();
        let (actor, handle) = Actor::spawn(
            None,
            ClassifierActor,
            ClassifierArgs {
                togc,
                version: 0,
                weighting: WeightGraspConfig::default(),
                table: Arc::new(GraspTable::new(entries)),
                policy,
                transport: Arc::new(transport),
                metrics: Metrics::new(),
                log: CsvLog::open(&dir.join("weights.csv"), None).unwrap(),
                episodes: 0,
                incarnation: 0,
                schedule: None,
            },
        )
        .await
        .unwrap();
        (actor, handle)
    }

    /// A training scheduled when the dataset was ready, reached after an outcome that
    /// overwrote a positive with a negative, is skipped: the actor keeps running and keeps
    /// its version. (Messages from one sender arrive in order, so the explicit `Train` stands
    /// for the one the fourth outcome scheduled.)
    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_training_that_finds_too_few_of_one_class_is_skipped_not_failed() {
        let dir = tempfile::tempdir().unwrap();
        let (_policy_tx, policy) = tokio::sync::watch::channel(None);
        let (actor, handle) = spawn_classifier(ready_togc(), policy, dir.path()).await;
        // Grasp 0 turns negative, then the training scheduled before it arrives.
        actor.cast(outcome(0, false, 1)).unwrap();
        actor.cast(ClassifierMsg::Train).unwrap();
        let status = call!(actor, ClassifierMsg::Status).expect("the classifier is alive");
        assert_eq!(
            status,
            ClassifierStatus {
                version: 0,
                dataset: 4,
                positives: 1,
                negatives: 3,
            }
        );
        actor.stop(None);
        handle.await.unwrap();
        let log = std::fs::read_to_string(dir.path().join("weights.csv")).unwrap();
        assert_eq!(
            log,
            format!("{WEIGHTS_CSV_HEADER}\n"),
            "no training, no row"
        );
    }

    /// A training appends one row to weights.csv whose values are WeightGrasp's, computed
    /// independently here from the same dataset and policy.
    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_training_logs_its_weights_row() {
        let dir = tempfile::tempdir().unwrap();
        let td3 = Td3::new(
            Td3Config {
                hidden: [8, 8],
                ..Td3Config::default()
            },
            4,
            6,
            &Device::flex(),
        )
        .unwrap();
        let (policy_tx, policy) = tokio::sync::watch::channel(None);
        policy_tx
            .send(Some(Arc::new(VersionedBytes {
                version: td3.policy_version(),
                incarnation: 0,
                bytes: td3.export_policy().unwrap(),
            })))
            .unwrap();
        let (actor, handle) = spawn_classifier(ready_togc(), policy, dir.path()).await;
        // Episode 7's outcome (grasp 0 succeeded again, from s_g = 0) schedules a training.
        actor.cast(outcome(0, true, 7)).unwrap();
        let mut status = call!(actor, ClassifierMsg::Status).unwrap();
        for _ in 0..200 {
            if status.version == 1 {
                break;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
            status = call!(actor, ClassifierMsg::Status).unwrap();
        }
        assert_eq!(status.version, 1, "one training");
        actor.stop(None);
        handle.await.unwrap();

        let states: Vec<Vec<f32>> = (0..4).map(|id| vec![id as f32 * 0.3; 4]).collect();
        let states = [vec![vec![0.0; 4]], states[1..].to_vec()].concat();
        let labels = [true, true, false, false];
        let w = weigh_grasps(
            &td3.policy(),
            &states,
            &labels,
            &WeightGraspConfig::default(),
        )
        .unwrap();
        let log = std::fs::read_to_string(dir.path().join("weights.csv")).unwrap();
        let lines: Vec<&str> = log.lines().collect();
        assert_eq!(lines.len(), 2, "{log}");
        let f: Vec<&str> = lines[1].split(',').collect();
        let num = |k: usize| f[k].parse::<f32>().unwrap();
        assert_eq!(&f[..5], &["7", "1", "0", "4", "2"], "{log}");
        assert_eq!(num(5), w.threshold);
        let mean = w.weights.iter().sum::<f32>() / 4.0;
        assert!((num(6) - mean).abs() < 1e-5, "{log} vs {w:?}");
        assert_eq!(
            num(7),
            w.weights.iter().copied().fold(f32::INFINITY, f32::min)
        );
        assert_eq!(num(8), w.weights.iter().copied().fold(0.0, f32::max));
        assert_eq!(num(9), w.critic_agreement);
        assert!(num(10).is_finite() && num(10) > 0.0, "loss {log}");
        assert!(num(8) > num(7), "the critics tell the grasps apart: {log}");
    }
}
