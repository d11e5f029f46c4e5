//! The learner's policy publications off its own thread (asynchronous schedule): the learner
//! hands over a [`PolicySnapshot`] (a copy of the weights) and goes on updating; a task
//! builds the bytes on a blocking thread and publishes them. When the learner offers
//! snapshots faster than they are exported, the newest replaces the one still waiting: a
//! rollout actor only ever takes the newest policy anyway. Exporting inline took 5 % of a
//! learner-bound run's wall time (`garla train --profile`, docs/benchmarks.md).

use std::sync::{Arc, Mutex};

use garla_learner::PolicySnapshot;
use garla_protocol::{Message, PolicyWeights};
use tokio::sync::Notify;

use crate::{LatestValue, Metrics, RuntimeError, Transport};

/// Exports and publishes the snapshots offered to it, newest first, one at a time.
pub(crate) struct PolicyExporter {
    waiting: Arc<Mutex<Option<PolicySnapshot>>>,
    wake: Arc<Notify>,
    failure: Arc<Mutex<Option<String>>>,
    task: tokio::task::JoinHandle<()>,
}

impl PolicyExporter {
    /// Starts the export task, publishing on `latest` with the learner's `incarnation`.
    pub(crate) fn start(
        latest: Arc<LatestValue>,
        transport: Arc<Transport>,
        metrics: Metrics,
        incarnation: u64,
    ) -> Self {
        let waiting = Arc::new(Mutex::new(None::<PolicySnapshot>));
        let wake = Arc::new(Notify::new());
        let failure = Arc::new(Mutex::new(None));
        let task = tokio::spawn({
            let (waiting, wake, failure) = (waiting.clone(), wake.clone(), failure.clone());
            async move {
                loop {
                    wake.notified().await;
                    let Some(snapshot) = lock(&waiting).take() else {
                        continue;
                    };
                    let published =
                        export_and_publish(snapshot, &latest, &transport, &metrics, incarnation)
                            .await;
                    if let Err(e) = published {
                        *lock(&failure) = Some(e.to_string());
                        return;
                    }
                }
            }
        });
        Self {
            waiting,
            wake,
            failure,
            task,
        }
    }

    /// Hands over `snapshot` to be published (replacing one not yet started); errs if an
    /// earlier export or publication failed.
    pub(crate) fn offer(&self, snapshot: PolicySnapshot) -> Result<(), RuntimeError> {
        if let Some(problem) = lock(&self.failure).clone() {
            return Err(RuntimeError::actor("learner")(format!(
                "publishing the policy failed: {problem}"
            )));
        }
        *lock(&self.waiting) = Some(snapshot);
        self.wake.notify_one();
        Ok(())
    }
}

impl Drop for PolicyExporter {
    fn drop(&mut self) {
        self.task.abort();
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

async fn export_and_publish(
    snapshot: PolicySnapshot,
    latest: &LatestValue,
    transport: &Transport,
    metrics: &Metrics,
    incarnation: u64,
) -> Result<(), RuntimeError> {
    let version = snapshot.version();
    let bytes = tokio::task::spawn_blocking(move || {
        let _span = crate::role_span!("policy_export");
        snapshot.export()
    })
    .await
    .map_err(|e| RuntimeError::actor("learner")(format!("the export thread failed: {e}")))??;
    let message = Message::PolicyWeights(PolicyWeights {
        version,
        incarnation,
        bytes,
    });
    latest.publish(transport, &message).await?;
    metrics.policy_version.set(version as i64);
    metrics.policy_incarnation.set(incarnation as i64);
    Ok(())
}
