//! `garla mmgpd` as a user runs it: a tiny dataset built and reported as JSON, read back from
//! its cache by a second call, a detector trained on it and saved, a decision timed with it, a
//! bad config named.

use std::process::Command;

fn garla(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(args)
        .output()
        .expect("garla runs")
}

#[test]
fn a_tiny_dataset_reports_its_candidates_attempts_and_rates_and_resumes_from_its_cache() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("mmgpd.toml");
    std::fs::write(
        &config,
        format!(
            "[dataset]\nobjects = 2\nview_pairs = 1\ncandidates_per_pair = 3\nworkers = 2\n\
             cache_dir = \"{}\"\n\n[dataset.generator]\nnum_centroids = 4\ngrasp_depth = 0.0\n",
            dir.path().join("cache").display()
        ),
    )
    .unwrap();
    let config = config.to_str().unwrap();
    let out = garla(&["mmgpd", "dataset", "--config", config, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let candidates = report["candidates"].as_u64().unwrap();
    assert!(candidates > 0, "{report}");
    assert_eq!(report["attempts"].as_u64().unwrap(), 5 * candidates);
    assert_eq!(report["from_cache"], 0);
    let types = report["types"].as_array().unwrap();
    assert_eq!(types.len(), 5);
    for t in types {
        let rate = t["positive_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&rate), "{t}");
        let counted = ["held", "dropped", "collides"]
            .iter()
            .map(|k| t[k].as_u64().unwrap())
            .sum::<u64>();
        assert_eq!(
            counted, candidates,
            "every candidate has one outcome per type: {t}"
        );
    }
    assert_eq!(types[4]["seed_positive_rate"], 0.58);
    let again = garla(&["mmgpd", "dataset", "--config", config, "--json"]);
    let again: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(again["from_cache"], 2);
    assert_eq!(again["candidates"], report["candidates"]);
    assert_eq!(again["types"], report["types"]);

    // A detector trained on it, saved, and timed deciding on a held-out object.
    let (detector, csv) = (dir.path().join("d.bin"), dir.path().join("epochs.csv"));
    let out = garla(&[
        "mmgpd",
        "train",
        "--config",
        config,
        "--cached-only",
        "--epochs",
        "2",
        "--save",
        detector.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--checkpoint",
        dir.path().join("train.ckpt").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trained: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(trained["epochs"].as_array().unwrap().len(), 2, "{trained}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 3);
    assert!(dir.path().join("train.ckpt").is_file());
    // Its calibration is fitted on the same validation part the run scored.
    let calibration = dir.path().join("calibration.json");
    let out = garla(&[
        "mmgpd",
        "calibrate",
        "--config",
        config,
        "--detector",
        detector.to_str().unwrap(),
        "--out",
        calibration.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fitted: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let per_type = fitted["per_type"].as_array().unwrap();
    assert_eq!(per_type.len(), 5);
    assert_eq!(per_type[0]["candidates"], trained["sizes"][1], "{fitted}");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&calibration).unwrap()).unwrap();
    assert_eq!(written, fitted);
    let missing = garla(&[
        "mmgpd",
        "calibrate",
        "--config",
        config,
        "--detector",
        dir.path().join("none.bin").to_str().unwrap(),
        "--out",
        calibration.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(
        !missing.status.success() && err.contains("none.bin"),
        "{err}"
    );
    let out = garla(&[
        "mmgpd",
        "latency",
        "--config",
        config,
        "--detector",
        detector.to_str().unwrap(),
        "--objects",
        "1",
        "--repeats",
        "2",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let latency: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(latency["decisions"], 2, "{latency}");
    let stages = latency["stages"].as_array().unwrap();
    let names: Vec<&str> = stages
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        ["views", "generate", "prune", "crop", "detect", "decision"]
    );
    let median = |i: usize| stages[i]["median_ms"].as_f64().unwrap();
    assert!(median(5) >= median(0) && median(0) > 0.0, "{latency}");
}

#[test]
fn an_unknown_key_and_an_unknown_architecture_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("bad.toml");
    std::fs::write(&config, "[dataset]\nobject = 2\n").unwrap();
    let out = garla(&["mmgpd", "dataset", "--config", config.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("object"), "{err}");
    let out = garla(&["mmgpd", "train", "--architecture", "combo"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("combo") && err.contains("separate"), "{err}");
}

#[test]
fn a_tiny_clutter_run_reports_each_system_on_the_same_pile_and_resumes_from_its_cache() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("mmgpd.toml");
    std::fs::write(
        &config,
        format!(
            "[clutter]\npiles = 1\nsystems = [\"5type\", \"geometric\"]\nsamples = 40\n\
             max_attempts = 3\ncache_dir = \"{}\"\n\n[clutter.pile]\ndropped = 2\nlarge = 0\n\n\
             [clutter.views]\nwidth = 320\nheight = 240\n",
            dir.path().join("trials").display()
        ),
    )
    .unwrap();
    let config = config.to_str().unwrap();
    let out_file = dir.path().join("report.json");
    let args = [
        "mmgpd",
        "clutter",
        "--config",
        config,
        "--json",
        "--out",
        out_file.to_str().unwrap(),
    ];
    let out = garla(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let systems = report["systems"].as_array().unwrap();
    let names: Vec<&str> = systems
        .iter()
        .map(|s| s["system"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["5type", "geometric"], "{report}");
    for s in systems {
        let attempts = s["attempts_per_pile"].as_f64().unwrap();
        let success = s["success_rate"].as_f64().unwrap();
        let removal = s["removal_rate"].as_f64().unwrap();
        assert!((0.0..=3.0).contains(&attempts), "{s}");
        assert!(
            (0.0..=1.0).contains(&success) && (0.0..=1.0).contains(&removal),
            "{s}"
        );
        let used: u64 = s["type_usage"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_u64().unwrap())
            .sum();
        assert_eq!(used as f64, attempts, "one type per attempt: {s}");
    }
    assert_eq!(report["paired"].as_array().unwrap().len(), 2, "{report}");
    // The whole report names the same pile's objects for both systems.
    let whole: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    let trials = whole["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);
    assert_eq!(trials[0]["pile"], trials[1]["pile"]);
    assert_eq!(
        trials[0]["result"]["initial_objects"],
        trials[1]["result"]["initial_objects"]
    );
    // A second call reads both trials back.
    let again = garla(&args);
    assert!(again.status.success());
    let again: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(again["from_cache"], 2, "{again}");
    assert_eq!(again["systems"], report["systems"]);
    // An unknown system is named, with the known ones.
    let bad = garla(&[
        "mmgpd",
        "clutter",
        "--config",
        config,
        "--systems",
        "5type,3type",
    ]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("3type") && err.contains("geometric"), "{err}");
}

#[test]
fn the_held_out_check_scores_the_committed_detector_and_the_figures_are_drawn_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = garla(&["mmgpd", "held-out", "--objects", "1", "--view-pairs", "1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let check = &report["check"];
    let candidates = check["candidates"].as_u64().unwrap();
    assert!(candidates > 0, "{report}");
    let counted: u64 = check["scores"]["per_type"][0]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(
        counted, candidates,
        "every candidate scored for each type: {report}"
    );
    for t in 0..5 {
        let p = check["mean_probability"][t].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&p), "{report}");
    }
    let held_out = dir.path().join("held-out.json");
    std::fs::write(&held_out, &out.stdout).unwrap();
    let figures = dir.path().join("figures");
    let out = garla(&[
        "mmgpd",
        "figures",
        "--held-out",
        held_out.to_str().unwrap(),
        "--clutter",
        dir.path().join("none.json").to_str().unwrap(),
        "--out-dir",
        figures.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let written = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        written.lines().count(),
        1,
        "no clutter report, one picture: {written}"
    );
    assert!(figures.join("per-type-accuracy.png").exists());
    // A report that is not JSON is named.
    std::fs::write(&held_out, "not json").unwrap();
    let out = garla(&[
        "mmgpd",
        "figures",
        "--held-out",
        held_out.to_str().unwrap(),
        "--out-dir",
        figures.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("held-out.json") && err.contains("not JSON"),
        "{err}"
    );
}

#[test]
fn the_tables_average_a_committed_train_report_and_name_an_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let committed = "docs/results/mmgpd/train/combined-random-seed0.json";
    std::fs::copy(
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/docs/results/mmgpd/train/combined-random-seed0.json"
        ),
        dir.path().join("run.json"),
    )
    .unwrap();
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("run.json")).unwrap())
            .unwrap();
    let dir_arg = dir.path().to_str().unwrap();
    let out = garla(&["mmgpd", "tables", "--dir", dir_arg, "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let tables: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let row = &tables["rows"][0];
    assert_eq!(row["split"], "random", "{tables}");
    assert_eq!(row["architecture"], "combined", "{tables}");
    let accuracy = &row["at_best_test_epoch"]["accuracy"];
    assert_eq!(
        accuracy["mean"], run["at_best_test_epoch"]["accuracy"],
        "one run's mean is its own figure ({committed})"
    );
    assert_eq!(accuracy["half_width"], 0.0);
    assert_eq!(
        row["seed"]["scores"][0], 0.867,
        "the seed's Table 3.1 beside it"
    );
    // A run still going (more epochs asked than it has) is left out and listed.
    let out = garla(&[
        "mmgpd", "tables", "--dir", dir_arg, "--epochs", "31", "--json",
    ]);
    let tables: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(tables["rows"].as_array().unwrap().len(), 0, "{tables}");
    assert_eq!(
        tables["unfinished"].as_array().unwrap().len(),
        1,
        "{tables}"
    );
    let empty = tempfile::tempdir().unwrap();
    let out = garla(&["mmgpd", "tables", "--dir", empty.path().to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("holds no train reports"), "{err}");
}
