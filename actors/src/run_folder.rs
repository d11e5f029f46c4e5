//! A run folder: the resolved config, the per-episode CSV, the checkpoint and the final
//! summary of one training run.
//!
//! ```text
//! <run dir>/config.toml      the config the run used, every default spelled out
//! <run dir>/episodes.csv     one row per episode that reached the replay buffer
//! <run dir>/weights.csv      one row per classifier training (see [`crate::logs`])
//! <run dir>/checkpoint/      learner.ckpt, classifier.ckpt, replay.bin, state.json
//! <run dir>/summary.json     written when the run ends
//! ```
//! A checkpoint is written into `checkpoint.new/` and then swapped in with renames, so a
//! crash at any moment leaves a complete `checkpoint/` (or, between the two renames, a
//! complete `checkpoint.old/`, which [`RunFolder::read_checkpoint`] and
//! [`RunFolder::resume_checkpoint`] fall back to).

use std::path::{Path, PathBuf};

use garla_replay::{RateLimiterCounters, ReplayBuffer, ReplayConfig, ReplayDims};
use serde::{Deserialize, Serialize};

use crate::RuntimeError;
use crate::logs::{CsvLog, EpisodeLog, LearnerLog, WeightsLog};

/// Counters of a run, saved with every checkpoint (`checkpoint/state.json`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunCounters {
    /// Episodes that reached the replay buffer.
    pub episodes: u64,
    /// Of those, the successful ones.
    pub successes: u64,
    /// Environment control steps of those episodes.
    pub env_steps: u64,
    /// TD3 updates.
    pub updates: u64,
    /// The learner's policy version.
    pub policy_version: u64,
    /// Classifier trainings (its version).
    pub classifier_version: u64,
    /// Transitions held by the replay buffer.
    pub replay_transitions: u64,
    /// Grasps in the classifier's dataset.
    pub grasp_dataset: u64,
    /// The rate limiter's counters.
    pub limiter: RateLimiterCounters,
    /// Results of the last episodes (at most 200), oldest first: the success window.
    pub recent_successes: Vec<bool>,
    /// Times this run was resumed.
    pub resumes: u64,
    /// Seconds the run has trained, summed over resumes.
    pub wall_seconds: f64,
    /// The episodes the replay had stored, by sender and sequence number: a resumed replay
    /// recognises a copy resent because its receipt was lost in a crash (empty in a
    /// checkpoint written before 2026-12-23, which then deduplicates from scratch).
    #[serde(default)]
    pub stored_episodes: Vec<crate::delivery::SenderSequences>,
}

/// The files of one checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointFiles {
    /// TD3: actor, critics, targets, optimizers, RNG.
    pub learner: Vec<u8>,
    /// The TOGC with its dataset.
    pub classifier: Vec<u8>,
    /// The replay buffer's contents.
    pub replay: Vec<u8>,
    /// The run's counters.
    pub counters: RunCounters,
    /// Under the deterministic schedule, its state ([`crate::schedule::ScheduleCheckpoint`]
    /// bytes, `schedule.bin`); empty under the asynchronous one.
    pub schedule: Vec<u8>,
}

/// A run folder on disk.
#[derive(Debug, Clone)]
pub struct RunFolder {
    dir: PathBuf,
}

fn read(path: &Path) -> Result<Vec<u8>, RuntimeError> {
    std::fs::read(path).map_err(RuntimeError::io(path))
}

/// The files of the checkpoint in `dir`; `replay.bin` too if `with_replay` and it is there
/// (a kept checkpoint has no replay buffer).
fn read_files(dir: &Path, with_replay: bool) -> Result<CheckpointFiles, RuntimeError> {
    let state_path = dir.join("state.json");
    let counters = serde_json::from_slice(&read(&state_path)?)
        .map_err(|e| bad(&state_path, format!("is not a garla checkpoint state: {e}")))?;
    Ok(CheckpointFiles {
        learner: read(&dir.join("learner.ckpt"))?,
        classifier: read(&dir.join("classifier.ckpt"))?,
        replay: match dir.join("replay.bin") {
            path if with_replay && path.exists() => read(&path)?,
            _ => Vec::new(),
        },
        counters,
        schedule: match dir.join("schedule.bin") {
            path if path.exists() => read(&path)?,
            _ => Vec::new(),
        },
    })
}

