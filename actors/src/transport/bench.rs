//! The transport's benchmark (`garla bench transport`): episode throughput and weight-broadcast latency between two
//! processes over zenoh on loopback TCP, with the real message sizes (door episodes of 200
//! steps, the door policy with both critics at the seed's network size).
//!
//! This process is the router (as the learner is); it starts a second process (`garla bench
//! transport-peer`, which runs [`peer`]) as the client (as an actor process is). Phase 1: this process publishes episodes as fast as it
//! can for the given time, the peer decodes and validates each and measures what arrives.
//! Phase 2: this process publishes policy weights one version at a time; the peer decodes
//! them into a policy and acknowledges the version (a small hello message carrying it); the
//! round trip, publish to acknowledgement, is the broadcast time.

use std::io::BufRead;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::{Inbox, RuntimeError, SessionMode, Transport, TransportConfig};
use garla_learner::{Device, Policy, Td3, Td3Config};
use garla_protocol::{
    Control, ControlCommand, DropCounter, EpisodeReport, Expectation, GraspOutcome, Hello, Message,
    MessageKind, PolicyWeights, Role,
};
use garla_types::{Episode, Transition};
use serde::{Deserialize, Serialize};

const RUN: &str = "bench-transport";
const OBS: usize = 34;
const GOAL: usize = 2;
const ACTION: usize = 6;
const STEPS: usize = 200;
const BROADCASTS: usize = 60;
/// How long a broadcast waits for its acknowledgement before it is sent again.
const RESEND_AFTER: Duration = Duration::from_secs(2);
/// How long a broadcast may go unacknowledged, over every resend, before the bench fails.
const ACK_TIMEOUT: Duration = Duration::from_secs(20);

/// The peer process, killed if the bench ends early with an error (an orphaned peer would
/// keep the caller's stderr open, so a caller waiting for it would wait for ever).
struct PeerProcess(std::process::Child);

impl Drop for PeerProcess {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

fn expectation() -> Expectation {
    Expectation::new(RUN, OBS, GOAL, ACTION, STEPS)
}

fn episode() -> Message {
    let transitions = (0..STEPS)
        .map(|t| Transition {
            observation: (0..OBS).map(|i| (t * OBS + i) as f32 * 1e-3).collect(),
            achieved_goal: vec![0.1; GOAL],
            desired_goal: vec![0.5; GOAL],
            action: vec![0.2; ACTION],
            reward: 0.0,
            next_observation: vec![0.3; OBS],
            next_achieved_goal: vec![0.1; GOAL],
            terminated: false,
            truncated: t + 1 == STEPS,
            policy_version: 1,
        })
        .collect();
    Message::EpisodeReport(EpisodeReport {
        episode: Episode { transitions },
        grasp: GraspOutcome {
            grasp_id: 3,
            s_g: vec![0.0; OBS + GOAL],
            label: false,
        },
        policy_version: 1,
        classifier_version: 0,
        env_steps: STEPS as u64,
        run_digest: 0,
        schedule_slot: None,
    })
}

/// What the peer measured (its one line of stdout, as JSON).
#[derive(Debug, Serialize, Deserialize)]
pub struct PeerReport {
    /// Episodes received, decoded and validated.
    pub episodes: u64,
    /// Their transitions.
    pub transitions: u64,
    /// Seconds from the first episode to the last.
    pub seconds: f64,
}

/// Latency percentiles, milliseconds.
#[derive(Debug, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Broadcasts measured.
    pub n: usize,
}

