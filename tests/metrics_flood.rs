//! 1,100 clients that connect to a training run's `/metrics` and never send a request (what
//! exhausts a naive endpoint's file descriptors): the run keeps training, the endpoint closes
//! the connections past its cap at once and the held ones at their header deadline, and a
//! real scrape answers within seconds, counting the refusals.

mod common;

use std::net::TcpStream;
use std::time::{Duration, Instant};

use common::{Child, free_port, scrape, small_switch_config, wait_for};

const IDLE_CLIENTS: usize = 1_100;

fn episodes(addr: &str) -> Option<f64> {
    let (m, _) = scrape(addr)?;
    Some(
        m["garla_episodes_total{result=\"failure\"}"]
            + m["garla_episodes_total{result=\"success\"}"],
    )
}

#[test]
fn idle_connections_to_metrics_leave_the_run_training_and_the_endpoint_answering() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, "flood-test");
    let addr = format!("127.0.0.1:{}", free_port());
    let mut run = Child::spawn(
        &[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--actors",
            "1",
            "--metrics",
            &addr,
            "--run-dir",
            dir.join("run").to_str().unwrap(),
            "--no-progress",
        ],
        dir.join("train.log"),
    );
    let before = wait_for("the run to play episodes", Duration::from_secs(120), || {
        episodes(&addr).filter(|&e| e >= 1.0)
    });

    let idle: Vec<TcpStream> = (0..IDLE_CLIENTS)
        .map(|i| {
            TcpStream::connect(&addr)
                .unwrap_or_else(|e| panic!("connection {i} of {IDLE_CLIENTS}: {e}"))
        })
        .collect();
    let flooded = Instant::now();
    // A scrape gets through while every idle client still holds its socket.
    let (m, _) = wait_for(
        "a scrape to answer beside the idle clients",
        Duration::from_secs(20),
        || scrape(&addr),
    );
    let waited = flooded.elapsed();
    // Past the cap of 64 every connection is closed at once; only a held connection that
    // reached its 5 s header deadline frees a slot, so a loaded machine that takes w seconds
    // to drain the backlog may seat 64 more per 5 s of w.
    let rounds = 1 + (waited.as_secs_f64() / 5.0).floor() as usize;
    let held_at_most = 64 * rounds;
    assert!(
        m["garla_scrape_connections_refused_total"]
            >= IDLE_CLIENTS.saturating_sub(held_at_most) as f64,
        "the endpoint closes what is past its cap of 64 ({held_at_most} seats in {waited:?}): {}",
        m["garla_scrape_connections_refused_total"]
    );
    // Training went on: more episodes, and the process is alive.
    wait_for(
        "more episodes while the idle clients are connected",
        Duration::from_secs(120),
        || episodes(&addr).filter(|&e| e > before),
    );
    assert!(run.child.try_wait().unwrap().is_none(), "{}", run.log());
    eprintln!("a scrape answered {waited:?} after {IDLE_CLIENTS} idle connections");
    drop(idle);
    run.kill();
}
