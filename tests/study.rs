//! `garla truth` and `garla weighting-study` on tiny runs: the ground truth's rates per
//! feasible grasp, a checkpoint of another config refused, and the study end to end (2 kept
//! checkpoints × 2 classifier seeds × 2 variants) with its CSV, its plot, and weights that
//! differ between the variants.

mod common;

use std::path::{Path, PathBuf};

use common::{edit_config, garla, json_report, small_config};
use toml::Value::{Float, Integer};

/// A tiny run of `task` in `dir/<name>`: few candidates, short episodes, a checkpoint kept
/// every 4 episodes; an easy enough goal that both outcomes occur.
fn tiny_run(dir: &Path, task: &str, name: &str, episodes: u64) -> PathBuf {
    let config_dir = dir.join(format!("{name}-config"));
    std::fs::create_dir_all(&config_dir).unwrap();
    let config = small_config(&config_dir, task, name);
    let goal: (&[&str], toml::Value) = match task {
        "switch" => (&["env", "switch_angle"], Float(SWITCH_ANGLE)),
        _ => (&["env", "door_open_angle"], Float(0.05)),
    };
    edit_config(
        &config,
        &[
            goal,
            (&["env", "max_episode_steps"], Integer(25)),
            (&["grasps", "generator", "num_centroids"], Integer(12)),
            (&["run", "actors"], Integer(1)),
            (&["run", "keep_checkpoint_every_episodes"], Integer(4)),
        ],
    );
    let run = dir.join(name);
    let out = garla(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--episodes",
        &episodes.to_string(),
        "--run-dir",
        run.to_str().unwrap(),
        "--no-progress",
        "--json",
    ]);
    json_report(&out);
    run
}

/// The header of the CSV at `path` and its rows.
fn read_csv(path: &Path) -> (Vec<String>, Vec<csv::StringRecord>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader
        .headers()
        .unwrap()
        .iter()
        .map(str::to_string)
        .collect();
    (header, reader.records().map(Result::unwrap).collect())
}

/// The lever angle of the tiny switch runs: small enough that some grasps succeed.
const SWITCH_ANGLE: f64 = 0.05;

#[test]
fn truth_rates_every_feasible_grasp_and_refuses_a_checkpoint_of_another_config() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let switch = tiny_run(dir, "switch", "switch-run", 4);
    let out = dir.join("truth.csv");
    let report = json_report(&garla(&[
        "truth",
        "--run",
        switch.to_str().unwrap(),
        "--repeats",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]));
    let grasps = report["grasps"].as_u64().unwrap() as usize;
    assert!(grasps > 0, "{report}");
    let (header, rows) = read_csv(&out);
    assert_eq!(
        header,
        [
            "grasp_id",
            "repeats",
            "held",
            "deterministic_successes",
            "deterministic_rate",
            "noisy_successes",
            "noisy_rate",
            "q_value",
            "final_goal_distance"
        ]
    );
    assert_eq!(rows.len(), grasps);
    for row in &rows {
        for k in [4, 6] {
            let rate: f64 = row[k].parse().unwrap();
            assert!((0.0..=1.0).contains(&rate), "{row:?}");
        }
        let q: f64 = row[7].parse().unwrap();
        let distance: f64 = row[8].parse().unwrap();
        assert!(
            q.is_finite() && distance.is_finite() && distance >= 0.0,
            "{row:?}"
        );
    }
    assert!(
        report["mean_q_value"].as_f64().unwrap().is_finite(),
        "{report}"
    );

    // A door run's checkpoint given for the switch run: refused, naming both configs.
    let door = tiny_run(dir, "door", "door-run", 2);
    let bad = garla(&[
        "truth",
        "--run",
        switch.to_str().unwrap(),
        "--checkpoint",
        door.join("checkpoint").to_str().unwrap(),
        "--out",
        dir.join("bad.csv").to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains(&door.join("config.toml").display().to_string())
            && err.contains(&switch.join("config.toml").display().to_string()),
        "{err}"
    );

    // R = 0 and a folder without checkpoints are clear errors.
    let zero = garla(&[
        "truth",
        "--run",
        switch.to_str().unwrap(),
        "--repeats",
        "0",
        "--out",
        dir.join("zero.csv").to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&zero.stderr).contains("--repeats is 0"));
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    std::fs::copy(switch.join("config.toml"), dir.join("empty/config.toml")).unwrap();
    let none = garla(&[
        "truth",
        "--run",
        dir.join("empty").to_str().unwrap(),
        "--out",
        dir.join("none.csv").to_str().unwrap(),
    ]);
    assert!(!none.status.success());
    assert!(
        String::from_utf8_lossy(&none.stderr).contains("no checkpoint"),
        "{}",
        String::from_utf8_lossy(&none.stderr)
    );
}

#[test]
fn the_weighting_study_runs_end_to_end_and_its_variants_weigh_differently() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let run = tiny_run(dir, "switch", "study-run", 8);
    let out = dir.join("study");
    let study = garla(&[
        "weighting-study",
        "--run",
        run.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--seeds",
        "2",
        "--repeats",
        "1",
        "--epochs",
        "5",
        "--variants",
        "fm-c0.1-two,unweighted",
    ]);
    assert!(
        study.status.success(),
        "{}",
        String::from_utf8_lossy(&study.stderr)
    );
    let (header, rows) = read_csv(&out.join("study.csv"));
    assert_eq!(
        header,
        [
            "episode",
            "policy_version",
            "dataset",
            "positives",
            "variant",
            "classifier_seed",
            "weight_mean",
            "weight_min",
            "weight_max",
            "mean_prediction",
            "accuracy",
            "precision",
            "poms",
            "expected_success"
        ]
    );
    let episodes: std::collections::BTreeSet<&str> = rows.iter().map(|r| &r[0]).collect();
    assert_eq!(episodes.len(), 2, "two kept checkpoints studied: {rows:?}");
    assert_eq!(rows.len(), 2 * 2 * 2);
    // The unweighted variant's weights are all 1; flipping mass spreads them.
    for r in &rows {
        let (min, max): (f64, f64) = (r[7].parse().unwrap(), r[8].parse().unwrap());
        match &r[4] {
            "unweighted" => assert_eq!((min, max), (1.0, 1.0), "{r:?}"),
            _ => assert!(max > min, "flipping mass gives unequal weights: {r:?}"),
        }
    }
    // A classifier that ignored its weights would predict the same for both variants.
    let prediction = |variant: &str, episode: &str, seed: &str| -> f64 {
        rows.iter()
            .find(|r| &r[4] == variant && &r[0] == episode && &r[5] == seed)
            .unwrap()[9]
            .parse()
            .unwrap()
    };
    assert!(
        episodes.iter().any(|e| ["0", "1"]
            .iter()
            .any(|s| prediction("fm-c0.1-two", e, s) != prediction("unweighted", e, s))),
        "{rows:?}"
    );
    let svg = std::fs::read_to_string(out.join("study.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("PoMS") && svg.contains("unweighted"));
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("Paired differences"), "{summary}");

    // A run folder without kept checkpoints is refused with the key that keeps them.
    let plain = dir.join("plain");
    std::fs::create_dir_all(plain.join("checkpoint")).unwrap();
    std::fs::copy(run.join("config.toml"), plain.join("config.toml")).unwrap();
    std::fs::copy(
        run.join("checkpoint/state.json"),
        plain.join("checkpoint/state.json"),
    )
    .unwrap();
    let bad = garla(&[
        "weighting-study",
        "--run",
        plain.to_str().unwrap(),
        "--out",
        dir.join("x").to_str().unwrap(),
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("keep_checkpoint_every_episodes"));
}
