//! The run folder's CSV logs, appended to one flushed row at a time:
//!
//! ```text
//! <run dir>/episodes.csv   one row per episode that reached the replay buffer
//! <run dir>/weights.csv    one row per classifier training: what WeightGrasp's weights did
//! ```
//! Both start with the episode number, so that on resume the rows after the checkpoint's
//! episode count can be cut back (see [`CsvLog::open`]).

use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use crate::RuntimeError;

/// A row of a run's CSV log: its first field is the episode number.
pub trait CsvRow {
    /// The CSV header.
    const HEADER: &'static str;
    /// The row as one CSV line (without the newline).
    fn csv(&self) -> String;
}

/// One row of `episodes.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRow {
    /// 1-based index of the episode in the run (arrival order at the replay buffer).
    pub episode: u64,
    /// The process that ran it.
    pub sender: String,
    /// The grasp candidate executed.
    pub grasp_id: u32,
    /// Whether the task succeeded.
    pub success: bool,
    /// Policy steps.
    pub steps: u64,
    /// The policy version that acted.
    pub policy_version: u64,
    /// The classifier version that chose the grasp (0: uniform choice, untrained).
    pub classifier_version: u64,
    /// Versions between the newest policy and the one that acted.
    pub staleness: u64,
    /// Seconds since the run started.
    pub wall_seconds: f64,
}

/// The CSV header of `episodes.csv`.
pub const EPISODES_CSV_HEADER: &str = "episode,sender,grasp_id,success,steps,policy_version,classifier_version,staleness,wall_seconds";

impl CsvRow for EpisodeRow {
    const HEADER: &'static str = EPISODES_CSV_HEADER;

    fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{:.3}",
            self.episode,
            self.sender.replace(',', "_"),
            self.grasp_id,
            u8::from(self.success),
            self.steps,
            self.policy_version,
            self.classifier_version,
            self.staleness,
            self.wall_seconds
        )
    }
}

/// One row of `weights.csv`: a classifier training and the WeightGrasp weights it used.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightsRow {
    /// Episodes stored when the training ran (the newest outcome's episode number).
    pub episode: u64,
    /// The classifier version this training made.
    pub classifier_version: u64,
    /// The policy (and critics) version the weights were computed with; 0 before the first
    /// policy arrived (then every weight is 1 and the critic columns are empty).
    pub policy_version: u64,
    /// Grasps in the dataset.
    pub dataset: usize,
    /// Of those, labelled successful.
    pub positives: usize,
    /// The critics' view: `t_D`, and the fraction of grasps whose verdict at `t_D` agrees
    /// with the label; `None` before the first policy.
    pub critic: Option<CriticView>,
    /// Mean, minimum and maximum weight.
    pub weight_mean: f32,
    /// Smallest weight.
    pub weight_min: f32,
    /// Largest weight.
    pub weight_max: f32,
    /// The training's last-epoch mean loss.
    pub loss: f32,
}

/// What the critics said of the dataset at one training.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticView {
    /// `t_D`, the median of all critic values (eq. 5.14).
    pub threshold: f32,
    /// The fraction of grasps whose critic verdict at `t_D` agrees with the stored label.
    pub agreement: f32,
}

/// The CSV header of `weights.csv`.
pub const WEIGHTS_CSV_HEADER: &str = "episode,classifier_version,policy_version,dataset,positives,threshold,weight_mean,weight_min,weight_max,critic_agreement,loss";

impl CsvRow for WeightsRow {
    const HEADER: &'static str = WEIGHTS_CSV_HEADER;

    fn csv(&self) -> String {
        let (threshold, agreement) = match self.critic {
            Some(c) => (c.threshold.to_string(), c.agreement.to_string()),
            None => (String::new(), String::new()),
        };
        format!(
            "{},{},{},{},{},{threshold},{},{},{},{agreement},{}",
            self.episode,
            self.classifier_version,
            self.policy_version,
            self.dataset,
            self.positives,
            self.weight_mean,
            self.weight_min,
            self.weight_max,
            self.loss
        )
    }
}

/// An append-only CSV log of rows `R`.
#[derive(Debug)]
pub struct CsvLog<R> {
    file: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    row: PhantomData<fn(&R)>,
}

/// `episodes.csv`.
pub type EpisodeLog = CsvLog<EpisodeRow>;
/// `weights.csv`.
pub type WeightsLog = CsvLog<WeightsRow>;

impl<R: CsvRow> CsvLog<R> {
    /// Opens `path` for appending (writing the header into a new file). With `keep` (on
    /// resume), rows of episodes after `keep` are removed first, so the log agrees with the
    /// restored counters.
    pub fn open(path: &Path, keep: Option<u64>) -> Result<Self, RuntimeError> {
        if let Some(keep) = keep
            && path.exists()
        {
            let text = std::fs::read_to_string(path).map_err(RuntimeError::io(path))?;
            let kept: Vec<&str> = text
                .lines()
                .enumerate()
                .filter(|(i, line)| {
                    *i == 0
                        || line
                            .split(',')
                            .next()
                            .and_then(|e| e.parse::<u64>().ok())
                            .is_some_and(|e| e <= keep)
                })
                .map(|(_, line)| line)
                .collect();
            std::fs::write(path, kept.join("\n") + "\n").map_err(RuntimeError::io(path))?;
        }
        let fresh = !path.exists();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(RuntimeError::io(path))?;
        let mut log = Self {
            file: std::io::BufWriter::new(file),
            path: path.to_path_buf(),
            row: PhantomData,
        };
        if fresh {
            log.write_line(R::HEADER)?;
        }
        Ok(log)
    }

    /// Appends one row.
    pub fn append(&mut self, row: &R) -> Result<(), RuntimeError> {
        self.write_line(&row.csv())
    }

    fn write_line(&mut self, line: &str) -> Result<(), RuntimeError> {
        writeln!(self.file, "{line}")
            .and_then(|_| self.file.flush())
            .map_err(RuntimeError::io(&self.path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_weights_row_writes_its_columns_and_leaves_the_critic_columns_empty_without_one() {
        let mut row = WeightsRow {
            episode: 12,
            classifier_version: 3,
            policy_version: 40,
            dataset: 20,
            positives: 10,
            critic: Some(CriticView {
                threshold: 0.25,
                agreement: 0.75,
            }),
            weight_mean: 5.0,
            weight_min: 0.5,
            weight_max: 10.0,
            loss: 0.125,
        };
        assert_eq!(
            WEIGHTS_CSV_HEADER.split(',').count(),
            row.csv().split(',').count()
        );
        assert_eq!(row.csv(), "12,3,40,20,10,0.25,5,0.5,10,0.75,0.125");
        row.critic = None;
        assert_eq!(row.csv(), "12,3,40,20,10,,5,0.5,10,,0.125");
    }
}
