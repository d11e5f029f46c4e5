//! Cross-process tests of the `garla` binary: real processes, real exit codes, real output.

use std::process::{Command, Output};

fn garla(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("the garla binary runs")
}

fn json(output: &Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {stdout}"))
}

#[test]
fn env_check_completes_both_tasks_from_the_shipped_configs() {
    let root = env!("CARGO_MANIFEST_DIR");
    for (task, config) in [
        ("door", "configs/door.toml"),
        ("switch", "configs/switch.toml"),
    ] {
        let out = garla(&[
            "env",
            "check",
            "--config",
            &format!("{root}/{config}"),
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{task}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let report = json(&out);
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
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = json(&out);
    let control = report["control_steps_per_s"].as_f64().unwrap();
    let physics = report["physics_steps_per_s"].as_f64().unwrap();
    let frame_skip = report["frame_skip"].as_f64().unwrap();
    let ratio = report["ratio"].as_f64().unwrap();
    assert!(control > 0.0 && physics > 0.0);
    assert!((ratio - control * frame_skip / physics).abs() < 1e-9);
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
