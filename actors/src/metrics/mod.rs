//! The Prometheus metrics of a garla process, with conventional names and base units
//! (`_total` for counters, seconds and plain counts, no prefixes of scale), the `GET /metrics`
//! endpoint that serves them ([`http`]) and its HTTPS and logins ([`security`]).

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::{Arc, Mutex};

use garla_protocol::DropReason;
use prometheus::{Gauge, IntCounter, IntCounterVec, IntGauge, Opts, Registry, TextEncoder};

pub mod http;
pub mod security;

/// Drop reasons counted by the actors themselves, besides the protocol's
/// [`DropReason::LABELS`]: weights that do not load into the run's networks (`weights`), a
/// grasp id outside the run's candidate table (`unknown_grasp`), an episode whose rewards are
/// not the task's (`reward`), weights whose version is implausibly far ahead of the held one
/// (`version_ahead`), a Pause that no one renewed (`pause_expired`), a resent copy of an
/// episode the replay had stored already (`duplicate`), and the oldest message of a full
/// subscription queue (`queue_full`, `transport::queue`; never an episode), and an episode
/// that does not fit the run's deterministic schedule (`schedule`: no slot, or a slot no
/// ticket reached).
pub const LOCAL_DROP_REASONS: [&str; 9] = [
    "weights",
    "unknown_grasp",
    "reward",
    "version_ahead",
    "incarnation",
    "pause_expired",
    "duplicate",
    "queue_full",
    "schedule",
];

/// Episodes the success rate is computed over (the seed's §5.4 smoothing window).
pub const SUCCESS_WINDOW: usize = 200;

/// The success of the last `capacity` episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessWindow {
    capacity: usize,
    outcomes: VecDeque<bool>,
    successes: usize,
}

impl SuccessWindow {
    /// An empty window over `capacity` episodes (at least 1).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        SuccessWindow {
            capacity,
            outcomes: VecDeque::with_capacity(capacity),
            successes: 0,
        }
    }

    /// Records one episode's outcome.
    pub fn push(&mut self, success: bool) {
        if self.outcomes.len() == self.capacity && self.outcomes.pop_front() == Some(true) {
            self.successes -= 1;
        }
        self.outcomes.push_back(success);
        self.successes += usize::from(success);
    }

    /// Fraction of successes among the episodes held (0 when empty).
    pub fn rate(&self) -> f64 {
        if self.outcomes.is_empty() {
            0.0
        } else {
            self.successes as f64 / self.outcomes.len() as f64
        }
    }

    /// Episodes held (at most the capacity).
    pub fn len(&self) -> usize {
        self.outcomes.len()
    }

    /// The outcomes held, oldest first.
    pub fn outcomes(&self) -> Vec<bool> {
        self.outcomes.iter().copied().collect()
    }

    /// Whether no episode was recorded.
    pub fn is_empty(&self) -> bool {
        self.outcomes.is_empty()
    }
}

