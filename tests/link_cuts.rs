//! Episodes survive a link that keeps dropping (issue 28, item 3): a TCP proxy between an
//! actor process and the learner cuts every connection through it every few seconds, after
//! a second in which it discards what it reads both ways (what a link that dies does to the
//! bytes in flight: without it, a cut between two episodes loses nothing). Every
//! episode the actor played is in `episodes.csv` exactly once (stored once, however many
//! copies were sent), no episode is left without a receipt, and no Pause outlives the
//! learner's order by anything like the Pause lease.

mod common;

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::{actor_process_at, free_port, learner_process, scrape, small_switch_config, wait_for};

/// How often the proxy cuts every connection through it.
const CUT_EVERY: Duration = Duration::from_secs(5);

/// How long before each cut the proxy discards what it reads.
const STALL: Duration = Duration::from_secs(1);

/// How long the actor plays through the cuts.
const CUTTING_FOR: Duration = Duration::from_secs(45);

/// A TCP proxy from a loopback port to `upstream` whose connections can all be cut at once.
struct CuttingProxy {
    port: u16,
    open: Arc<Mutex<Vec<TcpStream>>>,
    connections: Arc<AtomicU64>,
    /// While set, the pumps read and discard instead of forwarding.
    stalled: Arc<AtomicBool>,
}

impl CuttingProxy {
    fn start(upstream: u16) -> CuttingProxy {
        let listener = TcpListener::bind("127.0.0.1:0").expect("bind the proxy");
        let port = listener.local_addr().unwrap().port();
        let open: Arc<Mutex<Vec<TcpStream>>> = Arc::default();
        let connections = Arc::new(AtomicU64::new(0));
        let stalled = Arc::new(AtomicBool::new(false));
        let (book, count, stall) = (
            Arc::clone(&open),
            Arc::clone(&connections),
            Arc::clone(&stalled),
        );
        std::thread::spawn(move || {
            for client in listener.incoming() {
                let Ok(client) = client else { continue };
                let Ok(server) = TcpStream::connect(("127.0.0.1", upstream)) else {
                    continue;
                };
                count.fetch_add(1, Ordering::Relaxed);
                let mut book = book.lock().unwrap();
                book.push(client.try_clone().unwrap());
                book.push(server.try_clone().unwrap());
                pump(
                    client.try_clone().unwrap(),
                    server.try_clone().unwrap(),
                    Arc::clone(&stall),
                );
                pump(server, client, Arc::clone(&stall));
            }
        });
        CuttingProxy {
            port,
            open,
            connections,
            stalled,
        }
    }

    /// Discards what passes for [`STALL`], then closes every connection through the proxy
    /// (both of its sockets); returns how many sockets were open.
    fn cut(&self) -> usize {
        self.stalled.store(true, Ordering::Relaxed);
        std::thread::sleep(STALL);
        let mut open = self.open.lock().unwrap();
        self.stalled.store(false, Ordering::Relaxed);
        for stream in open.iter() {
            let _ = stream.shutdown(Shutdown::Both);
        }
        let n = open.len();
        open.clear();
        n
    }
}

/// Copies `from` into `to` on a thread until either side closes; while `stalled`, reads and
/// discards.
fn pump(mut from: TcpStream, mut to: TcpStream, stalled: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        let mut buf = vec![0u8; 64 * 1024];
        loop {
            match from.read(&mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) if stalled.load(Ordering::Relaxed) => {}
                Ok(n) => {
                    if to.write_all(&buf[..n]).is_err() {
                        break;
                    }
                }
            }
        }
        let _ = to.shutdown(Shutdown::Both);
        let _ = from.shutdown(Shutdown::Both);
    });
}

fn value(metrics: &BTreeMap<String, f64>, key: &str) -> f64 {
    metrics.get(key).copied().unwrap_or(0.0)
}

fn episodes(metrics: &BTreeMap<String, f64>) -> f64 {
    value(metrics, "garla_episodes_total{result=\"success\"}")
        + value(metrics, "garla_episodes_total{result=\"failure\"}")
}

fn summed(metrics: &BTreeMap<String, f64>, name: &str) -> f64 {
    let prefix = format!("{name}{{");
    metrics
        .iter()
        .filter(|(k, _)| *k == name || k.starts_with(&prefix))
        .map(|(_, v)| v)
        .sum()
}

/// The actor's closing "episode delivery" line, as numbers by name.
#[derive(Debug)]
struct Delivery {
    sent: u64,
    stored: u64,
    duplicate: u64,
    refused: u64,
    closed: u64,
    unacknowledged: u64,
    resent: u64,
}

fn delivery_line(log: &str) -> Delivery {
    let line = log
        .lines()
        .find(|l| l.contains("episode delivery: sent"))
        .unwrap_or_else(|| panic!("no episode delivery line in the actor's log:\n{log}"));
    let after = |label: &str| -> u64 {
        let start = line
            .find(label)
            .unwrap_or_else(|| panic!("{label} in {line}"));
        let rest = &line[start + label.len()..];
        rest.trim_start()
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|d| d.parse().ok())
            .unwrap_or_else(|| panic!("a number after {label} in {line}"))
    };
    Delivery {
        sent: after("sent"),
        stored: after("stored"),
        duplicate: after("duplicate"),
        refused: after("refused"),
        closed: after("after the close"),
        unacknowledged: after("unacknowledged"),
        resent: after("resent copies"),
    }
}

