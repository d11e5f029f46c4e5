//! Sources of the run's shared state for the actors that read it: the newest policy and
//! classifier weights (Acme's "variable source") and the run's control state (stop, pause).
//! Each is a `tokio::sync::watch` fed by a zenoh subscription, so an actor takes the newest
//! value between episodes without ever waiting for it.

use std::sync::Arc;
use std::time::Duration;

use garla_protocol::{
    ClassifierWeights, ControlCommand, DropCounter, Expectation, Message, MessageKind,
    PolicyWeights,
};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::{Metrics, RuntimeError, Transport};

/// A versioned weights payload (policy or classifier), as broadcast.
#[derive(Debug, Clone, PartialEq)]
pub struct VersionedBytes {
    /// The sender's version (policy: actor updates; classifier: trainings).
    pub version: u64,
    /// The learner process's incarnation (0 fresh, one more per resume).
    pub incarnation: u64,
    /// The serialized network.
    pub bytes: Vec<u8>,
}

/// Which of two weights is newer: a later incarnation (a resumed learner) whatever its
/// version, then a higher version. Field order is the comparison order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct WeightsStamp {
    /// The learner process's incarnation.
    pub incarnation: u64,
    /// The version within it.
    pub version: u64,
}

impl From<PolicyWeights> for VersionedBytes {
    fn from(w: PolicyWeights) -> Self {
        Self {
            version: w.version,
            incarnation: w.incarnation,
            bytes: w.bytes,
        }
    }
}

impl From<ClassifierWeights> for VersionedBytes {
    fn from(w: ClassifierWeights) -> Self {
        Self {
            version: w.version,
            incarnation: w.incarnation,
            bytes: w.bytes,
        }
    }
}

impl VersionedBytes {
    /// As the message body that carries policy weights.
    pub fn policy_weights(&self) -> PolicyWeights {
        PolicyWeights {
            version: self.version,
            incarnation: self.incarnation,
            bytes: self.bytes.clone(),
        }
    }

    /// As the message body that carries classifier weights.
    pub fn classifier_weights(&self) -> ClassifierWeights {
        ClassifierWeights {
            version: self.version,
            incarnation: self.incarnation,
            bytes: self.bytes.clone(),
        }
    }

    /// Its place in the order of newness.
    pub fn stamp(&self) -> WeightsStamp {
        WeightsStamp {
            incarnation: self.incarnation,
            version: self.version,
        }
    }
}

/// The newest weights of one kind, or `None` before any arrived.
pub type WeightsWatch = watch::Receiver<Option<Arc<VersionedBytes>>>;

/// What the control key has said so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunControl {
    /// A stop was published: finish the current episode and end.
    pub stopped: bool,
    /// The learner is behind the samples-per-insert ratio: do not start an episode.
    pub paused: bool,
    /// Checkpoint requests seen (the learner side checkpoints when this grows).
    pub checkpoint_requests: u64,
}

/// How long a Pause holds without being renewed. The replay republishes its Pause every
/// [`PAUSE_RENEW_EVERY`] while the learner is behind; a Pause nobody renews (a peer's, or one
/// of a replay that died) expires, is counted as a `pause_expired` drop, and actors go on.
pub const PAUSE_LEASE: Duration = Duration::from_secs(10);

/// How often the replay renews a Pause that still holds.
pub const PAUSE_RENEW_EVERY: Duration = Duration::from_secs(2);

/// The run's control state.
pub type ControlWatch = watch::Receiver<RunControl>;

/// Checks that weight bytes decode into the network they claim to be (a message with a valid
/// envelope may still carry bytes of another shape).
pub type WeightsCheck = Arc<dyn Fn(&[u8]) -> Result<(), String> + Send + Sync>;

fn versioned(message: Message) -> Option<VersionedBytes> {
    match message {
        Message::PolicyWeights(w) => Some(w.into()),
        Message::ClassifierWeights(w) => Some(w.into()),
        _ => None,
    }
}

/// Whether `v` passes `check`; a failure is logged and counted as a `weights` drop.
fn accept(
    v: &VersionedBytes,
    sender: &str,
    check: &WeightsCheck,
    metrics: Option<&Metrics>,
) -> bool {
    match check(&v.bytes) {
        Ok(()) => true,
        Err(problem) => {
            tracing::warn!(%sender, version = v.version, %problem, "weights that do not decode; dropped");
            if let Some(m) = metrics {
                m.record_drop("weights");
            }
            false
        }
    }
}