/// The printed figures.
#[derive(Debug, Serialize)]
pub struct TransportReport {
    /// Transitions per second that reached the peer, decoded and validated.
    pub transitions_per_s: f64,
    /// Episodes (200 door steps each) per second that reached the peer.
    pub episodes_per_s: f64,
    /// Episodes published and received (episodes block under congestion: they must match).
    pub episodes_sent: u64,
    /// Episodes the peer received.
    pub episodes_received: u64,
    /// Bytes of one episode message.
    pub episode_bytes: usize,
    /// Bytes of one policy weights message.
    pub weight_bytes: usize,
    /// Publish → decoded into a policy on the peer → acknowledgement back, milliseconds.
    pub weight_broadcast_ms: Percentiles,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// A failure of the benchmark, named as the actor `transport bench`.
fn failed(problem: impl std::fmt::Display) -> RuntimeError {
    RuntimeError::actor("transport bench")(problem)
}

/// Waits for the peer's hello whose `actors` is `value` (0: it is connected; a version: it
/// has decoded those weights).
async fn hello_of(acks: &Inbox, value: u64) -> Result<(), RuntimeError> {
    loop {
        if let Message::Hello(h) = acks.recv().await?.message
            && u64::from(h.actors) == value
        {
            return Ok(());
        }
    }
}

/// Measures `seconds` of episode throughput, then the broadcasts, against a peer process
/// started as `peer_command` (`garla bench transport-peer`; `--connect ENDPOINT` is added).
pub async fn measure(
    seconds: f64,
    mut peer_command: Command,
) -> Result<TransportReport, RuntimeError> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map_err(RuntimeError::io("127.0.0.1:0"))?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let config = TransportConfig {
        mode: SessionMode::Router,
        listen: vec![endpoint.clone()],
        connect: vec![],
        ..Default::default()
    };
    let transport = Transport::open(&config, RUN, "bench-router").await?;
    let drops = Arc::new(DropCounter::new());
    let acks = transport
        .subscribe(MessageKind::Hello, expectation(), drops, None)
        .await?;
    let td3 = Td3::new(Td3Config::default(), OBS + GOAL, ACTION, &Device::flex())?;
    let weights = td3.export_policy()?;
    let mut peer = PeerProcess(
        peer_command
            .args(["--connect", &endpoint])
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| failed(format!("cannot start the peer process: {e}")))?,
    );
    let ready = tokio::time::timeout(Duration::from_secs(30), hello_of(&acks, 0)).await;
    ready.map_err(|_| failed("the peer process did not connect within 30 s"))??;

    let message = episode();
    let episode_bytes = transport.envelope(&message)?.len();
    let start = Instant::now();
    let mut sent = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        transport.publish(&message).await?;
        sent += 1;
    }
    let control = |command| Message::Control(Control { command });
    // Marks the end of the episodes (control messages are ordered after them).
    transport
        .publish(&control(ControlCommand::Checkpoint))
        .await?;

    let mut times = Vec::with_capacity(BROADCASTS);
    let weights_message = |version| {
        Message::PolicyWeights(PolicyWeights {
            incarnation: 0,
            version,
            bytes: weights.clone(),
        })
    };
    let weight_bytes = transport.envelope(&weights_message(1))?.len();
    for version in 1..=BROADCASTS as u64 {
        let t = Instant::now();
        let mut sends = 0;
        // A broadcast lost behind the episode flood is sent again, as the learner's next
        // publication replaces a lost one in a run; the latency counts from the first send.
        loop {
            transport.publish(&weights_message(version)).await?;
            sends += 1;
            match tokio::time::timeout(RESEND_AFTER, hello_of(&acks, version)).await {
                Ok(acked) => break acked?,
                Err(_) if t.elapsed() < ACK_TIMEOUT => continue,
                Err(_) => {
                    return Err(failed(format!(
                        "no acknowledgement of weights v{version} within {} s ({sends} sends)",
                        ACK_TIMEOUT.as_secs()
                    )));
                }
            }
        }
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    transport.publish(&control(ControlCommand::Stop)).await?;
    let stdout = peer
        .0
        .stdout
        .take()
        .ok_or_else(|| failed("the peer has no stdout"))?;
    let line = tokio::task::spawn_blocking(move || {
        let mut line = String::new();
        std::io::BufReader::new(stdout)
            .read_line(&mut line)
            .map(|_| line)
    })
    .await
    .map_err(failed)?
    .map_err(RuntimeError::io("the peer's stdout"))?;
    let _ = peer.0.wait();
    let got: PeerReport = serde_json::from_str(line.trim())
        .map_err(|_| failed(format!("the peer printed no report: {line:?}")))?;
    times.sort_by(f64::total_cmp);
    Ok(TransportReport {
        transitions_per_s: got.transitions as f64 / got.seconds,
        episodes_per_s: got.episodes as f64 / got.seconds,
        episodes_sent: sent,
        episodes_received: got.episodes,
        episode_bytes,
        weight_bytes,
        weight_broadcast_ms: Percentiles {
            p50: percentile(&times, 0.5),
            p99: percentile(&times, 0.99),
            n: times.len(),
        },
    })
}

/// The peer process: receives, decodes and acknowledges until a stop; what it received.
pub async fn peer(connect: String) -> Result<PeerReport, RuntimeError> {
    let config = TransportConfig {
        mode: SessionMode::Client,
        listen: vec![],
        connect: vec![connect],
        ..Default::default()
    };
    let transport = Arc::new(Transport::open(&config, RUN, "bench-peer").await?);
    let drops = Arc::new(DropCounter::new());
    let subscribe = |kind| transport.subscribe(kind, expectation(), drops.clone(), None);
    let episodes = subscribe(MessageKind::EpisodeReport).await?;
    let policies = subscribe(MessageKind::PolicyWeights).await?;
    let control = subscribe(MessageKind::Control).await?;
    let hello = |actors| {
        Message::Hello(Hello {
            role: Role::Rollout,
            actors,
            fingerprint: bench_fingerprint(),
            incarnation: 0,
        })
    };
    let announcer = {
        let transport = Arc::clone(&transport);
        tokio::spawn(async move {
            let mut interval = tokio::time::interval(Duration::from_millis(100));
            loop {
                interval.tick().await;
                let _ = transport.publish(&hello(0)).await;
            }
        })
    };
    let device = Device::flex();
    let (mut count, mut transitions) = (0u64, 0u64);
    let mut first: Option<Instant> = None;
    let mut last = Instant::now();
    loop {
        tokio::select! {
            got = episodes.recv() => {
                if let Message::EpisodeReport(r) = got?.message {
                    announcer.abort();
                    first.get_or_insert_with(Instant::now);
                    last = Instant::now();
                    count += 1;
                    transitions += r.episode.len() as u64;
                }
            }
            got = policies.recv() => {
                if let Message::PolicyWeights(w) = got?.message {
                    let policy = Policy::from_bytes(&w.bytes, &device)?;
                    transport.publish(&hello(policy.version().max(w.version) as u32)).await?;
                }
            }
            got = control.recv() => {
                if let Message::Control(c) = got?.message
                    && c.command == ControlCommand::Stop
                {
                    break;
                }
            }
        }
    }
    let seconds = first.map_or(0.0, |f| last.duration_since(f).as_secs_f64());
    Ok(PeerReport {
        episodes: count,
        transitions,
        seconds: seconds.max(1e-9),
    })
}

/// The fingerprint the benchmark's hellos carry (no task, no candidates).
fn bench_fingerprint() -> garla_protocol::RunFingerprint {
    garla_protocol::RunFingerprint {
        task: "bench".into(),
        candidates: 0,
        candidates_digest: 0,
    }
}