fn rows_from(run_dir: &Path, sender: &str) -> usize {
    std::fs::read_to_string(run_dir.join("episodes.csv"))
        .expect("episodes.csv")
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some(sender))
        .count()
}

#[test]
fn every_episode_is_stored_once_through_a_link_cut_every_few_seconds() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, "link-cuts");
    let run_dir = dir.join("run");
    let port = free_port();
    let learner_metrics = format!("127.0.0.1:{}", free_port());
    let mut learner = learner_process(
        &config,
        port,
        &learner_metrics,
        &["--run-dir", run_dir.to_str().unwrap()],
        &dir.join("learner.log"),
    );
    wait_for("the learner's /metrics", Duration::from_secs(90), || {
        scrape(&learner_metrics)
    });
    let proxy = CuttingProxy::start(port);
    let (mut actor, actor_metrics) = actor_process_at(
        &config,
        &format!("tcp/127.0.0.1:{}", proxy.port),
        "cut",
        dir,
    );
    wait_for(
        "the actor's first episodes",
        Duration::from_secs(120),
        || scrape(&actor_metrics).and_then(|(m, _)| (episodes(&m) >= 2.0).then_some(())),
    );

    // Cut every few seconds; meanwhile watch for a Pause the learner no longer orders.
    let cutting = Arc::new(AtomicBool::new(true));
    let cuts = Arc::new(AtomicU64::new(0));
    let cutter = {
        let (cutting, cuts, proxy) = (Arc::clone(&cutting), Arc::clone(&cuts), proxy);
        std::thread::spawn(move || {
            while cutting.load(Ordering::Relaxed) {
                std::thread::sleep(CUT_EVERY - STALL);
                if proxy.cut() > 0 {
                    cuts.fetch_add(1, Ordering::Relaxed);
                }
            }
            proxy
        })
    };
    let started = Instant::now();
    let mut orphan_pause_since: Option<Instant> = None;
    let mut longest_orphan_pause = Duration::ZERO;
    let mut paused_samples = 0u32;
    while started.elapsed() < CUTTING_FOR {
        let (Some((learner_now, _)), Some((actor_now, _))) =
            (scrape(&learner_metrics), scrape(&actor_metrics))
        else {
            panic!("a process stopped answering /metrics:\n{}", actor.log());
        };
        let ordered = value(&learner_now, "garla_pause_ordered") > 0.0;
        let held = value(&actor_now, "garla_rollouts_paused") > 0.0;
        paused_samples += u32::from(held);
        if held && !ordered {
            let since = *orphan_pause_since.get_or_insert_with(Instant::now);
            longest_orphan_pause = longest_orphan_pause.max(since.elapsed());
        } else {
            orphan_pause_since = None;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    cutting.store(false, Ordering::Relaxed);
    let proxy = cutter.join().unwrap();
    let cuts = cuts.load(Ordering::Relaxed);
    let (actor_seen, _) = scrape(&actor_metrics).expect("the actor answers");
    let reopened = summed(&actor_seen, "garla_transports_closed_total");
    eprintln!(
        "{cuts} cuts, {} connections through the proxy, {reopened} transport closes seen by \
         the actor, {paused_samples} samples paused, longest pause not ordered by the \
         learner {longest_orphan_pause:?}",
        proxy.connections.load(Ordering::Relaxed)
    );
    assert!(cuts >= 5, "only {cuts} cuts hit a live connection");
    assert!(reopened >= 3.0, "the actor saw {reopened} transport closes");

    // The actor stops (Ctrl-C) while the learner is up, so every receipt can come.
    let pid = actor.child.id().to_string();
    let interrupted = std::process::Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap();
    assert!(interrupted.success());
    actor
        .wait_exit(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("the actor did not stop:\n{}", actor.log()));
    let delivery = delivery_line(&actor.log());
    eprintln!("{delivery:?}");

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
    let status = learner
        .wait_exit(Duration::from_secs(60))
        .unwrap_or_else(|| panic!("the learner did not stop:\n{}", learner.log()));
    assert!(status.success(), "{}", learner.log());

    let rows = rows_from(&run_dir, "cut") as u64;
    assert_eq!(
        delivery.unacknowledged,
        0,
        "every episode got its receipt: {delivery:?}\n{}",
        actor.log()
    );
    assert_eq!(delivery.refused + delivery.closed, 0, "{delivery:?}");
    assert_eq!(
        delivery.sent,
        delivery.stored + delivery.duplicate,
        "every episode played is in the replay: {delivery:?}"
    );
    assert_eq!(
        rows,
        delivery.stored + delivery.duplicate,
        "every episode the actor played is in episodes.csv exactly once: {delivery:?}"
    );
    assert!(
        delivery.resent > 0,
        "the cuts cost no episode a resend, so this test tested nothing: {delivery:?}"
    );
    // A Resume lost in a cut used to hold the actor until the 10 s lease; now the replay
    // repeats its pause state every 2 s, and a cut's outage adds a few seconds at most.
    assert!(
        longest_orphan_pause < Duration::from_secs(7),
        "the actor held a Pause the learner had lifted for {longest_orphan_pause:?}"
    );
}
