//! The monitoring path against a real Prometheus (Debian's `prometheus`, installed by
//! scripts/test-deps.sh): a two-run experiment keeps `prometheus-targets.json` listing its
//! live runs; Prometheus, started with the shipped `cluster/prometheus.yml`, discovers both
//! through it, and its HTTP API returns `garla_episodes_total` of each run with the run's
//! `run`, `agent` and `seed` labels, increasing; when the experiment stops, the file is empty.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{free_port, small_switch_config, wait_for, write_experiment};

/// A Prometheus server on a free loopback port, killed when dropped.
struct Prometheus {
    child: std::process::Child,
    url: String,
}

impl Drop for Prometheus {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts Prometheus with the shipped config copied into `dir` (its `targets/` beside it).
fn start_prometheus(dir: &Path) -> Prometheus {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("cluster/prometheus.yml");
    start_prometheus_with(dir, &std::fs::read_to_string(shipped).unwrap())
}

/// Starts Prometheus with `config` as its prometheus.yml in `dir`.
fn start_prometheus_with(dir: &Path, config: &str) -> Prometheus {
    std::fs::create_dir_all(dir.join("targets")).unwrap();
    std::fs::write(dir.join("prometheus.yml"), config).unwrap();
    let port = free_port();
    let log = std::fs::File::create(dir.join("prometheus.log")).unwrap();
    let child = Command::new("prometheus")
        .arg(format!(
            "--config.file={}",
            dir.join("prometheus.yml").display()
        ))
        .arg(format!(
            "--storage.tsdb.path={}",
            dir.join("data").display()
        ))
        .arg(format!("--web.listen-address=127.0.0.1:{port}"))
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start prometheus ({e}): install it with `bash scripts/test-deps.sh` \
                 (Debian's prometheus package)"
            )
        });
    let server = Prometheus {
        child,
        url: format!("http://127.0.0.1:{port}"),
    };
    wait_for("Prometheus to answer", Duration::from_secs(60), || {
        ureq::get(&format!("{}/-/ready", server.url)).call().ok()
    });
    server
}

/// A `garla experiment`, interrupted (SIGINT: it stops its runs and exits) if the test ends
/// before it does, so that a failed assertion leaves no run training behind.
struct Interrupted(std::process::Child);

impl Interrupted {
    /// Sends SIGINT and waits for the exit (at most 60 s, then SIGKILL).
    fn interrupt(&mut self) -> std::process::ExitStatus {
        // SAFETY: kill(2) on the child this test spawned.
        unsafe {
            libc::kill(self.0.id() as libc::pid_t, libc::SIGINT);
        }
        let deadline = std::time::Instant::now() + Duration::from_secs(60);
        while std::time::Instant::now() < deadline {
            if let Ok(Some(status)) = self.0.try_wait() {
                return status;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.0.kill();
        self.0.wait().unwrap()
    }
}

impl Drop for Interrupted {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            self.interrupt();
        }
    }
}

/// `sum by (run, agent, seed) (garla_episodes_total)` from Prometheus's query API: run name →
/// (agent, seed, episodes).
fn episodes_by_run(url: &str) -> BTreeMap<String, (String, String, f64)> {
    let Ok(mut response) = ureq::get(&format!("{url}/api/v1/query"))
        .query("query", "sum by (run, agent, seed) (garla_episodes_total)")
        .call()
    else {
        return BTreeMap::new();
    };
    let body: serde_json::Value =
        serde_json::from_str(&response.body_mut().read_to_string().unwrap()).unwrap();
    assert_eq!(body["status"], "success", "{body}");
    body["data"]["result"]
        .as_array()
        .unwrap()
        .iter()
        .map(|series| {
            let label = |k: &str| series["metric"][k].as_str().unwrap_or("").to_string();
            let value: f64 = series["value"][1].as_str().unwrap().parse().unwrap();
            (label("run"), (label("agent"), label("seed"), value))
        })
        .collect()
}

