//! `garla bench transport` and its hidden peer `garla bench transport-peer`
//! ([`garla_actors::transport::bench`]): episode throughput and policy-broadcast latency
//! between two processes over zenoh on loopback.

use anyhow::Context;
use garla_actors::transport::bench;

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the tokio runtime")
}

/// Measures for `seconds` against a peer process of this binary and prints the figures.
pub fn run(seconds: f64, json: bool) -> anyhow::Result<()> {
    let mut peer = std::process::Command::new(std::env::current_exe()?);
    peer.args(["bench", "transport-peer"]);
    let report = runtime()?.block_on(bench::measure(seconds, peer))?;
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "episodes {:.0}/s = {:.0} transitions/s ({} sent, {} received, {} bytes each)\n\
             policy broadcast ({} bytes): p50 {:.2} ms, p99 {:.2} ms over {}",
            report.episodes_per_s,
            report.transitions_per_s,
            report.episodes_sent,
            report.episodes_received,
            report.episode_bytes,
            report.weight_bytes,
            report.weight_broadcast_ms.p50,
            report.weight_broadcast_ms.p99,
            report.weight_broadcast_ms.n
        );
    }
    Ok(())
}

/// The peer: receives until the benchmark's stop, then prints what it got as one JSON line.
pub fn peer(connect: String) -> anyhow::Result<()> {
    let report = runtime()?.block_on(bench::peer(connect))?;
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}
