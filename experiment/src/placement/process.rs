//! Starting a run's process on this machine: its output appended to the run's log after a
//! header naming the attempt, in a process group of its own (a terminal's Ctrl-C reaches the
//! experiment, which passes it on, once, to each run), killed when dropped unreaped so that
//! no run outlives the `garla experiment` that placed it.

use std::io::Write as _;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::error::{Context, Result};

use super::Ended;

/// The path of this garla binary, for the run processes an experiment starts. On Linux a
/// binary replaced while it runs (a rebuild during a long experiment) reads back as
/// `PATH (deleted)`: the path itself, which now holds the new build, is what is meant.
pub fn garla_binary() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the garla binary")?;
    let text = exe.to_string_lossy();
    Ok(text
        .strip_suffix(" (deleted)")
        .map_or_else(|| exe.clone(), PathBuf::from))
}

/// Unix seconds now.
pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Runs `command` to its end with no input and its output dropped; whether it exited with
/// status 0 (false when it could not start).
pub fn quietly(command: &mut Command) -> bool {
    command
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Opens a run's log for appending.
pub fn append_to(log: &Path) -> Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("cannot open {}", log.display()))
}

/// A child process of this one; killed (and reaped) when dropped before it ended.
#[derive(Debug)]
pub struct Spawned {
    child: Child,
}

impl Spawned {
    /// Starts `command` with its stdout and stderr appended to `log`, after the line
    /// `== attempt {attempt} on {host} at unix …: {command}`.
    pub fn start(command: &mut Command, log: &Path, attempt: u32, host: &str) -> Result<Self> {
        let mut file = append_to(log)?;
        writeln!(
            file,
            "== attempt {attempt} on {host} at unix {:.0}: {command:?}",
            unix_now()
        )?;
        command
            .stdin(Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            .process_group(0);
        let child = command.spawn().with_context(|| {
            format!("cannot start {:?}", command.get_program().to_string_lossy())
        })?;
        Ok(Self { child })
    }

    /// Its pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// How it ended, if it has.
    pub fn try_wait(&mut self) -> Result<Option<Ended>> {
        Ok(self.child.try_wait()?.map(|status| Ended {
            success: status.success(),
            description: status.to_string(),
        }))
    }

    /// Whether it still runs.
    pub fn running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// Asks it to checkpoint and stop (SIGINT).
    pub fn interrupt(&self) {
        // SAFETY: kill(2) with the pid of a child this process spawned and has not reaped.
        unsafe {
            libc::kill(self.child.id() as libc::pid_t, libc::SIGINT);
        }
    }
}

impl Drop for Spawned {
    fn drop(&mut self) {
        if self.running() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