/// Largest version step accepted over the weights held. A learner publishes a version per
/// few updates and does well under 10⁵ updates an hour here, so a legitimate step this large
/// would mean days of missed broadcasts; a bigger one is a peer trying to lock the actors onto
/// its weights (every real version would then look old), and is dropped as `version_ahead`.
pub const MAX_VERSION_STEP: u64 = 1_000_000;

/// The largest step in incarnation (the learner's resumes) a receiver takes: a run resumed
/// this often is implausible; a bigger step is a peer trying to lock the actors onto its
/// weights, and is dropped as `version_ahead`.
pub const MAX_INCARNATION_STEP: u64 = 1_000;

/// Whether `(incarnation, version)` is implausibly far ahead of the held `current`: within
/// one incarnation by more than [`MAX_VERSION_STEP`] versions; across incarnations by more
/// than [`MAX_INCARNATION_STEP`] (a later incarnation may have any version: a resumed
/// learner starts again from its checkpoint's).
fn too_far_ahead((incarnation, version): (u64, u64), current: Option<(u64, u64)>) -> bool {
    current.is_some_and(|(held_incarnation, held_version)| {
        if incarnation == held_incarnation {
            version > held_version.saturating_add(MAX_VERSION_STEP)
        } else {
            incarnation > held_incarnation.saturating_add(MAX_INCARNATION_STEP)
        }
    })
}

/// How often a receiver asks the learner's hello whether a later incarnation is real (a
/// stream of forged ones must not turn into a stream of queries).
pub const INCARNATION_ASK_EVERY: Duration = Duration::from_secs(1);

/// How often a follower that holds no weights yet asks the run for them again (and how long
/// it waits for each answer).
pub const FIRST_WEIGHTS_ASK_EVERY: Duration = Duration::from_secs(2);

/// The incarnation the run's learner announces in its own hello, if one answers in time.
async fn announced_incarnation(
    transport: &Transport,
    expect: &Expectation,
    drops: &DropCounter,
) -> Option<u64> {
    let answer = transport
        .fetch_latest(MessageKind::Hello, expect, Duration::from_secs(2), drops)
        .await;
    match answer {
        Ok(Some(decoded)) => match decoded.message {
            Message::Hello(hello) if hello.role == garla_protocol::Role::Learner => {
                Some(hello.incarnation)
            }
            _ => None,
        },
        Ok(None) => None,
        Err(e) => {
            tracing::debug!(error = %e, "could not ask the learner's hello");
            None
        }
    }
}

