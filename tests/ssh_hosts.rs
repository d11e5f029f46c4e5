//! `garla experiment --hosts` against real sshd servers (Debian's openssh-server, installed
//! by scripts/test-deps.sh): two "hosts" are two sshd processes on loopback ports with a key
//! pair this test makes, reached through an ssh config (`GARLA_SSH="ssh -F FILE"`), one slot
//! each. One host's garla process is killed with SIGKILL mid-run: the run is retried on the
//! other host from its checkpoint, the experiment completes, every run's episodes.csv is
//! whole, and summary.md records the retry. A hostfile naming a host nobody answers on is
//! refused before any run starts, naming the host.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{
    assert_done_and_whole, experiment_state, free_port, small_switch_config, wait_for,
    wait_for_run_past_a_checkpoint, write_experiment,
};

/// An sshd on a loopback port, killed when dropped.
struct Sshd {
    child: std::process::Child,
}

impl Drop for Sshd {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

const SSHD: &str = "/usr/sbin/sshd";

fn run(program: &str, args: &[&str]) {
    let status = Command::new(program)
        .args(args)
        .stdout(Stdio::null())
        .status()
        .unwrap_or_else(|e| panic!("cannot run {program}: {e}"));
    assert!(status.success(), "{program} {args:?}: {status}");
}

/// The keys and configs of the test's ssh world, in `dir`.
struct SshWorld {
    dir: PathBuf,
    client_config: PathBuf,
    user: String,
}

impl SshWorld {
    fn new(dir: &Path) -> Self {
        assert!(
            Path::new(SSHD).exists(),
            "{SSHD} not found: install Debian's openssh-server with `bash scripts/test-deps.sh`"
        );
        // sshd refuses to start without its privilege-separation folder.
        std::fs::create_dir_all("/run/sshd").expect("create /run/sshd (the test runs as root)");
        let dir = dir.join("ssh");
        std::fs::create_dir_all(&dir).unwrap();
        for key in ["host_key", "client_key"] {
            let path = dir.join(key);
            run(
                "ssh-keygen",
                &[
                    "-q",
                    "-t",
                    "ed25519",
                    "-N",
                    "",
                    "-f",
                    path.to_str().unwrap(),
                ],
            );
        }
        std::fs::copy(dir.join("client_key.pub"), dir.join("authorized_keys")).unwrap();
        let client_config = dir.join("ssh_config");
        std::fs::write(&client_config, "").unwrap();
        let user = String::from_utf8(Command::new("id").arg("-un").output().unwrap().stdout)
            .unwrap()
            .trim()
            .to_string();
        SshWorld {
            dir,
            client_config,
            user,
        }
    }

    /// Starts an sshd on a free port and adds `alias` for it to the client config.
    fn host(&self, alias: &str) -> Sshd {
        let port = free_port();
        let config = self.dir.join(format!("sshd_{alias}"));
        let d = self.dir.display();
        std::fs::write(
            &config,
            format!(
                "Port {port}\nListenAddress 127.0.0.1\nHostKey {d}/host_key\n\
                 AuthorizedKeysFile {d}/authorized_keys\nPidFile none\nUsePAM no\n\
                 StrictModes no\nPasswordAuthentication no\nKbdInteractiveAuthentication no\n\
                 PermitRootLogin prohibit-password\nLogLevel ERROR\n"
            ),
        )
        .unwrap();
        let log = std::fs::File::create(self.dir.join(format!("sshd_{alias}.log"))).unwrap();
        let child = Command::new(SSHD)
            .args(["-D", "-e", "-f", config.to_str().unwrap()])
            .stderr(log)
            .spawn()
            .expect("start sshd");
        self.add_alias(alias, port);
        wait_for(
            &format!("sshd {alias} on port {port}"),
            Duration::from_secs(30),
            || std::net::TcpStream::connect(("127.0.0.1", port)).ok(),
        );
        Sshd { child }
    }

