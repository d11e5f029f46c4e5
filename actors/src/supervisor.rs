//! A one-for-one supervisor: starts its children linked, restarts one that failed (a panic
//! or an error in a handler) with fresh arguments and counts the restart, and stops when every
//! child has stopped normally.

use std::collections::HashMap;

use ractor::{Actor, ActorId, ActorProcessingErr, ActorRef, SupervisionEvent};

use crate::Metrics;

/// An actor its supervisor can rebuild after a failure.
pub trait Restartable: Actor + Clone + Default {
    /// The arguments of the `restart`-th restart (e.g. a new seed, so a restarted actor does
    /// not replay the episodes of its predecessor).
    fn for_restart(args: &Self::Arguments, restart: u64) -> Self::Arguments;
}

/// Arguments of a [`Supervisor`].
pub struct SupervisorArgs<A: Restartable> {
    /// One entry per child.
    pub children: Vec<A::Arguments>,
    /// Where restarts are counted (`garla_actor_restarts_total`).
    pub metrics: Metrics,
}

/// The supervisor's messages.
#[derive(Debug)]
pub enum SupervisorMsg {
    /// Reply with the number of children alive.
    Alive(ractor::RpcReplyPort<usize>),
}

/// A one-for-one supervisor of actors of type `A`.
#[derive(Debug, Default, Clone, Copy)]
pub struct Supervisor<A>(std::marker::PhantomData<fn() -> A>);

/// The supervisor's state.
pub struct SupervisorState<A: Restartable> {
    children: HashMap<ActorId, (usize, A::Arguments)>,
    restarts: u64,
    metrics: Metrics,
}

async fn start_child<A: Restartable>(
    myself: &ActorRef<SupervisorMsg>,
    args: A::Arguments,
) -> Result<ActorId, ActorProcessingErr>
where
    A::Arguments: Clone,
{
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
            restarts: 0,
            metrics: args.metrics,
        })
    }

    async fn handle(
        &self,
        _myself: ActorRef<Self::Msg>,
        message: Self::Msg,
        state: &mut Self::State,
    ) -> Result<(), ActorProcessingErr> {
        match message {
            SupervisorMsg::Alive(reply) => {
                let _ = reply.send(state.children.len());
            }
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
                state.restarts += 1;
                state.metrics.actor_restarts.inc();
                tracing::error!(child = index, restart = state.restarts, %error, "actor failed; restarting it");
                let args = A::for_restart(&args, state.restarts);
                let id = start_child::<A>(&myself, args.clone()).await?;
                state.children.insert(id, (index, args));
            }
            SupervisionEvent::ActorTerminated(cell, _, reason) => {
                if let Some((index, _)) = state.children.remove(&cell.get_id()) {
                    tracing::debug!(child = index, ?reason, "actor stopped");
                }
                if state.children.is_empty() {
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
pub type FailureWatch = tokio::sync::watch::Receiver<Option<String>>;

impl Actor for Escalate {
    type Msg = ();
    type State = tokio::sync::watch::Sender<Option<String>>;
    type Arguments = tokio::sync::watch::Sender<Option<String>>;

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
            failure.send_if_modified(|f| {
                let first = f.is_none();
                if first {
                    *f = Some(format!("{name}: {error}"));
                }
                first
            });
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
        let metrics = Metrics::new();
        let (_sup, handle) = Actor::spawn(
            None,
            Supervisor::<Flaky>::default(),
            SupervisorArgs {
                children: vec![
                    args.clone(),
                    FlakyArgs {
                        seed: 2,
                        ..args.clone()
                    },
                ],
                metrics: metrics.clone(),
            },
        )
        .await
        .expect("starts");
        tokio::time::timeout(std::time::Duration::from_secs(10), handle)
            .await
            .expect("the supervisor stops once both children stop")
            .expect("joins");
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
