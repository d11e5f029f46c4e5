//! `garla experiment --hosts HOSTFILE`: the machines an experiment places its runs on over
//! ssh, with a number of run slots each, and the ssh commands that start, probe and signal a
//! run's process there.
//!
//! Supported: a **shared filesystem**. Every host sees this checkout, the garla binary and the
//! experiment folder at the same paths as this machine (an NFS home or lab share mounted alike
//! everywhere); a run's process writes its run folder directly, so nothing is copied back.
//! The preflight check refuses a host that cannot be reached or does not see the binary.
//!
//! Hostfile: the line format of `cluster/launch.sh`, with a role word and a count.
//!
//! ```text
//! # hosts.txt
//! host cpu01 2            # two runs at once on cpu01
//! host alice@cpu02        # one run (the default)
//! ```
//!
//! `#` starts a comment; blank lines are ignored; a host is an ssh destination (`user@` in
//! front allowed; letters, digits, `.`, `_`, `-`; an alias of `~/.ssh/config` works). The ssh
//! command is `ssh` with `BatchMode=yes` and `ConnectTimeout=10`, or the words of `GARLA_SSH`
//! (for example `GARLA_SSH="ssh -F lab_ssh_config"`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crate::error::{Context, Result, bail, invalid};

use super::process::{Spawned, quietly};
use super::{Ended, Launch, Placement};

/// The environment variable that replaces the ssh command (split into words like a shell).
pub const SSH_ENV: &str = "GARLA_SSH";

/// One machine of the hostfile.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Host {
    /// Its ssh destination.
    pub destination: String,
    /// Runs it takes at once.
    pub slots: usize,
}

/// Reads a hostfile; errors name the file and the line.
pub fn read_hostfile(path: &Path) -> Result<Vec<Host>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the hostfile {}", path.display()))?;
    parse_hostfile(&text, &path.display().to_string())
}

/// Parses hostfile text; `origin` names it in errors.
pub fn parse_hostfile(text: &str, origin: &str) -> Result<Vec<Host>> {
    let mut hosts: Vec<Host> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = format!("{origin} line {}", i + 1);
        let content = line.split('#').next().unwrap_or("");
        let words: Vec<&str> = content.split_whitespace().collect();
        match words.as_slice() {
            [] => continue,
            ["host", destination, rest @ ..] => {
                if !valid_destination(destination) {
                    bail!(
                        "{at}: {destination:?} is not an ssh destination: use [user@]host with \
                         letters, digits, '.', '_' and '-', starting with a letter or digit"
                    );
                }
                let slots = match rest {
                    [] => 1,
                    [n] => match n.parse::<usize>() {
                        Ok(n) if n >= 1 => n,
                        _ => bail!("{at}: slots {n:?} must be a whole number ≥ 1"),
                    },
                    _ => bail!("{at}: expected `host DESTINATION [SLOTS]`"),
                };
                if hosts.iter().any(|h| h.destination == *destination) {
                    bail!(
                        "{at}: {destination} is listed twice; give it one line with all its slots"
                    );
                }
                hosts.push(Host {
                    destination: destination.to_string(),
                    slots,
                });
            }
            [word, ..] => {
                bail!("{at}: unknown line start {word:?}: expected `host DESTINATION [SLOTS]`")
            }
        }
    }
    if hosts.is_empty() {
        bail!("{origin} names no host: add lines `host DESTINATION [SLOTS]`");
    }
    Ok(hosts)
}

fn valid_destination(destination: &str) -> bool {
    let host = destination.rsplit('@').next().unwrap_or("");
    let name_ok = |s: &str| {
        s.chars().next().is_some_and(|c| c.is_ascii_alphanumeric())
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    };
    name_ok(host)
        && destination
            .split_once('@')
            .is_none_or(|(user, _)| name_ok(user))
}

/// The ssh command's words: `GARLA_SSH`'s, or `ssh -o BatchMode=yes -o ConnectTimeout=10`.
pub fn ssh_command() -> Result<Vec<String>> {
    match std::env::var(SSH_ENV) {
        Ok(words) => shlex::split(&words)
            .filter(|w| !w.is_empty())
            .ok_or_else(|| invalid!("{SSH_ENV}={words:?} is not a command line")),
        Err(_) => Ok(["ssh", "-o", "BatchMode=yes", "-o", "ConnectTimeout=10"]
            .map(String::from)
            .to_vec()),
    }
}