/// Every panel query of the shipped Grafana dashboard, its variables set to "All", is valid
/// PromQL to the real server, and each returns series for both runs (but dropped messages,
/// which have none while nothing is dropped).
fn check_dashboard_queries(url: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cluster/grafana/garla.json");
    let dashboard: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let panels = dashboard["panels"].as_array().unwrap();
    assert!(panels.len() >= 7, "{} panels", panels.len());
    for panel in panels {
        let title = panel["title"].as_str().unwrap();
        let expr = panel["targets"][0]["expr"]
            .as_str()
            .unwrap()
            .replace("$experiment", ".*")
            .replace("$agent", ".*");
        let mut response = ureq::get(&format!("{url}/api/v1/query"))
            .query("query", &expr)
            .config()
            .http_status_as_error(false)
            .build()
            .call()
            .unwrap();
        let body: serde_json::Value =
            serde_json::from_str(&response.body_mut().read_to_string().unwrap()).unwrap();
        assert_eq!(body["status"], "success", "panel {title:?}: {expr}: {body}");
        let series = body["data"]["result"].as_array().unwrap().len();
        if !title.starts_with("Dropped") {
            assert!(
                series >= 2,
                "panel {title:?}: {expr} returned {series} series: {body}"
            );
        }
    }
}

#[test]
fn prometheus_discovers_both_live_runs_and_reads_their_labelled_episode_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    small_switch_config(dir, "prom-test");
    // More episodes than the test waits for: it ends the experiment itself.
    let file = write_experiment(
        dir,
        "two.toml",
        "agents = [\"garla\", \"random\"]\nseeds = 1\nepisodes = 100000\nactors = 1\n",
    );
    let out = dir.join("exp");
    let log = std::fs::File::create(dir.join("experiment.log")).unwrap();
    let mut experiment = Interrupted(
        Command::new(env!("CARGO_BIN_EXE_garla"))
            .args(["experiment", "--config", file.to_str().unwrap()])
            .args(["--out", out.to_str().unwrap(), "--jobs", "2"])
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .unwrap(),
    );
    let targets_file = out.join("prometheus-targets.json");
    let read_targets = || -> Vec<serde_json::Value> {
        std::fs::read_to_string(&targets_file)
            .ok()
            .and_then(|t| serde_json::from_str::<Vec<serde_json::Value>>(&t).ok())
            .unwrap_or_default()
    };
    let groups = wait_for(
        "both runs in prometheus-targets.json",
        Duration::from_secs(180),
        || {
            let groups = read_targets();
            (groups.len() == 2).then_some(groups)
        },
    );
    for group in &groups {
        assert_eq!(group["labels"]["experiment"], "exp", "{group}");
        let target = group["targets"][0].as_str().unwrap();
        assert!(target.starts_with("127.0.0.1:"), "{target}");
    }

    let prom_dir = dir.join("prometheus");
    let prometheus = start_prometheus(&prom_dir);
    std::os::unix::fs::symlink(&targets_file, prom_dir.join("targets/exp.json")).unwrap();

    let first = wait_for(
        "Prometheus to scrape both runs",
        Duration::from_secs(90),
        || {
            let runs = episodes_by_run(&prometheus.url);
            (runs.len() == 2).then_some(runs)
        },
    );
    let expected = [("garla-seed0", "garla"), ("random-seed0", "random")];
    let seed = first["garla-seed0"].1.clone();
    assert!(seed.parse::<u64>().is_ok(), "seed label {seed:?}");
    for (run, agent) in expected {
        let (got_agent, got_seed, _) = &first
            .get(run)
            .unwrap_or_else(|| panic!("no series of {run}: {first:?}"));
        assert_eq!(got_agent, agent, "{first:?}");
        assert_eq!(got_seed, &seed, "both agents run the same seed: {first:?}");
    }
    let later = wait_for(
        "both runs' episode counts to rise in Prometheus",
        Duration::from_secs(90),
        || {
            let runs = episodes_by_run(&prometheus.url);
            expected
                .iter()
                .all(|(run, _)| runs.get(*run).is_some_and(|now| now.2 > first[*run].2))
                .then_some(runs)
        },
    );
    eprintln!("episodes first {first:?}, later {later:?}");
    check_dashboard_queries(&prometheus.url);

    let status = experiment.interrupt();
    assert!(
        !status.success(),
        "an interrupted experiment exits non-zero"
    );
    assert!(
        read_targets().is_empty(),
        "no run is live once the experiment stopped: {:?}",
        read_targets()
    );
}

