//! A real HTTP client scrapes `/metrics` and a real Prometheus text parser reads it.

use garla_actors::{Metrics, ScrapeGuard, ScrapeLimits, serve_metrics, serve_metrics_with};
use std::net::TcpStream;
use std::time::{Duration, Instant};

const COUNTERS: [&str; 6] = [
    "garla_env_steps_total",
    "garla_episodes_total",
    "garla_learner_updates_total",
    "garla_classifier_trainings_total",
    "garla_messages_dropped_total",
    "garla_actor_restarts_total",
];
const GAUGES: [&str; 8] = [
    "garla_success_rate",
    "garla_replay_transitions",
    "garla_critic_loss",
    "garla_actor_loss",
    "garla_policy_version",
    "garla_policy_staleness_versions",
    "garla_grasp_weight_mean",
    "garla_connected_actors",
];

fn scrape(url: &str) -> prometheus_parse::Scrape {
    let body = ureq::get(url)
        .call()
        .expect("the endpoint answers")
        .into_body()
        .read_to_string()
        .unwrap();
    prometheus_parse::Scrape::parse(body.lines().map(|l| Ok(l.to_string())))
        .expect("valid Prometheus text")
}

/// Sum of every sample of `name` (over its labels), and whether it was present.
fn total(scrape: &prometheus_parse::Scrape, name: &str) -> Option<f64> {
    let values: Vec<f64> = scrape
        .samples
        .iter()
        .filter(|s| s.metric == name)
        .map(|s| match s.value {
            prometheus_parse::Value::Counter(v)
            | prometheus_parse::Value::Gauge(v)
            | prometheus_parse::Value::Untyped(v) => v,
            _ => f64::NAN,
        })
        .collect();
    (!values.is_empty()).then(|| values.iter().sum())
}

#[test]
fn metrics_are_served_parsed_and_counters_never_decrease() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let metrics = Metrics::new();
    let server = runtime
        .block_on(serve_metrics("127.0.0.1:0", metrics.clone()))
        .unwrap();
    let url = format!("http://{}/metrics", server.local_addr());

    metrics.record_drop("decode");
    let first = scrape(&url);
    for name in COUNTERS.iter().chain(&GAUGES) {
        assert!(
            total(&first, name).is_some(),
            "{name} missing from /metrics"
        );
    }
    for name in COUNTERS {
        assert!(
            matches!(
                first
                    .samples
                    .iter()
                    .find(|s| s.metric == name)
                    .map(|s| &s.value),
                Some(prometheus_parse::Value::Counter(_))
            ),
            "{name} must be a counter"
        );
    }

    metrics.policy_version.set(3);
    metrics.record_episode(true, 50, 2);
    metrics.record_episode(false, 200, 3);
    metrics.learner_updates.inc_by(10);
    metrics.record_drop("schema");
    let second = scrape(&url);
    for name in COUNTERS {
        let (a, b) = (total(&first, name).unwrap(), total(&second, name).unwrap());
        assert!(b >= a, "{name} decreased from {a} to {b}");
    }
    assert_eq!(total(&second, "garla_env_steps_total"), Some(250.0));
    assert_eq!(total(&second, "garla_episodes_total"), Some(2.0));
    assert_eq!(total(&second, "garla_messages_dropped_total"), Some(2.0));
    assert_eq!(total(&second, "garla_success_rate"), Some(0.5));
    assert_eq!(total(&second, "garla_policy_staleness_versions"), Some(0.0));

    // Anything but GET /metrics is a 404, and the server keeps serving.
    let err = ureq::get(&format!("http://{}/other", server.local_addr()))
        .call()
        .unwrap_err();
    assert!(matches!(err, ureq::Error::StatusCode(404)), "{err}");
    assert!(total(&scrape(&url), "garla_env_steps_total").is_some());
    drop(server);
}

#[test]
fn a_port_in_use_is_a_clear_error() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let taken = runtime
        .block_on(serve_metrics("127.0.0.1:0", Metrics::new()))
        .unwrap();
    let addr = taken.local_addr().to_string();
    let err = runtime
        .block_on(serve_metrics(&addr, Metrics::new()))
        .unwrap_err();
    assert!(
        err.to_string().contains(&addr) && err.to_string().contains("pick a free port"),
        "{err}"
    );
}

#[test]
fn every_known_drop_reason_is_at_zero_from_the_first_scrape() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let server = runtime
        .block_on(serve_metrics("127.0.0.1:0", Metrics::new()))
        .unwrap();
    let first = scrape(&format!("http://{}/metrics", server.local_addr()));
    let reasons: Vec<&str> = garla_protocol::DropReason::LABELS
        .into_iter()
        .chain(garla_actors::LOCAL_DROP_REASONS)
        .collect();
    for reason in reasons {
        let sample = first
            .samples
            .iter()
            .find(|s| {
                s.metric == "garla_messages_dropped_total" && s.labels.get("reason") == Some(reason)
            })
            .unwrap_or_else(|| panic!("reason {reason} missing before its first drop"));
        assert!(matches!(sample.value, prometheus_parse::Value::Counter(v) if v == 0.0));
    }
}

#[test]
fn idle_connections_beyond_the_cap_are_closed_and_scrapes_still_answer() {
    use std::io::Read;
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let metrics = Metrics::new();
    let limits = ScrapeLimits {
        max_connections: 8,
        header_read_timeout: Duration::from_secs(1),
        connection_lifetime: Duration::from_secs(30),
    };
    let server = runtime
        .block_on(serve_metrics_with(
            "127.0.0.1:0",
            metrics.clone(),
            limits,
            ScrapeGuard::open(),
        ))
        .unwrap();
    let addr = server.local_addr();
    // 40 clients connect and never send a byte.
    let mut idle: Vec<TcpStream> = (0..40).map(|_| TcpStream::connect(addr).unwrap()).collect();
    // Those past the cap are closed by the server at once: a read sees end of stream.
    let mut closed = 0;
    for stream in idle.iter_mut().skip(8) {
        stream
            .set_read_timeout(Some(Duration::from_secs(5)))
            .unwrap();
        let mut byte = [0u8; 1];
        if matches!(stream.read(&mut byte), Ok(0)) {
            closed += 1;
        }
    }
    assert_eq!(closed, 32, "every connection past the cap of 8 is closed");
    assert_eq!(metrics.scrape_connections_refused.get(), 32);
    // The 8 held ones time out after the header deadline, and a scrape gets through.
    let started = Instant::now();
    let url = format!("http://{addr}/metrics");
    loop {
        match ureq::get(&url).call() {
            Ok(_) => break,
            Err(_) if started.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(100))
            }
            Err(e) => panic!("no answer 10 s after the idle clients connected: {e}"),
        }
    }
    drop(idle);
}
