//! A one-for-one supervisor: starts its children linked, restarts one that failed (a panic
//! or an error in a handler) with fresh arguments after an exponential backoff and counts the
//! restart, gives up once its restart budget is spent (a fault that repeats: a diverging
//! simulation, a config mistake), and stops when every child has stopped normally.

use std::collections::HashMap;
use std::time::Duration;

use ractor::{Actor, ActorId, ActorProcessingErr, ActorRef, SupervisionEvent};
use tokio::sync::watch;

use crate::Metrics;

/// An actor its supervisor can rebuild after a failure.
pub trait Restartable: Actor + Clone + Default {
    /// The arguments of the `restart`-th restart (e.g. a new seed, so a restarted actor does
    /// not replay the episodes of its predecessor).
    fn for_restart(args: &Self::Arguments, restart: u64) -> Self::Arguments;
}

/// When and how often a [`Supervisor`] restarts (RLlib's restart limits and delays).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestartPolicy {
    /// Restarts allowed over the supervisor's life, all children together; the next failure
    /// ends the supervisor with the error.
    pub budget: u32,
    /// Wait before a child's first restart; it doubles with each further failure of the same
    /// child.
    pub backoff: Duration,
    /// Longest wait before a restart.
    pub max_backoff: Duration,
}

impl RestartPolicy {
    /// The wait before restarting a child that has failed `failures` times (≥ 1).
    pub fn delay(&self, failures: u32) -> Duration {
        let doublings = failures.saturating_sub(1).min(30);
        self.backoff
            .saturating_mul(1u32 << doublings)
            .min(self.max_backoff)
    }
}

/// Arguments of a [`Supervisor`].
pub struct SupervisorArgs<A: Restartable> {
    /// One entry per child.
    pub children: Vec<A::Arguments>,
    /// Where restarts are counted (`garla_actor_restarts_total`).
    pub metrics: Metrics,
    /// Backoff and budget.
    pub policy: RestartPolicy,
    /// Set, once, to why the supervisor gave up (its budget spent), before it stops.
    pub gave_up: watch::Sender<Option<String>>,
}

/// The supervisor's messages.
#[derive(Debug)]
pub enum SupervisorMsg {
    /// Timer: restart child `index`, whose backoff has passed.
    Restart(usize),
}

/// A one-for-one supervisor of actors of type `A`.
#[derive(Debug, Default, Clone, Copy)]
pub struct Supervisor<A>(std::marker::PhantomData<fn() -> A>);

/// The supervisor's state.
pub struct SupervisorState<A: Restartable> {
    children: HashMap<ActorId, (usize, A::Arguments)>,
    /// Children waiting out their backoff, by index.
    pending: HashMap<usize, A::Arguments>,
    /// Failures so far, by child index.
    failures: HashMap<usize, u32>,
    restarts: u64,
    metrics: Metrics,
    policy: RestartPolicy,
    gave_up: watch::Sender<Option<String>>,
}

/// Sets `watch` to `why` unless it holds a reason already: the first one is kept.
fn keep_first(watch: &watch::Sender<Option<String>>, why: String) {
    watch.send_if_modified(|held| {
        let first = held.is_none();
        held.get_or_insert(why);
        first
    });
}

async fn start_child<A: Restartable>(
    myself: &ActorRef<SupervisorMsg>,
    args: A::Arguments,
) -> Result<ActorId, ActorProcessingErr> {
    let (child, _handle) = Actor::spawn_linked(None, A::default(), args, myself.get_cell()).await?;
    Ok(child.get_id())
}

