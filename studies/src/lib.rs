//! garla's offline studies: measurements that read a run (or chapter 4's datasets) but are
//! not part of one. The ground truth of one policy ([`truth`], `garla truth`), the study of
//! WeightGrasp's weights against that truth ([`weighting`], `garla weighting-study`) and
//! chapter 4's drivers ([`atog`]: the stability dataset and its branch's pre-training, the
//! task domains' labels, the §4.5 comparison: `garla atog …`).

#![warn(missing_docs)]

pub mod atog;
mod error;
pub mod truth;
pub mod weighting;

pub use error::{Context, Result, StudyError};
