//! The run folder's CSV logs, appended to one flushed row at a time:
//!
//! ```text
//! <run dir>/episodes.csv   one row per episode that reached the replay buffer
//! <run dir>/weights.csv    one row per classifier training: what WeightGrasp's weights did
//! <run dir>/learner.csv    one row every `run.learner_log_every_updates` TD3 updates: losses
//! ```
//! Each starts with the run counter it is cut back by on resume (the episode number; the
//! update count for `learner.csv`), so that the rows after the checkpoint's count can be
//! removed (see [`CsvLog::open`]).

use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use garla_support::serde_fmt::{bool_digit, display, display_opt, fixed3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::RuntimeError;

/// A row of a run's CSV log, written and read with the csv crate through serde: its first
/// field is the run counter (episodes or updates) that orders it.
pub trait CsvRow: Serialize + DeserializeOwned {
    /// The CSV header: the row's field names in order.
    const HEADER: &'static str;
}

/// One row of `episodes.csv`. The sender is the one field a peer chooses: the csv writer
/// quotes whatever it holds rather than let it start a row of its own (receivers also refuse
/// any sender id outside `garla_protocol::SENDER_ID_CHARS`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// 1-based index of the episode in the run (arrival order at the replay buffer).
    pub episode: u64,
    /// The process that ran it.
    pub sender: String,
    /// The grasp candidate executed.
    pub grasp_id: u32,
    /// Whether the task succeeded (`1`/`0`).
    #[serde(with = "bool_digit")]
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
    #[serde(serialize_with = "fixed3")]
    pub wall_seconds: f64,
}

/// The CSV header of `episodes.csv`.
pub const EPISODES_CSV_HEADER: &str = "episode,sender,grasp_id,success,steps,policy_version,classifier_version,staleness,wall_seconds";

impl CsvRow for EpisodeRow {
    const HEADER: &'static str = EPISODES_CSV_HEADER;
}

/// One row of `weights.csv`: a classifier training and the WeightGrasp weights it used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// `t_D`, the median of all critic values (eq. 5.14); empty before the first policy.
    #[serde(serialize_with = "display_opt")]
    pub threshold: Option<f32>,
    /// Mean weight.
    #[serde(serialize_with = "display")]
    pub weight_mean: f32,
    /// Smallest weight.
    #[serde(serialize_with = "display")]
    pub weight_min: f32,
    /// Largest weight.
    #[serde(serialize_with = "display")]
    pub weight_max: f32,
    /// The fraction of grasps whose critic verdict at `t_D` agrees with the stored label;
    /// empty before the first policy.
    #[serde(serialize_with = "display_opt")]
    pub critic_agreement: Option<f32>,
    /// The training's last-epoch mean loss.
    #[serde(serialize_with = "display")]
    pub loss: f32,
}

/// The CSV header of `weights.csv`.
pub const WEIGHTS_CSV_HEADER: &str = "episode,classifier_version,policy_version,dataset,positives,threshold,weight_mean,weight_min,weight_max,critic_agreement,loss";

impl CsvRow for WeightsRow {
    const HEADER: &'static str = WEIGHTS_CSV_HEADER;
}

/// One row of `learner.csv`: the TD3 losses over a window of updates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerRow {
    /// Critic updates done at the end of the window.
    pub updates: u64,
    /// Episodes stored at that moment.
    pub episode: u64,
    /// The policy version (actor updates).
    pub policy_version: u64,
    /// Mean over the window of `qf1_loss + qf2_loss`.
    #[serde(serialize_with = "display")]
    pub critic_loss: f32,
    /// Mean over the window's actor updates of `−mean qf1(s, π(s))`: minus the critics'
    /// value of the policy on replayed states (NaN when the window had no actor update).
    #[serde(serialize_with = "display")]
    pub actor_loss: f32,
    /// Seconds since the run started (over every resume).
    #[serde(serialize_with = "fixed3")]
    pub wall_seconds: f64,
}

/// The CSV header of `learner.csv`.
pub const LEARNER_CSV_HEADER: &str =
    "updates,episode,policy_version,critic_loss,actor_loss,wall_seconds";

impl CsvRow for LearnerRow {
    const HEADER: &'static str = LEARNER_CSV_HEADER;
}

/// Sums the losses of the updates since the last `learner.csv` row.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LossWindow {
    critic_sum: f64,
    critic_count: u64,
    actor_sum: f64,
    actor_count: u64,
}

impl LossWindow {
    /// Adds one update's losses (`actor_loss` is NaN on updates without an actor step, and
    /// is then not counted).
    pub fn add(&mut self, critic_loss: f32, actor_loss: f32) {
        self.critic_sum += f64::from(critic_loss);
        self.critic_count += 1;
        if !actor_loss.is_nan() {
            self.actor_sum += f64::from(actor_loss);
            self.actor_count += 1;
        }
    }

