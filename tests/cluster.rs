//! Cluster mode with real processes on loopback: a learner and two actor processes run a
//! short switch experiment; one actor is killed with SIGKILL and the learner keeps updating;
//! a new actor joins and acts with the current policy from its first episode; the learner is
//! killed with SIGKILL and resumed from its checkpoint, and the surviving actors reconnect;
//! `garla stop` ends every process. The learner's `/metrics` is scraped throughout and its
//! counters never decrease.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use common::{actor_process, free_port, learner_process, scrape, small_switch_config, wait_for};

const COUNTERS: [&str; 8] = [
    "garla_env_steps_total",
    "garla_episodes_total{result=\"success\"}",
    "garla_episodes_total{result=\"failure\"}",
    "garla_learner_updates_total",
    "garla_classifier_trainings_total",
    "garla_actor_restarts_total",
    "garla_messages_dropped_total",
    "garla_messages_dropped_total{reason=\"magic\"}",
];

const GAUGES: [&str; 8] = [
    "garla_success_rate",
    "garla_replay_transitions",
    "garla_critic_loss",
    "garla_actor_loss",
    "garla_policy_version",
    "garla_policy_staleness_versions",
    "garla_grasp_weight_mean",
    "garla_connected_actors",
];

fn value(metrics: &BTreeMap<String, f64>, key: &str) -> f64 {
    metrics.get(key).copied().unwrap_or(0.0)
}

fn episodes(metrics: &BTreeMap<String, f64>) -> f64 {
    value(metrics, COUNTERS[1]) + value(metrics, COUNTERS[2])
}

/// Scrapes `addr`, checks every counter is at least its last value, and remembers it.
struct Watch {
    addr: String,
    last: BTreeMap<String, f64>,
}

impl Watch {
    fn new(addr: String) -> Self {
        Self {
            addr,
            last: BTreeMap::new(),
        }
    }

    fn scrape(&mut self) -> BTreeMap<String, f64> {
        let (values, types) = scrape(&self.addr).expect("the learner answers /metrics");
        for name in COUNTERS.iter().take(6).chain(GAUGES.iter()) {
            assert!(values.contains_key(*name), "{name} missing from /metrics");
        }
        for name in [
            "garla_env_steps_total",
            "garla_learner_updates_total",
            "garla_episodes_total",
        ] {
            assert_eq!(
                types.get(name).map(String::as_str),
                Some("counter"),
                "{name}"
            );
        }
        for (key, v) in &values {
            let is_counter = key.split('{').next().is_some_and(|n| n.ends_with("_total"));
            if is_counter && let Some(before) = self.last.get(key) {
                assert!(v >= before, "counter {key} went down: {before} → {v}");
            }
        }
        self.last = values.clone();
        values
    }
}

/// The sum of `name` over its labels (the per-peer transport counters).
fn summed(metrics: &BTreeMap<String, f64>, name: &str) -> f64 {
    let prefix = format!("{name}{{");
    metrics
        .iter()
        .filter(|(k, _)| *k == name || k.starts_with(&prefix))
        .map(|(_, v)| v)
        .sum()
}