/// Every metric of a garla process, registered in one registry. Cloning is cheap: clones
/// share the same metrics.
#[derive(Clone)]
pub struct Metrics {
    registry: Registry,
    /// Environment control steps taken by the rollout actors.
    pub env_steps: IntCounter,
    /// Finished episodes by `result` (`success` or `failure`).
    pub episodes: IntCounterVec,
    /// Success over the last 200 episodes.
    pub success_rate: Gauge,
    /// Transitions held by the replay buffer.
    pub replay_transitions: IntGauge,
    /// TD3 updates done by the learner.
    pub learner_updates: IntCounter,
    /// The last critic loss (mean squared Bellman error).
    pub critic_loss: Gauge,
    /// The last actor loss (−Q of the policy's actions).
    pub actor_loss: Gauge,
    /// Version of the newest policy.
    pub policy_version: IntGauge,
    /// Incarnation (the learner's resumes) of the newest policy.
    pub policy_incarnation: IntGauge,
    /// Policy versions between the newest policy and the one that produced the last episode.
    pub policy_staleness_versions: IntGauge,
    /// Times the grasp classifier was trained.
    pub classifier_trainings: IntCounter,
    /// Mean WeightGrasp weight over the classifier's dataset.
    pub grasp_weight_mean: Gauge,
    /// Grasps in the classifier's dataset.
    pub grasp_dataset_size: IntGauge,
    /// Messages dropped by `reason` (decode, schema, run_id, dimension, non_finite, ...).
    pub messages_dropped: IntCounterVec,
    /// Messages that reached one of the process's subscriptions, by `kind`, before they were
    /// decoded: each is then handed on or counted in `messages_dropped`.
    pub messages_received: IntCounterVec,
    /// Rollout actors restarted by their supervisor after a panic.
    pub actor_restarts: IntCounter,
    /// Rollout actors currently sending episodes.
    pub connected_actors: IntGauge,
    /// Connections to `/metrics` closed at once because the endpoint was at its cap.
    pub scrape_connections_refused: IntCounter,
    /// Requests to `/metrics` answered 401: no login, or a wrong one (`[scrape]` users).
    pub scrape_unauthorized: IntCounter,
    /// Connections to an HTTPS `/metrics` whose TLS handshake failed or timed out.
    pub scrape_tls_failures: IntCounter,
    /// zenoh transports (sessions with another node) that opened, by `peer` (its zenoh id).
    pub transports_opened: IntCounterVec,
    /// zenoh transports that closed, by `peer`: a link that drops and comes back counts one
    /// close and one open.
    pub transports_closed: IntCounterVec,
    /// Episodes this process sent that the replay has not acknowledged yet.
    pub episodes_unacknowledged: IntGauge,
    /// Episodes sent again because no receipt came in time (a dropped link, a busy replay).
    pub episodes_resent: IntCounter,
    /// Receipts for this process's episodes, by `outcome` (`garla_protocol::AckOutcome`).
    pub episode_acks: IntCounterVec,
    /// 1 while this process's replay asks the run's actors to wait (the learner is behind).
    pub pause_ordered: IntGauge,
    /// 1 while this process's rollout actors hold for a Pause they heard.
    pub rollouts_paused: IntGauge,
    /// The peers named in the transport counters so far (at most [`MAX_NAMED_PEERS`]).
    named_peers: Arc<Mutex<std::collections::HashSet<String>>>,
    window: Arc<Mutex<SuccessWindow>>,
}

/// Peers the transport counters name; later ones are counted as `peer="other"`, so a
/// stream of new sessions cannot grow the registry without bound.
pub const MAX_NAMED_PEERS: usize = 64;

impl std::fmt::Debug for Metrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Metrics").finish_non_exhaustive()
    }
}

fn register<C: prometheus::core::Collector + Clone + 'static>(
    registry: &Registry,
    collector: prometheus::Result<C>,
) -> C {
    let collector = collector.expect("valid metric name");
    registry
        .register(Box::new(collector.clone()))
        .expect("every garla metric has a unique name");
    collector
}

impl Metrics {
    /// A fresh registry with every garla metric at zero.
    pub fn new() -> Self {
        Self::with_labels(&BTreeMap::new())
    }

