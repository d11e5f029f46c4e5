//! The distributed runtime of garla. For now: the metrics registry and its HTTP endpoint,
//! which every role (rollout actors, replay, learner, classifier) reports to.

pub mod metrics;
mod metrics_http;

pub use metrics::{Metrics, SuccessWindow};
pub use metrics_http::{MetricsError, MetricsServer, serve_metrics};
