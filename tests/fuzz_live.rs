//! A fuzz campaign against a live run: a real learner process and a real actor process over
//! loopback, and a stranger's zenoh session that puts generated and mutated messages on every
//! key of the run — real envelopes captured from the run itself (episodes, policy and
//! classifier weights, the learner's hello) and a made one (control), damaged by `garla_protocol::fuzz`
//! (bit flips, boundary values, forged lengths and shapes, cuts, splices), and pure noise.
//! Each is put with blocking congestion control, so none is lost on the way.
//!
//! It checks that both processes live through it, keep training afterwards, received every
//! message (`garla_messages_received_total{kind}`), and counted as a drop at least every
//! message that the protocol's own decoder refuses here (a message that does decode may still
//! be dropped later, by the replay's checks, or be taken).
//!
//! CI runs 20,000 messages. The campaign of docs/benchmarks.md ("Fuzzing a live run"):
//!
//! ```sh
//! GARLA_FUZZ_MESSAGES=1000000 cargo test --workspace --test fuzz_live -- --nocapture
//! ```

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{actor_process, free_port, learner_up, small_switch_config, wait_scrape};
use garla_protocol::fuzz::Mutator;
use garla_protocol::{
    Control, ControlCommand, Decoded, Expectation, Header, Keys, Message, MessageKind, decode_kind,
    encode,
};

const RUN: &str = "fuzz-test";

/// Which process subscribes to which kind.
const LEARNER_KINDS: [MessageKind; 3] = [
    MessageKind::EpisodeReport,
    MessageKind::Hello,
    MessageKind::Control,
];
const ACTOR_KINDS: [MessageKind; 4] = [
    MessageKind::PolicyWeights,
    MessageKind::ClassifierWeights,
    MessageKind::Control,
    MessageKind::EpisodeAcks,
];

fn received(m: &BTreeMap<String, f64>, kind: MessageKind) -> f64 {
    m[&format!("garla_messages_received_total{{kind=\"{kind}\"}}")]
}

fn dropped_total(m: &BTreeMap<String, f64>) -> f64 {
    m.iter()
        .filter(|(k, _)| k.starts_with("garla_messages_dropped_total{"))
        .map(|(_, v)| v)
        .sum()
}

/// The first sample on `key` within `timeout`, if any.
async fn capture(session: &zenoh::Session, key: &str, timeout: Duration) -> Option<Vec<u8>> {
    let subscriber = session.declare_subscriber(key).await.unwrap();
    tokio::time::timeout(timeout, subscriber.recv_async())
        .await
        .ok()
        .and_then(|s| s.ok())
        .map(|s| s.payload().to_bytes().to_vec())
}

/// Whether `decoded` is a command that would legitimately stop or pause the run (the campaign
/// skips those: they are the learner's to send, and with TLS only it can).
fn steers_the_run(decoded: &Result<Decoded, garla_protocol::Dropped>) -> bool {
    matches!(
        decoded,
        Ok(Decoded {
            message: Message::Control(Control {
                command: ControlCommand::Stop | ControlCommand::Pause
            }),
            ..
        })
    )
}

/// What one process has been sent and how the sender's decoder judged it.
struct Accounting {
    name: &'static str,
    metrics: String,
    kinds: &'static [MessageKind],
    before: BTreeMap<String, f64>,
}

impl Accounting {
    /// The sum of `counts` over the process's kinds.
    fn of(&self, counts: &BTreeMap<MessageKind, u64>) -> u64 {
        self.kinds
            .iter()
            .map(|k| counts.get(k).copied().unwrap_or(0))
            .sum()
    }

