//! `garla experiment --jobs N`: N run processes at once on this machine.

use std::process::Command;

use crate::error::{Result, bail};

use super::process::Spawned;
use super::{Ended, Launch, Placement};

/// N slots on this machine.
#[derive(Debug)]
pub struct Local {
    slots: usize,
    busy: usize,
}

impl Local {
    /// `slots` processes at once (at least 1).
    pub fn new(slots: usize) -> Result<Self> {
        if slots == 0 {
            bail!("--jobs is 0: run at least one process at a time");
        }
        Ok(Self { slots, busy: 0 })
    }
}

impl Placement for Local {
    type Slot = ();
    type Process = Spawned;

    fn slot_for(&self, _run: &str) -> Option<()> {
        (self.busy < self.slots).then_some(())
    }

    fn host_name(&self, _slot: ()) -> String {
        "localhost".into()
    }

    fn start(&mut self, _slot: (), launch: &Launch<'_>) -> Result<Spawned> {
        let mut command = Command::new(launch.program);
        command.args(launch.args);
        let process = Spawned::start(&mut command, launch.log, launch.attempt, "localhost")?;
        self.busy += 1;
        Ok(process)
    }

    fn pid(&self, process: &Spawned) -> Option<u32> {
        Some(process.pid())
    }

    fn host_of(&self, _process: &Spawned) -> String {
        "localhost".into()
    }

    fn try_wait(&self, process: &mut Spawned) -> Result<Option<Ended>> {
        process.try_wait()
    }

    fn interrupt(&self, process: &Spawned) {
        process.interrupt();
    }

    fn ended(&mut self, _run: &str, _process: Spawned, _ended: &Ended) -> Option<String> {
        self.busy = self.busy.saturating_sub(1);
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn launch<'a>(
        dir: &'a std::path::Path,
        args: &'a [String],
        log: &'a std::path::Path,
    ) -> Launch<'a> {
        Launch {
            task: 0,
            cpus: 1,
            program: std::path::Path::new("/bin/sh"),
            args,
            dir,
            log,
            attempt: 1,
        }
    }

    #[test]
    fn local_slots_are_counted_and_a_process_ends_with_its_status_in_its_log() {
        let tmp = tempfile::tempdir().unwrap();
        let log = tmp.path().join("garla.log");
        let mut p = Local::new(1).unwrap();
        assert!(Local::new(0).is_err());
        assert_eq!(p.slot_for("a"), Some(()));
        assert_eq!(p.host_name(()), "localhost");
        let args = ["-c".to_string(), "echo hello; exit 3".to_string()];
        let mut process = p.start((), &launch(tmp.path(), &args, &log)).unwrap();
        assert_eq!(p.slot_for("b"), None, "the one slot is taken");
        let ended = loop {
            if let Some(ended) = p.try_wait(&mut process).unwrap() {
                break ended;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert!(
            !ended.success && ended.description.contains('3'),
            "{ended:?}"
        );
        assert_eq!(p.ended("a", process, &ended), None);
        assert_eq!(p.slot_for("b"), Some(()), "freed");
        let text = std::fs::read_to_string(&log).unwrap();
        assert!(
            text.starts_with("== attempt 1 on localhost") && text.ends_with("hello\n"),
            "{text}"
        );
    }

    #[test]
    fn an_interrupted_process_stops_and_a_dropped_one_is_killed() {
        let tmp = tempfile::tempdir().unwrap();
        let log = tmp.path().join("garla.log");
        let mut p = Local::new(2).unwrap();
        // Python, not a shell trap: a shell started with SIGINT ignored (any background job of
        // a non-interactive shell, such as `cargo test &`) may not trap it (POSIX), and this
        // test then waited for ever. The program says when its handler is in place (in words
        // its command line, which the log's header repeats, does not hold).
        let program = "import signal, sys, time\n\
                       signal.signal(signal.SIGINT, lambda *_: sys.exit(7))\n\
                       print('handler ' + 'installed', flush=True)\n\
                       while True: time.sleep(0.01)";
        let args = ["-c".to_string(), format!("exec python3 -c \"{program}\"")];
        let mut process = p.start((), &launch(tmp.path(), &args, &log)).unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while !std::fs::read_to_string(&log)
            .unwrap_or_default()
            .contains("handler installed")
        {
            assert!(
                std::time::Instant::now() < deadline,
                "python3 did not start"
            );
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        p.interrupt(&process);
        let ended = loop {
            if let Some(ended) = p.try_wait(&mut process).unwrap() {
                break ended;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert!(ended.description.contains('7'), "{ended:?}");
        let args = ["-c".to_string(), "sleep 60".to_string()];
        let process = p.start((), &launch(tmp.path(), &args, &log)).unwrap();
        let pid = process.pid();
        drop(process);
        assert!(
            !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            "a dropped process is killed and reaped"
        );
    }
}