fn csv_rows(run_dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(run_dir.join("episodes.csv"))
        .unwrap_or_default()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn a_cluster_survives_killed_actors_and_a_killed_learner() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, "cluster-test");
    let run_dir = dir.join("run");
    let port = free_port();
    let learner_metrics = format!("127.0.0.1:{}", free_port());
    let mut lp = learner_process(
        &config,
        port,
        &learner_metrics,
        &["--run-dir", run_dir.to_str().unwrap()],
        &dir.join("learner.log"),
    );
    let mut watch = Watch::new(learner_metrics.clone());
    wait_for("the learner's /metrics", Duration::from_secs(60), || {
        scrape(&learner_metrics)
    });

    // Two actor processes: transitions reach the replay, policy versions advance on both.
    let (mut a1, a1_metrics) = actor_process(&config, port, "a1", dir);
    let (_a2, a2_metrics) = actor_process(&config, port, "a2", dir);
    let versions = |addr: &str| scrape(addr).map(|(v, _)| value(&v, "garla_policy_version") as u64);
    let first = wait_for(
        "both actors to act with a policy",
        Duration::from_secs(90),
        || {
            let m = watch.scrape();
            let (v1, v2) = (versions(&a1_metrics)?, versions(&a2_metrics)?);
            (value(&m, "garla_replay_transitions") > 0.0 && v1 > 0 && v2 > 0).then_some((v1, v2))
        },
    );
    wait_for(
        "policy versions to advance on both actors",
        Duration::from_secs(90),
        || {
            let (v1, v2) = (versions(&a1_metrics)?, versions(&a2_metrics)?);
            watch.scrape();
            (v1 > first.0 && v2 > first.1).then_some(())
        },
    );
    // One `run` label for every process of the run, the run id, so a dashboard joins them.
    for addr in [&learner_metrics, &a1_metrics, &a2_metrics] {
        let runs = common::constant_label_values(addr, "run");
        assert_eq!(
            runs,
            ["cluster-test".to_string()].into(),
            "run labels of {addr}"
        );
    }
    let m = watch.scrape();
    assert!(value(&m, "garla_connected_actors") >= 1.0, "{m:?}");
    let senders: std::collections::HashSet<String> =
        csv_rows(&run_dir).iter().map(|r| r[1].clone()).collect();
    assert!(
        senders.contains("a1") && senders.contains("a2"),
        "{senders:?}"
    );

    // kill -9 of one actor: the learner's update counter advances during the next 5 s, and
    // the connected-actors gauge drops without waiting for another hello.
    let connected_before = value(&watch.scrape(), "garla_connected_actors");
    a1.kill();
    let before = value(&watch.scrape(), "garla_learner_updates_total");
    std::thread::sleep(Duration::from_secs(5));
    let after = value(&watch.scrape(), "garla_learner_updates_total");
    assert!(
        after > before,
        "updates stalled after an actor died: {before} → {after}"
    );
    wait_for(
        "garla_connected_actors to drop after an actor died",
        Duration::from_secs(20),
        || (value(&watch.scrape(), "garla_connected_actors") < connected_before).then_some(()),
    );

    // A new actor receives the current weights before its first episode.
    let version_at_join = value(&watch.scrape(), "garla_policy_version") as u64;
    assert!(version_at_join > 0);
    let (_a3, _) = actor_process(&config, port, "a3", dir);
    let first_a3 = wait_for(
        "an episode of the new actor",
        Duration::from_secs(90),
        || {
            watch.scrape();
            csv_rows(&run_dir).into_iter().find(|r| r[1] == "a3")
        },
    );
    let used: u64 = first_a3[5].parse().unwrap();
    assert!(
        used >= version_at_join,
        "the new actor's first episode used policy v{used}, older than v{version_at_join} current when it joined"
    );

    // kill -9 of the learner once a checkpoint exists, then --resume.
    let state_path = run_dir.join("checkpoint/state.json");
    wait_for("a checkpoint", Duration::from_secs(120), || {
        watch.scrape();
        state_path.exists().then_some(())
    });
    // The actor's link to the learner has held so far: one transport opened, none closed.
    let (m, _) = scrape(&a2_metrics).expect("a2 answers");
    assert_eq!(summed(&m, "garla_transports_closed_total"), 0.0, "{m:?}");
    assert!(summed(&m, "garla_transports_opened_total") >= 1.0, "{m:?}");
    lp.kill();
    let state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&state_path).unwrap()).unwrap();
    let saved = |k: &str| state[k].as_u64().unwrap();
    assert!(saved("updates") >= 100 && saved("episodes") > 0 && saved("replay_transitions") > 0);
    let resumed_metrics = format!("127.0.0.1:{}", free_port());
    let mut resumed = learner_process(
        &config,
        port,
        &resumed_metrics,
        &["--resume", run_dir.to_str().unwrap()],
        &dir.join("learner-resumed.log"),
    );
    let mut watch = Watch::new(resumed_metrics.clone());
    let m = wait_for(
        "the resumed learner's /metrics",
        Duration::from_secs(60),
        || scrape(&resumed_metrics).map(|(v, _)| v),
    );
    // Counters, replay size and the grasp dataset continue from the checkpoint.
    assert!(
        value(&m, "garla_learner_updates_total") >= saved("updates") as f64,
        "{m:?}"
    );
    assert!(episodes(&m) >= saved("episodes") as f64, "{m:?}");
    assert!(
        value(&m, "garla_env_steps_total") >= saved("env_steps") as f64,
        "{m:?}"
    );
    assert!(value(&m, "garla_replay_transitions") >= saved("replay_transitions") as f64);
    assert!(value(&m, "garla_grasp_dataset_grasps") >= saved("grasp_dataset") as f64);
    let log = resumed.log();
    let line = log
        .lines()
        .find(|l| l.contains("resumed from checkpoint"))
        .unwrap_or_else(|| panic!("no resume line in:\n{log}"));
    for key in ["updates", "episodes", "replay"] {
        let want = match key {
            "replay" => saved("replay_transitions"),
            k => saved(k),
        };
        assert!(line.contains(&format!("{key}={want}")), "{line} vs {state}");
    }
    // It trains on: the actors that outlived the learner reconnect to the resumed one (and
    // are released from any pause the dead learner left them in), and new episodes arrive.
    wait_for(
        "training to continue after the resume",
        Duration::from_secs(120),
        || {
            let m = watch.scrape();
            (episodes(&m) > saved("episodes") as f64
                && value(&m, "garla_learner_updates_total") > saved("updates") as f64)
                .then_some(())
        },
    );
    // The actors that outlived the learner took the resumed one's policies (incarnation 1),
    // though their versions started again from the checkpoint's, below the ones they held.
    let a2_incarnation = wait_for(
        "the surviving actor to take the resumed learner's policy",
        Duration::from_secs(30),
        || {
            let (m, _) = scrape(&a2_metrics)?;
            let incarnation = value(&m, "garla_policy_incarnation");
            (incarnation >= 1.0).then_some(incarnation)
        },
    );
    assert_eq!(a2_incarnation, 1.0);
    // ... and counted the link to the learner that dropped and came back.
    let (m, _) = scrape(&a2_metrics).expect("a2 answers");
    assert!(summed(&m, "garla_transports_closed_total") >= 1.0, "{m:?}");
    assert!(summed(&m, "garla_transports_opened_total") >= 2.0, "{m:?}");
    let after: Vec<Vec<String>> = csv_rows(&run_dir)
        .into_iter()
        .filter(|r| r[0].parse::<u64>().unwrap() > saved("episodes"))
        .collect();
    assert!(
        after.iter().any(|r| r[1] == "a2" || r[1] == "a3"),
        "no surviving actor reconnected: {after:?}"
    );

    // `garla stop` ends every process within a few seconds.
    let stop = common::garla(&[
        "stop",
        "--config",
        config.to_str().unwrap(),
        "--connect",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    let t = Instant::now();
    let status = resumed
        .wait_exit(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("the learner did not stop:\n{}", resumed.log()));
    assert!(status.success(), "{}", resumed.log());
    eprintln!(
        "learner stopped {:.1} s after garla stop",
        t.elapsed().as_secs_f64()
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("summary.json")).expect("summary.json"),
    )
    .unwrap();
    assert_eq!(summary["ended_by"], "stop message");
    assert_eq!(summary["resumes"], 1);
    let rows = csv_rows(&run_dir);
    assert_eq!(rows.len() as u64, summary["episodes"].as_u64().unwrap());
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(
            row[0],
            (i + 1).to_string(),
            "episodes.csv rows are the run's episodes in order"
        );
    }
}
