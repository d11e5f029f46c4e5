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

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::Context;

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
pub fn read_hostfile(path: &Path) -> anyhow::Result<Vec<Host>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the hostfile {}", path.display()))?;
    parse_hostfile(&text, &path.display().to_string())
}

/// Parses hostfile text; `origin` names it in errors.
pub fn parse_hostfile(text: &str, origin: &str) -> anyhow::Result<Vec<Host>> {
    let mut hosts: Vec<Host> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let at = || format!("{origin} line {}", i + 1);
        let words: Vec<&str> = line
            .split('#')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .collect();
        match words.as_slice() {
            [] => continue,
            ["host", destination, rest @ ..] => {
                if !valid_destination(destination) {
                    anyhow::bail!(
                        "{}: {destination:?} is not an ssh destination: use [user@]host with \
                         letters, digits, '.', '_' and '-', starting with a letter or digit",
                        at()
                    );
                }
                let slots = match rest {
                    [] => 1,
                    [n] => n
                        .parse::<usize>()
                        .ok()
                        .filter(|&n| n >= 1)
                        .with_context(|| {
                            format!("{}: slots {n:?} must be a whole number ≥ 1", at())
                        })?,
                    _ => anyhow::bail!("{}: expected `host DESTINATION [SLOTS]`", at()),
                };
                if hosts.iter().any(|h| h.destination == *destination) {
                    anyhow::bail!(
                        "{}: {destination} is listed twice; give it one line with all its slots",
                        at()
                    );
                }
                hosts.push(Host {
                    destination: destination.to_string(),
                    slots,
                });
            }
            [word, ..] => anyhow::bail!(
                "{}: unknown line start {word:?}: expected `host DESTINATION [SLOTS]`",
                at()
            ),
        }
    }
    if hosts.is_empty() {
        anyhow::bail!("{origin} names no host: add lines `host DESTINATION [SLOTS]`");
    }
    Ok(hosts)
}

fn valid_destination(destination: &str) -> bool {
    let host = destination.rsplit('@').next().unwrap_or("");
    let user_ok = match destination.split_once('@') {
        Some((user, _)) => !user.is_empty() && !user.contains('@'),
        None => true,
    };
    let name_ok = |s: &str| {
        s.chars().next().is_some_and(|c| c.is_ascii_alphanumeric())
            && s.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
    };
    user_ok
        && name_ok(host)
        && destination
            .split_once('@')
            .is_none_or(|(user, _)| name_ok(user))
}

/// The ssh command's words: `GARLA_SSH`'s, or `ssh -o BatchMode=yes -o ConnectTimeout=10`.
pub fn ssh_command() -> anyhow::Result<Vec<String>> {
    match std::env::var(SSH_ENV) {
        Ok(words) => {
            let split = shlex::split(&words)
                .filter(|w| !w.is_empty())
                .with_context(|| format!("{SSH_ENV}={words:?} is not a command line"))?;
            Ok(split)
        }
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
pub fn shell_line<S: AsRef<str>>(words: &[S]) -> anyhow::Result<String> {
    let words: Vec<&str> = words.iter().map(AsRef::as_ref).collect();
    shlex::try_join(words).context("a word of the remote command holds a NUL byte")
}

/// The remote command line of one run: in the same folder as here, record the process's pid
/// in `pid_file` (on the shared filesystem), then become `exe args…`.
pub fn run_line(
    cwd: &Path,
    pid_file: &Path,
    exe: &Path,
    args: &[String],
) -> anyhow::Result<String> {
    let path = |p: &Path| p.display().to_string();
    let mut words = vec![path(exe)];
    words.extend(args.iter().cloned());
    Ok(format!(
        "cd {} && echo $$ > {} && exec {}",
        shell_line(&[path(cwd)])?,
        shell_line(&[path(pid_file)])?,
        shell_line(&words)?
    ))
}

/// Checks that `host` answers over ssh and sees `exe` (the shared filesystem); the error
/// says which and how to fix it.
pub fn preflight(ssh: &[String], host: &Host, exe: &Path) -> anyhow::Result<()> {
    let line = format!("test -x {}", shell_line(&[exe.display().to_string()])?);
    let output = remote(ssh, &host.destination, &line)
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("cannot run {:?}: is ssh installed?", ssh[0]))?;
    match output.status.code() {
        Some(0) => Ok(()),
        Some(255) | None => anyhow::bail!(
            "host {} is unreachable over ssh ({}): {}; check that `{} {} true` works without a \
             prompt (keys, ~/.ssh/config), or remove the host from the hostfile",
            host.destination,
            output.status,
            String::from_utf8_lossy(&output.stderr).trim(),
            ssh.join(" "),
            host.destination
        ),
        Some(_) => anyhow::bail!(
            "host {} does not see {}: garla --hosts needs a shared filesystem where every host \
             sees this checkout and the experiment folder at the same paths",
            host.destination,
            exe.display()
        ),
    }
}

/// Whether `host` still answers over ssh (after a run's process there ended abnormally).
pub fn answers(ssh: &[String], host: &str) -> bool {
    remote(ssh, host, "true")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Sends `signal` (`INT`, `TERM`) to the process whose pid is in `pid_file` on `host`; best
/// effort (the host may be gone).
pub fn signal(ssh: &[String], host: &str, pid_file: &Path, signal: &str) {
    let Some(pid) = read_pid(pid_file) else {
        return;
    };
    let _ = remote(ssh, host, &format!("kill -{signal} {pid}"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

/// The pid a run's remote shell wrote.
pub fn read_pid(pid_file: &Path) -> Option<u32> {
    std::fs::read_to_string(pid_file).ok()?.trim().parse().ok()
}

/// The run folder's file that holds its remote process's pid.
pub fn pid_file(run_dir: &Path) -> PathBuf {
    run_dir.join("remote.pid")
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
