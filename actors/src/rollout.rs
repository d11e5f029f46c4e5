//! The rollout actor: owns a MuJoCo environment, the grasp candidates, a grasp selector and a
//! local copy of the policy and classifier; runs episodes (grasp, then the policy) and sends
//! each finished episode with its grasp outcome to the replay buffer over zenoh.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use garla_envs::grasp::{self, GraspControllerConfig, GraspPlan};
use garla_envs::{EnvConfig, ManipulationEnv};
use garla_learner::{Device, GraspSelector, Policy, Selector, Togc, TogcConfig};
use garla_protocol::{EpisodeReport, GraspOutcome};
use garla_types::{Episode, GoalEnv, GoalObs, Transition};
use ractor::{Actor, ActorProcessingErr, ActorRef};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::delivery::Outbox;
use crate::feeds::{ControlWatch, WeightsStamp, WeightsWatch};
use crate::schedule::TicketWeights;
use crate::supervisor::Restartable;
use crate::tickets::{NextTicket, TicketSource};
use crate::{GraspTable, Metrics, RuntimeError};

/// How long an idle rollout actor (no policy yet, or paused) waits before looking again.
const IDLE_RETRY: Duration = Duration::from_millis(20);

/// Everything a rollout actor is built from (cloned for a restart).
#[derive(Debug, Clone)]
pub struct RolloutArgs {
    /// The actor's index in its process.
    pub index: usize,
    /// The task.
    pub env: EnvConfig,
    /// The grasp controller.
    pub controller: GraspControllerConfig,
    /// The candidate set.
    pub table: Arc<GraspTable>,
    /// How grasps are chosen.
    pub selector: GraspSelector,
    /// The classifier's shape (its weights come from the classifier actor).
    pub togc: TogcConfig,
    /// Seed of this actor's episodes, exploration noise and grasp choices.
    pub seed: u64,
    /// Where finished episodes go: kept and resent until the replay acknowledges them.
    pub outbox: Arc<Outbox>,
    /// The newest policy.
    pub policy: WeightsWatch,
    /// The newest classifier.
    pub classifier: WeightsWatch,
    /// Stop and pause.
    pub control: ControlWatch,
    /// Where this process counts its own episodes (`None` when the process's replay actor
    /// counts them, as in `garla train`).
    pub metrics: Option<Metrics>,
    /// [`garla_protocol::RunFingerprint::digest`] of the task and candidate set, sent with
    /// every episode.
    pub run_digest: u64,
    /// The deterministic schedule, when the run uses it: episodes are then played by ticket,
    /// with the ticket's weights and seeds instead of the newest weights and this actor's.
    pub schedule: Option<TicketSource>,
}

/// The rollout actor's messages.
#[derive(Debug)]
pub enum RolloutMsg {
    /// Run the next episode (the actor sends this to itself after each one).
    RunEpisode,
}

/// The rollout actor.
#[derive(Debug, Default, Clone, Copy)]
pub struct RolloutActor;

/// The rollout actor's state, built in `pre_start`.
pub struct RolloutState {
    args: RolloutArgs,
    env: ManipulationEnv,
    plans: HashMap<u64, GraspPlan>,
    selector: Selector,
    rng: ChaCha8Rng,
    policy: Option<Policy>,
    /// Incarnation and version of the held policy: a resumed learner's policies replace a
    /// dead one's at once, though their versions start again lower.
    policy_stamp: Option<WeightsStamp>,
    togc: Togc,
    /// Incarnation and version of the held classifier.
    classifier_stamp: Option<WeightsStamp>,
    predictions: Option<Vec<f32>>,
    episodes: u64,
    device: Device,
    /// Under the deterministic schedule: the ticket taken and not yet sent.
    ticket: Option<u64>,
    /// Under the deterministic schedule: the count whose policy and classifier are held.
    held_count: Option<u64>,
    /// Open while the actor waits (paused, no room in its outbox, no weights yet).
    idle: Option<tracing::Span>,
}