    /// A fresh registry whose every metric carries `labels` as constant labels (`run`,
    /// `agent`, `seed` in an experiment's runs), so that a Prometheus scraping many runs tells
    /// their series apart. Label names must be valid Prometheus label names.
    pub fn with_labels(labels: &BTreeMap<String, String>) -> Self {
        let registry = if labels.is_empty() {
            Registry::new()
        } else {
            let labels: HashMap<String, String> = labels.clone().into_iter().collect();
            Registry::new_custom(None, Some(labels)).expect("valid constant label names")
        };
        let counter = |name: &str, help: &str| register(&registry, IntCounter::new(name, help));
        let gauge = |name: &str, help: &str| register(&registry, Gauge::new(name, help));
        let int_gauge = |name: &str, help: &str| register(&registry, IntGauge::new(name, help));
        let counter_vec = |name: &str, help: &str, label: &str| {
            register(
                &registry,
                IntCounterVec::new(Opts::new(name, help), &[label]),
            )
        };
        let episodes = counter_vec(
            "garla_episodes_total",
            "Finished episodes by result.",
            "result",
        );
        // Both results exist from the start, so a scrape sees them at zero.
        episodes.with_label_values(&["success"]);
        episodes.with_label_values(&["failure"]);
        let messages_dropped = counter_vec(
            "garla_messages_dropped_total",
            "Messages dropped by reason.",
            "reason",
        );
        // Every known reason exists from the first scrape, at 0, so that a dashboard or an
        // alert on a rate sees 0 rather than "no data" (Prometheus's instrumentation practice).
        for reason in DropReason::LABELS.into_iter().chain(LOCAL_DROP_REASONS) {
            messages_dropped.with_label_values(&[reason]);
        }
        let messages_received = counter_vec(
            "garla_messages_received_total",
            "Messages received by the process's subscriptions, by kind, before decoding.",
            "kind",
        );
        for kind in garla_protocol::MessageKind::ALL {
            messages_received.with_label_values(&[kind.as_str()]);
        }
        let episode_acks = counter_vec(
            "garla_episode_acks_total",
            "Receipts from the replay for this process's episodes, by outcome (stored, duplicate, refused, closed).",
            "outcome",
        );
        for outcome in garla_protocol::AckOutcome::ALL {
            episode_acks.with_label_values(&[outcome.as_str()]);
        }
        Metrics {
            env_steps: counter("garla_env_steps_total", "Environment control steps taken."),
            episodes,
            success_rate: gauge("garla_success_rate", "Success over the last 200 episodes."),
            replay_transitions: int_gauge(
                "garla_replay_transitions",
                "Transitions in the replay buffer.",
            ),
            learner_updates: counter(
                "garla_learner_updates_total",
                "TD3 updates done by the learner.",
            ),
            critic_loss: gauge(
                "garla_critic_loss",
                "Last critic loss (mean squared Bellman error).",
            ),
            actor_loss: gauge("garla_actor_loss", "Last actor loss."),
            policy_version: int_gauge("garla_policy_version", "Version of the newest policy."),
            policy_incarnation: int_gauge(
                "garla_policy_incarnation",
                "Incarnation of the newest policy: the resumes of the learner that made it.",
            ),
            policy_staleness_versions: int_gauge(
                "garla_policy_staleness_versions",
                "Policy versions between the newest policy and the one that produced the last episode.",
            ),
            classifier_trainings: counter(
                "garla_classifier_trainings_total",
                "Times the grasp classifier was trained.",
            ),
            grasp_weight_mean: gauge(
                "garla_grasp_weight_mean",
                "Mean WeightGrasp weight of the classifier's dataset.",
            ),
            grasp_dataset_size: int_gauge(
                "garla_grasp_dataset_grasps",
                "Grasps in the classifier's dataset (each with its latest label).",
            ),
            messages_dropped,
            messages_received,
            actor_restarts: counter(
                "garla_actor_restarts_total",
                "Rollout actors restarted after a panic.",
            ),
            connected_actors: int_gauge(
                "garla_connected_actors",
                "Rollout actors currently sending episodes.",
            ),
            scrape_connections_refused: counter(
                "garla_scrape_connections_refused_total",
                "Connections to /metrics closed at once because the endpoint was at its connection cap.",
            ),
            scrape_unauthorized: counter(
                "garla_scrape_unauthorized_total",
                "Requests to /metrics refused (401) for a missing or wrong login.",
            ),
            scrape_tls_failures: counter(
                "garla_scrape_tls_failures_total",
                "Connections to an HTTPS /metrics whose TLS handshake failed or timed out.",
            ),
            transports_opened: counter_vec(
                "garla_transports_opened_total",
                "zenoh transports (sessions with another node) that opened, by peer zenoh id.",
                "peer",
            ),
            transports_closed: counter_vec(
                "garla_transports_closed_total",
                "zenoh transports that closed, by peer zenoh id (a link that drops and comes back: one close, one open).",
                "peer",
            ),
            episodes_unacknowledged: int_gauge(
                "garla_episodes_unacknowledged",
                "Episodes this process sent that the replay has not acknowledged yet.",
            ),
            episodes_resent: counter(
                "garla_episodes_resent_total",
                "Episodes sent again because no receipt came in time.",
            ),
            pause_ordered: int_gauge(
                "garla_pause_ordered",
                "1 while this process's replay asks the run's actors to wait for the learner.",
            ),
            rollouts_paused: int_gauge(
                "garla_rollouts_paused",
                "1 while this process's rollout actors hold for a Pause they heard.",
            ),
            episode_acks,
            named_peers: Arc::default(),
            window: Arc::new(Mutex::new(SuccessWindow::new(SUCCESS_WINDOW))),
            registry,
        }
    }