impl<A> Actor for Supervisor<A>
where
    A: Restartable,
    A::Arguments: Clone + Sync,
{
    type Msg = SupervisorMsg;
    type State = SupervisorState<A>;
    type Arguments = SupervisorArgs<A>;

    async fn pre_start(
        &self,
        myself: ActorRef<Self::Msg>,
        args: SupervisorArgs<A>,
    ) -> Result<Self::State, ActorProcessingErr> {
        let mut children = HashMap::new();
        for (index, child_args) in args.children.into_iter().enumerate() {
            let id = start_child::<A>(&myself, child_args.clone()).await?;
            children.insert(id, (index, child_args));
        }
        Ok(SupervisorState {
            children,
            pending: HashMap::new(),
            failures: HashMap::new(),
            restarts: 0,
            metrics: args.metrics,
            policy: args.policy,
            gave_up: args.gave_up,
        })
    }

    async fn handle(
        &self,
        myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        let SupervisorMsg::Restart(index) = message;
        if let Some(args) = state.pending.remove(&index) {
            let id = start_child::<A>(&myself, args.clone()).await?;
            state.children.insert(id, (index, args));
        }
        Ok(())
    }

    async fn handle_supervisor_evt(
        &self,
        myself: ActorRef<Self::Msg>,
        event: SupervisionEvent,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match event {
            SupervisionEvent::ActorFailed(cell, error) => {
                let Some((index, args)) = state.children.remove(&cell.get_id()) else {
                    return Ok(());
                };
                let failures = state.failures.entry(index).or_insert(0);
                *failures += 1;
                let failures = *failures;
                if state.restarts >= u64::from(state.policy.budget) {
                    let why = format!(
                        "actor {index} failed again after {} restarts, the run's restart budget \
                         (run.restart_budget = {}), so the fault repeats rather than passes; \
                         its last error: {error}",
                        state.restarts, state.policy.budget
                    );
                    tracing::error!("{why}");
                    keep_first(&state.gave_up, why.clone());
                    state.pending.clear();
                    myself.stop_children(None);
                    myself.stop(Some(why));
                    return Ok(());
                }
                state.restarts += 1;
                state.metrics.actor_restarts.inc();
                let delay = state.policy.delay(failures);
                tracing::error!(child = index, restart = state.restarts, ?delay, %error, "actor failed; restarting it after the backoff");
                state
                    .pending
                    .insert(index, A::for_restart(&args, state.restarts));
                myself.send_after(delay, move || SupervisorMsg::Restart(index));
            }
            SupervisionEvent::ActorTerminated(cell, _, reason) => {
                if let Some((index, _)) = state.children.remove(&cell.get_id()) {
                    tracing::debug!(child = index, ?reason, "actor stopped");
                }
                if state.children.is_empty() && state.pending.is_empty() {
                    myself.stop(Some("every child stopped".into()));
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// The supervisor of the learner half's actors (replay, learner, classifier), whose state
/// cannot be rebuilt from arguments: a failure of any of them is escalated, not restarted.
/// It reports the first failure on a watch channel (the process then stops with that error,
/// and the run resumes from its last checkpoint).
#[derive(Debug, Default, Clone, Copy)]
pub struct Escalate;

/// The first failure among an [`Escalate`] supervisor's children, as `actor: error`.
pub type FailureWatch = watch::Receiver<Option<String>>;

impl Actor for Escalate {
    type Msg = ();
    type State = watch::Sender<Option<String>>;
    type Arguments = watch::Sender<Option<String>>;

    async fn pre_start(
        &self,
        _myself: ActorRef<()>,
        failure: Self::Arguments,
    ) -> Result<Self::State, ActorProcessingErr> {
        Ok(failure)
    }

    async fn handle_supervisor_evt(
        &self,
        _myself: ActorRef<()>,
        event: SupervisionEvent,
        failure: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        if let SupervisionEvent::ActorFailed(cell, error) = event {
            let name = cell.get_name().unwrap_or_else(|| cell.get_id().to_string());
            tracing::error!(actor = %name, %error, "actor failed; the run stops");
            keep_first(failure, format!("{name}: {error}"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};

    use super::*;

    /// Panics on its first message while `panics_left` > 0, then stops itself cleanly.
    #[derive(Debug, Default, Clone, Copy)]
    struct Flaky;

    #[derive(Clone)]
    struct FlakyArgs {
        panics_left: Arc<AtomicU64>,
        starts: Arc<AtomicU64>,
        seed: u64,
        seeds: Arc<std::sync::Mutex<Vec<u64>>>,
    }

    impl Actor for Flaky {
        type Msg = ();
        type State = FlakyArgs;
        type Arguments = FlakyArgs;
        async fn pre_start(
            &self,
            myself: ActorRef<()>,
            args: FlakyArgs,
        ) -> Result<FlakyArgs, ActorProcessingErr> {
            args.starts.fetch_add(1, Ordering::SeqCst);
            args.seeds.lock().expect("lock").push(args.seed);
            myself.cast(())?;
            Ok(args)
        }
        async fn handle(
            &self,
            myself: ActorRef<()>,
            _: (),
            state: &mut FlakyArgs,
        ) -> Result<(), ActorProcessingErr> {
            let left = state.panics_left.load(Ordering::SeqCst);
            if left > 0 {
                state.panics_left.store(left - 1, Ordering::SeqCst);
                panic!("injected failure");
            }
            myself.stop(None);
            Ok(())
        }
    }

    impl Restartable for Flaky {
        fn for_restart(args: &FlakyArgs, restart: u64) -> FlakyArgs {
            FlakyArgs {
                seed: args.seed + 100 * restart,
                ..args.clone()
            }
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_panicking_child_is_restarted_and_counted_then_the_supervisor_stops() {
        let args = FlakyArgs {
            panics_left: Arc::new(AtomicU64::new(3)),
            starts: Arc::new(AtomicU64::new(0)),
            seed: 1,
            seeds: Arc::default(),
        };
        let children = vec![
            args.clone(),
            FlakyArgs {
                seed: 2,
                ..args.clone()
            },
        ];
        let (metrics, gave_up_rx) = supervise_until_stopped(children, 3).await;
        assert_eq!(metrics.actor_restarts.get(), 3);
        assert_eq!(
            args.starts.load(Ordering::SeqCst),
            5,
            "2 starts + 3 restarts"
        );
        let seeds = args.seeds.lock().expect("lock").clone();
        let unique: std::collections::HashSet<_> = seeds.iter().collect();
        assert_eq!(
            unique.len(),
            seeds.len(),
            "every restart has a new seed: {seeds:?}"
        );
        assert_eq!(*gave_up_rx.borrow(), None, "3 restarts fit a budget of 3");
    }

    /// Supervises `children` with a restart budget of `budget` and 20–50 ms backoffs until
    /// the supervisor stops (at most 10 s): its metrics and why it gave up, if it did.
    async fn supervise_until_stopped(
        children: Vec<FlakyArgs>,
        budget: u32,
    ) -> (Metrics, watch::Receiver<Option<String>>) {
        let metrics = Metrics::new();
        let (gave_up, gave_up_rx) = watch::channel(None);
        let policy = RestartPolicy {
            budget,
            backoff: Duration::from_millis(20),
            max_backoff: Duration::from_millis(50),
        };
        let (_sup, handle) = Actor::spawn(
            None,
            Supervisor::<Flaky>::default(),
            SupervisorArgs {
                children,
                metrics: metrics.clone(),
                policy,
                gave_up,
            },
        )
        .await
        .expect("starts");
        tokio::time::timeout(Duration::from_secs(10), handle)
            .await
            .expect("the supervisor stops")
            .expect("joins");
        (metrics, gave_up_rx)
    }

    #[test]
    fn the_backoff_doubles_per_failure_up_to_its_cap() {
        let policy = RestartPolicy {
            budget: 10,
            backoff: Duration::from_secs(1),
            max_backoff: Duration::from_secs(60),
        };
        let delays: Vec<u64> = (1..=8).map(|f| policy.delay(f).as_secs()).collect();
        assert_eq!(delays, [1, 2, 4, 8, 16, 32, 60, 60]);
        assert_eq!(policy.delay(u32::MAX), Duration::from_secs(60));
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_fault_that_repeats_spends_the_budget_and_ends_the_supervisor_with_the_error() {
        let args = FlakyArgs {
            panics_left: Arc::new(AtomicU64::new(u64::MAX)),
            starts: Arc::new(AtomicU64::new(0)),
            seed: 1,
            seeds: Arc::default(),
        };
        let (metrics, gave_up_rx) = supervise_until_stopped(vec![args.clone()], 4).await;
        assert_eq!(metrics.actor_restarts.get(), 4);
        assert_eq!(
            args.starts.load(Ordering::SeqCst),
            5,
            "1 start + 4 restarts"
        );
        let why = gave_up_rx.borrow().clone().expect("the reason is reported");
        assert!(why.contains("run.restart_budget = 4"), "{why}");
        assert!(why.contains("injected failure"), "{why}");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_failure_under_escalate_is_reported_not_restarted() {
        let (tx, mut failure) = tokio::sync::watch::channel(None);
        let (escalate, _) = Actor::spawn(None, Escalate, tx).await.expect("starts");
        let args = FlakyArgs {
            panics_left: Arc::new(AtomicU64::new(1)),
            starts: Arc::new(AtomicU64::new(0)),
            seed: 1,
            seeds: Arc::default(),
        };
        let (_child, handle) = Actor::spawn_linked(
            Some("flaky-learner".into()),
            Flaky,
            args.clone(),
            escalate.get_cell(),
        )
        .await
        .expect("starts");
        tokio::time::timeout(std::time::Duration::from_secs(10), failure.changed())
            .await
            .expect("the failure is reported")
            .expect("open");
        let report = failure.borrow().clone().expect("a failure");
        assert!(report.starts_with("flaky-learner:"), "{report}");
        assert!(report.contains("injected failure"), "{report}");
        handle.await.expect("the child ended");
        assert_eq!(args.starts.load(Ordering::SeqCst), 1, "not restarted");
        escalate.stop(None);
    }
}