impl RolloutState {
    /// Takes the newest policy and classifier, if newer than the ones held.
    fn refresh_weights(&mut self) -> Result<(), RuntimeError> {
        let newest = self.args.policy.borrow_and_update().clone();
        if let Some(w) = newest
            // CRUCIAL: compare incarnations first; by version alone, an actor that outlived
            // its learner would ignore the resumed one until it passed the old version.
            && self.policy_stamp.is_none_or(|held| w.stamp() > held)
        {
            let policy = crate::role_span!("policy_load")
                .in_scope(|| Policy::from_bytes(&w.bytes, &self.device))?;
            tracing::debug!(
                actor = self.args.index,
                version = policy.version(),
                "new policy"
            );
            if let Some(m) = &self.args.metrics {
                m.policy_version.set(policy.version() as i64);
                m.policy_incarnation.set(w.incarnation as i64);
            }
            self.policy = Some(policy);
            self.policy_stamp = Some(w.stamp());
        }
        let newest = self.args.classifier.borrow_and_update().clone();
        if let Some(w) = newest
            && self.classifier_stamp.is_none_or(|held| w.stamp() > held)
        {
            self.togc.load_weights(&w.bytes)?;
            self.classifier_stamp = Some(w.stamp());
            self.predictions = None;
        }
        Ok(())
    }

    /// Loads a ticket's policy and classifier unless they are the ones held.
    fn load_ticket_weights(&mut self, weights: &TicketWeights) -> Result<(), RuntimeError> {
        if self.held_count == Some(weights.count) {
            return Ok(());
        }
        let policy = crate::role_span!("policy_load")
            .in_scope(|| Policy::from_bytes(&weights.policy.bytes, &self.device))?;
        self.policy = Some(policy);
        self.policy_stamp = Some(weights.policy.stamp());
        match &weights.classifier {
            Some(c) => {
                self.togc.load_weights(&c.bytes)?;
                self.classifier_stamp = Some(c.stamp());
            }
            None => self.classifier_stamp = None,
        }
        self.predictions = None;
        self.held_count = Some(weights.count);
        Ok(())
    }

    /// One episode: choose a grasp, execute it, run the policy until success or the step
    /// limit. With a schedule slot, its grasp choice, grasp seed and exploration noise come
    /// from the slot's seed (the same for every agent of the run seed), else from this
    /// actor's streams.
    fn run_episode(&mut self, slot: Option<u64>) -> Result<EpisodeReport, RuntimeError> {
        let policy = self.policy.as_ref().expect("checked by the caller");
        let classifier_version = self.classifier_stamp.map_or(0, |held| held.version);
        if classifier_version > 0 && self.predictions.is_none() {
            let _span = crate::role_span!("classifier_predict");
            self.predictions = Some(self.togc.predict_success(self.args.table.inputs())?);
        }
        let mut slot_streams = None;
        let (selector, rng) = match (slot, &self.args.schedule) {
            (Some(slot), Some(schedule)) => {
                let mut seeds = ChaCha8Rng::seed_from_u64(schedule.episode_seed(slot));
                let selector = Selector::new(self.args.selector.clone(), seeds.next_u64());
                let rng = ChaCha8Rng::seed_from_u64(seeds.next_u64());
                let (selector, rng) = slot_streams.insert((selector, rng));
                (selector, rng)
            }
            _ => (&mut self.selector, &mut self.rng),
        };
        let id = selector.select(self.args.table.ids(), self.predictions.as_deref())?;
        let entry = self
            .args
            .table
            .get(id)
            .expect("the selector picks among the table's ids");
        let grasping = crate::role_span!("grasp_execute");
        let plan = match self.plans.get(&id) {
            Some(plan) => *plan,
            None => {
                let plan = grasp::plan(&mut self.env, &entry.world_pose, &self.args.controller)?
                    .map_err(|reason| {
                        RuntimeError::actor("rollout")(format!(
                            "grasp {id} of the candidate set is not reachable here ({reason:?}): \
                             every process of a run must use the same config"
                        ))
                    })?;
                self.plans.insert(id, plan);
                plan
            }
        };
        let seed = rng.next_u64();
        let execution = grasp::execute(
            &mut self.env,
            &plan,
            &entry.world_pose,
            seed,
            &self.args.controller,
        )?;
        drop(grasping);
        let s_g = execution.s_g.policy_input();
        let version = policy.version();
        let episode = play(&mut self.env, policy, execution.s_g, true, rng)?;
        let label = episode.succeeded();
        let steps = episode.len() as u64;
        self.episodes += 1;
        if let Some(m) = &self.args.metrics {
            m.record_episode(label, steps, version);
        }
        Ok(EpisodeReport {
            episode,
            grasp: GraspOutcome {
                grasp_id: id as u32,
                s_g,
                label,
            },
            policy_version: version,
            classifier_version,
            env_steps: steps,
            run_digest: self.args.run_digest,
            schedule_slot: slot,
        })
    }

