//! The distributed runtime of garla. For now: the metrics registry and its HTTP endpoint,
//! which every role (rollout actors, replay, learner, classifier) reports to, and the zenoh
//! transport that carries `garla-protocol` messages between them.

pub mod metrics;
mod metrics_http;
pub mod transport;

pub use metrics::{Metrics, SuccessWindow};
pub use metrics_http::{MetricsError, MetricsServer, serve_metrics};
pub use transport::{Inbox, LatestValue, SessionMode, Transport, TransportConfig, TransportError};