    /// The window's means `(critic, actor)` (NaN where nothing was added), and a fresh
    /// window.
    pub fn take(&mut self) -> (f32, f32) {
        let mean = |sum: f64, n: u64| {
            if n == 0 {
                f32::NAN
            } else {
                (sum / n as f64) as f32
            }
        };
        let means = (
            mean(self.critic_sum, self.critic_count),
            mean(self.actor_sum, self.actor_count),
        );
        *self = Self::default();
        means
    }
}

/// An append-only CSV log of rows `R`, each row flushed as it is written.
#[derive(Debug)]
pub struct CsvLog<R> {
    writer: csv::Writer<std::fs::File>,
    path: PathBuf,
    row: PhantomData<fn(&R)>,
}

/// `episodes.csv`.
pub type EpisodeLog = CsvLog<EpisodeRow>;
/// `weights.csv`.
pub type WeightsLog = CsvLog<WeightsRow>;
/// `learner.csv`.
pub type LearnerLog = CsvLog<LearnerRow>;

/// The csv writer every log and its rewrite use: `\n` line ends, no automatic header.
fn writer<W: std::io::Write>(to: W) -> csv::Writer<W> {
    csv::WriterBuilder::new()
        .has_headers(false)
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(to)
}

impl<R: CsvRow> CsvLog<R> {
    /// Opens `path` for appending (writing the header into a new file). With `keep` (on
    /// resume), rows whose first field (the run counter) is above `keep` are removed first,
    /// so the log agrees with the restored counters.
    pub fn open(path: &Path, keep: Option<u64>) -> Result<Self, RuntimeError> {
        if let Some(keep) = keep
            && path.exists()
        {
            // Write-then-rename: a crash here leaves the old log or the trimmed one, never a
            // half-written file.
            let kept = kept_rows(path, keep)?;
            garla_support::fs::write_atomic(path, &kept).map_err(RuntimeError::io(path))?;
        }
        let fresh = !path.exists();
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(RuntimeError::io(path))?;
        let mut log = Self {
            writer: writer(file),
            path: path.to_path_buf(),
            row: PhantomData,
        };
        if fresh {
            log.writer
                .write_record(R::HEADER.split(','))
                .map_err(RuntimeError::csv(path))?;
            log.flush()?;
        }
        Ok(log)
    }

    /// Appends one row.
    pub fn append(&mut self, row: &R) -> Result<(), RuntimeError> {
        self.writer
            .serialize(row)
            .map_err(RuntimeError::csv(&self.path))?;
        self.flush()
    }

    fn flush(&mut self) -> Result<(), RuntimeError> {
        self.writer.flush().map_err(RuntimeError::io(&self.path))
    }
}

/// The log at `path` as text: its header and the rows whose first field is at most `keep`.
fn kept_rows(path: &Path, keep: u64) -> Result<Vec<u8>, RuntimeError> {
    let csv_error = RuntimeError::csv(path);
    let mut reader = csv::Reader::from_path(path).map_err(&csv_error)?;
    let mut out = writer(Vec::new());
    out.write_record(reader.headers().map_err(&csv_error)?)
        .map_err(&csv_error)?;
    for record in reader.records() {
        let record = record.map_err(&csv_error)?;
        let counter = record.get(0).and_then(|c| c.parse::<u64>().ok());
        if counter.is_some_and(|c| c <= keep) {
            out.write_record(&record).map_err(&csv_error)?;
        }
    }
    out.into_inner()
        .map_err(|e| RuntimeError::io(path)(e.into_error()))
}

/// Reads every row of a run's CSV log (`episodes.csv`, `weights.csv`, `learner.csv`); an
/// error names the file and the line.
pub fn read_rows<R: CsvRow>(path: &Path) -> Result<Vec<R>, RuntimeError> {
    let mut reader = csv::Reader::from_path(path).map_err(RuntimeError::csv(path))?;
    reader
        .deserialize()
        .enumerate()
        .map(|(i, row)| {
            row.map_err(|e| RuntimeError::Malformed {
                path: path.display().to_string(),
                line: i + 2,
                problem: e.to_string(),
            })
        })
        .collect()
}

