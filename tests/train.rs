//! `garla train`: every role in one process over an in-process zenoh session; the run folder
//! it writes, and `--resume` continuing it.

mod common;

use common::{edit_config, garla, json_report, small_switch_config};

/// The update counts of `learner.csv`'s rows, checking that each has a finite critic loss.
fn learner_log_updates(dir: &std::path::Path) -> Vec<u64> {
    let text = std::fs::read_to_string(dir.join("learner.csv")).expect("learner.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("updates,episode,policy_version,critic_loss,actor_loss,wall_seconds")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let critic_loss: f64 = f[3].parse().unwrap();
            assert!(critic_loss.is_finite() && critic_loss >= 0.0, "{l}");
            f[0].parse().unwrap()
        })
        .collect()
}

fn csv_episodes(dir: &std::path::Path) -> Vec<u64> {
    std::fs::read_to_string(dir.join("episodes.csv"))
        .expect("episodes.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn train_writes_a_run_folder_and_resume_continues_it() {
    let tmp = tempfile::tempdir().unwrap();
    let config = small_switch_config(tmp.path(), "train-test");
    edit_config(
        &config,
        &[(
            &["run", "learner_log_every_updates"],
            toml::Value::Integer(10),
        )],
    );
    let run = tmp.path().join("run");
    let run_str = run.to_str().unwrap();
    let first = json_report(&garla(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--episodes",
        "12",
        "--actors",
        "2",
        "--run-dir",
        run_str,
        "--json",
    ]));
    assert_eq!(first["episodes"], 12, "{first}");
    assert_eq!(first["ended_by"], "episodes");
    assert_eq!(first["embedded_actors"], 2);
    assert!(first["updates"].as_u64().unwrap() > 0, "{first}");
    assert!(first["policy_version"].as_u64().unwrap() > 0, "{first}");
    assert_eq!(
        first["replay_transitions"].as_u64(),
        first["env_steps"].as_u64(),
        "every step reached the replay: {first}"
    );
    assert_eq!(csv_episodes(&run), (1..=12).collect::<Vec<u64>>());
    // The learner's loss log: a row every 10 updates, up to the final count.
    let logged = learner_log_updates(&run);
    let updates = first["updates"].as_u64().unwrap();
    assert_eq!(
        logged,
        (1..=updates / 10).map(|k| 10 * k).collect::<Vec<u64>>(),
        "{first}"
    );
    // The run folder records the resolved config, which reads back as a valid config.
    let resolved = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(resolved.contains("[learner.td3]") && resolved.contains("id = \"train-test\""));
    assert!(run.join("checkpoint/state.json").exists() && run.join("summary.json").exists());

    // A fresh train into the same folder is refused; --resume continues it.
    let again = garla(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--run-dir",
        run_str,
    ]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    let second = json_report(&garla(&[
        "train",
        "--resume",
        run_str,
        "--episodes",
        "20",
        "--json",
    ]));
    assert_eq!(second["episodes"], 20, "{second}");
    assert_eq!(second["resumes"], 1);
    assert!(
        second["updates"].as_u64() > first["updates"].as_u64(),
        "{second}"
    );
    assert!(second["env_steps"].as_u64() > first["env_steps"].as_u64());
    assert!(second["grasp_dataset"].as_u64() >= first["grasp_dataset"].as_u64());
    assert_eq!(csv_episodes(&run), (1..=20).collect::<Vec<u64>>());
    // Resumed: rows continue from the checkpoint's update count, none twice.
    let logged = learner_log_updates(&run);
    let updates = second["updates"].as_u64().unwrap();
    assert_eq!(
        logged,
        (1..=updates / 10).map(|k| 10 * k).collect::<Vec<u64>>(),
        "{second}"
    );

    // A run folder whose config was edited to another replay capacity is refused on resume
    // (the snapshot's header no longer sizes the buffer), naming what differs and touching
    // nothing of the run.
    let state = std::fs::read(run.join("checkpoint/state.json")).unwrap();
    edit_config(
        &run.join("config.toml"),
        &[(
            &["learner", "replay", "capacity"],
            toml::Value::Integer(50_000),
        )],
    );
    let edited = garla(&["train", "--resume", run_str, "--episodes", "24"]);
    assert!(!edited.status.success());
    let stderr = String::from_utf8_lossy(&edited.stderr);
    assert!(
        stderr.contains("capacity 100000 rows") && stderr.contains("says 50000 rows"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(run.join("checkpoint/state.json")).unwrap(),
        state
    );
    assert_eq!(csv_episodes(&run), (1..=20).collect::<Vec<u64>>());

    // A folder that is not a run cannot be resumed; the error names it.
    let bad = garla(&["train", "--resume", tmp.path().to_str().unwrap()]);
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("config.toml") || stderr.contains("checkpoint"),
        "{stderr}"
    );
}

