//! The classifier actor: holds the grasp dataset (each grasp's latest `s_g` and label),
//! recomputes WeightGrasp's flipping-mass weights with the newest policy and critics, retrains
//! the TOGC after new outcomes and broadcasts it. Outcomes that arrive while it trains are
//! all learned from in the next single training.

use std::sync::Arc;

use garla_learner::{Device, Policy, Togc, WeightGraspConfig, classifier_bytes, weigh_grasps};
use garla_protocol::{ClassifierWeights, GraspOutcome, Message, MessageKind};
use ractor::{Actor, ActorProcessingErr, ActorRef, RpcReplyPort};

use crate::feeds::WeightsWatch;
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
    Outcome(GraspOutcome),
    /// Train once on the dataset as it is now.
    Train,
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
}

impl ClassifierState {
    fn refresh_policy(&mut self) -> Result<(), ActorProcessingErr> {
        let newest = self.args.policy.borrow_and_update().clone();
        if let Some(w) = newest
            && self.policy.as_ref().is_none_or(|p| w.version > p.version())
        {
            self.policy = Some(Policy::from_bytes(&w.bytes, &self.device)?);
        }
        Ok(())
    }

    /// WeightGrasp weights and one training of `epochs`; the mean weight.
    fn train(&mut self) -> Result<f32, ActorProcessingErr> {
        let (states, labels) = self.args.togc.states_and_labels();
        let weights = match &self.policy {
            Some(policy) => weigh_grasps(policy, &states, &labels, &self.args.weighting)?.weights,
            // Before the first policy arrives there are no critics to weigh with.
            None => vec![1.0; labels.len()],
        };
        let epochs = self.args.togc.config().epochs;
        self.args.togc.train_epochs(epochs, &weights)?;
        Ok(weights.iter().sum::<f32>() / weights.len().max(1) as f32)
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
        let latest = args
            .transport
            .serve_latest(MessageKind::ClassifierWeights)
            .await?;
        if args.version > 0 {
            // A resumed classifier serves its weights at once.
            let message = Message::ClassifierWeights(ClassifierWeights {
                version: args.version,
                bytes: args.togc.weights_bytes()?,
            });
            latest.publish(&args.transport, &message).await?;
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
        })
    }

    async fn handle(
        &self,
        myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match message {
            ClassifierMsg::Outcome(outcome) => {
                let id = u64::from(outcome.grasp_id);
                let Some(entry) = state.args.table.get(id) else {
                    tracing::warn!(
                        grasp_id = id,
                        "outcome for a grasp that is not a candidate of this run; dropped"
                    );
                    state.args.metrics.record_drop("unknown_grasp");
                    return Ok(());
                };
                state
                    .args
                    .togc
                    .record(id, entry.togc_pose, outcome.s_g, outcome.label);
                state
                    .args
                    .metrics
                    .grasp_dataset_size
                    .set(state.args.togc.dataset().len() as i64);
                if !state.train_pending && state.args.togc.ready() {
                    state.train_pending = true;
                    myself.cast(ClassifierMsg::Train)?;
                }
            }
            ClassifierMsg::Train => {
                state.train_pending = false;
                state.refresh_policy()?;
                let mean_weight = tokio::task::block_in_place(|| state.train())?;
                state.args.version += 1;
                let message = Message::ClassifierWeights(ClassifierWeights {
                    version: state.args.version,
                    bytes: state.args.togc.weights_bytes()?,
                });
                state
                    .latest
                    .publish(&state.args.transport, &message)
                    .await?;
                let m = &state.args.metrics;
                m.classifier_trainings.inc();
                m.grasp_weight_mean.set(f64::from(mean_weight));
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