/// Follows the weights of `kind` (policy or classifier): subscribes, asks the run for the
/// current value (so a late joiner has it before its first episode; asked again every
/// [`FIRST_WEIGHTS_ASK_EVERY`] until some are held), then keeps the newest
/// version whose bytes pass `check`. Weights of a later incarnation than the held ones (a
/// resumed learner) are taken only once the learner's own hello announces that incarnation;
/// others are dropped as `incarnation`. The task ends when the session closes.
pub async fn follow_weights(
    transport: &Arc<Transport>,
    kind: MessageKind,
    expect: Expectation,
    drops: Arc<DropCounter>,
    metrics: Option<Metrics>,
    check: WeightsCheck,
) -> Result<(WeightsWatch, JoinHandle<()>), RuntimeError> {
    let inbox = transport
        .subscribe(kind, expect.clone(), Arc::clone(&drops), metrics.clone())
        .await?;
    let (tx, rx) = watch::channel(None);
    if let Some(decoded) = transport
        .fetch_latest(kind, &expect, Duration::from_secs(2), &drops)
        .await?
        && let Some(v) = versioned(decoded.message)
        && accept(&v, &decoded.header.sender, &check, metrics.as_ref())
    {
        tx.send_replace(Some(Arc::new(v)));
    }
    let transport = Arc::clone(transport);
    let task = tokio::spawn(async move {
        // The latest incarnation the learner's hello confirmed, and when it was last asked.
        let mut confirmed: Option<u64> = None;
        let mut asked: Option<tokio::time::Instant> = None;
        // Until the first weights are held, ask again: a lost first answer would otherwise
        // leave a joiner waiting for a broadcast that, with no episodes of its own yet sent,
        // its learner may never make (4 of 10 secured QUIC joins of tests/secure_attacks.rs
        // on 2026-12-24 got no first answer; with this, 8 of 8 passed).
        let mut ask_again = tokio::time::interval(FIRST_WEIGHTS_ASK_EVERY);
        ask_again.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        ask_again.reset();
        loop {
            let decoded = tokio::select! {
                received = inbox.recv() => match received {
                    Ok(decoded) => decoded,
                    Err(_) => break,
                },
                _ = ask_again.tick(), if tx.borrow().is_none() => {
                    match transport.fetch_latest(kind, &expect, FIRST_WEIGHTS_ASK_EVERY, &drops).await {
                        Ok(Some(decoded)) => decoded,
                        Ok(None) => continue,
                        Err(e) => {
                            tracing::debug!(error = %e, ?kind, "could not ask the run for its weights");
                            continue;
                        }
                    }
                }
            };
            let Some(v) = versioned(decoded.message) else {
                continue;
            };
            let held = tx.borrow().as_ref().map(|c| (c.incarnation, c.version));
            if too_far_ahead((v.incarnation, v.version), held) {
                tracing::warn!(sender = %decoded.header.sender, incarnation = v.incarnation, version = v.version, ?held, "weights implausibly far ahead of the held ones (incarnation or version); dropped");
                if let Some(m) = &metrics {
                    m.record_drop("version_ahead");
                }
                continue;
            }
            let later = held.is_some_and(|(i, _)| v.incarnation > i);
            if later && confirmed != Some(v.incarnation) {
                let may_ask = asked.is_none_or(|t| t.elapsed() >= INCARNATION_ASK_EVERY);
                if may_ask {
                    asked = Some(tokio::time::Instant::now());
                    confirmed = announced_incarnation(&transport, &expect, &drops).await;
                }
                if confirmed != Some(v.incarnation) {
                    tracing::warn!(sender = %decoded.header.sender, incarnation = v.incarnation, announced = ?confirmed, ?held, "weights of an incarnation the learner's hello does not announce; dropped");
                    if let Some(m) = &metrics {
                        m.record_drop("incarnation");
                    }
                    continue;
                }
            }
            let newer = held.is_none_or(|c| (v.incarnation, v.version) > c);
            // This task is the watch's one sender: what it held is still what it holds.
            if newer && accept(&v, &decoded.header.sender, &check, metrics.as_ref()) {
                tx.send_replace(Some(Arc::new(v)));
            }
        }
    });
    Ok((rx, task))
}

/// Follows the run's control key; a Pause lapses after [`PAUSE_LEASE`] unless renewed.
pub async fn follow_control(
    transport: &Arc<Transport>,
    expect: Expectation,
    drops: Arc<DropCounter>,
    metrics: Option<Metrics>,
) -> Result<(ControlWatch, watch::Sender<RunControl>, JoinHandle<()>), RuntimeError> {
    follow_control_with_lease(transport, expect, drops, metrics, PAUSE_LEASE).await
}

