//! Replay for garla's TD3 learner: an episode-aware ring buffer with hindsight experience
//! replay (HER) and a samples-per-insert rate limiter.
//!
//! - [`ReplayBuffer`] stores whole [`garla_types::Episode`]s in struct-of-arrays `f32`
//!   storage; the next observation of a step is the following row of the same episode, so
//!   each state is stored once.
//! - [`GoalStrategy`] chooses HER relabeling ("final", the seed's, or "future" with `k`).
//! - [`SampleToInsertRatio`] keeps the learner's sampling rate tied to the actors' insert rate,
//!   as Reverb's rate limiter of the same name does.
//! - [`ReplayBuffer::write_snapshot`] / [`ReplayBuffer::read_snapshot`] checkpoint the buffer:
//!   a restored buffer samples, inserts and evicts bit-identically to the one snapshotted;
//!   [`RateLimiterCounters`] and [`SampleToInsertRatio::restore`] do the same for the limiter.

#![warn(missing_docs)]

mod batch;
mod buffer;
mod error;
mod her;
mod inspect;
mod rate_limiter;
mod snapshot;

pub use batch::Batch;
pub use buffer::{ReplayBuffer, ReplayDims};
pub use error::{ReplayError, SharedIoError};
pub use her::{GoalStrategy, ReplayConfig};
pub use inspect::StoredEpisode;
pub use rate_limiter::{RateLimiterConfig, SampleToInsertRatio};
pub use snapshot::RateLimiterCounters;