    /// Waits until the process received at least `sent` fuzz messages of its kinds and
    /// counted at least `refused` drops (its own traffic adds to both, never takes away);
    /// the figures if it does not within `timeout`. The drops counted.
    async fn settle(
        &self,
        sent: &BTreeMap<MessageKind, u64>,
        refused: &BTreeMap<MessageKind, u64>,
        timeout: Duration,
    ) -> Result<f64, String> {
        let (to_it, refused) = (self.of(sent) as f64, self.of(refused) as f64);
        let deadline = Instant::now() + timeout;
        loop {
            let Some((m, _)) = common::scrape(&self.metrics) else {
                // Busy (a scrape times out) or gone: retried until the deadline.
                if Instant::now() >= deadline {
                    return Err(format!(
                        "{}'s /metrics did not answer for {timeout:?} (did it die?)",
                        self.name
                    ));
                }
                tokio::time::sleep(Duration::from_millis(200)).await;
                continue;
            };
            let got: f64 = self
                .kinds
                .iter()
                .map(|k| received(&m, *k) - received(&self.before, *k))
                .sum();
            let counted = dropped_total(&m) - dropped_total(&self.before);
            if got >= to_it && counted >= refused {
                return Ok(counted);
            }
            if Instant::now() >= deadline {
                return Err(format!(
                    "{}: {got} of {to_it} fuzz messages received, {counted} drops counted of at \
                     least {refused}, after {timeout:?}",
                    self.name
                ));
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mutated_messages_into_a_live_run_are_each_received_and_counted_and_crash_nothing() {
    let total: u64 = std::env::var("GARLA_FUZZ_MESSAGES")
        .map(|v| v.parse().expect("GARLA_FUZZ_MESSAGES is a count"))
        .unwrap_or(20_000);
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
    let (mut actor, actor_metrics) = actor_process(&config, port, "rollout-1", dir);

    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"client\"".to_string()),
        ("connect/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
        ("scouting/multicast/enabled", "false".into()),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    let session = zenoh::open(c).await.unwrap();
    let keys = Keys::new(RUN).unwrap();

    // Seeds: the run's own episodes and weights, and a made hello and control.
    let made = |message: Message| encode(&Header::new(RUN, "fuzzer", 0), &message).unwrap();
    let mut seeds: BTreeMap<MessageKind, Vec<u8>> = BTreeMap::new();
    // The classifier publishes only once it has both labels: a made one if not within 20 s.
    let (episode, policy, classifier) = tokio::join!(
        capture(&session, keys.episodes(), Duration::from_secs(90)),
        capture(&session, keys.policy_weights(), Duration::from_secs(90)),
        capture(&session, keys.classifier_weights(), Duration::from_secs(20)),
    );
    for (kind, bytes) in [
        (MessageKind::EpisodeReport, episode),
        (MessageKind::PolicyWeights, policy),
        (MessageKind::ClassifierWeights, classifier),
    ] {
        if let Some(bytes) = bytes {
            seeds.insert(kind, bytes);
        }
    }
    assert!(
        seeds.contains_key(&MessageKind::EpisodeReport)
            && seeds.contains_key(&MessageKind::PolicyWeights),
        "the run published no episode or policy within 90 s:\n{}\n{}",
        learner.log(),
        actor.log()
    );
    seeds
        .entry(MessageKind::ClassifierWeights)
        .or_insert_with(|| {
            made(Message::ClassifierWeights(
                garla_protocol::ClassifierWeights {
                    incarnation: 0,
                    version: 1,
                    bytes: vec![3; 4096],
                },
            ))
        });
    // The learner's own hello, as any peer can ask for it.
    let replies = session.get(keys.hello()).await.unwrap();
    let hello = replies
        .recv_async()
        .await
        .ok()
        .and_then(|r| r.result().ok().map(|s| s.payload().to_bytes().to_vec()))
        .expect("the learner answers with its hello");
    seeds.insert(MessageKind::Hello, hello);
    seeds.insert(
        MessageKind::Control,
        made(Message::Control(Control {
            command: ControlCommand::Resume,
        })),
    );
    // Receipts for another sender's episodes (the actor keeps only its own).
    seeds.insert(
        MessageKind::EpisodeAcks,
        made(Message::EpisodeAcks(garla_protocol::EpisodeAcks {
            acks: vec![garla_protocol::EpisodeAck {
                sender: "fuzzer-actor".into(),
                sequence: 1_766_000_000_000_000,
                outcome: garla_protocol::AckOutcome::Stored,
            }],
        })),
    );

    let before_learner = wait_scrape("learner", &learner_metrics, Duration::from_secs(10), |_| {
        true
    })
    .await;
    let before_actor =
        wait_scrape("actor", &actor_metrics, Duration::from_secs(10), |_| true).await;

    let expect = Expectation::new(RUN, common::SWITCH_OBS, 1, 6, 200);
    let mut mutator = Mutator::new(2026);
    let mut sent: BTreeMap<MessageKind, u64> = BTreeMap::new();
    let mut refused_here: BTreeMap<MessageKind, u64> = BTreeMap::new();
    let mut skipped = 0u64;
    let accounts = [
        Accounting {
            name: "learner",
            metrics: learner_metrics.clone(),
            kinds: &LEARNER_KINDS,
            before: before_learner,
        },
        Accounting {
            name: "actor",
            metrics: actor_metrics.clone(),
            kinds: &ACTOR_KINDS,
            before: before_actor,
        },
    ];
    // Every published kind: a ScheduleTicket travels only as the reply to a query (nothing
    // subscribes to its key), so a put of one reaches nobody to count it.
    let published: Vec<MessageKind> = MessageKind::ALL
        .into_iter()
        .filter(|&k| k != MessageKind::ScheduleTicket)
        .collect();
    let started = Instant::now();
    let mut i = 0u64;
    while sent.values().sum::<u64>() < total {
        let kind = published[(i % published.len() as u64) as usize];
        i += 1;
        let bytes = if i.is_multiple_of(20) {
            let n = mutator.below(512);
            mutator.bytes(n)
        } else {
            mutator.mutate(&seeds[&kind])
        };
        let local = decode_kind(&bytes, &expect, kind);
        if steers_the_run(&local) {
            skipped += 1;
            continue;
        }
        if local.is_err() {
            *refused_here.entry(kind).or_default() += 1;
        }
        session
            .put(keys.for_kind(kind), bytes)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
        *sent.entry(kind).or_default() += 1;
        // Every 10,000 messages, the receivers must have caught up: a loss shows where it
        // happened, and the campaign goes at the receivers' pace.
        if sent.values().sum::<u64>().is_multiple_of(10_000) {
            for account in &accounts {
                if let Err(e) = account
                    .settle(&sent, &refused_here, Duration::from_secs(120))
                    .await
                {
                    panic!("{e}\nlearner:\n{}\nactor:\n{}", learner.log(), actor.log());
                }
            }
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let mut results = Vec::new();
    for account in &accounts {
        let counted = account
            .settle(&sent, &refused_here, Duration::from_secs(120))
            .await
            .unwrap_or_else(|e| {
                panic!("{e}\nlearner:\n{}\nactor:\n{}", learner.log(), actor.log())
            });
        results.push((
            account.name,
            account.of(&sent),
            account.of(&refused_here),
            counted,
        ));
    }
    assert!(
        learner.child.try_wait().unwrap().is_none(),
        "{}",
        learner.log()
    );
    assert!(actor.child.try_wait().unwrap().is_none(), "{}", actor.log());

    eprintln!(
        "fuzz: {} messages in {seconds:.1} s ({:.0}/s), {skipped} skipped (a valid Stop or Pause); \
         sent by kind {sent:?}",
        sent.values().sum::<u64>(),
        sent.values().sum::<u64>() as f64 / seconds
    );
    for (name, to_it, refused, counted) in results {
        eprintln!(
            "fuzz: {name}: {to_it} received, {refused} refused by the decoder here, {counted} \
             drops counted there"
        );
    }
    // And the run trains on: the learner keeps updating (on the actor's episodes, and on
    // what fuzzed episodes passed every check: while it works those off, the replay may
    // rightly pause the actor, so the actor's steps are not the measure).
    let learner_now = wait_scrape("learner", &learner_metrics, Duration::from_secs(30), |_| {
        true
    })
    .await;
    let updates = learner_now["garla_learner_updates_total"];
    eprintln!(
        "fuzz: after the campaign the replay holds {} transitions; learner updates {updates}",
        learner_now["garla_replay_transitions"]
    );
    wait_scrape(
        "the learner to keep updating after the campaign",
        &learner_metrics,
        Duration::from_secs(120),
        move |m| m["garla_learner_updates_total"] > updates + 50.0,
    )
    .await;
    assert!(
        learner.child.try_wait().unwrap().is_none(),
        "{}",
        learner.log()
    );
    assert!(actor.child.try_wait().unwrap().is_none(), "{}", actor.log());
    learner.kill();
    actor.kill();
}
