//! Sources of the run's shared state for the actors that read it: the newest policy and
//! classifier weights (Acme's "variable source") and the run's control state (stop, pause).
//! Each is a `tokio::sync::watch` fed by a zenoh subscription, so an actor takes the newest
//! value between episodes without ever waiting for it.

use std::sync::Arc;
use std::time::Duration;

use garla_protocol::{ControlCommand, DropCounter, Expectation, Message, MessageKind};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::{Metrics, RuntimeError, Transport};

/// A versioned weights payload (policy or classifier), as broadcast.
#[derive(Debug, Clone, PartialEq)]
pub struct VersionedBytes {
    /// The sender's version (policy: actor updates; classifier: trainings).
    pub version: u64,
    /// The serialized network.
    pub bytes: Vec<u8>,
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

/// The run's control state.
pub type ControlWatch = watch::Receiver<RunControl>;

/// Checks that weight bytes decode into the network they claim to be (a message with a valid
/// envelope may still carry bytes of another shape).
pub type WeightsCheck = Arc<dyn Fn(&[u8]) -> Result<(), String> + Send + Sync>;

fn versioned(message: Message) -> Option<VersionedBytes> {
    match message {
        Message::PolicyWeights(w) => Some(VersionedBytes {
            version: w.version,
            bytes: w.bytes,
        }),
        Message::ClassifierWeights(w) => Some(VersionedBytes {
            version: w.version,
            bytes: w.bytes,
        }),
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

/// Follows the weights of `kind` (policy or classifier): subscribes, asks the run for the
/// current value (so a late joiner has it before its first episode), then keeps the newest
/// version whose bytes pass `check`. The task ends when the session closes.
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
    let task = tokio::spawn(async move {
        while let Ok(decoded) = inbox.recv().await {
            let Some(v) = versioned(decoded.message) else {
                continue;
            };
            let newer = tx.borrow().as_ref().is_none_or(|c| v.version > c.version);
            if !newer || !accept(&v, &decoded.header.sender, &check, metrics.as_ref()) {
                continue;
            }
            tx.send_if_modified(|current| {
                let newer = current.as_ref().is_none_or(|c| v.version > c.version);
                if newer {
                    *current = Some(Arc::new(v.clone()));
                }
                newer
            });
        }
    });
    Ok((rx, task))
}

/// Follows the run's control key.
pub async fn follow_control(
    transport: &Arc<Transport>,
    expect: Expectation,
    drops: Arc<DropCounter>,
    metrics: Option<Metrics>,
) -> Result<(ControlWatch, watch::Sender<RunControl>, JoinHandle<()>), RuntimeError> {
    let inbox = transport
        .subscribe(MessageKind::Control, expect, drops, metrics)
        .await?;
    let (tx, rx) = watch::channel(RunControl::default());
    let sender = tx.clone();
    let task = tokio::spawn(async move {
        while let Ok(decoded) = inbox.recv().await {
            let Message::Control(control) = decoded.message else {
                continue;
            };
            tx.send_modify(|state| match control.command {
                ControlCommand::Stop => state.stopped = true,
                ControlCommand::Pause => state.paused = true,
                ControlCommand::Resume => state.paused = false,
                ControlCommand::Checkpoint => state.checkpoint_requests += 1,
            });
        }
    });
    Ok((rx, sender, task))
}
