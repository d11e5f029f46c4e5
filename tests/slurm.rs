//! `garla experiment --slurm` against a real one-node Slurm (Debian's slurm-wlm and munge,
//! installed by scripts/test-deps.sh and started by cluster/slurm-local.sh): a two-run
//! experiment is submitted as one job array from cluster/garla.slurm; one task is killed with
//! `scancel` mid-run, resubmitted, and resumes from its checkpoint; the experiment completes
//! with every run's episodes.csv whole and the retry in summary.md.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{
    assert_done_and_whole, experiment_state, small_switch_config, wait_for,
    wait_for_run_past_a_checkpoint, write_experiment,
};

/// The local Slurm, stopped when dropped.
struct LocalSlurm {
    dir: PathBuf,
    conf: PathBuf,
}

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("cluster/slurm-local.sh")
}

impl LocalSlurm {
    fn start(dir: &Path) -> Self {
        let output = Command::new("bash")
            .arg(script())
            .args(["start", dir.to_str().unwrap()])
            .output()
            .expect("run cluster/slurm-local.sh");
        assert!(
            output.status.success(),
            "cannot start the local Slurm (install it with `bash scripts/test-deps.sh`): {}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        LocalSlurm {
            dir: dir.to_path_buf(),
            conf: dir.join("slurm.conf"),
        }
    }
}

impl Drop for LocalSlurm {
    fn drop(&mut self) {
        let _ = Command::new("bash")
            .arg(script())
            .args(["stop", self.dir.to_str().unwrap()])
            .stdout(Stdio::null())
            .status();
    }
}

#[test]
fn a_job_array_runs_the_experiment_and_a_cancelled_task_resumes_from_its_checkpoint() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let slurm = LocalSlurm::start(&dir.join("slurm"));
    small_switch_config(dir, "slurm-test");
    let episodes = 60;
    let file = write_experiment(
        dir,
        "two.toml",
        &format!("agents = [\"random\"]\nseeds = 2\nepisodes = {episodes}\nactors = 1\n"),
    );
    let out = dir.join("exp");
    let log = dir.join("experiment.log");
    let mut experiment = Command::new(env!("CARGO_BIN_EXE_garla"))
        .current_dir(dir)
        .args(["experiment", "--config", file.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap(), "--slurm", "--time=30"])
        .arg("--slurm-template")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("cluster/garla.slurm"))
        .env("SLURM_CONF", &slurm.conf)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();

    // Once a task's run has stored episodes past a checkpoint, cancel that task.
    let (victim, task) = wait_for_run_past_a_checkpoint(&out, Duration::from_secs(300), |r| {
        // "garla-node (slurm 4_1)" while it runs.
        let host = r["host"].as_str()?;
        let task = host.strip_prefix("garla-node (slurm ")?.strip_suffix(')')?;
        Some(task.to_string())
    });
    let cancelled = Command::new("scancel")
        .arg(&task)
        .env("SLURM_CONF", &slurm.conf)
        .status()
        .unwrap();
    assert!(cancelled.success(), "scancel {task}");

    let status = wait_for("the experiment to end", Duration::from_secs(600), || {
        experiment.try_wait().unwrap()
    });
    let log_text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{status}: {log_text}");
    assert!(
        log_text.matches("submitted Slurm array job").count() >= 2,
        "one array, then the resubmission: {log_text}"
    );

    let s = experiment_state(&out);
    let record = &s["runs"][&victim];
    assert_eq!(record["status"], "done", "{s}");
    assert_eq!(record["retries"].as_array().unwrap().len(), 1, "{s}");
    let run_log =
        std::fs::read_to_string(out.join("runs").join(&victim).join("garla.log")).unwrap();
    assert!(
        run_log.contains("stopping (terminated)"),
        "scancel's SIGTERM checkpointed the run: {run_log}"
    );
    let attempts: Vec<&str> = run_log
        .lines()
        .filter(|l| l.starts_with("== attempt"))
        .collect();
    assert_eq!(attempts.len(), 2, "{run_log}");
    assert!(attempts[1].contains("--resume"), "{}", attempts[1]);
    assert_done_and_whole(
        &out,
        &["random-seed0", "random-seed1"],
        episodes,
        &format!("`{victim}`: 1 retry"),
    );
}

#[test]
fn slurm_without_sbatch_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "slurm-none");
    let file = write_experiment(
        dir,
        "one.toml",
        "agents = [\"random\"]\nseeds = 1\nepisodes = 5\n",
    );
    let output = Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(["experiment", "--config", file.to_str().unwrap()])
        .args(["--out", dir.join("exp").to_str().unwrap(), "--slurm"])
        // A PATH without Slurm's commands.
        .env("PATH", dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("sbatch is not installed here") && stderr.contains("slurm-client"),
        "{stderr}"
    );
    assert!(!dir.join("exp").exists(), "nothing was started: {stderr}");
}
