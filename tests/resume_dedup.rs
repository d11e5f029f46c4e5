//! A resumed learner knows what its predecessor's replay stored: a real `garla learner` stores
//! an episode a client sent, writes its final checkpoint at `garla stop`, and is resumed
//! from it; the very same envelope sent again (as an actor process resends one whose receipt
//! was lost when the learner went down) is answered `duplicate` and not stored twice, while a
//! new episode of the same sender is stored.

mod common;

use std::time::Duration;

use common::{
    client_transport, dropped, forged_switch_episode, free_port, garla, learner_run_digest,
    learner_up, small_switch_config, wait_scrape,
};
use garla_actors::transport::Numbered;
use garla_actors::{Inbox, Transport};
use garla_protocol::{AckOutcome, DropCounter, Expectation, Message, MessageKind};

const RUN: &str = "resume-dedup-test";

/// The switch's step limit: a failed episode is truncated there.
const STEP_LIMIT: usize = 200;

/// The replay's receipt for `sender`'s episode `sequence`, from the receipts on `acks`;
/// `None` if none comes within 30 s.
async fn receipt(acks: &Inbox, sender: &str, sequence: u64) -> Option<AckOutcome> {
    let wait = async {
        loop {
            let decoded = acks.recv().await.expect("the receipts key stays open");
            if let Message::EpisodeAcks(batch) = decoded.message
                && let Some(ack) = batch
                    .acks
                    .iter()
                    .find(|a| a.sender == sender && a.sequence == sequence)
            {
                return ack.outcome;
            }
        }
    };
    tokio::time::timeout(Duration::from_secs(30), wait)
        .await
        .ok()
}

/// Puts `envelope` (an episode `sender` numbered) on the episodes key and returns the
/// replay's receipt for it, as an actor process's outbox sends and resends one.
async fn deliver(sender: &Transport, acks: &Inbox, envelope: &Numbered) -> Option<AckOutcome> {
    sender
        .put_bytes(MessageKind::EpisodeReport, envelope.bytes.clone())
        .await
        .unwrap();
    receipt(acks, sender.sender(), envelope.sequence).await
}

/// A client of the learner on `port` that follows the replay's receipts.
async fn client(port: u16, name: &str) -> (Transport, Inbox) {
    let transport = client_transport(port, RUN, name).await;
    let expect = Expectation::new(RUN, common::SWITCH_OBS, 1, 6, 200);
    let acks = transport
        .subscribe(
            MessageKind::EpisodeAcks,
            expect,
            std::sync::Arc::new(DropCounter::default()),
            None,
        )
        .await
        .unwrap();
    (transport, acks)
}

/// Rows of `episodes.csv` whose sender is `sender`.
fn rows_of(run_dir: &std::path::Path, sender: &str) -> usize {
    std::fs::read_to_string(run_dir.join("episodes.csv"))
        .unwrap_or_default()
        .lines()
        .filter(|l| l.split(',').nth(1) == Some(sender))
        .count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_resumed_learner_answers_a_copy_its_predecessor_stored_as_a_duplicate() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, RUN);
    let port = free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let run_dir = dir.join("run");
    let run_arg = run_dir.to_str().unwrap();
    let (mut learner, _) = learner_up(&config, &listen, &["--run-dir", run_arg], dir).await;

    // An episode stored by the first learner, its envelope kept as an outbox keeps it.
    let (sender, acks) = client(port, "replayer").await;
    let digest = learner_run_digest(&sender).await;
    let kept = sender
        .numbered_envelope(&forged_switch_episode(STEP_LIMIT, false, digest))
        .unwrap();
    assert_eq!(
        deliver(&sender, &acks, &kept).await,
        Some(AckOutcome::Stored),
        "{}",
        learner.log()
    );
    drop((sender, acks));

    // Stopped: the final checkpoint holds the replay's record with the episode in it.
    let stop = garla(&[
        "stop",
        "--config",
        config.to_str().unwrap(),
        "--connect",
        &listen,
    ]);
    assert!(stop.status.success(), "{stop:?}");
    let status = learner.wait_exit(Duration::from_secs(60));
    assert!(status.is_some(), "the learner stops: {}", learner.log());
    let state: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run_dir.join("checkpoint/state.json")).unwrap(),
    )
    .unwrap();
    let record = &state["stored_episodes"];
    assert!(
        record
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["sender"] == "replayer"
                && r["sequences"]
                    .as_array()
                    .unwrap()
                    .contains(&kept.sequence.into())),
        "{record}"
    );
    assert_eq!(rows_of(&run_dir, "replayer"), 1);

    // Resumed: the same envelope again is a duplicate; a new episode is stored.
    let resumed_dir = dir.join("resumed");
    std::fs::create_dir_all(&resumed_dir).unwrap();
    let (mut resumed, metrics) =
        learner_up(&config, &listen, &["--resume", run_arg], &resumed_dir).await;
    let (sender, acks) = client(port, "replayer").await;
    assert_eq!(
        deliver(&sender, &acks, &kept).await,
        Some(AckOutcome::Duplicate),
        "{}",
        resumed.log()
    );
    let new = sender
        .numbered_envelope(&forged_switch_episode(STEP_LIMIT, false, digest))
        .unwrap();
    assert_eq!(
        deliver(&sender, &acks, &new).await,
        Some(AckOutcome::Stored),
        "{}",
        resumed.log()
    );
    wait_scrape(
        "the resumed learner to count the duplicate",
        &metrics,
        Duration::from_secs(10),
        |m| dropped(m, "duplicate") >= 1.0,
    )
    .await;
    assert_eq!(
        rows_of(&run_dir, "replayer"),
        2,
        "the kept episode once, the new one once"
    );
    resumed.kill();
}
