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

// The roles of a run and how they are built and supervised.
pub mod classifier;
pub mod connected;
pub mod delivery;
mod exporter;
pub mod feeds;
mod grasp_table;
pub mod learner_actor;
pub mod replay_actor;
pub mod roles;
pub mod rollout;
pub mod schedule;
pub mod supervisor;
pub mod system;
pub mod tickets;
// A run's config table and its files.
pub mod logs;
pub mod run_config;
pub mod run_folder;
// How the roles talk (zenoh, with its security) and how a process is watched (Prometheus,
// with its endpoint's security).
pub mod metrics;
pub mod transport;

mod error;
pub mod exposure;

pub use error::RuntimeError;
pub use grasp_table::{GraspEntry, GraspTable};
pub use metrics::http::{
    MetricsError, MetricsServer, ScrapeLimits, serve_metrics, serve_metrics_with,
};
pub use metrics::security::{ScrapeGuard, ScrapeSecurity, ScrapeSecurityError};
pub use metrics::{LOCAL_DROP_REASONS, Metrics, SuccessWindow};
pub use run_config::RunConfig;
pub use run_folder::{RunCounters, RunFolder};
pub use transport::security::{Identity, Role, SecureLink, SecurityError, TransportSecurity};
pub use transport::{Inbox, LatestValue, SessionMode, Transport, TransportConfig, TransportError};
