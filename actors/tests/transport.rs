//! Two zenoh sessions on loopback TCP (a router and a client, as a learner and an actor
//! process use them): messages cross, bad messages are dropped and counted by reason, and a
//! late joiner gets the current weights without waiting for the next broadcast.

use std::sync::Arc;
use std::time::{Duration, Instant};

use garla_actors::{Metrics, SessionMode, Transport, TransportConfig};
use garla_protocol::{
    DropCounter, EpisodeReport, Expectation, GraspOutcome, Header, Message, MessageKind,
    PolicyWeights, encode,
};
use garla_types::{Episode, Transition};

const RUN: &str = "transport-test";

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn router(port: u16) -> TransportConfig {
    TransportConfig {
        mode: SessionMode::Router,
        listen: vec![format!("tcp/127.0.0.1:{port}")],
        connect: vec![],
        ..Default::default()
    }
}

fn client(port: u16) -> TransportConfig {
    TransportConfig {
        mode: SessionMode::Client,
        listen: vec![],
        connect: vec![format!("tcp/127.0.0.1:{port}")],
        ..Default::default()
    }
}

/// The test's task: observation 2, goal 1, action 1.
fn expectation() -> Expectation {
    Expectation::new(RUN, 2, 1, 1, 1)
}

fn report(env_steps: u64) -> Message {
    let step = Transition {
        observation: vec![0.0, 1.0],
        achieved_goal: vec![0.0],
        desired_goal: vec![1.0],
        action: vec![0.5],
        reward: 0.0,
        next_observation: vec![0.1, 1.0],
        next_achieved_goal: vec![0.1],
        terminated: false,
        truncated: true,
        policy_version: 3,
    };
    Message::EpisodeReport(EpisodeReport {
        episode: Episode {
            transitions: vec![step],
        },
        grasp: GraspOutcome {
            grasp_id: 7,
            s_g: vec![0.0, 1.0, 1.0],
            label: false,
        },
        policy_version: 3,
        classifier_version: 0,
        env_steps,
        run_digest: 0,
        schedule_slot: None,
    })
}

fn with_episode(message: &Message, change: impl FnOnce(&mut Transition)) -> Message {
    let mut message = message.clone();
    if let Message::EpisodeReport(r) = &mut message {
        change(&mut r.episode.transitions[0]);
    }
    message
}

#[test]
fn episodes_cross_sessions_and_bad_messages_are_dropped_and_counted() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let port = free_port();
        let learner = Transport::open(&router(port), RUN, "learner")
            .await
            .unwrap();
        let actor = Transport::open(&client(port), RUN, "actor-0")
            .await
            .unwrap();
        let drops = Arc::new(DropCounter::new());
        let metrics = Metrics::new();
        let inbox = learner
            .subscribe(
                MessageKind::EpisodeReport,
                expectation(),
                drops.clone(),
                Some(metrics.clone()),
            )
            .await
            .unwrap();

        // Until the subscription has reached the client, puts are lost: probe until one lands.
        let started = Instant::now();
        loop {
            actor.publish(&report(1)).await.unwrap();
            if let Ok(Ok(_)) = tokio::time::timeout(Duration::from_millis(200), inbox.recv()).await
            {
                break;
            }
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "the subscription never connected"
            );
        }
        while let Ok(Ok(_)) = tokio::time::timeout(Duration::from_millis(200), inbox.recv()).await {
        }

        let good = report(42);
        let kind = MessageKind::EpisodeReport;
        actor
            .put_bytes(kind, b"definitely not an envelope".to_vec())
            .await
            .unwrap();
        let other_run = encode(&Header::new("another-run", "actor-0", 9), &good).unwrap();
        actor.put_bytes(kind, other_run).await.unwrap();
        let short = with_episode(&good, |t| {
            t.observation.pop();
        });
        actor.publish(&short).await.unwrap();
        let nan = with_episode(&good, |t| t.action[0] = f32::NAN);
        actor.publish(&nan).await.unwrap();
        actor.publish(&good).await.unwrap();

        let received = tokio::time::timeout(Duration::from_secs(5), inbox.recv())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(
            received.message, good,
            "only the valid message comes through"
        );
        assert_eq!(received.header.sender, "actor-0");
        let counts = drops.counts();
        assert_eq!(counts["magic"], 1, "{counts:?}");
        assert_eq!(counts["run_id"], 1, "{counts:?}");
        assert_eq!(counts["dimension"], 1, "{counts:?}");
        assert_eq!(counts["non_finite"], 1, "{counts:?}");
        assert_eq!(drops.total(), 4);
        for reason in ["magic", "run_id", "dimension", "non_finite"] {
            assert_eq!(
                metrics.messages_dropped.with_label_values(&[reason]).get(),
                1,
                "{reason}"
            );
        }
    });
}

#[test]
fn a_late_joiner_gets_the_current_weights_without_waiting_for_a_broadcast() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let port = free_port();
        let learner = Transport::open(&router(port), RUN, "learner")
            .await
            .unwrap();
        let latest = learner
            .serve_latest(MessageKind::PolicyWeights)
            .await
            .unwrap();
        let weights = Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version: 7,
            bytes: vec![1, 2, 3, 4],
        });
        latest.publish(&learner, &weights).await.unwrap();

        // An actor process that starts after the broadcast.
        let joiner = Transport::open(&client(port), RUN, "actor-late")
            .await
            .unwrap();
        let drops = DropCounter::new();
        let started = Instant::now();
        let fetched = loop {
            let got = joiner
                .fetch_latest(
                    MessageKind::PolicyWeights,
                    &expectation(),
                    Duration::from_secs(1),
                    &drops,
                )
                .await
                .unwrap();
            if let Some(decoded) = got {
                break decoded;
            }
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "no answer from the learner"
            );
        };
        assert_eq!(fetched.message, weights);
        assert_eq!(fetched.header.sender, "learner");
        assert_eq!(drops.total(), 0);
    });
}

#[test]
fn a_malformed_endpoint_is_a_clear_error() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let config = TransportConfig {
        mode: SessionMode::Client,
        listen: vec![],
        connect: vec!["not-an-endpoint".to_string()],
        ..Default::default()
    };
    let err = runtime
        .block_on(Transport::open(&config, RUN, "x"))
        .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("not-an-endpoint"), "{msg}");
}
