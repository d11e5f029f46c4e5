//! A real HTTP client scrapes `/metrics` and a real Prometheus text parser reads it.

use garla_actors::{Metrics, serve_metrics};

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
