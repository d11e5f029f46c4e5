//! The few helpers every layer of garla needs and no role owns, each in one place so that
//! there is one of each: [`fs::write_atomic`] (a file a reader may load after a crash),
//! [`hash::Fnv1a`] (digests that must be the same in every build), [`parallel::try_map`]
//! (a parallel map over worker threads with per-worker state, errors as a `Result`),
//! [`cache_file`] (versioned, keyed cache files of built data), [`framed_file`] (a network's
//! file with the header its loader checks) and
//! [`stats`] (means, Student-t and bootstrap intervals, power) and [`serde_fmt`] (how a few
//! CSV fields are written).

#![warn(missing_docs)]

pub mod cache_file;
pub mod error;
pub mod framed_file;
pub mod fs;
pub mod hash;
pub mod parallel;
pub mod serde_fmt;
pub mod stats;
