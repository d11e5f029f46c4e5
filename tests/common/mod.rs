//! Helpers shared by the cross-process tests: run the real `garla` binary and read its output.
#![allow(dead_code)] // each test binary uses a different subset of these helpers

use std::process::{Command, Output};

/// Runs `garla` with `args`, backtraces off so errors read as a user sees them.
pub fn garla(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("the garla binary runs")
}

/// The one JSON object a successful `--json` run printed.
pub fn json_report(output: &Output) -> serde_json::Value {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(stdout.trim())
        .unwrap_or_else(|e| panic!("not one JSON object ({e}): {stdout}"))
}

/// The standard error of a `garla` run that must have failed.
pub fn failure_message(output: &Output) -> String {
    assert!(
        !output.status.success(),
        "expected a failure; stdout: {}",
        String::from_utf8_lossy(&output.stdout)
    );
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Path of a shipped config file.
pub fn shipped_config(name: &str) -> String {
    format!("{}/configs/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

/// A child process killed (SIGKILL) when dropped, with its stderr in a file.
pub struct Child {
    /// The process.
    pub child: std::process::Child,
    /// Its stderr.
    pub log: std::path::PathBuf,
}

impl Child {
    /// Starts `garla args`, stderr to `log`.
    pub fn spawn(args: &[&str], log: std::path::PathBuf) -> Child {
        Child::spawn_binary(env!("CARGO_BIN_EXE_garla"), args, log)
    }

    /// Starts `bin args` (another build of garla), stderr to `log`.
    pub fn spawn_binary(bin: &str, args: &[&str], log: std::path::PathBuf) -> Child {
        let file = std::fs::File::create(&log).expect("log file");
        let child = Command::new(bin)
            .args(args)
            .env("RUST_BACKTRACE", "1")
            .env("RUST_LOG", "info")
            .stdout(file.try_clone().expect("clone"))
            .stderr(file)
            .spawn()
            .expect("the garla binary starts");
        Child { child, log }
    }

    /// Its stderr so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// `kill -9`.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Waits at most `timeout` for the process to exit; its status.
    pub fn wait_exit(&mut self, timeout: std::time::Duration) -> Option<std::process::ExitStatus> {
        let deadline = std::time::Instant::now() + timeout;
        while std::time::Instant::now() < deadline {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        None
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        self.kill();
    }
}

/// `garla certs --out out --learner 127.0.0.1`: the tables it prints (also its
/// `transport.toml`), to append to a run's config.
pub fn garla_certs(out: &std::path::Path) -> String {
    garla_certs_with(out, &[])
}

/// [`garla_certs`] with more options (`--actor NAME`, say).
pub fn garla_certs_with(out: &std::path::Path, more: &[&str]) -> String {
    let mut args = vec![
        "certs",
        "--out",
        out.to_str().unwrap(),
        "--learner",
        "127.0.0.1",
    ];
    args.extend_from_slice(more);
    let made = garla(&args);
    assert!(
        made.status.success(),
        "{}",
        String::from_utf8_lossy(&made.stderr)
    );
    String::from_utf8(made.stdout).expect("UTF-8 tables")
}

/// A free TCP port on loopback.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

/// A UDP port of loopback free at the time of the call: for a QUIC listener (the default
/// secured link), which a free TCP port does not promise.
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .expect("bind")
        .local_addr()
        .expect("addr")
        .port()
}

/// The constant labels of every garla process's metrics.
pub const CONSTANT_LABELS: [&str; 3] = ["run", "agent", "seed"];

/// One scrape of `http://addr/metrics`, parsed as Prometheus text: `name{labels}` → value
/// (labels sorted, `name` alone when it has none), and the metric types by name.
pub fn scrape(
    addr: &str,
) -> Option<(
    std::collections::BTreeMap<String, f64>,
    std::collections::BTreeMap<String, String>,
)> {
    let body = ureq::get(&format!("http://{addr}/metrics"))
        .call()
        .ok()?
        .body_mut()
        .read_to_string()
        .ok()?;
    let lines = body.lines().map(|l| Ok(l.to_string()));
    let parsed = prometheus_parse::Scrape::parse(lines).expect("valid Prometheus text");
    let mut values = std::collections::BTreeMap::new();
    for sample in &parsed.samples {
        // The constant labels every garla process puts on every series (`run`, `agent`,
        // `seed`) are left out of the key: tests look series up by name and variable label.
        let mut labels: Vec<String> = sample
            .labels
            .iter()
            .filter(|(k, _)| !CONSTANT_LABELS.contains(&k.as_str()))
            .map(|(k, v)| format!("{k}=\"{v}\""))
            .collect();
        labels.sort();
        let key = if labels.is_empty() {
            sample.metric.clone()
        } else {
            format!("{}{{{}}}", sample.metric, labels.join(","))
        };
        let value = match sample.value {
            prometheus_parse::Value::Counter(v)
            | prometheus_parse::Value::Gauge(v)
            | prometheus_parse::Value::Untyped(v) => v,
            _ => f64::NAN,
        };
        values.insert(key, value);
    }
    let types = parsed
        .docs
        .keys()
        .map(|name| {
            let kind = parsed
                .samples
                .iter()
                .find(|s| &s.metric == name)
                .map(|s| match s.value {
                    prometheus_parse::Value::Counter(_) => "counter",
                    prometheus_parse::Value::Gauge(_) => "gauge",
                    _ => "other",
                })
                .unwrap_or("none");
            (name.clone(), kind.to_string())
        })
        .collect();
    Some((values, types))
}

/// The values of the constant label `label` on the series of `http://addr/metrics` (every
/// series carries it, so one value is expected).
pub fn constant_label_values(addr: &str, label: &str) -> std::collections::BTreeSet<String> {
    let body = ureq::get(&format!("http://{addr}/metrics"))
        .call()
        .expect("/metrics answers")
        .body_mut()
        .read_to_string()
        .expect("text");
    let parsed = prometheus_parse::Scrape::parse(body.lines().map(|l| Ok(l.to_string())))
        .expect("valid Prometheus text");
    parsed
        .samples
        .iter()
        .map(|s| s.labels.get(label).unwrap_or("(none)").to_string())
        .collect()
}

/// Polls `check` every 100 ms until it returns `Some`, at most `timeout`; panics with `what`.
pub fn wait_for<T>(
    what: &str,
    timeout: std::time::Duration,
    mut check: impl FnMut() -> Option<T>,
) -> T {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        if let Some(v) = check() {
            return v;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "timed out after {timeout:?} waiting for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
}

/// Sets `path` (a dotted key as its parts) to `v` in `table`, creating tables on the way.
pub fn set_key(table: &mut toml::Table, path: &[&str], v: toml::Value) {
    let mut table = table;
    for key in &path[..path.len() - 1] {
        table = table
            .entry(key.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .expect("table");
    }
    table.insert(path[path.len() - 1].to_string(), v);
}

/// Rewrites the config file at `path` with `keys` set.
pub fn edit_config(path: &std::path::Path, keys: &[(&[&str], toml::Value)]) {
    let text = std::fs::read_to_string(path).expect("config");
    let mut value: toml::Table = toml::from_str(&text).expect("toml");
    for (key, v) in keys {
        set_key(&mut value, key, v.clone());
    }
    std::fs::write(path, toml::to_string(&value).expect("toml")).expect("write");
}

/// A small switch config for cross-process runs (small networks and batches so a few
/// seconds of training make progress on 2 cores), written to `dir/config.toml`.
pub fn small_switch_config(dir: &std::path::Path, run_id: &str) -> std::path::PathBuf {
    small_config(dir, "switch", run_id)
}

/// [`small_switch_config`] for either shipped task (`door` or `switch`).
pub fn small_config(dir: &std::path::Path, task: &str, run_id: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(shipped_config(task)).expect("task config");
    let mut value: toml::Table = toml::from_str(&text).expect("toml");
    let cache = dir.join("cache").display().to_string();
    use toml::Value::{Float, Integer, String as Str};
    let keys: [(&[&str], toml::Value); 13] = [
        (&["grasps", "cache_dir"], Str(cache)),
        // Fewer candidates than the shipped configs' ~1,000: quicker to build in every test.
        (&["grasps", "generator", "num_centroids"], Integer(500)),
        (&["learner", "td3", "batch_size"], Integer(64)),
        (
            &["learner", "td3", "hidden"],
            toml::Value::Array(vec![Integer(64), Integer(64)]),
        ),
        (&["learner", "replay", "capacity"], Integer(100_000)),
        (
            &["learner", "rate_limiter", "samples_per_insert"],
            Float(16.0),
        ),
        (
            &["learner", "rate_limiter", "min_size_to_sample"],
            Integer(400),
        ),
        (&["learner", "rate_limiter", "error_buffer"], Float(1024.0)),
        (&["learner", "togc", "min_per_class"], Integer(1)),
        (&["run", "id"], Str(run_id.into())),
        (&["run", "episodes"], Integer(0)),
        (&["run", "publish_every_updates"], Integer(5)),
        (&["run", "checkpoint_every_updates"], Integer(100)),
    ];
    for (key, v) in keys {
        set_key(&mut value, key, v);
    }
    let path = dir.join("config.toml");
    std::fs::write(&path, toml::to_string(&value).expect("toml")).expect("write");
    path
}

/// Writes an experiment file `dir/name` whose base is `dir/config.toml`, with `body` after
/// `[experiment]`'s base line.
pub fn write_experiment(dir: &std::path::Path, name: &str, body: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(
        &path,
        format!("[experiment]\nbase = \"config.toml\"\n{body}"),
    )
    .expect("write the experiment file");
    path
}

/// The episode numbers of a run folder's episodes.csv, in order.
pub fn episode_numbers(run: &std::path::Path) -> Vec<u64> {
    std::fs::read_to_string(run.join("episodes.csv"))
        .expect("episodes.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

/// An experiment folder's experiment-state.json.
pub fn experiment_state(out: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("experiment-state.json")).expect("state file");
    serde_json::from_str(&text).expect("state JSON")
}

/// Asserts that each of `runs` in the experiment folder `out` is done with episodes 1..=n in
/// its episodes.csv, none lost or repeated, and that summary.md records `retry_line`.
pub fn assert_done_and_whole(out: &std::path::Path, runs: &[&str], n: u64, retry_line: &str) {
    let state = experiment_state(out);
    for run in runs {
        assert_eq!(state["runs"][run]["status"], "done", "{state}");
        assert_eq!(
            episode_numbers(&out.join("runs").join(run)),
            (1..=n).collect::<Vec<u64>>(),
            "{run}'s episodes.csv is whole"
        );
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    assert!(summary.contains(retry_line), "{summary}");
}

/// Waits (up to `timeout`) for a run of the experiment in `out` whose state record gives
/// `pick` a value and whose folder holds more than 25 episodes and a checkpoint: a run worth
/// killing mid-way. Returns the run's name and what `pick` gave.
pub fn wait_for_run_past_a_checkpoint<T>(
    out: &std::path::Path,
    timeout: std::time::Duration,
    pick: impl Fn(&serde_json::Value) -> Option<T>,
) -> (String, T) {
    wait_for("a run with 25 episodes and a checkpoint", timeout, || {
        let text = std::fs::read_to_string(out.join("experiment-state.json")).ok()?;
        let state: serde_json::Value = serde_json::from_str(&text).ok()?;
        state["runs"]
            .as_object()?
            .iter()
            .find_map(|(name, record)| {
                let picked = pick(record)?;
                let run = out.join("runs").join(name);
                let rows = std::fs::read_to_string(run.join("episodes.csv"))
                    .ok()?
                    .lines()
                    .count();
                (rows > 25 && run.join("checkpoint").is_dir()).then(|| (name.clone(), picked))
            })
    })
}

/// `garla actor` with one rollout actor named `name`, connected to the learner on loopback
/// `port`, its log in `dir/<name>.log`: the process and its metrics address.
pub fn actor_process(
    config: &std::path::Path,
    port: u16,
    name: &str,
    dir: &std::path::Path,
) -> (Child, String) {
    actor_process_at(config, &format!("tcp/127.0.0.1:{port}"), name, dir)
}

/// [`actor_process`] connecting to the endpoint `connect` (e.g. `tls/127.0.0.1:PORT`).
pub fn actor_process_at(
    config: &std::path::Path,
    connect: &str,
    name: &str,
    dir: &std::path::Path,
) -> (Child, String) {
    let metrics = format!("127.0.0.1:{}", free_port());
    let child = Child::spawn(
        &[
            "actor",
            "--config",
            config.to_str().unwrap(),
            "--connect",
            connect,
            "--actors",
            "1",
            "--name",
            name,
            "--metrics",
            &metrics,
        ],
        dir.join(format!("{name}.log")),
    );
    (child, metrics)
}

/// `garla learner` listening on loopback `port`, serving metrics at `metrics`, with `run`
/// (`--run-dir DIR`, or `--resume DIR`, which takes the folder's config instead of `config`).
pub fn learner_process(
    config: &std::path::Path,
    port: u16,
    metrics: &str,
    run: &[&str],
    log: &std::path::Path,
) -> Child {
    learner_process_at(config, &format!("tcp/127.0.0.1:{port}"), metrics, run, log)
}

/// [`learner_process`] listening on the endpoint `listen` (e.g. `tls/127.0.0.1:PORT`).
pub fn learner_process_at(
    config: &std::path::Path,
    listen: &str,
    metrics: &str,
    run: &[&str],
    log: &std::path::Path,
) -> Child {
    let mut args = vec!["learner", "--listen", listen, "--metrics", metrics];
    args.extend_from_slice(run);
    if !run.contains(&"--resume") {
        args.extend_from_slice(&["--config", config.to_str().unwrap()]);
    }
    Child::spawn(&args, log.to_path_buf())
}

/// [`learner_process_at`] listening on `listen` with `run`, its log in `dir/learner.log`,
/// once its `/metrics` answers: the process and its metrics address.
pub async fn learner_up(
    config: &std::path::Path,
    listen: &str,
    run: &[&str],
    dir: &std::path::Path,
) -> (Child, String) {
    let metrics = format!("127.0.0.1:{}", free_port());
    let child = learner_process_at(config, listen, &metrics, run, &dir.join("learner.log"));
    wait_scrape(
        "the learner's /metrics",
        &metrics,
        std::time::Duration::from_secs(60),
        |_| true,
    )
    .await;
    (child, metrics)
}

/// A zenoh client of run `run_id`, connected to the learner on loopback `port`, sending as
/// `sender`: what a stranger on the run's network can open.
pub async fn client_transport(port: u16, run_id: &str, sender: &str) -> garla_actors::Transport {
    garla_actors::Transport::open(
        &garla_actors::TransportConfig {
            mode: garla_actors::SessionMode::Client,
            listen: vec![],
            connect: vec![format!("tcp/127.0.0.1:{port}")],
            ..Default::default()
        },
        run_id,
        sender,
    )
    .await
    .expect("connects to the learner")
}

/// `garla_messages_dropped_total{reason}` in a scrape from [`scrape`] (0 if absent).
pub fn dropped(metrics: &std::collections::BTreeMap<String, f64>, reason: &str) -> f64 {
    metrics
        .get(&format!(
            "garla_messages_dropped_total{{reason=\"{reason}\"}}"
        ))
        .copied()
        .unwrap_or(0.0)
}

/// [`wait_for`] a scrape of `addr` that passes `check`, off the async runtime's workers;
/// that scrape.
pub async fn wait_scrape(
    what: &'static str,
    addr: &str,
    timeout: std::time::Duration,
    check: impl Fn(&std::collections::BTreeMap<String, f64>) -> bool + Send + 'static,
) -> std::collections::BTreeMap<String, f64> {
    let addr = addr.to_string();
    tokio::task::spawn_blocking(move || {
        wait_for(what, timeout, || {
            let (m, _) = scrape(&addr)?;
            check(&m).then_some(m)
        })
    })
    .await
    .unwrap()
}

/// The switch task's observation size.
pub const SWITCH_OBS: usize = 32;

/// The hello the learner on `transport`'s run answers to anyone who asks (its role and run
/// fingerprint).
pub async fn learner_hello(transport: &garla_actors::Transport) -> garla_protocol::Hello {
    let expect = garla_protocol::Expectation::new(transport.keys().run_id(), SWITCH_OBS, 1, 6, 200);
    let hello = transport
        .fetch_latest(
            garla_protocol::MessageKind::Hello,
            &expect,
            std::time::Duration::from_secs(10),
            &garla_protocol::DropCounter::default(),
        )
        .await
        .unwrap()
        .expect("the learner answers with its hello");
    match hello.message {
        garla_protocol::Message::Hello(h) => h,
        other => panic!("not a hello: {other:?}"),
    }
}

/// The run digest the learner on `transport`'s run announces in its hello (what any peer can
/// ask for, and what an episode must carry to be judged rather than refused outright).
pub async fn learner_run_digest(transport: &garla_actors::Transport) -> u64 {
    learner_hello(transport).await.fingerprint.digest()
}

/// A switch episode of `steps` transitions whose lever never moves (achieved 0, goal 3):
/// `last_claims_success` ends it terminated with reward 1 and a success label, which the goals
/// contradict; otherwise it is truncated at its last step.
pub fn forged_switch_episode(
    steps: usize,
    last_claims_success: bool,
    run_digest: u64,
) -> garla_protocol::Message {
    let transitions = (0..steps)
        .map(|t| {
            let last = t + 1 == steps;
            garla_types::Transition {
                observation: vec![0.1; SWITCH_OBS],
                achieved_goal: vec![0.0],
                desired_goal: vec![3.0],
                action: vec![0.0; 6],
                reward: if last && last_claims_success {
                    1.0
                } else {
                    0.0
                },
                next_observation: vec![0.1; SWITCH_OBS],
                next_achieved_goal: vec![0.0],
                terminated: last && last_claims_success,
                truncated: last && !last_claims_success,
                policy_version: 1,
            }
        })
        .collect();
    garla_protocol::Message::EpisodeReport(garla_protocol::EpisodeReport {
        episode: garla_types::Episode { transitions },
        grasp: garla_protocol::GraspOutcome {
            grasp_id: 0,
            s_g: vec![0.0; SWITCH_OBS + 1],
            label: last_claims_success,
        },
        policy_version: 1,
        classifier_version: 0,
        env_steps: steps as u64,
        run_digest,
        schedule_slot: None,
    })
}
