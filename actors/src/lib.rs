//! The distributed runtime of garla: the rollout, replay, learner and classifier actors
//! (ractor), their supervisor, the zenoh transport that carries `garla-protocol` messages
//! between them (also inside one process), the metrics registry and its HTTP endpoint, and
//! the run folder.
//!
//! ```text
//! rollout ×N ── episode + grasp outcome ──► replay (+HER) ──► learner (TD3)
//!    ▲                                        └─ outcome ──► classifier (WeightGrasp, TOGC)
//!    ├─── policy weights (versioned) ───────────────────────────── learner
//!    └─── classifier weights ───────────────────────────────────── classifier
//! ```

#![warn(missing_docs)]

pub mod classifier;
mod error;
pub mod feeds;
mod grasp_table;
pub mod learner_actor;
pub mod logs;
pub mod metrics;
mod metrics_http;
pub mod replay_actor;
pub mod rollout;
pub mod run_config;
pub mod run_folder;
pub mod scrape_security;
pub mod supervisor;
pub mod system;
pub mod transport;
pub mod transport_security;
pub mod truth;

pub use error::RuntimeError;
pub use grasp_table::{GraspEntry, GraspTable};
pub use metrics::{LOCAL_DROP_REASONS, Metrics, SuccessWindow};
pub use metrics_http::{
    MetricsError, MetricsServer, ScrapeLimits, serve_metrics, serve_metrics_with,
};
pub use run_config::RunConfig;
pub use run_folder::{RunCounters, RunFolder};
pub use scrape_security::{ScrapeGuard, ScrapeSecurity, ScrapeSecurityError};
pub use transport::{Inbox, LatestValue, SessionMode, Transport, TransportConfig, TransportError};
pub use transport_security::{Identity, Role, SecurityError, TransportSecurity};