    fn add_alias(&self, alias: &str, port: u16) {
        let user = &self.user;
        let mut text = std::fs::read_to_string(&self.client_config).unwrap();
        text.push_str(&format!(
            "Host {alias}\n  HostName 127.0.0.1\n  Port {port}\n  User {user}\n  \
             IdentityFile {}/client_key\n  IdentitiesOnly yes\n  BatchMode yes\n  \
             ConnectTimeout 5\n  StrictHostKeyChecking no\n  UserKnownHostsFile /dev/null\n  \
             LogLevel ERROR\n",
            self.dir.display()
        ));
        std::fs::write(&self.client_config, text).unwrap();
    }

    fn ssh_env(&self) -> String {
        format!("ssh -F {}", self.client_config.display())
    }
}

#[test]
fn a_run_whose_host_process_is_killed_is_retried_on_the_other_host_and_completes() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let world = SshWorld::new(dir);
    let _a = world.host("hosta");
    let _b = world.host("hostb");
    // The small config checkpoints every 100 updates: the retry resumes from one.
    small_switch_config(dir, "ssh-test");
    let episodes = 60;
    let file = write_experiment(
        dir,
        "two.toml",
        &format!("agents = [\"random\"]\nseeds = 2\nepisodes = {episodes}\nactors = 1\n"),
    );
    let hostfile = dir.join("hosts.txt");
    std::fs::write(
        &hostfile,
        "# two loopback sshd\nhost hosta 1\nhost hostb 1\n",
    )
    .unwrap();
    let out = dir.join("exp");
    let log = dir.join("experiment.log");
    let mut experiment = Command::new(env!("CARGO_BIN_EXE_garla"))
        .current_dir(dir)
        .args(["experiment", "--config", file.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .args(["--hosts", hostfile.to_str().unwrap()])
        .env("GARLA_SSH", world.ssh_env())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();

    // Wait until a run on hosta has stored episodes past a checkpoint, then kill its process.
    let (victim, pid) = wait_for_run_past_a_checkpoint(&out, Duration::from_secs(240), |r| {
        (r["host"] == "hosta" && r["status"] == "running")
            .then(|| r["pid"].as_u64())
            .flatten()
    });
    // SAFETY: kill(2) on a garla process this test's experiment started through sshd.
    let killed = unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    assert_eq!(killed, 0, "kill -9 {pid}");

    let status = wait_for("the experiment to end", Duration::from_secs(600), || {
        experiment.try_wait().unwrap()
    });
    let log_text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{status}: {log_text}");

    let s = experiment_state(&out);
    let record = &s["runs"][&victim];
    assert_eq!(record["status"], "done", "{s}");
    let retries = record["retries"].as_array().unwrap();
    assert_eq!(retries.len(), 1, "{s}");
    assert!(
        retries[0].as_str().unwrap().contains("on hosta"),
        "the retry names the host it left: {s}"
    );
    assert_eq!(record["host"], "hostb", "retried on the other host: {s}");
    let run_log =
        std::fs::read_to_string(out.join("runs").join(&victim).join("garla.log")).unwrap();
    assert!(
        run_log.contains("--resume"),
        "the retry resumed from the checkpoint: {run_log}"
    );
    assert_done_and_whole(
        &out,
        &["random-seed0", "random-seed1"],
        episodes,
        &format!("`{victim}`: 1 retry, last process on hostb"),
    );
}

#[test]
fn a_hostfile_naming_an_unreachable_host_is_refused_before_any_run_starts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let world = SshWorld::new(dir);
    let _a = world.host("hosta");
    // hostgone: a port nobody listens on.
    world.add_alias("hostgone", free_port());
    small_switch_config(dir, "ssh-bad");
    let file = write_experiment(
        dir,
        "one.toml",
        "agents = [\"random\"]\nseeds = 1\nepisodes = 5\nactors = 1\n",
    );
    let hostfile = dir.join("hosts.txt");
    std::fs::write(&hostfile, "host hosta\nhost hostgone 2\n").unwrap();
    let out = dir.join("exp");
    let output = Command::new(env!("CARGO_BIN_EXE_garla"))
        .current_dir(dir)
        .args(["experiment", "--config", file.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .args(["--hosts", hostfile.to_str().unwrap()])
        .env("GARLA_SSH", world.ssh_env())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("host hostgone is unreachable") && stderr.contains("hosts.txt"),
        "{stderr}"
    );
    assert!(!out.join("runs").exists(), "no run started: {stderr}");
}