/// A `Command` that runs `remote` (a shell command line) on `destination`.
pub fn remote(ssh: &[String], destination: &str, remote: &str) -> Command {
    let mut command = Command::new(&ssh[0]);
    command.args(&ssh[1..]).arg(destination).arg(remote);
    command
}

/// Quotes words into one POSIX shell command line.
pub fn shell_line<S: AsRef<str>>(words: &[S]) -> Result<String> {
    shlex::try_join(words.iter().map(AsRef::as_ref))
        .map_err(|_| invalid!("a word of the remote command holds a NUL byte"))
}

/// The remote command line of one run: in the same folder as here, record the process's pid
/// in `pid_file` (on the shared filesystem), then become `exe args…`.
pub fn run_line(cwd: &Path, pid_file: &Path, exe: &Path, args: &[String]) -> Result<String> {
    let quoted = |p: &Path| shell_line(&[p.display().to_string()]);
    let mut words = vec![exe.display().to_string()];
    words.extend_from_slice(args);
    let (cwd, pid_file, line) = (quoted(cwd)?, quoted(pid_file)?, shell_line(&words)?);
    Ok(format!("cd {cwd} && echo $$ > {pid_file} && exec {line}"))
}

/// Checks that `host` answers over ssh and sees `exe` (the shared filesystem); the error
/// says which and how to fix it.
pub fn preflight(ssh: &[String], host: &Host, exe: &Path) -> Result<()> {
    let line = format!("test -x {}", shell_line(&[exe.display().to_string()])?);
    let output = remote(ssh, &host.destination, &line)
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("cannot run {:?}: is ssh installed?", ssh[0]))?;
    match output.status.code() {
        Some(0) => Ok(()),
        Some(255) | None => bail!(
            "host {} is unreachable over ssh ({}): {}; check that `{} {} true` works without a \
             prompt (keys, ~/.ssh/config), or remove the host from the hostfile",
            host.destination,
            output.status,
            String::from_utf8_lossy(&output.stderr).trim(),
            ssh.join(" "),
            host.destination
        ),
        Some(_) => bail!(
            "host {} does not see {}: garla --hosts needs a shared filesystem where every host \
             sees this checkout and the experiment folder at the same paths",
            host.destination,
            exe.display()
        ),
    }
}

/// Whether `host` still answers over ssh (after a run's process there ended abnormally).
pub fn answers(ssh: &[String], host: &str) -> bool {
    quietly(&mut remote(ssh, host, "true"))
}

/// Sends `signal` (`INT`, `TERM`) to the process whose pid is in `pid_file` on `host`; best
/// effort (the host may be gone).
pub fn signal(ssh: &[String], host: &str, pid_file: &Path, signal: &str) {
    if let Some(pid) = read_pid(pid_file) {
        quietly(&mut remote(ssh, host, &format!("kill -{signal} {pid}")));
    }
}

/// The pid a run's remote shell wrote.
pub fn read_pid(pid_file: &Path) -> Option<u32> {
    std::fs::read_to_string(pid_file).ok()?.trim().parse().ok()
}

/// The run folder's file that holds its remote process's pid.
pub fn pid_file(run_dir: &Path) -> PathBuf {
    run_dir.join("remote.pid")
}

/// The slots of a hostfile's machines, reached over ssh. A run that failed on a host is
/// retried on another host with a free slot when there is one; a host that stops answering
/// ssh takes no more runs.
#[derive(Debug)]
pub struct Hosts {
    hosts: Vec<Host>,
    ssh: Vec<String>,
    busy: Vec<usize>,
    down: BTreeSet<usize>,
    failed_on: BTreeMap<String, BTreeSet<usize>>,
}

/// A run's process on a host: the local ssh client, and the remote pid its shell wrote.
#[derive(Debug)]
pub struct RemoteProcess {
    host: usize,
    client: Spawned,
    pid_file: PathBuf,
    destination: String,
    ssh: Vec<String>,
}

impl Drop for RemoteProcess {
    fn drop(&mut self) {
        if self.client.running() {
            signal(&self.ssh, &self.destination, &self.pid_file, "TERM");
        }
    }
}

impl Hosts {
    /// The hosts of `hostfile`, each checked over ssh first (it answers and sees
    /// `program`, the garla binary: a shared filesystem).
    pub fn from_hostfile(hostfile: &Path, program: &Path) -> Result<Self> {
        let hosts = read_hostfile(hostfile)?;
        let ssh = ssh_command()?;
        for host in &hosts {
            preflight(&ssh, host, program)
                .with_context(|| format!("in the hostfile {}", hostfile.display()))?;
        }
        Ok(Self::new(hosts, ssh))
    }

