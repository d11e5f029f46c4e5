//! A run secured the way cluster/README.md says (`garla certs`, its `[transport]` table in the
//! config, plain endpoints that it upgrades to its default link, QUIC): a real learner process
//! and a real actor process over QUIC (TLS 1.3) with mutual authentication, logins and access
//! control, attacked over loopback.
//!
//! - A process with no certificate, one with a certificate of another CA, one with the
//!   actor's certificate but a wrong password, and one with a revoked machine's own
//!   certificate and login (`garla certs --actor`, `transport.revoked`) cannot open a session
//!   at all; the actor process plays with its machine's own identity.
//! - A process with the actor's valid identity gets in, and tries a Stop, a Pause, weights
//!   with a huge version, a queryable that answers late joiners with forged weights, and an
//!   episode: only the episode reaches the replay (which judges it like any other), the
//!   actors never see the rest, the run goes on, and a late joiner gets the learner's policy.
//! - The learner's identity (`garla stop`) ends the run.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{
    actor_process_at, dropped, edit_config, forged_switch_episode, free_udp_port, garla,
    learner_up, small_switch_config, wait_scrape,
};
use garla_actors::{Role, SessionMode, Transport, TransportConfig, TransportSecurity};
use garla_protocol::{
    Control, ControlCommand, DropCounter, Expectation, Message, MessageKind, PolicyWeights,
};

const RUN: &str = "secure-attack-test";

/// `garla certs --out dir --learner 127.0.0.1 --actor lab-a --actor lab-b`: the learner's
/// `[transport]` table.
fn make_certs(dir: &Path) -> toml::Value {
    let table = common::garla_certs_with(dir, &["--actor", "lab-a", "--actor", "lab-b"]);
    let table: toml::Table = toml::from_str(&table).unwrap();
    table["transport"].clone()
}

/// The `[transport]` table `garla certs` wrote for the actor machine `name`.
fn machine_table(certs: &Path, name: &str) -> toml::Value {
    let text = std::fs::read_to_string(certs.join(format!("actors/{name}.toml"))).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    table["transport"].clone()
}

/// A zenoh client session to `endpoint` built by hand: it trusts the run's CA (so it would
/// accept the learner), presents `certificate` (a PEM certificate and key) if any, and logs
/// in with `login` if any. Its error if the learner refuses it.
async fn raw_open(
    endpoint: &str,
    ca: &Path,
    certificate: Option<(&Path, &Path)>,
    login: (&str, &str),
) -> Result<zenoh::Session, String> {
    let mut c = zenoh::Config::default();
    let q = |s: &str| serde_json::to_string(s).unwrap();
    let mut keys = vec![
        ("mode".to_string(), q("client")),
        ("connect/endpoints".into(), format!("[{}]", q(endpoint))),
        ("scouting/multicast/enabled".into(), "false".into()),
        (
            "transport/link/tls/root_ca_certificate".into(),
            q(ca.to_str().unwrap()),
        ),
        ("transport/auth/usrpwd/user".into(), q(login.0)),
        ("transport/auth/usrpwd/password".into(), q(login.1)),
    ];
    if let Some((cert, key)) = certificate {
        // Without it a zenoh client presents no certificate at all.
        keys.push(("transport/link/tls/enable_mtls".into(), "true".into()));
        keys.push((
            "transport/link/tls/connect_certificate".into(),
            q(cert.to_str().unwrap()),
        ));
        keys.push((
            "transport/link/tls/connect_private_key".into(),
            q(key.to_str().unwrap()),
        ));
    }
    for (k, v) in keys {
        c.insert_json5(&k, &v).unwrap();
    }
    zenoh::open(c).await.map_err(|e| e.to_string())
}