/// The steps of each stored episode, in storing order (`episodes.csv`'s `steps` column).
fn csv_steps(dir: &std::path::Path) -> Vec<u64> {
    std::fs::read_to_string(dir.join("episodes.csv"))
        .expect("episodes.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
        .collect()
}

/// Issue 30, item 2: a run keeps the ratio of sampled to inserted transitions that
/// `samples_per_insert` sets, within the limiter's stated slack. The limiter keeps
/// `diff = inserts · spi − samples` within `error_buffer` of `spi · min_size_to_sample`; the
/// learner never runs ahead of that band, and behind it only by the episodes the actors were
/// already playing (one each). Under the deterministic schedule the learner makes every update
/// the limiter allows after each episode, so it ends each episode's updates one batch short of
/// the band's top. Checked at every `learner.csv` row (`updates`, `episode` = episodes stored),
/// with the inserts read off `episodes.csv` (one episode either way for the moment the
/// learner read the count). Margins seen here: 384 samples at the top, 320 under the
/// deterministic bottom.
#[test]
fn a_run_keeps_the_samples_per_insert_ratio() {
    let (spi, min_size, error_buffer, batch) = (16.0, 400.0, 1024.0, 64.0);
    for schedule in ["asynchronous", "deterministic"] {
        let tmp = tempfile::tempdir().unwrap();
        let config = small_switch_config(tmp.path(), "ratio");
        edit_config(
            &config,
            &[
                (
                    &["run", "learner_log_every_updates"],
                    toml::Value::Integer(10),
                ),
                (&["run", "schedule"], toml::Value::String(schedule.into())),
            ],
        );
        let run = tmp.path().join("run");
        let report = json_report(&garla(&[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--episodes",
            "30",
            "--actors",
            "2",
            "--run-dir",
            run.to_str().unwrap(),
            "--json",
        ]));
        let steps = csv_steps(&run);
        assert_eq!(steps.len(), 30, "{report}");
        let longest = *steps.iter().max().unwrap() as f64;
        let inserted =
            |episodes: usize| steps[..episodes.min(steps.len())].iter().sum::<u64>() as f64;
        let text = std::fs::read_to_string(run.join("learner.csv")).unwrap();
        let mut checked = 0;
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split(',').collect();
            let (updates, episode): (f64, usize) = (f[0].parse().unwrap(), f[1].parse().unwrap());
            let samples = updates * batch;
            let (fewest, most) = (inserted(episode.saturating_sub(1)), inserted(episode + 1));
            // Never ahead of the band: at most `error_buffer` past the target.
            assert!(
                samples <= most * spi - spi * min_size + error_buffer,
                "{schedule}: {line}: {samples} samples after at most {most} inserts"
            );
            let behind = match schedule {
                // Behind by at most the band and one episode per actor.
                "asynchronous" => error_buffer + 2.0 * longest * spi,
                // Every allowed update made after the previous episode: within one batch
                // of the band's top.
                _ => batch - error_buffer,
            };
            assert!(
                samples >= fewest * spi - spi * min_size - behind,
                "{schedule}: {line}: {samples} samples after at least {fewest} inserts"
            );
            checked += 1;
        }
        assert!(
            checked >= 20,
            "{schedule}: only {checked} learner.csv rows: {report}"
        );
    }
}
