//! Bad messages on every key of a run, sent into a real learner process and a real actor
//! process over loopback: garbage bytes, another schema version, another run id, a
//! wrong-size observation, NaNs, and weights whose envelope is valid but whose bytes are not
//! a network. Nothing crashes, nothing is stored, and `garla_messages_dropped_total` counts
//! each reason.

mod common;

use std::time::Duration;

use common::{
    actor_process, client_transport, dropped, free_port, learner_up, small_switch_config,
    wait_scrape,
};
use garla_protocol::{
    ClassifierWeights, Control, ControlCommand, EpisodeReport, GraspOutcome, Header, Hello,
    Message, MessageKind, PolicyWeights, Role, encode,
};
use garla_types::{Episode, Transition};

const RUN: &str = "garbage-test";
/// The switch task's sizes: observation 32, goal 1, action 6.
const OBS: usize = 32;

fn report(obs_len: usize, value: f32) -> Message {
    let step = Transition {
        observation: vec![value; obs_len],
        achieved_goal: vec![0.0],
        desired_goal: vec![3.0],
        action: vec![0.0; 6],
        reward: 0.0,
        next_observation: vec![0.0; obs_len],
        next_achieved_goal: vec![0.0],
        terminated: false,
        truncated: true,
        policy_version: 0,
    };
    Message::EpisodeReport(EpisodeReport {
        episode: Episode {
            transitions: vec![step],
        },
        grasp: GraspOutcome {
            grasp_id: 1,
            s_g: vec![0.0; OBS + 1],
            label: false,
        },
        policy_version: 0,
        classifier_version: 0,
        env_steps: 1,
        run_digest: 0,
        schedule_slot: None,
    })
}

fn one_of_each() -> Vec<Message> {
    vec![
        report(OBS, 0.0),
        Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version: 1,
            bytes: vec![1],
        }),
        Message::ClassifierWeights(ClassifierWeights {
            incarnation: 0,
            version: 1,
            bytes: vec![1],
        }),
        Message::Control(Control {
            command: ControlCommand::Stop,
        }),
        Message::Hello(Hello {
            role: Role::Rollout,
            actors: 1,
            fingerprint: garla_protocol::RunFingerprint {
                task: "switch".into(),
                candidates: 0,
                candidates_digest: 0,
            },
            incarnation: 0,
        }),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_messages_on_every_key_are_dropped_and_counted() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, RUN);
    let port = free_port();
    let run_dir = dir.join("run");
    let (mut learner, learner_metrics) = learner_up(
        &config,
        &format!("tcp/127.0.0.1:{port}"),
        &["--run-dir", run_dir.to_str().unwrap()],
        dir,
    )
    .await;
    let sender = client_transport(port, RUN, "vandal").await;

    // Every kind: garbage, another schema version, another run id (on this run's keys).
    for message in one_of_each() {
        let kind = message.kind();
        sender
            .put_bytes(kind, b"\x00 not a garla message".to_vec())
            .await
            .unwrap();
        let mut other_schema = sender.envelope(&message).unwrap();
        other_schema[4..6].copy_from_slice(&999u16.to_le_bytes());
        sender.put_bytes(kind, other_schema).await.unwrap();
        let other_run = encode(&Header::new("another-run", "vandal", 0), &message).unwrap();
        sender.put_bytes(kind, other_run).await.unwrap();
    }
    // Episodes with a short observation and with a NaN; weights that are not a network.
    sender.publish(&report(OBS - 3, 0.0)).await.unwrap();
    sender.publish(&report(OBS, f32::NAN)).await.unwrap();
    sender
        .publish(&Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version: 1_000_000,
            bytes: vec![7; 64],
        }))
        .await
        .unwrap();

    let m = wait_scrape(
        "the drops to be counted",
        &learner_metrics,
        Duration::from_secs(30),
        |m| dropped(m, "non_finite") >= 1.0 && dropped(m, "weights") >= 1.0,
    )
    .await;
    // The learner listens to episodes, hellos, policy weights and control: 4 keys.
    for reason in ["magic", "schema", "run_id"] {
        assert!(dropped(&m, reason) >= 4.0, "{reason}: {m:?}");
    }
    assert!(dropped(&m, "dimension") >= 1.0, "{m:?}");
    // Nothing was stored and the learner is alive, still at its own policy.
    assert_eq!(m["garla_replay_transitions"], 0.0);
    assert_eq!(
        m["garla_episodes_total{result=\"failure\"}"]
            + m["garla_episodes_total{result=\"success\"}"],
        0.0
    );
    assert!(m["garla_policy_version"] < 1_000_000.0);
    assert!(
        learner.child.try_wait().unwrap().is_none(),
        "{}",
        learner.log()
    );
    assert_eq!(
        std::fs::read_to_string(run_dir.join("episodes.csv"))
            .unwrap()
            .lines()
            .count(),
        1,
        "only the header"
    );

    // An actor process: garbage classifier weights (its key) and non-network weights are
    // dropped, and it keeps running episodes without a restart.
    let (mut actor, actor_metrics) = actor_process(&config, port, "garbage-actor", dir);
    wait_scrape(
        "the actor's /metrics",
        &actor_metrics,
        Duration::from_secs(60),
        |_| true,
    )
    .await;
    sender
        .put_bytes(MessageKind::ClassifierWeights, b"garbage".to_vec())
        .await
        .unwrap();
    sender
        .publish(&Message::ClassifierWeights(ClassifierWeights {
            incarnation: 0,
            version: 5,
            bytes: vec![3; 100],
        }))
        .await
        .unwrap();
    let m = wait_scrape(
        "the actor to drop and keep working",
        &actor_metrics,
        Duration::from_secs(90),
        |m| {
            dropped(m, "magic") >= 1.0
                && dropped(m, "weights") >= 1.0
                && m["garla_env_steps_total"] > 0.0
        },
    )
    .await;
    assert_eq!(m["garla_actor_restarts_total"], 0.0, "{}", actor.log());
    assert!(actor.child.try_wait().unwrap().is_none(), "{}", actor.log());
    actor.kill();
    learner.kill();
}
