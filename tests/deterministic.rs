//! The deterministic schedule (`run.schedule = "deterministic"`): two `garla train` runs of
//! one config and seed write the same files, with one or two rollout actors, and so does a
//! run killed after a checkpoint and resumed; another seed does not; agents of one seed share
//! their episodes until their grasp selectors differ; and what the schedule cannot reproduce
//! is refused with the reason; a learner and two actor processes over zenoh write the files of
//! two embedded actors.

mod common;

use std::path::{Path, PathBuf};

use common::{
    Child, edit_config, failure_message, garla, json_report, small_switch_config, wait_for,
};
use toml::Value;

/// The two columns of `episodes.csv` that say where and when (the sending process's name,
/// which holds its pid, and the clock), and `learner.csv`'s clock: the only fields a
/// deterministic run leaves to its machine.
const WHERE_AND_WHEN: [&str; 2] = ["sender", "wall_seconds"];

/// A small switch config in the deterministic schedule, on the eased switch (§4.4.1's 0.75
/// rad) so that some episodes succeed and the classifier trains within the run.
fn deterministic_config(dir: &Path, episodes: i64) -> PathBuf {
    let config = small_switch_config(dir, "deterministic-test");
    edit_config(
        &config,
        &[
            (&["env", "switch_angle"], Value::Float(0.75)),
            (&["run", "schedule"], Value::String("deterministic".into())),
            (&["run", "episodes"], Value::Integer(episodes)),
            (&["run", "learner_log_every_updates"], Value::Integer(20)),
        ],
    );
    config
}

/// `garla train` of `config` into `dir/name` with `actors` embedded actors; its summary.
fn train(config: &Path, dir: &Path, name: &str, actors: usize) -> (PathBuf, serde_json::Value) {
    let run = dir.join(name);
    let actors = actors.to_string();
    let summary = json_report(&garla(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--actors",
        &actors,
        "--run-dir",
        run.to_str().unwrap(),
        "--json",
    ]));
    (run, summary)
}

/// A CSV log of a run folder without the [`WHERE_AND_WHEN`] columns.
fn deterministic_columns(run: &Path, file: &str) -> String {
    let text = std::fs::read_to_string(run.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !WHERE_AND_WHEN.contains(&header[i]))
        .collect();
    let pick = |line: &str| {
        let fields: Vec<&str> = line.split(',').collect();
        keep.iter()
            .map(|&i| fields[i])
            .collect::<Vec<_>>()
            .join(",")
    };
    std::iter::once(pick(&header.join(",")))
        .chain(lines.map(pick))
        .collect::<Vec<_>>()
        .join("\n")
}

fn bytes(path: PathBuf) -> Vec<u8> {
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The rows of `episodes.csv` as (grasp id, success, steps, classifier version).
fn episode_rows(run: &Path) -> Vec<(String, String, String, u64)> {
    std::fs::read_to_string(run.join("episodes.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[2].to_string(),
                f[3].to_string(),
                f[4].to_string(),
                f[6].parse().unwrap(),
            )
        })
        .collect()
}