/// The [`RuntimeError::BadRunFolder`] of `path`.
fn bad(path: &Path, problem: impl Into<String>) -> RuntimeError {
    RuntimeError::BadRunFolder {
        path: path.display().to_string(),
        problem: problem.into(),
    }
}

/// Writes the files of a checkpoint into `dir` (`replay.bin` only `with_replay`), each whole,
/// `state.json` last.
fn write_files(dir: &Path, files: &CheckpointFiles, with_replay: bool) -> Result<(), RuntimeError> {
    let state = serde_json::to_vec_pretty(&files.counters).expect("counters serialize");
    let mut parts = vec![
        ("learner.ckpt", &files.learner[..]),
        ("classifier.ckpt", &files.classifier[..]),
    ];
    if with_replay {
        parts.push(("replay.bin", &files.replay[..]));
        if !files.schedule.is_empty() {
            parts.push(("schedule.bin", &files.schedule[..]));
        }
    }
    parts.push(("state.json", &state[..]));
    for (name, bytes) in parts {
        let path = dir.join(name);
        garla_support::fs::write_atomic(&path, bytes).map_err(RuntimeError::io(&path))?;
    }
    Ok(())
}

impl RunFolder {
    /// Creates `dir` (which must not hold a run already) and writes `config.toml`.
    pub fn create(dir: &Path, config_toml: &str) -> Result<Self, RuntimeError> {
        if dir.join("episodes.csv").exists() || dir.join("checkpoint").exists() {
            return Err(bad(
                dir,
                "already holds a run: pass --resume to continue it, or choose another --run-dir",
            ));
        }
        std::fs::create_dir_all(dir).map_err(RuntimeError::io(dir))?;
        let config = dir.join("config.toml");
        std::fs::write(&config, config_toml).map_err(RuntimeError::io(&config))?;
        Ok(Self {
            dir: dir.to_path_buf(),
        })
    }

    /// A fresh folder `<runs_dir>/<run id>-<unix seconds>[-n]`.
    pub fn create_under(
        runs_dir: &Path,
        run_id: &str,
        config_toml: &str,
    ) -> Result<Self, RuntimeError> {
        let stamp = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let mut dir = runs_dir.join(format!("{run_id}-{stamp}"));
        let mut n = 1;
        while dir.exists() {
            dir = runs_dir.join(format!("{run_id}-{stamp}-{n}"));
            n += 1;
        }
        Self::create(&dir, config_toml)
    }