    /// Finished episodes counted so far (both results).
    pub fn episodes_total(&self) -> u64 {
        ["success", "failure"]
            .into_iter()
            .map(|r| self.episodes.with_label_values(&[r]).get())
            .sum()
    }

    /// Records a finished episode: its result, its steps, the success rate over the window
    /// and the staleness of the policy that produced it.
    pub fn record_episode(&self, success: bool, steps: u64, policy_version_used: u64) {
        let result = if success { "success" } else { "failure" };
        self.episodes.with_label_values(&[result]).inc();
        self.env_steps.inc_by(steps);
        self.push_outcomes([success]);
        let newest = self.policy_version.get().max(0) as u64;
        self.policy_staleness_versions
            .set(newest.saturating_sub(policy_version_used) as i64);
    }

    /// Pushes `outcomes` into the success window and sets the success rate from it.
    fn push_outcomes(&self, outcomes: impl IntoIterator<Item = bool>) {
        let mut window = self.lock_window();
        for success in outcomes {
            window.push(success);
        }
        self.success_rate.set(window.rate());
    }

    fn lock_window(&self) -> std::sync::MutexGuard<'_, SuccessWindow> {
        self.window
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The success window's outcomes, oldest first (saved with a checkpoint).
    pub fn recent_outcomes(&self) -> Vec<bool> {
        self.lock_window().outcomes()
    }

    /// Starts the counters of a resumed run where its checkpoint left them (a fresh registry
    /// then continues the run's totals instead of restarting them at zero).
    pub fn continue_from(&self, counters: &crate::run_folder::RunCounters) {
        self.env_steps.inc_by(counters.env_steps);
        self.episodes
            .with_label_values(&["success"])
            .inc_by(counters.successes);
        self.episodes
            .with_label_values(&["failure"])
            .inc_by(counters.episodes.saturating_sub(counters.successes));
        self.learner_updates.inc_by(counters.updates);
        self.classifier_trainings
            .inc_by(counters.classifier_version);
        self.policy_version.set(counters.policy_version as i64);
        self.replay_transitions
            .set(counters.replay_transitions as i64);
        self.grasp_dataset_size.set(counters.grasp_dataset as i64);
        self.push_outcomes(counters.recent_successes.iter().copied());
    }

    /// Counts one dropped message; `reason` is one of [`DropReason::LABELS`] or
    /// [`LOCAL_DROP_REASONS`] (another label works but is not at 0 before its first drop).
    pub fn record_drop(&self, reason: &str) {
        self.messages_dropped.with_label_values(&[reason]).inc();
    }