    /// These hosts, reached with the words of `ssh`, unchecked.
    pub fn new(hosts: Vec<Host>, ssh: Vec<String>) -> Self {
        Self {
            busy: vec![0; hosts.len()],
            hosts,
            ssh,
            down: BTreeSet::new(),
            failed_on: BTreeMap::new(),
        }
    }
}

impl Placement for Hosts {
    /// Host `i` of the hostfile.
    type Slot = usize;
    type Process = RemoteProcess;

    /// A host that is up, has a free slot and has not failed this run, or, when every host
    /// that is up has failed it, any of them with a free slot; the one with the most free
    /// slots (hostfile order among equals).
    fn slot_for(&self, run: &str) -> Option<usize> {
        let up = (0..self.hosts.len()).filter(|i| !self.down.contains(i));
        let failed = |i: &usize| self.failed_on.get(run).is_some_and(|f| f.contains(i));
        let any_fresh = up.clone().any(|i| !failed(&i));
        up.filter(|i| !any_fresh || !failed(i))
            .map(|i| (self.hosts[i].slots.saturating_sub(self.busy[i]), i))
            .filter(|&(free, _)| free > 0)
            .max_by_key(|&(free, i)| (free, std::cmp::Reverse(i)))
            .map(|(_, i)| i)
    }

    fn host_name(&self, slot: usize) -> String {
        self.hosts[slot].destination.clone()
    }

    fn start(&mut self, slot: usize, launch: &Launch<'_>) -> Result<RemoteProcess> {
        let pid_file = pid_file(launch.dir);
        let _ = std::fs::remove_file(&pid_file);
        let cwd = std::env::current_dir().context("cannot read the current folder")?;
        let line = run_line(&cwd, &pid_file, launch.program, launch.args)?;
        let destination = self.hosts[slot].destination.clone();
        let mut command = remote(&self.ssh, &destination, &line);
        let client = Spawned::start(&mut command, launch.log, launch.attempt, &destination)?;
        self.busy[slot] += 1;
        Ok(RemoteProcess {
            host: slot,
            client,
            pid_file,
            destination,
            ssh: self.ssh.clone(),
        })
    }

    fn pid(&self, process: &RemoteProcess) -> Option<u32> {
        read_pid(&process.pid_file)
    }

    fn host_of(&self, process: &RemoteProcess) -> String {
        process.destination.clone()
    }

    fn try_wait(&self, process: &mut RemoteProcess) -> Result<Option<Ended>> {
        process.client.try_wait()
    }

    fn interrupt(&self, process: &RemoteProcess) {
        signal(&self.ssh, &process.destination, &process.pid_file, "INT");
    }

    /// When the process ended abnormally, the run will prefer other hosts, and a host that
    /// no longer answers ssh takes no more runs.
    fn ended(&mut self, run: &str, process: RemoteProcess, ended: &Ended) -> Option<String> {
        let i = process.host;
        self.busy[i] = self.busy[i].saturating_sub(1);
        if ended.success {
            return None;
        }
        self.failed_on.entry(run.to_string()).or_default().insert(i);
        let host = self.hosts[i].destination.clone();
        if answers(&self.ssh, &host) {
            None
        } else {
            self.down.insert(i);
            Some(format!(
                "host {host} no longer answers ssh: it takes no more runs"
            ))
        }
    }

