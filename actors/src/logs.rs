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

use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use crate::RuntimeError;

/// A row of a run's CSV log: its first field is the run counter (episodes or updates) that
/// orders it.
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

    /// Written with the csv crate: the sender is the one field a peer chooses, and whatever it
    /// holds is quoted rather than able to start a row of its own (receivers also refuse any
    /// sender id outside `garla_protocol::SENDER_ID_CHARS`).
    fn csv(&self) -> String {
        let fields = [
            self.episode.to_string(),
            self.sender.clone(),
            self.grasp_id.to_string(),
            u8::from(self.success).to_string(),
            self.steps.to_string(),
            self.policy_version.to_string(),
            self.classifier_version.to_string(),
            self.staleness.to_string(),
            format!("{:.3}", self.wall_seconds),
        ];
        let mut writer = csv::WriterBuilder::new()
            .terminator(csv::Terminator::Any(b'\n'))
            .from_writer(Vec::new());
        writer
            .write_record(&fields)
            .expect("writing to memory cannot fail");
        let bytes = writer.into_inner().expect("writing to memory cannot fail");
        String::from_utf8(bytes)
            .expect("every field is UTF-8")
            .trim_end_matches('\n')
            .to_string()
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

/// One row of `learner.csv`: the TD3 losses over a window of updates.
#[derive(Debug, Clone, PartialEq)]
pub struct LearnerRow {
    /// Critic updates done at the end of the window.
    pub updates: u64,
    /// Episodes stored at that moment.
    pub episode: u64,
    /// The policy version (actor updates).
    pub policy_version: u64,
    /// Mean over the window of `qf1_loss + qf2_loss`.
    pub critic_loss: f32,
    /// Mean over the window's actor updates of `−mean qf1(s, π(s))`: minus the critics'
    /// value of the policy on replayed states (NaN when the window had no actor update).
    pub actor_loss: f32,
    /// Seconds since the run started (over every resume).
    pub wall_seconds: f64,
}

/// The CSV header of `learner.csv`.
pub const LEARNER_CSV_HEADER: &str =
    "updates,episode,policy_version,critic_loss,actor_loss,wall_seconds";

impl CsvRow for LearnerRow {
    const HEADER: &'static str = LEARNER_CSV_HEADER;

    fn csv(&self) -> String {
        format!(
            "{},{},{},{},{},{:.3}",
            self.updates,
            self.episode,
            self.policy_version,
            self.critic_loss,
            self.actor_loss,
            self.wall_seconds
        )
    }
}

/// Sums the losses of the updates since the last `learner.csv` row.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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
/// `learner.csv`.
pub type LearnerLog = CsvLog<LearnerRow>;

impl<R: CsvRow> CsvLog<R> {
    /// Opens `path` for appending (writing the header into a new file). With `keep` (on
    /// resume), rows whose first field (the run counter) is above `keep` are removed first,
    /// so the log agrees with the restored counters.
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
            // Write-then-rename: a crash here leaves the old log or the trimmed one, never a
            // half-written file.
            garla_learner::write_atomic(path, (kept.join("\n") + "\n").as_bytes())?;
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
        assert_eq!(row("actor-1").csv(), "7,actor-1,3,1,40,9,2,1,1.500");
        let forged = row("x\n999,forged,0,true").csv();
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
        assert_eq!(row.csv(), "2000,9,1000,0.5,-0.25,12.000");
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