    /// Counts a zenoh transport with `peer` that opened (`opened`) or closed, under the
    /// peer's name for the first [`MAX_NAMED_PEERS`] peers and as `other` after them.
    pub fn record_transport(&self, peer: &str, opened: bool) {
        let label = {
            let mut named = self.named_peers.lock().unwrap_or_else(|p| p.into_inner());
            if named.contains(peer) || named.len() < MAX_NAMED_PEERS {
                named.insert(peer.to_string());
                peer
            } else {
                "other"
            }
        };
        let counter = if opened {
            &self.transports_opened
        } else {
            &self.transports_closed
        };
        counter.with_label_values(&[label]).inc();
    }

    /// Counts one message received on a subscription of `kind`.
    pub fn record_received(&self, kind: garla_protocol::MessageKind) {
        self.messages_received
            .with_label_values(&[kind.as_str()])
            .inc();
    }

    /// The text exposition of every metric, as `/metrics` serves it.
    pub fn render(&self) -> String {
        TextEncoder::new()
            .encode_to_string(&self.registry.gather())
            .expect("text encoding of gathered metrics cannot fail")
    }
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transports_are_counted_by_peer_and_the_names_are_bounded() {
        let metrics = Metrics::new();
        metrics.record_transport("a", true);
        metrics.record_transport("a", false);
        metrics.record_transport("a", true);
        assert_eq!(metrics.transports_opened.with_label_values(&["a"]).get(), 2);
        assert_eq!(metrics.transports_closed.with_label_values(&["a"]).get(), 1);
        for i in 1..MAX_NAMED_PEERS {
            metrics.record_transport(&format!("p{i}"), true);
        }
        metrics.record_transport("one-too-many", true);
        metrics.record_transport("a", false);
        let opened = &metrics.transports_opened;
        assert_eq!(opened.with_label_values(&["other"]).get(), 1);
        assert_eq!(opened.with_label_values(&["one-too-many"]).get(), 0);
        assert_eq!(metrics.transports_closed.with_label_values(&["a"]).get(), 2);
    }

    #[test]
    fn the_success_window_forgets_the_oldest_episode() {
        let mut window = SuccessWindow::new(3);
        assert_eq!(window.rate(), 0.0);
        window.push(true);
        window.push(false);
        assert_eq!(window.rate(), 0.5);
        window.push(true);
        window.push(false); // drops the first `true`
        assert!((window.rate() - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(window.len(), 3);
    }

    #[test]
    fn an_episode_updates_counts_rate_and_staleness() {
        let metrics = Metrics::new();
        metrics.policy_version.set(7);
        metrics.record_episode(true, 40, 5);
        metrics.record_episode(false, 200, 7);
        assert_eq!(metrics.env_steps.get(), 240);
        assert_eq!(metrics.episodes.with_label_values(&["success"]).get(), 1);
        assert_eq!(metrics.episodes.with_label_values(&["failure"]).get(), 1);
        assert_eq!(metrics.success_rate.get(), 0.5);
        assert_eq!(metrics.policy_staleness_versions.get(), 0);
        let text = metrics.render();
        assert!(
            text.contains("garla_episodes_total{result=\"success\"} 1"),
            "{text}"
        );
    }

    #[test]
    fn constant_labels_are_on_every_series() {
        let labels: BTreeMap<String, String> =
            [("run", "garla-seed3"), ("agent", "garla"), ("seed", "42")]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect();
        let metrics = Metrics::with_labels(&labels);
        metrics.record_episode(true, 10, 0);
        let text = metrics.render();
        let series: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
        assert!(!series.is_empty());
        for line in series {
            for needle in ["run=\"garla-seed3\"", "agent=\"garla\"", "seed=\"42\""] {
                assert!(line.contains(needle), "{line} lacks {needle}");
            }
        }
        assert!(
            text.contains("result=\"success\""),
            "the variable label stays beside the constant ones: {text}"
        );
    }
}
