//! Faults that repeat end a run cleanly: a model whose simulation diverges in every episode
//! makes `garla train` exit non-zero, naming the instability and the spent restart budget,
//! after its backoffs, instead of restarting its rollout actor forever.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::{edit_config, small_switch_config};

/// The switch model with one more body: a hinge whose spring (1e9 N·m/rad, pulled 1 rad from
/// where it starts, on a 1 g box) gives an acceleration far past MuJoCo's bound at the first
/// physics step of every episode. It collides with nothing and is in no rendered group, so
/// the grasp candidates (depth views of group 1, kinematics only) are the same as the
/// shipped model's; only the dynamics diverge.
fn write_diverging_switch_model(dir: &Path) -> std::path::PathBuf {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("envs/assets");
    std::fs::copy(assets.join("jaco_like.xml"), dir.join("jaco_like.xml")).unwrap();
    let switch = std::fs::read_to_string(assets.join("switch.xml")).unwrap();
    let spring = r#"    <body name="diverging_spring" pos="0 -1 0.5">
      <joint name="diverging_hinge" type="hinge" axis="1 0 0" stiffness="1e9" springref="1" damping="0"/>
      <geom type="box" size="0.01 0.01 0.01" mass="0.001" contype="0" conaffinity="0" group="5"/>
    </body>
  </worldbody>"#;
    assert!(switch.contains("  </worldbody>"));
    let path = dir.join("switch-diverging.xml");
    std::fs::write(&path, switch.replacen("  </worldbody>", spring, 1)).unwrap();
    path
}

#[test]
fn a_simulation_that_diverges_every_episode_ends_the_run_naming_the_instability() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, "diverging");
    let model = write_diverging_switch_model(dir);
    use toml::Value::{Float, Integer, String as Str};
    edit_config(
        &config,
        &[
            (&["env", "model_path"], Str(model.display().to_string())),
            (&["run", "restart_budget"], Integer(3)),
            (&["run", "restart_backoff_seconds"], Float(0.2)),
            (&["run", "restart_backoff_max_seconds"], Float(1.0)),
        ],
    );
    let started = Instant::now();
    let mut train = common::Child::spawn(
        &[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--episodes",
            "1000",
            "--run-dir",
            dir.join("run").to_str().unwrap(),
        ],
        dir.join("train.log"),
    );
    // The stated bound: the candidate set (built once, cached under the test's folder), three
    // backoffs of at most 0.2 + 0.4 + 0.8 s, and the shutdown.
    let status = train
        .wait_exit(Duration::from_secs(240))
        .unwrap_or_else(|| panic!("the run did not end:\n{}", train.log()));
    let took = started.elapsed();
    let log = train.log();
    assert!(
        !status.success(),
        "a run whose every episode diverges exits non-zero:\n{log}"
    );
    assert!(
        log.contains("unstable"),
        "the error names the instability:\n{log}"
    );
    assert!(
        log.contains("run.restart_budget = 3"),
        "the error names the spent restart budget:\n{log}"
    );
    // MuJoCo's own warning reaches the log, not a file in the working directory.
    assert!(log.contains("The simulation is unstable"), "{log}");
    let restarts = log.matches("restarting it after the backoff").count();
    assert_eq!(
        restarts, 3,
        "one restart per unit of budget, then the end:\n{log}"
    );
    eprintln!(
        "ended {:.1} s after start, {restarts} restart lines",
        took.as_secs_f64()
    );
}