/// [`follow_control`] with another Pause lease.
pub async fn follow_control_with_lease(
    transport: &Arc<Transport>,
    expect: Expectation,
    drops: Arc<DropCounter>,
    metrics: Option<Metrics>,
    lease: Duration,
) -> Result<(ControlWatch, watch::Sender<RunControl>, JoinHandle<()>), RuntimeError> {
    let metrics_for_lease = metrics.clone();
    let inbox = transport
        .subscribe(MessageKind::Control, expect, drops, metrics)
        .await?;
    let (tx, rx) = watch::channel(RunControl::default());
    let sender = tx.clone();
    let task = tokio::spawn(async move {
        let mut lease_ends: Option<tokio::time::Instant> = None;
        loop {
            let expiry = async {
                match lease_ends {
                    Some(at) => tokio::time::sleep_until(at).await,
                    None => std::future::pending().await,
                }
            };
            let command = tokio::select! {
                received = inbox.recv() => match received {
                    Ok(decoded) => match decoded.message {
                        Message::Control(control) => control.command,
                        _ => continue,
                    },
                    Err(_) => break,
                },
                () = expiry => {
                    lease_ends = None;
                    tracing::warn!("a Pause was not renewed within {lease:?}; rollout actors go on");
                    if let Some(m) = &metrics_for_lease {
                        m.record_drop("pause_expired");
                    }
                    tx.send_modify(|state| state.paused = false);
                    if let Some(m) = &metrics_for_lease {
                        m.rollouts_paused.set(0);
                    }
                    continue;
                }
            };
            match command {
                ControlCommand::Pause => lease_ends = Some(tokio::time::Instant::now() + lease),
                ControlCommand::Resume => lease_ends = None,
                ControlCommand::Stop | ControlCommand::Checkpoint => {}
            }
            tx.send_modify(|state| match command {
                ControlCommand::Stop => state.stopped = true,
                ControlCommand::Pause => state.paused = true,
                ControlCommand::Resume => state.paused = false,
                ControlCommand::Checkpoint => state.checkpoint_requests += 1,
            });
            if let Some(m) = &metrics_for_lease {
                m.rollouts_paused.set(i64::from(tx.borrow().paused));
            }
        }
    });
    Ok((rx, sender, task))
}

#[cfg(test)]
mod tests {
    use super::*;
    use garla_protocol::Control;

