//! Cross-process tests of the `garla` binary: real processes, real exit codes, real output.

mod common;

use common::{garla, json_report, shipped_config};

#[test]
fn env_check_completes_both_tasks_from_the_shipped_configs() {
    for task in ["door", "switch"] {
        let out = garla(&["env", "check", "--config", &shipped_config(task), "--json"]);
        let report = json_report(&out);
        assert_eq!(report["task"], task);
        assert_eq!(report["success"], true);
        let steps = report["steps"].as_u64().unwrap();
        assert!(steps > 10 && steps < 200, "{task}: {steps} steps");
    }
}

#[test]
fn bench_env_prints_the_documented_figures() {
    let out = garla(&[
        "bench",
        "env",
        "--env",
        "switch",
        "--seconds",
        "0.3",
        "--json",
    ]);
    let report = json_report(&out);
    let control = report["control_steps_per_s"].as_f64().unwrap();
    let physics = report["physics_steps_per_s"].as_f64().unwrap();
    let frame_skip = report["frame_skip"].as_f64().unwrap();
    let ratio = report["ratio"].as_f64().unwrap();
    assert!(control > 0.0 && physics > 0.0);
    assert!((ratio - control * frame_skip / physics).abs() < 1e-9);
}

#[test]
fn bench_learner_names_the_missing_pytorch_reference_and_how_to_get_it() {
    // A machine without torch (here: an interpreter that does not exist) still gets garla's
    // figure, and the reference's absence says what to install.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(["bench", "learner", "--seconds", "0.3", "--json"])
        .env("GARLA_PYTHON", "/nonexistent/python3")
        .output()
        .expect("garla runs");
    let report = json_report(&out);
    assert!(report["updates_per_s"].as_f64().unwrap() > 0.0, "{report}");
    for native in ["native_one_thread_updates_per_s", "native_updates_per_s"] {
        assert!(report[native].as_f64().unwrap() > 0.0, "{report}");
    }
    assert!(report["native_ratio"].is_null(), "{report}");
    let reference = &report["reference"];
    assert_eq!(reference["status"], "unavailable", "{report}");
    assert!(reference["updates_per_s"].is_null());
    let note = reference["note"].as_str().unwrap();
    assert!(
        note.contains("/nonexistent/python3") && note.contains("pip install torch"),
        "{note}"
    );
    let out = garla(&[
        "bench",
        "learner",
        "--seconds",
        "0.3",
        "--json",
        "--no-reference",
    ]);
    assert_eq!(json_report(&out)["reference"]["status"], "skipped");
}

#[test]
fn bench_run_sets_a_profiled_run_beside_the_bench_of_its_update() {
    let dir = tempfile::tempdir().unwrap();
    let out = garla(&[
        "bench",
        "run",
        "--config",
        &shipped_config("switch"),
        "--episodes",
        "12",
        "--actors",
        "1",
        "--repeats",
        "1",
        "--seconds",
        "0.5",
        "--out",
        dir.path().to_str().unwrap(),
        "--json",
    ]);
    let report = json_report(&out);
    let pair = &report["pairs"][0];
    let run = pair["run_updates_per_s"].as_f64().unwrap();
    let bench = pair["bench_updates_per_s"].as_f64().unwrap();
    assert!(run > 0.0 && bench > 0.0, "{report}");
    assert!((pair["ratio"].as_f64().unwrap() - run / bench).abs() < 1e-9);
    assert_eq!(report["engine"], "burn", "the shipped config's engine");
    // The run's role profile: every update and env step timed, and the learner's roles
    // (it does one thing at a time) filling about its wall time.
    let profile = std::fs::read_to_string(dir.path().join("run-0/profile.csv")).unwrap();
    let mut rows = csv::Reader::from_reader(profile.as_bytes());
    let mut spans = std::collections::BTreeMap::new();
    let mut learner_share = 0.0;
    for row in rows.records() {
        let row = row.unwrap();
        spans.insert(row[1].to_string(), row[2].parse::<u64>().unwrap());
        if &row[0] == "learner" {
            learner_share += row[4].parse::<f64>().unwrap();
        }
    }
    let updates = pair["updates"].as_u64().unwrap();
    assert!(
        spans["td3_update"] >= updates,
        "{spans:?} for {updates} updates"
    );
    // The stored episodes' steps, and at most one more episode that the stop cut off.
    let steps = pair["env_steps"].as_u64().unwrap();
    assert!(
        (steps..=steps + 200).contains(&spans["env_step"]),
        "{spans:?} for {steps} stored steps"
    );
    assert!(
        (0.8..1.02).contains(&learner_share),
        "learner roles {learner_share} of the wall time"
    );
}

#[test]
fn a_bad_config_fails_with_the_key_named_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, "[env]\ntask = \"door\"\nmax_episode_step = 10\n").unwrap();
    let out = garla(&["env", "check", "--config", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("max_episode_step") && stderr.contains("bad.toml"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty());

    let out = garla(&["env", "check", "--env", "drawer"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("drawer"));
}

#[test]
fn bench_transport_measures_two_processes_and_loses_no_episode() {
    let output = garla(&["bench", "transport", "--seconds", "1", "--json"]);
    let report = json_report(&output);
    let sent = report["episodes_sent"].as_u64().expect("episodes_sent");
    assert!(sent > 0, "{report}");
    // Episodes block under congestion instead of being dropped: every one arrives.
    assert_eq!(report["episodes_received"].as_u64(), Some(sent), "{report}");
    assert!(
        report["transitions_per_s"]
            .as_f64()
            .expect("transitions_per_s")
            > 0.0
    );
    let ms = &report["weight_broadcast_ms"];
    let (p50, p99) = (ms["p50"].as_f64().unwrap(), ms["p99"].as_f64().unwrap());
    assert!(p50 > 0.0 && p99 >= p50, "{report}");
    assert_eq!(ms["n"].as_u64(), Some(60));
    // The door policy with both critics at 256-256: well above 100 kB.
    assert!(
        report["weight_bytes"].as_u64().unwrap() > 100_000,
        "{report}"
    );
}
