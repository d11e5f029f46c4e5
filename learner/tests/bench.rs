//! Learner throughput at the door's sizes; run with
//! `cargo test --release -p garla-learner --test bench -- --ignored --nocapture`
//! (`GARLA_BURN_BACKEND=ndarray`, `RAYON_NUM_THREADS=1` select variants;
//! `GARLA_BENCH_SECONDS` the duration, default 10).

#[test]
#[ignore = "benchmark: runs for GARLA_BENCH_SECONDS (default 10 s)"]
fn td3_updates_per_second_door() {
    let seconds = std::env::var("GARLA_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10.0);
    let report = garla_learner::bench_updates(256, seconds, 36, 6);
    println!("{}", serde_json::to_string(&report).expect("serialisable"));
    assert!(report.updates_per_s > 0.0);
}