/// A run folder's `episodes.csv`.
pub fn read_episodes(run_dir: &Path) -> Result<Vec<EpisodeRow>, RuntimeError> {
    read_rows(&run_dir.join("episodes.csv"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row as one CSV line, as its log writes it.
    fn line<R: CsvRow>(row: &R) -> String {
        let mut w = writer(Vec::new());
        w.serialize(row).unwrap();
        String::from_utf8(w.into_inner().unwrap())
            .unwrap()
            .trim_end()
            .to_string()
    }

    #[test]
    fn an_episode_row_is_one_csv_record_whatever_its_sender_holds() {
        let row = |sender: &str| EpisodeRow {
            episode: 7,
            sender: sender.into(),
            grasp_id: 3,
            success: true,
            steps: 40,
            policy_version: 9,
            classifier_version: 2,
            staleness: 1,
            wall_seconds: 1.5,
        };
        assert_eq!(line(&row("actor-1")), "7,actor-1,3,1,40,9,2,1,1.500");
        let forged = line(&row("x\n999,forged,0,true"));
        let text = format!("{EPISODES_CSV_HEADER}\n{forged}\n");
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let records: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert_eq!(records.len(), 1, "{text}");
        assert_eq!(&records[0][1], "x\n999,forged,0,true");
        assert_eq!(&records[0][0], "7");
    }

    #[test]
    fn a_weights_row_writes_its_columns_and_leaves_the_critic_columns_empty_without_one() {
        let mut row = WeightsRow {
            episode: 12,
            classifier_version: 3,
            policy_version: 40,
            dataset: 20,
            positives: 10,
            threshold: Some(0.25),
            weight_mean: 5.0,
            weight_min: 0.5,
            weight_max: 10.0,
            critic_agreement: Some(0.75),
            loss: 0.125,
        };
        assert_eq!(
            WEIGHTS_CSV_HEADER.split(',').count(),
            line(&row).split(',').count()
        );
        assert_eq!(line(&row), "12,3,40,20,10,0.25,5,0.5,10,0.75,0.125");
        row.threshold = None;
        row.critic_agreement = None;
        assert_eq!(line(&row), "12,3,40,20,10,,5,0.5,10,,0.125");
    }

    #[test]
    fn every_header_is_its_rows_field_names_and_rows_read_back_as_written() {
        fn header_of<R: CsvRow>(row: &R) -> String {
            let mut w = csv::WriterBuilder::new().from_writer(Vec::new());
            w.serialize(row).unwrap();
            let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
            text.lines().next().unwrap().to_string()
        }
        let dir = tempfile::tempdir().unwrap();
        let episode = EpisodeRow {
            episode: 1,
            sender: "actor-1".into(),
            grasp_id: 4,
            success: true,
            steps: 9,
            policy_version: 2,
            classifier_version: 0,
            staleness: 0,
            wall_seconds: 0.25,
        };
        assert_eq!(header_of(&episode), EPISODES_CSV_HEADER);
        let mut log = EpisodeLog::open(&dir.path().join("episodes.csv"), None).unwrap();
        log.append(&episode).unwrap();
        drop(log);
        assert_eq!(read_episodes(dir.path()).unwrap(), vec![episode]);
        let learner = LearnerRow {
            updates: 1,
            episode: 1,
            policy_version: 0,
            critic_loss: 1.0,
            actor_loss: f32::NAN,
            wall_seconds: 0.0,
        };
        assert_eq!(header_of(&learner), LEARNER_CSV_HEADER);
        let weights = WeightsRow {
            episode: 1,
            classifier_version: 1,
            policy_version: 0,
            dataset: 2,
            positives: 1,
            threshold: None,
            weight_mean: 1.0,
            weight_min: 1.0,
            weight_max: 1.0,
            critic_agreement: None,
            loss: 0.5,
        };
        assert_eq!(header_of(&weights), WEIGHTS_CSV_HEADER);
        // A row garla did not write is refused by file and line.
        let path = dir.path().join("episodes.csv");
        std::fs::write(
            &path,
            format!("{EPISODES_CSV_HEADER}\n1,a,4,2,9,2,0,0,0.250\n"),
        )
        .unwrap();
        let err = read_episodes(dir.path()).unwrap_err().to_string();
        assert!(
            err.contains("episodes.csv line 2") && err.contains("0 or 1"),
            "{err}"
        );
    }

    #[test]
    fn a_loss_window_averages_its_updates_and_skips_updates_without_an_actor_step() {
        let mut window = LossWindow::default();
        window.add(1.0, f32::NAN);
        window.add(3.0, -2.0);
        window.add(5.0, f32::NAN);
        assert_eq!(window.take(), (3.0, -2.0));
        let (critic, actor) = window.take();
        assert!(
            critic.is_nan() && actor.is_nan(),
            "a taken window starts afresh"
        );
        let row = LearnerRow {
            updates: 2000,
            episode: 9,
            policy_version: 1000,
            critic_loss: 0.5,
            actor_loss: -0.25,
            wall_seconds: 12.0,
        };
        assert_eq!(line(&row), "2000,9,1000,0.5,-0.25,12.000");
        assert_eq!(LEARNER_CSV_HEADER.split(',').count(), 6);
    }

    #[test]
    fn a_resumed_learner_log_keeps_only_rows_up_to_the_checkpoints_update_count() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("learner.csv");
        let mut log = LearnerLog::open(&path, None).unwrap();
        for updates in [1000, 2000, 3000] {
            let row = LearnerRow {
                updates,
                episode: 1,
                policy_version: updates / 2,
                critic_loss: 1.0,
                actor_loss: -1.0,
                wall_seconds: 1.0,
            };
            log.append(&row).unwrap();
        }
        drop(log);
        drop(LearnerLog::open(&path, Some(2500)).unwrap());
        let text = std::fs::read_to_string(&path).unwrap();
        let counters: Vec<&str> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        assert_eq!(counters, ["1000", "2000"]);
    }
}