    /// Under the deterministic schedule: plays the held (or next) ticket once its weights
    /// are published and sends it; `false` when it must wait. A ticket whose episode was
    /// not sent goes back to the schedule, so another actor plays it.
    async fn scheduled_episode(
        &mut self,
        schedule: &TicketSource,
        paused: bool,
    ) -> Result<bool, RuntimeError> {
        if paused || !self.args.outbox.has_room() {
            return Ok(false);
        }
        let (ticket, weights) = match schedule.next(self.ticket, self.held_count).await? {
            NextTicket::Play { ticket, weights } => (ticket, weights),
            NextTicket::Wait { ticket } => {
                self.ticket = ticket;
                return Ok(false);
            }
            // Every episode of the target is handed out: wait for the stop.
            NextTicket::Done => return Ok(false),
        };
        self.ticket = Some(ticket);
        let loaded = weights.map_or(Ok(()), |w| self.load_ticket_weights(&w));
        let played = match loaded {
            Ok(()) => tokio::task::block_in_place(|| self.run_episode(Some(ticket))),
            Err(e) => Err(e),
        };
        self.ticket = None;
        let sent = match played {
            Ok(report) => {
                let _span = crate::role_span!("episode_send");
                self.args.outbox.send(report).await.map(|_| ())
            }
            Err(e) => Err(e),
        };
        if let Err(e) = sent {
            schedule.return_ticket(ticket);
            return Err(e);
        }
        Ok(true)
    }
}

/// Runs `policy` from the post-grasp observation `s_g` until success or the step limit (with
/// `explore`, its exploration noise on every action): the episode, each transition stamped
/// with the policy's version. The rollout actor and `garla truth` play episodes with it.
pub fn play(
    env: &mut ManipulationEnv,
    policy: &Policy,
    s_g: GoalObs,
    explore: bool,
    rng: &mut ChaCha8Rng,
) -> Result<Episode, RuntimeError> {
    play_observed(env, policy, s_g, explore, rng, |_, _| {})
}

/// [`play`], calling `after_step` with the environment and the transition after every step
/// (`garla render` draws a frame there); the episode is the same as [`play`]'s.
pub fn play_observed(
    env: &mut ManipulationEnv,
    policy: &Policy,
    s_g: GoalObs,
    explore: bool,
    rng: &mut ChaCha8Rng,
    mut after_step: impl FnMut(&ManipulationEnv, &Transition),
) -> Result<Episode, RuntimeError> {
    let version = policy.version();
    let mut obs = s_g;
    let mut transitions = Vec::with_capacity(env.max_episode_steps());
    loop {
        let action = crate::role_span!("policy_act")
            .in_scope(|| policy.act(&obs.policy_input(), explore, rng))?;
        let step = crate::role_span!("env_step").in_scope(|| env.step(&action))?;
        let done = step.terminated || step.truncated;
        transitions.push(Transition {
            observation: obs.observation,
            achieved_goal: obs.achieved_goal,
            desired_goal: obs.desired_goal,
            action,
            reward: step.reward,
            next_observation: step.obs.observation.clone(),
            next_achieved_goal: step.obs.achieved_goal.clone(),
            terminated: step.terminated,
            truncated: step.truncated,
            policy_version: version,
        });
        after_step(env, transitions.last().expect("just pushed"));
        obs = step.obs;
        if done {
            return Ok(Episode { transitions });
        }
    }
}