    /// An existing run folder with a checkpoint, to resume.
    pub fn open(dir: &Path) -> Result<Self, RuntimeError> {
        let folder = Self {
            dir: dir.to_path_buf(),
        };
        if folder.checkpoint_dir().is_none() {
            return Err(bad(
                dir,
                "holds no checkpoint/ folder: it is not a garla run folder, or the run \
                 was killed before its first checkpoint (start it afresh)",
            ));
        }
        Ok(folder)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The newest complete checkpoint folder (`checkpoint/`, or `checkpoint.old/` after a
    /// crash between the swap's renames), if any.
    pub fn checkpoint_dir(&self) -> Option<PathBuf> {
        ["checkpoint", "checkpoint.old"]
            .iter()
            .map(|name| self.dir.join(name))
            .find(|d| d.join("state.json").exists())
    }

    /// Opens `episodes.csv` for appending. With `keep` (on resume), rows of episodes after the
    /// checkpoint's count are removed first, so the CSV agrees with the restored counters.
    pub fn episode_log(&self, keep: Option<u64>) -> Result<EpisodeLog, RuntimeError> {
        CsvLog::open(&self.dir.join("episodes.csv"), keep)
    }

    /// Opens `weights.csv` (one row per classifier training) for appending, cut back on
    /// resume as [`RunFolder::episode_log`] is.
    pub fn weights_log(&self, keep: Option<u64>) -> Result<WeightsLog, RuntimeError> {
        CsvLog::open(&self.dir.join("weights.csv"), keep)
    }

    /// Opens `learner.csv` (the TD3 losses every few updates) for appending. With `keep` (on
    /// resume: the checkpoint's update count), later rows are removed first.
    pub fn learner_log(&self, keep: Option<u64>) -> Result<LearnerLog, RuntimeError> {
        CsvLog::open(&self.dir.join("learner.csv"), keep)
    }

    /// Writes a checkpoint (see the module docs for how it stays whole).
    pub fn write_checkpoint(&self, files: &CheckpointFiles) -> Result<(), RuntimeError> {
        let new = self.dir.join("checkpoint.new");
        let current = self.dir.join("checkpoint");
        let old = self.dir.join("checkpoint.old");
        if new.exists() {
            std::fs::remove_dir_all(&new).map_err(RuntimeError::io(&new))?;
        }
        std::fs::create_dir_all(&new).map_err(RuntimeError::io(&new))?;
        write_files(&new, files, true)?;
        if current.exists() {
            if old.exists() {
                std::fs::remove_dir_all(&old).map_err(RuntimeError::io(&old))?;
            }
            std::fs::rename(&current, &old).map_err(RuntimeError::io(&current))?;
        }
        std::fs::rename(&new, &current).map_err(RuntimeError::io(&new))?;
        // The swap's renames are entries of the run folder: fsync it before the old
        // checkpoint goes, so that a power loss cannot leave neither.
        garla_support::fs::sync_dir(&self.dir).map_err(RuntimeError::io(&self.dir))?;
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(RuntimeError::io(&old))?;
        }
        Ok(())
    }

    /// Writes a kept checkpoint (the learner, the classifier with its dataset, the counters;
    /// no replay buffer) to `checkpoints/episode-<N>/`; its path.
    pub fn keep_checkpoint(&self, files: &CheckpointFiles) -> Result<PathBuf, RuntimeError> {
        let dir = self
            .dir
            .join("checkpoints")
            .join(format!("episode-{:07}", files.counters.episodes));
        std::fs::create_dir_all(&dir).map_err(RuntimeError::io(&dir))?;
        write_files(&dir, files, false)?;
        Ok(dir)
    }

    /// The kept checkpoints (see [`RunFolder::keep_checkpoint`]), oldest first.
    pub fn kept_checkpoints(&self) -> Result<Vec<PathBuf>, RuntimeError> {
        let root = self.dir.join("checkpoints");
        if !root.exists() {
            return Ok(Vec::new());
        }
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
            .map_err(RuntimeError::io(&root))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|d| d.join("state.json").exists())
            .collect();
        dirs.sort();
        Ok(dirs)
    }

    /// Reads the newest complete checkpoint.
    pub fn read_checkpoint(&self) -> Result<CheckpointFiles, RuntimeError> {
        let dir = self
            .checkpoint_dir()
            .ok_or_else(|| bad(&self.dir, "holds no complete checkpoint"))?;
        Self::read_checkpoint_dir(&dir)
    }

    /// The newest complete checkpoint, for a resume: its files (`replay` left empty) and its
    /// replay buffer, streamed from `replay.bin` into a buffer of the run's `config` and
    /// `dims`. A snapshot of another buffer is refused from its header, before anything is
    /// allocated, and the file's bytes are never held beside the buffer they fill.
    pub fn resume_checkpoint(
        &self,
        config: &ReplayConfig,
        dims: ReplayDims,
    ) -> Result<(CheckpointFiles, ReplayBuffer), RuntimeError> {
        let dir = self
            .checkpoint_dir()
            .ok_or_else(|| bad(&self.dir, "holds no complete checkpoint"))?;
        let files = read_files(&dir, false)?;
        let path = dir.join("replay.bin");
        let file = std::fs::File::open(&path).map_err(RuntimeError::io(&path))?;
        let mut reader = std::io::BufReader::new(file);
        let buffer = ReplayBuffer::read_snapshot_for(&mut reader, config, dims)?;
        Ok((files, buffer))
    }