/// A session with one of the run's identities, as garla opens it.
async fn open_as(
    role: Role,
    security: &TransportSecurity,
    endpoint: &str,
    sender: &str,
) -> Transport {
    let config = TransportConfig {
        mode: SessionMode::Client,
        connect: vec![endpoint.to_string()],
        role,
        security: security.clone(),
        ..Default::default()
    };
    Transport::open(&config, RUN, sender)
        .await
        .unwrap_or_else(|e| panic!("{role:?} identity connects: {e}"))
}

fn episodes(m: &std::collections::BTreeMap<String, f64>) -> f64 {
    m["garla_episodes_total{result=\"failure\"}"] + m["garla_episodes_total{result=\"success\"}"]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_tls_and_access_control_strangers_stay_out_and_an_actor_may_only_send_episodes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let certs = dir.join("certs");
    let mut transport = make_certs(&certs);
    // lab-b's machine was stolen: the learner refuses it, lab-a plays on.
    transport["revoked"] = toml::Value::from(vec!["lab-b"]);
    let other_ca = dir.join("other-ca");
    make_certs(&other_ca);
    let security: TransportSecurity = transport.clone().try_into().unwrap();
    let config = small_switch_config(dir, RUN);
    edit_config(&config, &[(&["transport"], transport)]);
    let lab_a = dir.join("lab-a.toml");
    std::fs::copy(&config, &lab_a).unwrap();
    edit_config(&lab_a, &[(&["transport"], machine_table(&certs, "lab-a"))]);

    // The learner and the actor are given plain endpoints, as launch.sh gives them: TLS in
    // the config upgrades them to its default link, QUIC, where the strangers knock.
    let plain = format!("tcp/127.0.0.1:{}", free_udp_port());
    let endpoint = plain.replace("tcp/", "quic/");
    let run_dir = dir.join("run");
    let (mut learner, learner_metrics) = learner_up(
        &config,
        &plain,
        &["--run-dir", run_dir.to_str().unwrap()],
        dir,
    )
    .await;
    let (mut actor, actor_metrics) = actor_process_at(&lab_a, &plain, "rollout-1", dir);
    wait_scrape(
        "the actor to play with the learner's policy over QUIC",
        &actor_metrics,
        Duration::from_secs(90),
        |m| m["garla_policy_version"] > 0.0 && m["garla_env_steps_total"] > 0.0,
    )
    .await;

    // Four strangers that the learner refuses before any message.
    let ca = certs.join("ca.pem");
    let lab_b_password = std::fs::read_to_string(certs.join("actors/lab-b.password")).unwrap();
    let actor_password = std::fs::read_to_string(certs.join("actor.password")).unwrap();
    let login = ("garla-actor", actor_password.trim());
    let refused = [
        (
            "no certificate",
            raw_open(&endpoint, &ca, None, login).await,
        ),
        (
            "a certificate of another CA",
            raw_open(
                &endpoint,
                &ca,
                Some((&other_ca.join("actor.pem"), &other_ca.join("actor-key.pem"))),
                login,
            )
            .await,
        ),
        (
            "the actor's certificate with a wrong password",
            raw_open(
                &endpoint,
                &ca,
                Some((&certs.join("actor.pem"), &certs.join("actor-key.pem"))),
                ("garla-actor", "not-the-password"),
            )
            .await,
        ),
        (
            "a revoked machine's own certificate and login",
            raw_open(
                &endpoint,
                &ca,
                Some((
                    &certs.join("actors/lab-b.pem"),
                    &certs.join("actors/lab-b-key.pem"),
                )),
                ("lab-b", lab_b_password.trim()),
            )
            .await,
        ),
    ];
    for (who, result) in refused {
        assert!(result.is_err(), "{who}: the learner let it in");
        eprintln!("{who}: refused ({})", result.err().unwrap());
    }
    // The same call with a machine that is not revoked opens: lab-b is refused for its
    // revocation, not for how it connects.
    let lab_a_password = std::fs::read_to_string(certs.join("actors/lab-a.password")).unwrap();
    let admitted = raw_open(
        &endpoint,
        &ca,
        Some((
            &certs.join("actors/lab-a.pem"),
            &certs.join("actors/lab-a-key.pem"),
        )),
        ("lab-a", lab_a_password.trim()),
    )
    .await
    .unwrap_or_else(|e| panic!("lab-a's own identity is refused: {e}\n{}", learner.log()));
    admitted.close().await.unwrap();

    // The actor identity gets in, and tries what only the learner may do.
    let insider = open_as(Role::Actor, &security, &endpoint, "insider").await;
    let forged = Message::PolicyWeights(PolicyWeights {
        incarnation: 0,
        version: u64::MAX,
        bytes: vec![7; 64],
    });
    let server = insider
        .serve_latest(MessageKind::PolicyWeights)
        .await
        .expect("declaring is local; the learner's router drops it");
    server.publish(&insider, &forged).await.unwrap();
    for command in [ControlCommand::Pause, ControlCommand::Stop] {
        insider
            .publish(&Message::Control(Control { command }))
            .await
            .unwrap();
    }
    // What it may do: send an episode. This one's rewards are not the task's, so the replay,
    // having received it, drops it by that reason.
    let digest = common::learner_run_digest(&insider).await;
    insider
        .publish(&forged_switch_episode(3, true, digest))
        .await
        .unwrap();
    let m = wait_scrape(
        "the learner to receive and judge the insider's episode",
        &learner_metrics,
        Duration::from_secs(30),
        |m| dropped(m, "reward") >= 1.0,
    )
    .await;
    let before = episodes(&m);

    // A late joiner with the actor identity asks for the latest policy: the learner answers.
    let joiner = open_as(Role::Actor, &security, &endpoint, "joiner").await;
    let expect = Expectation::new(RUN, common::SWITCH_OBS, 1, 6, 200);
    let fetched = joiner
        .fetch_latest(
            MessageKind::PolicyWeights,
            &expect,
            Duration::from_secs(10),
            &DropCounter::default(),
        )
        .await
        .unwrap()
        .expect("the learner answers the joiner");
    assert_ne!(fetched.header.sender, "insider");
    match fetched.message {
        Message::PolicyWeights(w) => assert!(w.version < 1_000_000, "{}", w.version),
        other => panic!("not weights: {other:?}"),
    }

    // The run goes on: more episodes after the Stop, and the actor never saw the forged
    // version or the Pause (nothing to drop, no lease to expire).
    let m = wait_scrape(
        "more episodes after the insider's Stop",
        &learner_metrics,
        Duration::from_secs(120),
        move |m| episodes(m) >= before + 5.0,
    )
    .await;
    assert_eq!(
        dropped(&m, "reward"),
        1.0,
        "only the insider's episode: {m:?}"
    );
    let a = wait_scrape("the actor", &actor_metrics, Duration::from_secs(10), |_| {
        true
    })
    .await;
    for reason in ["version_ahead", "pause_expired", "decode", "kind"] {
        assert_eq!(dropped(&a, reason), 0.0, "{reason} at the actor: {a:?}");
    }
    assert!(a["garla_policy_version"] < 1e6, "{a:?}");
    assert!(
        learner.child.try_wait().unwrap().is_none(),
        "{}",
        learner.log()
    );
    assert!(actor.child.try_wait().unwrap().is_none(), "{}", actor.log());

    // The learner's identity may stop the run.
    let stop = garla(&[
        "stop",
        "--config",
        config.to_str().unwrap(),
        "--connect",
        &endpoint,
    ]);
    assert!(
        stop.status.success(),
        "{}",
        String::from_utf8_lossy(&stop.stderr)
    );
    let status = learner
        .wait_exit(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("garla stop did not end the learner: {}", learner.log()));
    assert!(status.success(), "{}", learner.log());
    let csv = std::fs::read_to_string(run_dir.join("episodes.csv")).unwrap();
    for row in csv.lines().skip(1) {
        assert!(
            row.split(',').nth(1).unwrap().starts_with("rollout-1"),
            "{row}"
        );
    }
    actor.kill();
}
