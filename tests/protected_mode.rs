//! Protected mode with the real binary: a learner, actor, stop or train process refuses to put
//! a run's zenoh session or its `/metrics` where other machines reach it in plain text, before
//! it builds anything, and says how to secure it; `--insecure` / `--insecure-metrics` and a
//! `garla certs` folder given with `--transport` each let a learner listen on every interface.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

use common::{Child, free_port, garla, garla_certs, scrape, small_switch_config, wait_for};

/// Asserts `output` failed and its stderr holds every one of `needles`.
fn refused(what: &str, output: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{what} started: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{what}: no {needle:?} in: {stderr}"
        );
    }
}

/// Waits until the learner of `run_dir` serves `/metrics` (it names the endpoint in the run
/// folder once it does), failing with its log if it exits first.
fn wait_until_serving(learner: &mut Child, run_dir: &Path) {
    wait_for(
        "the learner's metrics endpoint",
        Duration::from_secs(120),
        || {
            if let Ok(Some(status)) = learner.child.try_wait() {
                panic!("the learner exited ({status}): {}", learner.log());
            }
            run_dir.join("metrics-endpoint").exists().then_some(())
        },
    );
}

/// `garla learner` on every interface (zenoh and `/metrics`) with `extra` options, its run
/// folder `run_dir`, once it serves: the process, its metrics port and the folder.
fn learner_everywhere(config: &str, run_dir: &Path, extra: &[&str]) -> (Child, u16, PathBuf) {
    let port = free_port();
    let listen = format!("tcp/0.0.0.0:{}", free_port());
    let metrics = format!("0.0.0.0:{port}");
    let run = run_dir.to_str().unwrap();
    let mut args = vec!["learner", "--config", config, "--listen", &listen];
    args.extend(["--metrics", &metrics, "--run-dir", run]);
    args.extend_from_slice(extra);
    let log = run_dir.with_extension("log");
    let mut learner = Child::spawn(&args, log);
    wait_until_serving(&mut learner, run_dir);
    (learner, port, run_dir.to_path_buf())
}

#[test]
fn plain_text_where_other_machines_reach_is_refused_before_anything_is_built() {
    let tmp = tempfile::tempdir().unwrap();
    let config = small_switch_config(tmp.path(), "protected");
    let config = config.to_str().unwrap();
    let run_dir = tmp.path().join("run");
    let run = run_dir.to_str().unwrap();

    let listen = format!("tcp/0.0.0.0:{}", free_port());
    let learner = garla(&[
        "learner",
        "--config",
        config,
        "--listen",
        &listen,
        "--run-dir",
        run,
    ]);
    let refusal = format!("refusing to listen on {listen} in plain text");
    refused(
        "learner",
        &learner,
        &[&refusal, "garla certs", "--transport", "--insecure"],
    );
    assert!(!run_dir.exists(), "a refused learner made its run folder");

    let far = "tcp/192.0.2.1:7447"; // TEST-NET-1: never this machine
    let actor = garla(&["actor", "--config", config, "--connect", far]);
    refused(
        "actor",
        &actor,
        &[&format!("refusing to connect to {far}"), "--insecure"],
    );
    let stop = garla(&["stop", "--config", config, "--connect", far]);
    refused("stop", &stop, &[&format!("refusing to connect to {far}")]);

    let metrics = format!("0.0.0.0:{}", free_port());
    let loopback = format!("tcp/127.0.0.1:{}", free_port());
    let exposed = format!("refusing to serve /metrics on {metrics} over plain HTTP");
    let learner = garla(&[
        "learner",
        "--config",
        config,
        "--listen",
        &loopback,
        "--metrics",
        &metrics,
        "--run-dir",
        run,
    ]);
    refused(
        "learner metrics",
        &learner,
        &[&exposed, "--insecure-metrics", "[scrape]"],
    );
    let train = garla(&[
        "train",
        "--config",
        config,
        "--metrics",
        &metrics,
        "--run-dir",
        run,
    ]);
    refused("train metrics", &train, &[&exposed]);
    assert!(!run_dir.exists(), "a refused process made its run folder");
}

#[test]
fn the_insecure_flags_or_a_certificate_folder_let_a_learner_listen_everywhere() {
    let tmp = tempfile::tempdir().unwrap();
    let config = small_switch_config(tmp.path(), "protected-ok");
    let config = config.to_str().unwrap();

    // Told it is a trusted network: plain TCP and plain HTTP on every interface.
    let (insecure, port, _) = learner_everywhere(
        config,
        &tmp.path().join("insecure"),
        &["--insecure", "--insecure-metrics"],
    );
    let scraped = scrape(&format!("127.0.0.1:{port}")).expect("plain /metrics answers");
    assert!(scraped.0.contains_key("garla_learner_updates_total"));
    drop(insecure);

    // Secured by the folder `garla certs` makes, given with --transport: TLS for zenoh,
    // HTTPS with a login for /metrics, so plain HTTP gets no metrics.
    let certs = tmp.path().join("certs");
    garla_certs(&certs);
    let transport = certs.join("transport.toml");
    let (_learner, port, run_dir) = learner_everywhere(
        config,
        &tmp.path().join("secured"),
        &["--transport", transport.to_str().unwrap()],
    );
    assert!(
        scrape(&format!("127.0.0.1:{port}")).is_none(),
        "a secured learner answered plain HTTP"
    );
    let recorded = std::fs::read_to_string(run_dir.join("config.toml")).unwrap();
    assert!(
        recorded.contains("ca.pem"),
        "the run folder's config lacks the --transport table (a resume would be plain)"
    );
}