    /// Reads the checkpoint in `dir` (a run's `checkpoint/`, or one it kept).
    pub fn read_checkpoint_dir(dir: &Path) -> Result<CheckpointFiles, RuntimeError> {
        read_files(dir, true)
    }

    /// Writes `summary.json` (whole: an experiment reads it to tell a finished run).
    pub fn write_summary(&self, summary: &impl Serialize) -> Result<PathBuf, RuntimeError> {
        let path = self.dir.join("summary.json");
        let text = serde_json::to_string_pretty(summary).expect("summary serializes");
        garla_support::fs::write_atomic(&path, (text + "\n").as_bytes())
            .map_err(RuntimeError::io(&path))?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logs::{EPISODES_CSV_HEADER, EpisodeRow};

    fn row(episode: u64) -> EpisodeRow {
        EpisodeRow {
            episode,
            sender: "a,b".into(),
            grasp_id: 7,
            success: episode.is_multiple_of(2),
            steps: 200,
            policy_version: 3,
            classifier_version: 1,
            staleness: 0,
            wall_seconds: 1.5,
        }
    }

    #[test]
    fn checkpoints_swap_whole_and_the_csv_is_cut_back_on_resume() {
        let tmp = tempfile::tempdir().expect("tempdir");
        let folder = RunFolder::create(&tmp.path().join("run"), "[run]\n").expect("creates");
        let mut log = folder.episode_log(None).expect("log");
        for e in 1..=5 {
            log.append(&row(e)).expect("row");
        }
        drop(log);
        let mut files = CheckpointFiles {
            learner: vec![1, 2],
            classifier: vec![3],
            replay: vec![4; 10],
            counters: RunCounters {
                episodes: 3,
                stored_episodes: vec![crate::delivery::SenderSequences {
                    sender: "lab-a-0".into(),
                    sequences: vec![7, 9],
                }],
                ..RunCounters::default()
            },
            schedule: Vec::new(),
        };
        // A state.json of before the record of stored episodes still reads (an empty one).
        let mut old = serde_json::to_value(&files.counters).unwrap();
        old.as_object_mut().unwrap().remove("stored_episodes");
        let old: RunCounters = serde_json::from_value(old).expect("an older state.json reads");
        assert!(old.stored_episodes.is_empty());
        folder.write_checkpoint(&files).expect("first");
        files.counters.episodes = 4;
        folder.write_checkpoint(&files).expect("second");
        assert_eq!(folder.read_checkpoint().expect("reads"), files);
        // A crash between the renames leaves only checkpoint.old: it is used.
        std::fs::rename(
            folder.dir().join("checkpoint"),
            folder.dir().join("checkpoint.old"),
        )
        .expect("rename");
        let reopened = RunFolder::open(folder.dir()).expect("opens");
        assert_eq!(
            reopened
                .read_checkpoint()
                .expect("falls back")
                .counters
                .episodes,
            4
        );
        let _log = reopened.episode_log(Some(4)).expect("cut");
        let text = std::fs::read_to_string(folder.dir().join("episodes.csv")).expect("csv");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], EPISODES_CSV_HEADER);
        assert_eq!(lines.len(), 5, "{text}");
        // A comma in the sender is quoted by the csv writer, not a new field.
        assert_eq!(lines[4], "4,\"a,b\",7,1,200,3,1,0,1.500");
        // A folder with a run refuses to be created again; one without a checkpoint cannot resume.
        assert!(RunFolder::create(folder.dir(), "").is_err());
        let err = RunFolder::open(tmp.path()).expect_err("no checkpoint");
        assert!(err.to_string().contains("no checkpoint"), "{err}");
    }
}