/// `up` of every job Prometheus scrapes: job → 0 or 1.
fn up_by_job(url: &str) -> BTreeMap<String, f64> {
    let Ok(mut response) = ureq::get(&format!("{url}/api/v1/query"))
        .query("query", "up")
        .call()
    else {
        return BTreeMap::new();
    };
    let body: serde_json::Value =
        serde_json::from_str(&response.body_mut().read_to_string().unwrap()).unwrap();
    body["data"]["result"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|series| {
            let job = series["metric"]["job"].as_str().unwrap_or("").to_string();
            (job, series["value"][1].as_str().unwrap().parse().unwrap())
        })
        .collect()
}

/// A run secured by `garla certs` serves /metrics over HTTPS with a login: Prometheus, set
/// up with the job settings `garla certs` writes (prometheus-tls.yml), scrapes it; the same
/// job with a wrong password, and one over plain HTTP, are down; the endpoint counts the
/// refused requests and handshakes.
#[test]
fn prometheus_scrapes_a_secured_run_over_https_with_the_login_garla_certs_made() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let config = small_switch_config(dir, "prom-tls");
    let certs = dir.join("certs");
    let mut text = std::fs::read_to_string(&config).unwrap();
    text += &common::garla_certs(&certs);
    std::fs::write(&config, text).unwrap();

    let port = free_port();
    let metrics = format!("127.0.0.1:{port}");
    // Killed when the test ends, however it ends.
    let _train = common::Child::spawn(
        &[
            "train",
            "--config",
            config.to_str().unwrap(),
            "--episodes",
            "100000",
            "--metrics",
            &metrics,
            // The run folder's name is the series' `run` label.
            "--run-dir",
            dir.join("prom-tls").to_str().unwrap(),
        ],
        dir.join("train.log"),
    );

    // The job as `garla certs` wrote it, indented under a job entry; then the same job with a
    // wrong password, and a plain-HTTP one.
    let job: String = std::fs::read_to_string(certs.join("prometheus-tls.yml"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("    {l}\n"))
        .collect();
    std::fs::write(dir.join("wrong.password"), "guess\n").unwrap();
    let wrong = job.replace(
        &certs.join("scrape.password").display().to_string(),
        &dir.join("wrong.password").display().to_string(),
    );
    let target = format!("    static_configs:\n      - targets: [\"127.0.0.1:{port}\"]\n");
    let prometheus_config = format!(
        "global:\n  scrape_interval: 1s\nscrape_configs:\n\
         \x20 - job_name: secured\n{job}{target}\
         \x20 - job_name: wrong-password\n{wrong}{target}\
         \x20 - job_name: plain\n{target}"
    );
    let prometheus = start_prometheus_with(&dir.join("prometheus"), &prometheus_config);
    let up = wait_for(
        "Prometheus to scrape the secured run",
        Duration::from_secs(180),
        || {
            let up = up_by_job(&prometheus.url);
            (up.get("secured") == Some(&1.0) && up.len() == 3).then_some(up)
        },
    );
    assert_eq!(up["wrong-password"], 0.0, "{up:?}");
    assert_eq!(up["plain"], 0.0, "{up:?}");
    let episodes = wait_for(
        "the secured run's episodes in Prometheus",
        Duration::from_secs(120),
        || {
            let runs = episodes_by_run(&prometheus.url);
            runs.get("prom-tls").map(|r| r.2)
        },
    );
    eprintln!("secured run scraped: up {up:?}, {episodes} episodes");
    let refused = wait_for(
        "the endpoint to count the refused scrapes",
        Duration::from_secs(60),
        || {
            let mut response = ureq::get(&format!("{}/api/v1/query", prometheus.url))
                .query(
                    "query",
                    "garla_scrape_unauthorized_total + garla_scrape_tls_failures_total",
                )
                .call()
                .ok()?;
            let body: serde_json::Value =
                serde_json::from_str(&response.body_mut().read_to_string().ok()?).ok()?;
            let value: f64 = body["data"]["result"][0]["value"][1]
                .as_str()?
                .parse()
                .ok()?;
            (value >= 2.0).then_some(value)
        },
    );
    eprintln!("refused scrapes counted: {refused}");
}