impl Actor for RolloutActor {
    type Msg = RolloutMsg;
    type State = RolloutState;
    type Arguments = RolloutArgs;

    async fn pre_start(
        &self,
        myself: ActorRef<Self::Msg>,
        args: RolloutArgs,
    ) -> Result<Self::State, ActorProcessingErr> {
        let env = tokio::task::block_in_place(|| ManipulationEnv::new(args.env.clone()))?;
        let device = Device::flex();
        let togc = Togc::new(args.togc.clone(), &device)?;
        args.table.check_fits(&togc)?;
        let mut seeds = ChaCha8Rng::seed_from_u64(args.seed);
        let selector = Selector::new(args.selector.clone(), seeds.next_u64());
        let rng = ChaCha8Rng::seed_from_u64(seeds.next_u64());
        myself.cast(RolloutMsg::RunEpisode)?;
        Ok(RolloutState {
            args,
            env,
            plans: HashMap::new(),
            selector,
            rng,
            policy: None,
            policy_stamp: None,
            togc,
            classifier_stamp: None,
            predictions: None,
            episodes: 0,
            device,
            ticket: None,
            held_count: None,
            idle: None,
        })
    }

    async fn handle(
        &self,
        myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match message {
            RolloutMsg::RunEpisode => {
                let control = *state.args.control.borrow();
                if control.stopped {
                    if let (Some(schedule), Some(ticket)) =
                        (&state.args.schedule, state.ticket.take())
                    {
                        schedule.return_ticket(ticket);
                    }
                    tracing::debug!(
                        actor = state.args.index,
                        episodes = state.episodes,
                        "stopping"
                    );
                    myself.stop(Some("run stopped".into()));
                    return Ok(());
                }
                if let Some(schedule) = state.args.schedule.clone() {
                    if state.scheduled_episode(&schedule, control.paused).await? {
                        state.idle = None;
                        myself.cast(RolloutMsg::RunEpisode)?;
                    } else {
                        state
                            .idle
                            .get_or_insert_with(|| crate::role_span!("actor_idle"));
                        myself.send_after(IDLE_RETRY, || RolloutMsg::RunEpisode);
                    }
                    return Ok(());
                }
                // Weights are loaded only when an episode can start (a load takes
                // milliseconds: done on every idle retry it took a fifth of a core).
                if !control.paused && state.args.outbox.has_room() {
                    state.refresh_weights()?;
                }
                if control.paused || state.policy.is_none() || !state.args.outbox.has_room() {
                    // No policy yet (waiting for the learner), the learner is behind, or
                    // the replay has not acknowledged this process's last episodes.
                    state
                        .idle
                        .get_or_insert_with(|| crate::role_span!("actor_idle"));
                    myself.send_after(IDLE_RETRY, || RolloutMsg::RunEpisode);
                    return Ok(());
                }
                state.idle = None;
                let report = tokio::task::block_in_place(|| state.run_episode(None))?;
                let _span = crate::role_span!("episode_send");
                state.args.outbox.send(report).await?;
                myself.cast(RolloutMsg::RunEpisode)?;
            }
        }
        Ok(())
    }
}

impl Restartable for RolloutActor {
    fn for_restart(args: &Self::Arguments, restart: u64) -> Self::Arguments {
        RolloutArgs {
            seed: crate::run_config::actor_seed(args.seed, 1_000_000 + restart),
            ..args.clone()
        }
    }
}