    async fn wait_until(rx: &mut ControlWatch, what: &str, pred: impl Fn(&RunControl) -> bool) {
        tokio::time::timeout(Duration::from_secs(10), rx.wait_for(|c| pred(c)))
            .await
            .unwrap_or_else(|_| panic!("timed out waiting for {what}"))
            .expect("open");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_pause_nobody_renews_lapses_and_a_renewed_one_holds() {
        let transport = Arc::new(
            Transport::open(&crate::TransportConfig::default(), "lease-test", "t")
                .await
                .unwrap(),
        );
        let metrics = Metrics::new();
        let lease = Duration::from_millis(600);
        let (mut rx, _tx, _task) = follow_control_with_lease(
            &transport,
            Expectation::new("lease-test", 1, 1, 1, 1),
            Arc::new(DropCounter::new()),
            Some(metrics.clone()),
            lease,
        )
        .await
        .unwrap();
        let pause = Message::Control(Control {
            command: ControlCommand::Pause,
        });
        transport.publish(&pause).await.unwrap();
        wait_until(&mut rx, "the pause", |c| c.paused).await;
        let paused_at = std::time::Instant::now();
        wait_until(&mut rx, "the lease to lapse", |c| !c.paused).await;
        assert!(paused_at.elapsed() >= lease / 2, "lapsed too early");
        assert_eq!(
            metrics
                .messages_dropped
                .with_label_values(&["pause_expired"])
                .get(),
            1
        );

        // Renewed every lease/4 for 3 leases: it holds the whole time, then a Resume ends it.
        transport.publish(&pause).await.unwrap();
        wait_until(&mut rx, "the second pause", |c| c.paused).await;
        for _ in 0..12 {
            tokio::time::sleep(lease / 4).await;
            assert!(rx.borrow().paused, "a renewed pause lapsed");
            transport.publish(&pause).await.unwrap();
        }
        transport
            .publish(&Message::Control(Control {
                command: ControlCommand::Resume,
            }))
            .await
            .unwrap();
        wait_until(&mut rx, "the resume", |c| !c.paused).await;
        tokio::time::sleep(lease).await;
        assert_eq!(
            metrics
                .messages_dropped
                .with_label_values(&["pause_expired"])
                .get(),
            1,
            "a resumed pause does not lapse"
        );
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_later_incarnation_is_taken_only_once_the_learner_s_hello_announces_it() {
        let transport = Arc::new(
            Transport::open(&crate::TransportConfig::default(), "incarnation-test", "t")
                .await
                .unwrap(),
        );
        let fingerprint = garla_protocol::RunFingerprint {
            task: "switch".into(),
            candidates: 1,
            candidates_digest: 7,
        };
        let learner_hello = |incarnation| {
            Message::Hello(garla_protocol::Hello {
                role: garla_protocol::Role::Learner,
                actors: 0,
                fingerprint: fingerprint.clone(),
                incarnation,
            })
        };
        let hello = transport.serve_latest(MessageKind::Hello).await.unwrap();
        hello.publish(&transport, &learner_hello(0)).await.unwrap();
        let metrics = Metrics::new();
        let (mut rx, _task) = follow_weights(
            &transport,
            MessageKind::PolicyWeights,
            Expectation::new("incarnation-test", 1, 1, 1, 1),
            Arc::new(DropCounter::new()),
            Some(metrics.clone()),
            Arc::new(|_| Ok(())),
        )
        .await
        .unwrap();
        let weights = |incarnation, version| {
            Message::PolicyWeights(garla_protocol::PolicyWeights {
                incarnation,
                version,
                bytes: vec![1, 2, 3],
            })
        };
        let held = |rx: &WeightsWatch| rx.borrow().as_ref().map(|v| (v.incarnation, v.version));
        let dropped = || {
            metrics
                .messages_dropped
                .with_label_values(&["incarnation"])
                .get()
        };
        transport.publish(&weights(0, 5)).await.unwrap();
        tokio::time::timeout(Duration::from_secs(10), rx.wait_for(|v| v.is_some()))
            .await
            .expect("the first weights")
            .unwrap();
        assert_eq!(held(&rx), Some((0, 5)));

        // A broadcast with a raised incarnation the hello does not announce: dropped.
        transport.publish(&weights(1, 6)).await.unwrap();
        let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
        while dropped() < 1 {
            assert!(tokio::time::Instant::now() < deadline, "never dropped");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        assert_eq!(held(&rx), Some((0, 5)));
        // Its own incarnation still goes on.
        transport.publish(&weights(0, 7)).await.unwrap();
        tokio::time::timeout(
            Duration::from_secs(10),
            rx.wait_for(|v| v.as_ref().is_some_and(|v| v.version == 7)),
        )
        .await
        .expect("the learner's next version")
        .unwrap();

        // The learner resumes: its hello says incarnation 1, and its lower versions are taken.
        hello.publish(&transport, &learner_hello(1)).await.unwrap();
        tokio::time::sleep(INCARNATION_ASK_EVERY).await;
        transport.publish(&weights(1, 2)).await.unwrap();
        tokio::time::timeout(
            Duration::from_secs(10),
            rx.wait_for(|v| v.as_ref().is_some_and(|v| v.incarnation == 1)),
        )
        .await
        .expect("the resumed learner's weights")
        .unwrap();
        assert_eq!(held(&rx), Some((1, 2)));
        assert_eq!(dropped(), 1);
    }

    #[test]
    fn a_version_far_ahead_of_the_held_one_is_refused() {
        assert!(
            !too_far_ahead((0, u64::MAX), None),
            "nothing held: the first is taken"
        );
        assert!(!too_far_ahead((0, 10 + MAX_VERSION_STEP), Some((0, 10))));
        assert!(too_far_ahead((0, 11 + MAX_VERSION_STEP), Some((0, 10))));
        assert!(too_far_ahead(
            (3, u64::MAX),
            Some((3, u64::MAX - 1 - MAX_VERSION_STEP))
        ));
        assert!(!too_far_ahead((0, u64::MAX), Some((0, u64::MAX))));
    }

    #[test]
    fn a_later_incarnation_is_newer_whatever_its_version() {
        let stamp = |incarnation, version| WeightsStamp {
            incarnation,
            version,
        };
        assert!(stamp(1, 40) > stamp(0, 90));
        assert!(stamp(0, 91) > stamp(0, 90));
        assert!(stamp(1, 40) < stamp(1, 41));
    }

    #[test]
    fn a_resumed_learner_s_lower_versions_replace_the_dead_one_s_but_not_a_forged_incarnation() {
        // The resumed learner (incarnation 1) starts again from its checkpoint's version 40,
        // below the 90 the actor holds from incarnation 0: taken, being later.
        let held = Some((0, 90));
        assert!(!too_far_ahead((1, 40), held));
        assert!(
            (1, 40) > (0, 90),
            "a later incarnation is newer whatever its version"
        );
        // A peer claiming a far later incarnation is refused like a far-ahead version.
        assert!(!too_far_ahead((MAX_INCARNATION_STEP, 0), held));
        assert!(too_far_ahead((MAX_INCARNATION_STEP + 1, 0), held));
        assert!(too_far_ahead((u64::MAX, 0), held));
    }
}