/// A run of `config` into `dir/name`, killed (`kill -9`) once it holds a checkpoint and 25
/// episodes, then resumed to its end.
fn killed_and_resumed(config: &Path, dir: &Path, name: &str) -> PathBuf {
    let run = dir.join(name);
    let mut child = Child::spawn(
        &[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--actors",
            "2",
            "--run-dir",
            run.to_str().unwrap(),
        ],
        dir.join(format!("{name}.log")),
    );
    wait_for(
        "25 episodes and a checkpoint",
        std::time::Duration::from_secs(300),
        || {
            let rows = std::fs::read_to_string(run.join("episodes.csv")).ok()?;
            (rows.lines().count() > 25 && run.join("checkpoint/state.json").exists()).then_some(())
        },
    );
    child.kill();
    assert!(
        !run.join("summary.json").exists(),
        "the run ended before it was killed: {}",
        child.log()
    );
    let resumed = json_report(&garla(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(resumed["resumes"], 1, "{resumed}");
    run
}

#[test]
fn one_config_and_seed_give_the_same_run_with_one_or_two_actors_and_another_seed_does_not() {
    let tmp = tempfile::tempdir().unwrap();
    let config = deterministic_config(tmp.path(), 60);
    let (a, first) = train(&config, tmp.path(), "a", 2);
    let (b, _) = train(&config, tmp.path(), "b", 2);
    let (c, _) = train(&config, tmp.path(), "c", 1);
    let e = killed_and_resumed(&config, tmp.path(), "e");
    assert_eq!(first["episodes"], 60, "{first}");
    let trainings = first["classifier_trainings"].as_u64().unwrap();
    assert!(
        trainings > 0 && first["updates"].as_u64().unwrap() > 0,
        "the run must exercise the learner and the classifier: {first}"
    );
    for other in [&b, &c, &e] {
        for file in ["episodes.csv", "learner.csv"] {
            assert_eq!(
                deterministic_columns(&a, file),
                deterministic_columns(other, file),
                "{file} of {} and {}",
                a.display(),
                other.display()
            );
        }
        for file in ["weights.csv", "checkpoint/learner.ckpt"] {
            assert!(
                bytes(a.join(file)) == bytes(other.join(file)),
                "{file} of {} and {} differ",
                a.display(),
                other.display()
            );
        }
        for file in ["checkpoint/classifier.ckpt", "checkpoint/replay.bin"] {
            assert!(bytes(a.join(file)) == bytes(other.join(file)), "{file}");
        }
    }
    let weights = std::fs::read_to_string(a.join("weights.csv")).unwrap();
    assert_eq!(weights.lines().count() as u64, trainings + 1, "{weights}");

    // Another seed: another run (so the comparisons above could fail).
    edit_config(&config, &[(&["run", "seed"], Value::Integer(1))]);
    let (d, _) = train(&config, tmp.path(), "d", 2);
    assert_ne!(
        deterministic_columns(&a, "episodes.csv"),
        deterministic_columns(&d, "episodes.csv"),
        "run.seed 1 played the episodes of run.seed 0"
    );
}

/// garla's selector chooses uniformly until its classifier is first trained, as the random
/// agent always does; with the deterministic schedule both draw from the same per-episode
/// seeds, so their runs are the same episode for episode until garla's first episode whose
/// grasp its classifier chose.
#[test]
fn agents_of_one_seed_play_the_same_episodes_until_their_selectors_differ() {
    let tmp = tempfile::tempdir().unwrap();
    let config = deterministic_config(tmp.path(), 40);
    let (garla_run, _) = train(&config, tmp.path(), "garla", 2);
    edit_config(
        &config,
        &[(
            &["learner", "selector", "kind"],
            Value::String("random".into()),
        )],
    );
    let (random_run, _) = train(&config, tmp.path(), "random", 2);
    let ours = episode_rows(&garla_run);
    let theirs = episode_rows(&random_run);
    let first_chosen = ours
        .iter()
        .position(|row| row.3 > 0)
        .expect("garla's classifier chose a grasp within 40 episodes");
    assert!(
        first_chosen >= 3,
        "too few shared episodes to test: {ours:?}"
    );
    let strip = |rows: &[(String, String, String, u64)]| -> Vec<(String, String, String)> {
        rows.iter()
            .map(|(g, s, n, _)| (g.clone(), s.clone(), n.clone()))
            .collect()
    };
    assert_eq!(
        strip(&ours[..first_chosen]),
        strip(&theirs[..first_chosen]),
        "the first {first_chosen} episodes"
    );
    assert_ne!(
        strip(&ours),
        strip(&theirs),
        "the classifier's choices changed nothing"
    );
}

#[test]
fn what_the_deterministic_schedule_cannot_reproduce_is_refused_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let config = deterministic_config(tmp.path(), 6);
    let (run, _) = train(&config, tmp.path(), "run", 1);
    // A resume whose schedule is not the one the checkpoint was written under.
    let folder_config = run.join("config.toml");
    edit_config(
        &folder_config,
        &[(&["run", "schedule"], Value::String("asynchronous".into()))],
    );
    let stderr = failure_message(&garla(&[
        "train",
        "--resume",
        run.to_str().unwrap(),
        "--json",
    ]));
    assert!(
        stderr.contains("run.schedule")
            && stderr.contains("written under the deterministic schedule"),
        "{stderr}"
    );
}

/// `garla learner` and two `garla actor` processes over zenoh (the actors take their tickets
/// and weights from the learner's schedule) write the files of `garla train --actors 2`.
#[test]
fn two_actor_processes_over_zenoh_play_the_run_of_two_embedded_actors() {
    let tmp = tempfile::tempdir().unwrap();
    let config = deterministic_config(tmp.path(), 30);
    let (embedded, summary) = train(&config, tmp.path(), "embedded", 2);
    assert_eq!(summary["episodes"], 30, "{summary}");
    let port = common::free_port();
    let cluster = tmp.path().join("cluster");
    let metrics = format!("127.0.0.1:{}", common::free_port());
    let mut learner = common::learner_process(
        &config,
        port,
        &metrics,
        &["--run-dir", cluster.to_str().unwrap()],
        &tmp.path().join("learner.log"),
    );
    // An actor process needs its learner up (its session connects to the learner's).
    wait_for(
        "the learner's metrics endpoint",
        std::time::Duration::from_secs(120),
        || cluster.join("metrics-endpoint").exists().then_some(()),
    );
    let mut actors: Vec<Child> = ["actor-a", "actor-b"]
        .into_iter()
        .map(|name| common::actor_process(&config, port, name, tmp.path()).0)
        .collect();
    let ended = learner.wait_exit(std::time::Duration::from_secs(600));
    assert!(
        ended.is_some_and(|s| s.success()),
        "the learner did not end at its target: {}",
        learner.log()
    );
    for actor in &mut actors {
        let ended = actor.wait_exit(std::time::Duration::from_secs(60));
        assert!(
            ended.is_some(),
            "an actor outlived the run: {}",
            actor.log()
        );
    }
    for file in ["episodes.csv", "learner.csv"] {
        assert_eq!(
            deterministic_columns(&embedded, file),
            deterministic_columns(&cluster, file),
            "{file}"
        );
    }
    for file in [
        "weights.csv",
        "checkpoint/learner.ckpt",
        "checkpoint/replay.bin",
    ] {
        assert!(
            bytes(embedded.join(file)) == bytes(cluster.join(file)),
            "{file} differs"
        );
    }
    let episodes = std::fs::read_to_string(cluster.join("episodes.csv")).unwrap();
    for name in ["actor-a", "actor-b"] {
        assert!(
            episodes.lines().any(|l| l.contains(name)),
            "{name} played no episode: {episodes}"
        );
    }
}
