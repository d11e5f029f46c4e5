//! Processes of one run agree on its task and candidate set: a real learner process, and an
//! actor process started with another config of the same run id (fewer GEN centroids, so
//! another candidate set) is refused at once, naming the difference, before it plays. A
//! hello or an episode that carries another fingerprint is dropped and counted by the
//! learner as `fingerprint`.

mod common;

use std::time::Duration;

use common::{
    Child, client_transport, dropped, edit_config, forged_switch_episode, free_port, learner_up,
    small_switch_config, wait_scrape,
};
use garla_protocol::{Hello, Message, Role, RunFingerprint};

const RUN: &str = "fingerprint-test";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_actor_with_another_candidate_set_is_refused_naming_the_difference() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, RUN);
    let port = free_port();
    let (mut learner, learner_metrics) = learner_up(
        &config,
        &format!("tcp/127.0.0.1:{port}"),
        &["--run-dir", dir.join("run").to_str().unwrap()],
        dir,
    )
    .await;

    // The same run id, another candidate set.
    let other_dir = dir.join("other");
    std::fs::create_dir_all(&other_dir).unwrap();
    let other = small_switch_config(&other_dir, RUN);
    edit_config(
        &other,
        &[(
            &["grasps", "generator", "num_centroids"],
            toml::Value::Integer(400),
        )],
    );
    let mut actor = Child::spawn(
        &[
            "actor",
            "--config",
            other.to_str().unwrap(),
            "--connect",
            &format!("tcp/127.0.0.1:{port}"),
            "--actors",
            "1",
            "--name",
            "stranger-config",
        ],
        dir.join("actor.log"),
    );
    let status = tokio::task::block_in_place(|| actor.wait_exit(Duration::from_secs(180)))
        .unwrap_or_else(|| panic!("the actor was not refused: {}", actor.log()));
    let log = actor.log();
    assert!(!status.success(), "{log}");
    assert!(
        log.contains("refused by run fingerprint-test's learner")
            && log.contains("grasp candidates here")
            && log.contains("there"),
        "{log}"
    );
    assert!(
        !log.contains("rollout actors joined"),
        "it did not play: {log}"
    );

    // A hello and an episode with another fingerprint, on the wire: dropped, counted.
    let peer = client_transport(port, RUN, "peer").await;
    let theirs = RunFingerprint {
        task: "switch".into(),
        candidates: 1,
        candidates_digest: 1,
    };
    peer.publish(&Message::Hello(Hello {
        role: Role::Rollout,
        actors: 1,
        fingerprint: theirs.clone(),
        incarnation: 0,
    }))
    .await
    .unwrap();
    peer.publish(&forged_switch_episode(200, false, theirs.digest()))
        .await
        .unwrap();
    let m = wait_scrape(
        "the learner to drop both as fingerprint",
        &learner_metrics,
        Duration::from_secs(30),
        |m| dropped(m, "fingerprint") >= 2.0,
    )
    .await;
    assert_eq!(m["garla_replay_transitions"], 0.0, "{m:?}");
    assert!(
        learner.child.try_wait().unwrap().is_none(),
        "{}",
        learner.log()
    );
    assert!(
        learner.log().contains("grasp candidates"),
        "the learner's log names the difference: {}",
        learner.log()
    );
    learner.kill();
}
