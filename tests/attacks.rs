//! A stranger on the run's network without TLS, against a real learner process and a real
//! actor process over loopback: it sends well-formed messages that would take the run over
//! — a policy version far ahead of the actors' (to lock them onto its weights), a Pause that
//! is never renewed, an episode whose rewards are not the task's, an episode longer than the
//! step limit, a 1-step episode (a stream of those would end the run early), and an episode
//! under a sender name that would forge a row of `episodes.csv`. Each is dropped and counted
//! by its reason (the Pause outlives its lease at most), and the run completes its episodes,
//! every one of them the actor's. A flood of hellos from made-up senders, each claiming 1,000
//! rollout actors, leaves `garla_connected_actors` at the real actor's count, and a captured
//! broadcast republished with a raised incarnation leaves the actor following the learner.

mod common;

use std::time::Duration;

use common::{
    actor_process, client_transport, dropped, edit_config, forged_switch_episode as episode,
    free_port, learner_hello, learner_run_digest, learner_up, small_switch_config, wait_scrape,
};
use garla_protocol::{Control, ControlCommand, Hello, Message, PolicyWeights};

const RUN: &str = "attack-test";
/// The switch task's step limit.
const STEP_LIMIT: usize = 200;
const EPISODES: i64 = 40;

/// The actor's scrape once it has dropped `weights` for `reason`. Weights are put with
/// congestion control `Drop` (a newer version always follows), so one copy sent right after a
/// burst may never leave the sender under load: a stranger simply repeats it, and so does
/// this, once a second for at most 30 s.
async fn refused_by_the_actor(
    vandal: &garla_actors::Transport,
    weights: &Message,
    actor_metrics: &str,
    reason: &str,
) -> std::collections::BTreeMap<String, f64> {
    for copies in 1..=30 {
        vandal.publish(weights).await.unwrap();
        let seen = {
            let (addr, reason) = (actor_metrics.to_string(), reason.to_string());
            tokio::task::spawn_blocking(move || {
                let deadline = std::time::Instant::now() + Duration::from_secs(1);
                while std::time::Instant::now() < deadline {
                    if let Some((m, _)) = common::scrape(&addr)
                        && dropped(&m, &reason) >= 1.0
                    {
                        return Some(m);
                    }
                    std::thread::sleep(Duration::from_millis(100));
                }
                None
            })
            .await
            .unwrap()
        };
        if let Some(m) = seen {
            eprintln!("the actor dropped the weights for {reason} after {copies} copies");
            return m;
        }
    }
    panic!("the actor never dropped the weights for {reason} in 30 s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_strangers_takeover_messages_are_dropped_by_reason_and_the_run_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, RUN);
    edit_config(
        &config,
        &[(&["run", "episodes"], toml::Value::Integer(EPISODES))],
    );
    let port = free_port();
    let run_dir = dir.join("run");
    let (mut learner, learner_metrics) = learner_up(
        &config,
        &format!("tcp/127.0.0.1:{port}"),
        &["--run-dir", run_dir.to_str().unwrap()],
        dir,
    )
    .await;
    let (mut actor, actor_metrics) = actor_process(&config, port, "rollout-1", dir);
    // The actor holds the learner's policy and is playing episodes.
    wait_scrape(
        "the actor to play with the learner's policy",
        &actor_metrics,
        Duration::from_secs(90),
        |m| m["garla_policy_version"] > 0.0 && m["garla_env_steps_total"] > 0.0,
    )
    .await;

    let vandal = client_transport(port, RUN, "vandal").await;
    // The run's digest is no secret: the learner tells anyone who asks.
    let digest = learner_run_digest(&vandal).await;

    // A hello flood: 300 made-up actor processes, each claiming 1,000 rollout actors, with the
    // run's real fingerprint. Only a process that delivered an episode counts.
    let real = wait_scrape(
        "the learner to count the real actor",
        &learner_metrics,
        Duration::from_secs(90),
        |m| m["garla_connected_actors"] >= 1.0,
    )
    .await["garla_connected_actors"];
    let hellos = |m: &std::collections::BTreeMap<String, f64>| {
        let key = "garla_messages_received_total{kind=\"hello\"}";
        m.get(key).copied().unwrap_or(0.0)
    };
    let before = hellos(
        &wait_scrape("a scrape", &learner_metrics, Duration::from_secs(5), |_| {
            true
        })
        .await,
    );
    let fingerprint = learner_hello(&vandal).await.fingerprint;
    for i in 0..300 {
        let hello = Message::Hello(Hello {
            role: garla_protocol::Role::Rollout,
            actors: 1000,
            fingerprint: fingerprint.clone(),
            incarnation: 0,
        });
        let header = garla_protocol::Header::new(RUN, format!("flood-{i}"), 0);
        let bytes = garla_protocol::encode(&header, &hello).unwrap();
        vandal
            .put_bytes(garla_protocol::MessageKind::Hello, bytes)
            .await
            .unwrap();
    }
    wait_scrape(
        "the learner to receive the flood",
        &learner_metrics,
        Duration::from_secs(30),
        move |m| hellos(m) >= before + 300.0,
    )
    .await;
    // Handled by the replay, and a tick past it.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let m = wait_scrape("a scrape", &learner_metrics, Duration::from_secs(5), |_| {
        true
    })
    .await;
    assert_eq!(
        m["garla_connected_actors"], real,
        "a hello flood moved the gauge: {m:?}"
    );
    // Weights far ahead of the held version, and a Pause nobody will renew.
    vandal
        .publish(&Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version: u64::MAX,
            bytes: vec![7; 64],
        }))
        .await
        .unwrap();
    vandal
        .publish(&Message::Control(Control {
            command: ControlCommand::Pause,
        }))
        .await
        .unwrap();
    // Episodes the replay must not store.
    vandal.publish(&episode(3, true, digest)).await.unwrap();
    vandal
        .publish(&episode(STEP_LIMIT + 1, false, digest))
        .await
        .unwrap();
    for _ in 0..5 {
        vandal.publish(&episode(1, false, digest)).await.unwrap();
    }
    // A sender name with a newline and commas: a forged row of episodes.csv if it got there.
    let forger = client_transport(port, RUN, "ok").await;
    let forged = garla_protocol::encode(
        &garla_protocol::Header::new(RUN, "x\n999,forged,0,true", 0),
        &episode(STEP_LIMIT, false, digest),
    )
    .unwrap();
    forger
        .put_bytes(garla_protocol::MessageKind::EpisodeReport, forged)
        .await
        .unwrap();

    let m = wait_scrape(
        "the learner to drop the forged episodes",
        &learner_metrics,
        Duration::from_secs(30),
        |m| {
            dropped(m, "reward") >= 1.0
                && dropped(m, "episode_shape") >= 6.0
                && dropped(m, "sender") >= 1.0
        },
    )
    .await;
    assert_eq!(
        dropped(&m, "episode_shape"),
        6.0,
        "the long one and the 5 short ones"
    );
    // The far-ahead version was refused. The Pause either lapses (its 10 s lease, tested in
    // garla-actors' feeds) or is overridden by the replay's own Resume: either way the run
    // reaches its episode target below, which a Pause that held for good would prevent.
    let far_ahead = Message::PolicyWeights(PolicyWeights {
        incarnation: 0,
        version: u64::MAX,
        bytes: vec![7; 64],
    });
    let m = refused_by_the_actor(&vandal, &far_ahead, &actor_metrics, "version_ahead").await;
    assert!(m["garla_policy_version"] < 1e12, "{m:?}");

    // A captured broadcast republished with its incarnation raised by one (as if the learner
    // had resumed): the learner's hello does not announce it, so the actor drops it and goes
    // on following the real learner.
    let expect = garla_protocol::Expectation::new(RUN, common::SWITCH_OBS, 1, 6, STEP_LIMIT);
    let captured = vandal
        .fetch_latest(
            garla_protocol::MessageKind::PolicyWeights,
            &expect,
            Duration::from_secs(10),
            &garla_protocol::DropCounter::default(),
        )
        .await
        .unwrap()
        .expect("the learner answers with its policy");
    let Message::PolicyWeights(mut forged) = captured.message else {
        panic!("not policy weights");
    };
    let held = forged.version;
    forged.incarnation += 1;
    forged.version += 1;
    let raised = Message::PolicyWeights(forged);
    let m = refused_by_the_actor(&vandal, &raised, &actor_metrics, "incarnation").await;
    assert_eq!(m["garla_policy_incarnation"], 0.0, "{m:?}");
    wait_scrape(
        "the actor to take the real learner's next policies",
        &actor_metrics,
        Duration::from_secs(120),
        move |m| m["garla_policy_version"] > held as f64 && m["garla_policy_incarnation"] == 0.0,
    )
    .await;

    // The run ends by itself at its episode target, and every row is the actor's.
    let status = learner
        .wait_exit(Duration::from_secs(600))
        .unwrap_or_else(|| panic!("the learner did not finish: {}", learner.log()));
    assert!(status.success(), "{}", learner.log());
    let csv = std::fs::read_to_string(run_dir.join("episodes.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), EPISODES as usize, "{csv}");
    for (i, row) in rows.iter().enumerate() {
        let fields: Vec<&str> = row.split(',').collect();
        assert_eq!(fields[0], (i + 1).to_string(), "{row}");
        assert!(
            fields[1].starts_with("rollout-1"),
            "a stranger's row: {row}"
        );
    }
    actor.kill();
}
