//! `garla experiment --jobs`: runs as separate processes, N at a time (their wall-clock
//! intervals overlap, and each run's episodes are those of `--jobs 1`); an experiment
//! interrupted with SIGINT resumes its unfinished runs and keeps the finished ones; a run that
//! fails every attempt is reported failed with its last error while the rest completes; two
//! experiments on one folder are refused; `garla experiment status` and the partial summary.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::{garla, small_switch_config, wait_for, write_experiment};

fn experiment_args<'a>(file: &'a Path, out: &'a Path, jobs: &'a str) -> Vec<&'a str> {
    vec![
        "experiment",
        "--config",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        jobs,
    ]
}

fn state(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("experiment-state.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The grasp ids of a run's episodes.csv, in order.
fn grasps(run: &Path) -> Vec<String> {
    std::fs::read_to_string(run.join("episodes.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().to_string())
        .collect()
}

#[test]
fn two_jobs_overlap_in_time_and_give_each_run_the_episodes_of_one_job() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "jobs-test");
    let file = write_experiment(
        dir,
        "two.toml",
        "agents = [\"random\"]\nseeds = 2\nepisodes = 8\nactors = 1\n",
    );
    let (one, two) = (dir.join("one"), dir.join("two"));
    for (out, jobs) in [(&one, "1"), (&two, "2")] {
        let run = garla(&experiment_args(&file, out, jobs));
        assert!(
            run.status.success(),
            "--jobs {jobs}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    let interval = |out: &Path, run: &str| {
        let s = state(out);
        let r = &s["runs"][run];
        assert_eq!(r["status"], "done", "{s}");
        assert_eq!(r["attempts"], 1, "{s}");
        (
            r["started_unix"].as_f64().unwrap(),
            r["finished_unix"].as_f64().unwrap(),
        )
    };
    let (a, b) = (
        interval(&two, "random-seed0"),
        interval(&two, "random-seed1"),
    );
    assert!(
        a.0.max(b.0) < a.1.min(b.1),
        "--jobs 2: the runs did not overlap: {a:?} {b:?}"
    );
    let (a, b) = (
        interval(&one, "random-seed0"),
        interval(&one, "random-seed1"),
    );
    assert!(a.1 <= b.0, "--jobs 1: one run after the other: {a:?} {b:?}");
    // `garla experiment status`: both runs done with their episodes.
    let status = garla(&["experiment", "status", two.to_str().unwrap()]);
    let table = String::from_utf8_lossy(&status.stdout);
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    assert!(table.contains("2 of 2 runs done"), "{table}");
    assert_eq!(table.matches(" done ").count(), 2, "{table}");
    assert!(table.contains("8/8"), "{table}");
    for run in ["random-seed0", "random-seed1"] {
        let (g1, g2) = (
            grasps(&one.join("runs").join(run)),
            grasps(&two.join("runs").join(run)),
        );
        assert_eq!(g1.len(), 8, "{run}");
        assert_eq!(g1, g2, "{run}: the same seed gives the same episodes");
        let log = std::fs::read_to_string(two.join("runs").join(run).join("garla.log")).unwrap();
        assert!(log.contains("== attempt 1"), "{log}");
    }
}

#[test]
fn an_interrupted_experiment_resumes_its_unfinished_runs_and_keeps_the_finished_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "interrupt-test");
    let file = write_experiment(
        dir,
        "long.toml",
        "agents = [\"random\"]\nseeds = 2\nepisodes = 60\nactors = 1\n",
    );
    let out = dir.join("out");
    let log = std::fs::File::create(dir.join("experiment.log")).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(experiment_args(&file, &out, "1"))
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .unwrap();
    // Interrupt once the first run is done and the second has stored a few episodes.
    let second = out.join("runs/random-seed1");
    wait_for(
        "the second run's third episode",
        Duration::from_secs(300),
        || {
            let rows = std::fs::read_to_string(second.join("episodes.csv")).ok()?;
            (rows.lines().count() > 3).then_some(())
        },
    );
    let finished_first = std::fs::read(out.join("runs/random-seed0/episodes.csv")).unwrap();
    // The outputs so far are written, marked partial, once the first run is done.
    let partial = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(partial.contains("**Partial**: 1 of 2 runs"), "{partial}");
    assert!(partial.contains("| random-seed0 |"), "{partial}");
    // SAFETY: kill(2) on the child this test spawned.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let status = child.wait().unwrap();
    let stderr = std::fs::read_to_string(dir.join("experiment.log")).unwrap();
    assert!(
        !status.success(),
        "an interrupted experiment reports it: {stderr}"
    );
    assert!(stderr.contains("interrupted"), "{stderr}");
    let s = state(&out);
    assert_eq!(s["runs"]["random-seed0"]["status"], "done", "{s}");
    assert_eq!(s["runs"]["random-seed1"]["status"], "interrupted", "{s}");
    let stored = grasps(&second).len();
    assert!(
        stored < 60,
        "the second run stopped early ({stored} episodes)"
    );
    assert!(
        !out.join("experiment.lock").exists(),
        "the lock is released"
    );
    let status = garla(&["experiment", "status", out.to_str().unwrap(), "--json"]);
    let progress: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    let runs = progress["runs"].as_array().unwrap();
    assert_eq!(progress["done"], 1, "{progress}");
    assert_eq!(runs[1]["status"], "interrupted", "{progress}");
    assert_eq!(runs[1]["episodes"], stored as u64, "{progress}");
    assert_eq!(runs[1]["target"], 60, "{progress}");

    // Started again: the first run is kept as it was, the second resumes from its checkpoint.
    let again = garla(&experiment_args(&file, &out, "1"));
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr}");
    assert!(
        stderr.contains("random-seed0: done before, kept"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(out.join("runs/random-seed0/episodes.csv")).unwrap(),
        finished_first
    );
    let log = std::fs::read_to_string(second.join("garla.log")).unwrap();
    assert!(log.contains("--resume"), "{log}");
    let episodes: Vec<u64> = std::fs::read_to_string(second.join("episodes.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(episodes, (1..=60).collect::<Vec<_>>(), "episodes.csv whole");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(!summary.contains("Partial"), "{summary}");
    assert!(summary.contains("| random-seed1 |"), "{summary}");
}

#[test]
fn a_run_failing_every_attempt_is_reported_with_its_error_and_the_rest_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "failure-test");
    // An oracle list of no feasible candidate: its run fails at start, every time.
    std::fs::write(dir.join("oracle.json"), "[999999]").unwrap();
    let file = write_experiment(
        dir,
        "failing.toml",
        "agents = [\"random\", \"oracle\"]\nseeds = 1\nepisodes = 4\nactors = 1\n\
         oracle_file = \"oracle.json\"\nmax_attempts = 3\n",
    );
    let out = dir.join("out");
    let run = garla(&experiment_args(&file, &out, "2"));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(stderr.contains("1 runs failed (oracle-seed0)"), "{stderr}");
    let s = state(&out);
    let failed = &s["runs"]["oracle-seed0"];
    assert_eq!(failed["status"], "failed", "{s}");
    assert_eq!(failed["attempts"], 3, "{s}");
    assert_eq!(failed["retries"].as_array().unwrap().len(), 2, "{s}");
    let error = failed["error"].as_str().unwrap();
    assert!(error.contains("learner.selector.ids"), "{error}");
    assert_eq!(s["runs"]["random-seed0"]["status"], "done", "{s}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(
        summary.contains("| random-seed0 |") && summary.contains("`oracle-seed0`"),
        "{summary}"
    );
    assert_eq!(grasps(&out.join("runs/random-seed0")).len(), 4);
}

#[test]
fn a_second_experiment_on_a_folder_in_use_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "lock-test");
    let file = write_experiment(
        dir,
        "one.toml",
        "agents = [\"random\"]\nseeds = 1\nepisodes = 2\nactors = 1\n",
    );
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A live process (this test) holds the folder's lock.
    std::fs::write(
        out.join("experiment.lock"),
        format!("{}\n", std::process::id()),
    )
    .unwrap();
    let run = garla(&experiment_args(&file, &out, "1"));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("in use by another `garla experiment`")
            && stderr.contains(&std::process::id().to_string()),
        "{stderr}"
    );
    assert!(!out.join("runs/random-seed0").exists(), "nothing started");
}
