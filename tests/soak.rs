//! Soak: the main job's embedded run (`garla train` on the eased switch, two rollout actors)
//! with its replay buffer made small enough to fill during warm-up, its resident memory
//! sampled from /proc while it trains. After warm-up (the replay full, then one more warm-up
//! period) the memory must not grow by more than 5 %: what the run keeps (replay, classifier
//! data set, metrics, logs) is bounded, and nothing leaks per episode, message or checkpoint.
//!
//! CI runs a short version (150 s, longer if warm-up ends late). The long one (docs/benchmarks.md):
//!
//! ```sh
//! GARLA_SOAK_SECONDS=3600 GARLA_SOAK_SAMPLE_SECONDS=10 GARLA_SOAK_CSV=runs/soak.csv \
//!   cargo test --workspace --test soak -- --nocapture
//! ```
//!
//! `GARLA_SOAK_BIN` runs another build of `garla` (a copy, so that a rebuild during the hour
//! cannot replace the running binary).

mod common;

use std::io::Write;
use std::time::{Duration, Instant};

use common::{Child, free_port, scrape, set_key, shipped_config};

/// The allowed growth of resident memory after warm-up.
const MAX_GROWTH: f64 = 0.05;
/// Samples after warm-up the comparison needs (a quarter of them on each side).
const MIN_SAMPLES_AFTER_WARM_UP: usize = 40;
/// Replay rows of the soak run: full after about a minute of the eased switch on 2 cores.
const REPLAY_CAPACITY: i64 = 20_000;

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|e| panic!("{name}={v:?} is not a whole number of seconds: {e}")),
        Err(_) => default,
    }
}

/// Resident set size of `pid` in KiB (VmRSS of /proc/PID/status).
fn rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// One memory sample.
struct Sample {
    seconds: f64,
    rss_kib: u64,
    replay: f64,
    episodes: f64,
}

/// The soak config: the main job's, with a small replay, no episode limit and a checkpoint
/// every 2,000 updates (so checkpoints are part of what is soaked).
fn soak_config(dir: &std::path::Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(shipped_config("switch-eased")).expect("main job config");
    let mut value: toml::Table = toml::from_str(&text).expect("toml");
    use toml::Value::{Integer, String as Str};
    let keys: [(&[&str], toml::Value); 6] = [
        (&["base"], Str(shipped_config("switch"))),
        (
            &["grasps", "cache_dir"],
            Str(dir.join("cache").display().to_string()),
        ),
        (&["learner", "replay", "capacity"], Integer(REPLAY_CAPACITY)),
        (&["run", "id"], Str("soak".into())),
        (&["run", "episodes"], Integer(0)),
        (&["run", "checkpoint_every_updates"], Integer(2_000)),
    ];
    for (key, v) in keys {
        set_key(&mut value, key, v);
    }
    let path = dir.join("config.toml");
    std::fs::write(&path, toml::to_string(&value).expect("toml")).expect("write");
    path
}

