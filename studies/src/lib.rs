//! garla's offline studies: measurements that read a run (or chapter 4's datasets) but are
//! not part of one. The ground truth of one policy ([`truth`], `garla truth`), the study of
//! WeightGrasp's weights against that truth ([`weighting`], `garla weighting-study`), a run's
//! critics against the returns its stored episodes earned ([`critic_audit`], `garla
//! critic-audit`), episodes of a run's policy drawn as videos ([`render`], `garla render`)
//! and chapter 4's drivers ([`atog`]: the stability dataset and its branch's pre-training, the
//! task domains' labels, the §4.5 comparison: `garla atog …`) and chapter 3's ([`mmgpd`]: the
//! labelled attempt dataset, `garla mmgpd dataset`).

#![warn(missing_docs)]

pub mod atog;
pub mod critic_audit;
mod error;
pub mod mmgpd;
pub mod render;
pub mod truth;
pub mod weighting;

pub use error::{Context, Result, StudyError};

/// Writes `rows` to the CSV file `path`, one row each (the header from their fields).
pub(crate) fn write_csv<T: serde::Serialize>(path: &std::path::Path, rows: &[T]) -> Result<()> {
    let mut writer =
        csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    for row in rows {
        writer.serialize(row)?;
    }
    writer.flush()?;
    Ok(())
}