    fn exhausted(&self) -> bool {
        self.down.len() == self.hosts.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hostfile_gives_hosts_with_slots_and_names_bad_lines() {
        let hosts = parse_hostfile(
            "# lab\nhost cpu01 2   # two at once\n\nhost alice@cpu-02.lab\n",
            "hosts.txt",
        )
        .unwrap();
        assert_eq!(
            hosts,
            vec![
                Host {
                    destination: "cpu01".into(),
                    slots: 2
                },
                Host {
                    destination: "alice@cpu-02.lab".into(),
                    slots: 1
                }
            ]
        );
        for (text, needle) in [
            ("host cpu01 0\n", "line 1: slots"),
            ("host cpu01 x\n", "line 1: slots"),
            ("\nhost -x\n", "line 2"),
            ("host a;rm\n", "not an ssh destination"),
            ("actor cpu01 2\n", "unknown line start"),
            ("host a\nhost a 2\n", "listed twice"),
            ("# nothing\n", "names no host"),
            ("host a 1 2\n", "expected `host"),
        ] {
            let err = parse_hostfile(text, "hosts.txt").unwrap_err().to_string();
            assert!(
                err.contains(needle) && err.contains("hosts.txt"),
                "{text:?}: {err}"
            );
        }
    }

    fn hosts(slots: &[usize]) -> Hosts {
        let hosts = slots
            .iter()
            .enumerate()
            .map(|(i, &slots)| Host {
                destination: format!("h{i}"),
                slots,
            })
            .collect();
        Hosts::new(hosts, vec!["ssh".into()])
    }

    #[test]
    fn runs_fill_the_freest_host_and_a_failed_run_moves_to_another() {
        let mut p = hosts(&[1, 2]);
        assert_eq!(p.slot_for("a"), Some(1));
        p.busy[1] += 1;
        // One free slot on each: hostfile order.
        assert_eq!(p.slot_for("b"), Some(0));
        // `a` failed on h0: it waits for h1 rather than go back to h0.
        p.failed_on.entry("a".into()).or_default().insert(0);
        p.busy[1] += 1;
        assert_eq!(p.slot_for("a"), None);
        assert_eq!(p.slot_for("b"), Some(0));
        // Once it failed on every host that is up, any free slot will do.
        p.failed_on.entry("a".into()).or_default().insert(1);
        assert_eq!(p.slot_for("a"), Some(0));
        // A host that is down takes nothing; with every host down, nothing can run.
        p.down.insert(0);
        assert_eq!(p.slot_for("b"), None);
        assert!(!p.exhausted());
        p.down.insert(1);
        assert!(p.exhausted());
    }

    /// A stand-in for ssh: runs the remote line with sh here, and fails for the host `dead`.
    fn fake_ssh(dir: &Path) -> Vec<String> {
        let script = dir.join("fake-ssh");
        std::fs::write(
            &script,
            "#!/bin/sh\n[ \"$1\" = dead ] && exit 255\nshift\nexec /bin/sh -c \"$1\"\n",
        )
        .unwrap();
        std::process::Command::new("chmod")
            .arg("+x")
            .arg(&script)
            .status()
            .unwrap();
        vec![script.display().to_string()]
    }

    #[test]
    fn a_run_on_a_host_writes_its_remote_pid_and_a_host_that_stops_answering_is_dropped() {
        let tmp = tempfile::tempdir().unwrap();
        let ssh = fake_ssh(tmp.path());
        let host = |name: &str| Host {
            destination: name.into(),
            slots: 1,
        };
        let mut p = Hosts::new(vec![host("alive"), host("dead")], ssh);
        let log = tmp.path().join("garla.log");
        let args = ["-c".to_string(), "exit 4".to_string()];
        let launch = Launch {
            task: 0,
            cpus: 1,
            program: Path::new("/bin/sh"),
            args: &args,
            dir: tmp.path(),
            log: &log,
            attempt: 1,
        };
        for (slot, note) in [(0, None), (1, Some("host dead no longer answers ssh"))] {
            let mut process = p.start(slot, &launch).unwrap();
            let ended = loop {
                if let Some(ended) = p.try_wait(&mut process).unwrap() {
                    break ended;
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            };
            assert!(!ended.success, "{ended:?}");
            if slot == 0 {
                assert!(p.pid(&process).is_some(), "the remote shell wrote its pid");
                assert!(ended.description.contains('4'), "{ended:?}");
            }
            let said = p.ended("r", process, &ended);
            match note {
                None => assert_eq!(said, None),
                Some(note) => assert!(said.as_deref().unwrap_or("").starts_with(note), "{said:?}"),
            }
        }
        // The run failed on both: it may go back to the live host; the dead one is out.
        assert_eq!(p.slot_for("r"), Some(0));
        assert!(!p.exhausted());
    }

    #[test]
    fn the_remote_line_quotes_every_word() {
        let line = run_line(
            Path::new("/lab/my runs"),
            Path::new("/lab/my runs/r/remote.pid"),
            Path::new("/lab/garla"),
            &["train".into(), "--run-dir".into(), "/lab/it's".into()],
        )
        .unwrap();
        // A POSIX shell splits it back into the very words.
        assert_eq!(
            shlex::split(&line).unwrap(),
            [
                "cd",
                "/lab/my runs",
                "&&",
                "echo",
                "$$",
                ">",
                "/lab/my runs/r/remote.pid",
                "&&",
                "exec",
                "/lab/garla",
                "train",
                "--run-dir",
                "/lab/it's"
            ]
        );
    }
}