#[test]
fn an_embedded_run_does_not_grow_in_memory_after_warm_up() {
    let seconds = env_u64("GARLA_SOAK_SECONDS", 150);
    let period = Duration::from_secs(env_u64("GARLA_SOAK_SAMPLE_SECONDS", 2));
    let warm_up = Duration::from_secs(env_u64("GARLA_SOAK_WARM_UP_SECONDS", 30));
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = soak_config(dir);
    let addr = format!("127.0.0.1:{}", free_port());
    let run_dir = dir.join("run");
    let args = [
        "train",
        "--config",
        config.to_str().unwrap(),
        "--metrics",
        &addr,
        "--run-dir",
        run_dir.to_str().unwrap(),
        "--no-progress",
    ];
    let mut run = match std::env::var("GARLA_SOAK_BIN") {
        Ok(bin) => Child::spawn_binary(&bin, &args, dir.join("train.log")),
        Err(_) => Child::spawn(&args, dir.join("train.log")),
    };
    let pid = run.child.id();
    let mut csv = std::env::var("GARLA_SOAK_CSV").ok().map(|path| {
        let mut f = std::fs::File::create(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        writeln!(f, "seconds,rss_kib,replay_transitions,episodes").unwrap();
        f
    });

    let start = Instant::now();
    let mut samples: Vec<Sample> = Vec::new();
    let mut full_at: Option<Duration> = None;
    let mut warm_index: Option<usize> = None;
    let mut next = start;
    loop {
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        assert!(
            run.child.try_wait().unwrap().is_none(),
            "the run ended during the soak:\n{}",
            run.log()
        );
        let rss = rss_kib(pid).expect("VmRSS of the run");
        let (replay, episodes) = match scrape(&addr) {
            Some((m, _)) => (
                m["garla_replay_transitions"],
                m["garla_episodes_total{result=\"failure\"}"]
                    + m["garla_episodes_total{result=\"success\"}"],
            ),
            None => (f64::NAN, f64::NAN),
        };
        let now = start.elapsed();
        let sample = Sample {
            seconds: now.as_secs_f64(),
            rss_kib: rss,
            replay,
            episodes,
        };
        if let Some(f) = csv.as_mut() {
            writeln!(
                f,
                "{:.1},{},{},{}",
                sample.seconds, sample.rss_kib, sample.replay, sample.episodes
            )
            .unwrap();
        }
        samples.push(sample);
        if full_at.is_none() && replay >= REPLAY_CAPACITY as f64 - 400.0 {
            full_at = Some(now);
        }
        if warm_index.is_none() && full_at.is_some_and(|t| now >= t + warm_up) {
            warm_index = Some(samples.len() - 1);
        }
        // At least `seconds`, and at least 40 samples after warm-up (a slow machine fills the
        // replay later), but never more than 5 minutes past `seconds`.
        let after_warm = warm_index.map_or(0, |w| samples.len() - w);
        if now >= Duration::from_secs(seconds)
            && (after_warm >= MIN_SAMPLES_AFTER_WARM_UP
                || now >= Duration::from_secs(seconds + 300))
        {
            break;
        }
        assert!(
            full_at.is_some() || now < Duration::from_secs(600),
            "the replay ({REPLAY_CAPACITY} rows) is not full after 10 minutes: {replay}"
        );
    }
    run.kill();

    let warm = warm_index.unwrap_or_else(|| {
        panic!(
            "the soak of {seconds} s ended before warm-up did (replay full at {full_at:?}, then \
             {warm_up:?}): give it more GARLA_SOAK_SECONDS"
        )
    });
    let after = &samples[warm..];
    assert!(
        after.len() >= MIN_SAMPLES_AFTER_WARM_UP,
        "only {} samples after warm-up: give the soak more GARLA_SOAK_SECONDS",
        after.len()
    );
    // The level after warm-up and at the end: the medians of the first and the last quarter of
    // the samples after warm-up (a checkpoint briefly raises one or two, and glibc gives
    // memory back in steps of a few MiB).
    let median = |s: &[Sample]| {
        let mut v: Vec<u64> = s.iter().map(|s| s.rss_kib).collect();
        v.sort_unstable();
        v[v.len() / 2] as f64
    };
    let quarter = after.len() / 4;
    let baseline = median(&after[..quarter]);
    let end = median(&after[after.len() - quarter..]);
    let peak = after.iter().map(|s| s.rss_kib).max().unwrap() as f64;
    let growth = end / baseline - 1.0;
    let first = &after[0];
    let last = after.last().unwrap();
    eprintln!(
        "soak: {:.0} s, replay full at {:.0} s, warm at {:.0} s; RSS after warm-up (median of the first quarter) \
         {:.1} MiB, at the end (of the last quarter) {:.1} MiB (growth {:+.2} %), peak {:.1} MiB; episodes {} -> {}",
        last.seconds,
        full_at.unwrap().as_secs_f64(),
        first.seconds,
        baseline / 1024.0,
        end / 1024.0,
        100.0 * growth,
        peak / 1024.0,
        first.episodes,
        last.episodes,
    );
    assert!(
        last.episodes > first.episodes,
        "the run kept training after warm-up: {} -> {}",
        first.episodes,
        last.episodes
    );
    assert!(
        growth < MAX_GROWTH,
        "resident memory grew {:.2} % after warm-up ({:.1} -> {:.1} MiB), more than {} %",
        100.0 * growth,
        baseline / 1024.0,
        end / 1024.0,
        100.0 * MAX_GROWTH
    );
}
