//! Where an experiment's run processes go and how they are started, watched, signalled and
//! killed: `jobs` slots on this machine, the slots of a hostfile's machines over ssh
//! (`crate::commands::hosts`), or the tasks of a Slurm job array (`crate::commands::slurm`).
//! A run that failed on a host is retried on another host with a free slot when there is
//! one; a host that stops answering ssh takes no more runs.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write as _;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use anyhow::Context;

use crate::commands::hosts::{self, Host};
use crate::commands::slurm::{self, SlurmOptions, SlurmTask, TaskState};

/// The machines of a `--hosts` experiment and the ssh command that reaches them.
#[derive(Debug, Clone)]
pub struct Remote {
    /// The hosts, in hostfile order.
    pub hosts: Vec<Host>,
    /// The ssh command's words.
    pub ssh: Vec<String>,
}

/// Where runs may go.
#[derive(Debug, Clone)]
pub enum Slots {
    /// `n` processes at once on this machine.
    Local(usize),
    /// The slots of these hosts, over ssh.
    Hosts(Remote),
    /// Tasks of Slurm job arrays (as many at once as the cluster gives).
    Slurm(SlurmOptions),
}

/// The path of this garla binary, for the run processes an experiment starts. On Linux a
/// binary replaced while it runs (a rebuild during a long experiment) reads back as
/// `PATH (deleted)`: the path itself, which now holds the new build, is what is meant.
pub fn garla_binary() -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the garla binary")?;
    let text = exe.to_string_lossy();
    Ok(match text.strip_suffix(" (deleted)") {
        Some(path) => PathBuf::from(path),
        None => exe,
    })
}

/// The slots of an experiment from the command line: `--hosts HOSTFILE` (each host checked
/// over ssh first: it answers and sees this garla binary), else `--jobs N` here (default:
/// one per core).
pub fn slots_from(hostfile: Option<&Path>, jobs: Option<usize>) -> anyhow::Result<Slots> {
    let Some(hostfile) = hostfile else {
        return Ok(Slots::Local(jobs.unwrap_or_else(|| {
            crate::commands::truth::threads_or_cores(None)
        })));
    };
    let hosts = hosts::read_hostfile(hostfile)?;
    let ssh = hosts::ssh_command()?;
    let exe = garla_binary()?;
    for host in &hosts {
        hosts::preflight(&ssh, host, &exe)
            .with_context(|| format!("in the hostfile {}", hostfile.display()))?;
    }
    Ok(Slots::Hosts(Remote { hosts, ssh }))
}

/// The slot a process was given: this machine, or host `i` of the hostfile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Slot {
    /// This machine.
    Local,
    /// Host `i` of [`Remote::hosts`].
    Host(usize),
    /// A Slurm array task.
    Slurm,
}

/// How a run's process ended.
#[derive(Debug, Clone)]
pub struct Ended {
    /// Whether it exited with status 0.
    pub success: bool,
    /// Its exit status or final Slurm state, for the run's error.
    pub description: String,
}

/// The bookkeeping of placement: what runs where, which hosts are down, where each run failed.
#[derive(Debug)]
pub struct Placer {
    slots: Slots,
    busy: BTreeMap<Slot, usize>,
    down: BTreeSet<usize>,
    failed_on: BTreeMap<String, BTreeSet<usize>>,
    /// Slurm: tasks started since the last [`Placer::flush`], by task index.
    unsubmitted: BTreeMap<usize, SlurmTask>,
    /// Slurm: the task id (`JOB_INDEX`) of each submitted task index.
    task_ids: BTreeMap<usize, String>,
    /// Slurm: the last `squeue` reading, and when it was taken.
    task_states: BTreeMap<String, TaskState>,
    last_query: Option<Instant>,
    cpus_per_task: usize,
}

impl Placer {
    /// Starts with every slot free.
    pub fn new(slots: Slots) -> Self {
        Self {
            slots,
            busy: BTreeMap::new(),
            down: BTreeSet::new(),
            failed_on: BTreeMap::new(),
            unsubmitted: BTreeMap::new(),
            task_ids: BTreeMap::new(),
            task_states: BTreeMap::new(),
            last_query: None,
            cpus_per_task: 1,
        }
    }

    /// Whether no host can take a run any more (every host of a hostfile is down).
    pub fn exhausted(&self) -> bool {
        match &self.slots {
            Slots::Local(_) | Slots::Slurm(_) => false,
            Slots::Hosts(remote) => self.down.len() == remote.hosts.len(),
        }
    }

    /// A free slot for run `name`, if one may take it now: on this machine; or on a host that
    /// is up, has a free slot and has not failed this run, or, when every host that is up
    /// has failed it, on any of them with a free slot. `None`: wait.
    pub fn slot_for(&self, name: &str) -> Option<Slot> {
        match &self.slots {
            Slots::Local(n) => {
                (self.busy.get(&Slot::Local).copied().unwrap_or(0) < *n).then_some(Slot::Local)
            }
            Slots::Slurm(_) => Some(Slot::Slurm),
            Slots::Hosts(remote) => {
                let up: Vec<usize> = (0..remote.hosts.len())
                    .filter(|i| !self.down.contains(i))
                    .collect();
                let failed = self.failed_on.get(name);
                let fresh: Vec<usize> = up
                    .iter()
                    .copied()
                    .filter(|i| failed.is_none_or(|f| !f.contains(i)))
                    .collect();
                let candidates = if fresh.is_empty() { up } else { fresh };
                // The candidate with the most free slots (hostfile order among equals).
                candidates
                    .into_iter()
                    .map(|i| {
                        let used = self.busy.get(&Slot::Host(i)).copied().unwrap_or(0);
                        (remote.hosts[i].slots.saturating_sub(used), i)
                    })
                    .filter(|&(free, _)| free > 0)
                    .max_by_key(|&(free, i)| (free, std::cmp::Reverse(i)))
                    .map(|(_, i)| Slot::Host(i))
            }
        }
    }

    /// The name of a slot's machine, as the state file records it.
    pub fn host_name(&self, slot: Slot) -> String {
        match (slot, &self.slots) {
            (Slot::Host(i), Slots::Hosts(remote)) => remote.hosts[i].destination.clone(),
            (Slot::Slurm, _) => "slurm".into(),
            _ => "localhost".into(),
        }
    }

    /// The machine a run's process is on: for a Slurm task, its node once it runs (with its
    /// task id), else the slot's host.
    pub fn host_of(&self, running: &Running) -> String {
        match &running.kind {
            Kind::Slurm { index } => match self.task_ids.get(index) {
                Some(id) => match self.task_states.get(id) {
                    Some(state) if !state.node.is_empty() => {
                        format!("{} (slurm {id})", state.node)
                    }
                    _ => format!("slurm {id}, pending"),
                },
                None => "slurm, unsubmitted".into(),
            },
            Kind::Process { .. } => self.host_name(running.slot),
        }
    }

    fn remote(&self) -> Option<&Remote> {
        match &self.slots {
            Slots::Hosts(remote) => Some(remote),
            Slots::Local(_) | Slots::Slurm(_) => None,
        }
    }

    /// Starts `args` (a `garla` command line) for run `name` in `slot`; its stdout and stderr
    /// are appended to `log`, after a header line naming the attempt.
    /// `task` is the run's index in the experiment (its Slurm array index); `cpus` the
    /// cores it needs (its Slurm `--cpus-per-task`).
    #[allow(clippy::too_many_arguments)]
    pub fn start(
        &mut self,
        slot: Slot,
        task: usize,
        cpus: usize,
        run_dir: &Path,
        args: &[String],
        log: &Path,
        attempt: u32,
    ) -> anyhow::Result<Running> {
        if slot == Slot::Slurm {
            writeln!(
                append_to(log)?,
                "== attempt {attempt} as Slurm array task {task} at unix {:.0}: garla {}",
                crate::commands::jobs::unix_now(),
                args.join(" ")
            )?;
            self.cpus_per_task = self.cpus_per_task.max(cpus);
            self.task_ids.remove(&task);
            self.unsubmitted.insert(
                task,
                SlurmTask {
                    args: args.to_vec(),
                    log: log.to_path_buf(),
                },
            );
            return Ok(Running {
                slot,
                kind: Kind::Slurm { index: task },
            });
        }
        let exe = garla_binary()?;
        let pid_file = hosts::pid_file(run_dir);
        let mut command = match (slot, self.remote()) {
            (Slot::Host(i), Some(remote)) => {
                let _ = std::fs::remove_file(&pid_file);
                let cwd = std::env::current_dir().context("cannot read the current folder")?;
                let line = hosts::run_line(&cwd, &pid_file, &exe, args)?;
                hosts::remote(&remote.ssh, &remote.hosts[i].destination, &line)
            }
            _ => {
                let mut command = Command::new(&exe);
                command.args(args);
                command
            }
        };
        let mut file = append_to(log)?;
        writeln!(
            file,
            "== attempt {attempt} on {} at unix {:.0}: {command:?}",
            self.host_name(slot),
            crate::commands::jobs::unix_now()
        )?;
        command
            .stdin(std::process::Stdio::null())
            .stdout(file.try_clone()?)
            .stderr(file)
            // Its own process group: a terminal's Ctrl-C reaches the experiment, which passes
            // it on, once, to each run.
            .process_group(0);
        let child = command.spawn().with_context(|| {
            format!("cannot start {:?}", command.get_program().to_string_lossy())
        })?;
        *self.busy.entry(slot).or_default() += 1;
        Ok(Running {
            slot,
            kind: Kind::Process {
                child,
                pid_file,
                remote: match slot {
                    Slot::Host(i) => self
                        .remote()
                        .map(|r| (r.ssh.clone(), r.hosts[i].destination.clone())),
                    _ => None,
                },
            },
        })
    }

    /// Submits the Slurm tasks started since the last call as one job array (nothing to do
    /// for processes, which start at once).
    pub fn flush(&mut self, out: &Path) -> anyhow::Result<()> {
        let Slots::Slurm(options) = &self.slots else {
            return Ok(());
        };
        if self.unsubmitted.is_empty() {
            return Ok(());
        }
        slurm::write_tasks(out, &self.unsubmitted)?;
        let indices: Vec<usize> = self.unsubmitted.keys().copied().collect();
        let job = slurm::submit(options, out, &indices, self.cpus_per_task)?;
        eprintln!(
            "submitted Slurm array job {job} (tasks {})",
            indices
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(",")
        );
        for index in indices {
            self.task_ids.insert(index, format!("{job}_{index}"));
        }
        self.unsubmitted.clear();
        // Read the queue at the next poll.
        self.last_query = None;
        Ok(())
    }

    /// Reads the Slurm queue (at most every 2 s; nothing to do for processes).
    pub fn refresh(&mut self) -> anyhow::Result<()> {
        if !matches!(self.slots, Slots::Slurm(_)) || self.task_ids.is_empty() {
            return Ok(());
        }
        if self
            .last_query
            .is_some_and(|t| t.elapsed() < Duration::from_secs(2))
        {
            return Ok(());
        }
        let jobs: BTreeSet<String> = self
            .task_ids
            .values()
            .filter_map(|id| id.split('_').next().map(str::to_string))
            .collect();
        self.task_states = slurm::query(&jobs.into_iter().collect::<Vec<_>>())?;
        self.last_query = Some(Instant::now());
        Ok(())
    }

    /// How `running` ended, if it has.
    pub fn try_wait(&self, running: &mut Running) -> anyhow::Result<Option<Ended>> {
        match &mut running.kind {
            Kind::Process { child, .. } => Ok(child.try_wait()?.map(|status| Ended {
                success: status.success(),
                description: status.to_string(),
            })),
            Kind::Slurm { index } => {
                let Some(id) = self.task_ids.get(index) else {
                    return Ok(None);
                };
                if self.last_query.is_none() {
                    return Ok(None);
                }
                Ok(match self.task_states.get(id) {
                    Some(state) if !state.ended() => None,
                    Some(state) => Some(Ended {
                        success: state.state == "COMPLETED",
                        description: format!("Slurm task {id} {}", state.state),
                    }),
                    None => Some(Ended {
                        success: false,
                        description: format!("Slurm task {id} left the queue"),
                    }),
                })
            }
        }
    }

    /// Asks the run's process to checkpoint and stop (SIGINT).
    pub fn interrupt(&self, running: &Running) {
        match &running.kind {
            Kind::Process {
                remote: Some((ssh, host)),
                pid_file,
                ..
            } => hosts::signal(ssh, host, pid_file, "INT"),
            // SAFETY: kill(2) with the pid of a child this process spawned and has not yet
            // reaped.
            Kind::Process { child, .. } => unsafe {
                libc::kill(child.id() as libc::pid_t, libc::SIGINT);
            },
            Kind::Slurm { index } => {
                if let Some(id) = self.task_ids.get(index) {
                    slurm::cancel(id, Some("INT"));
                }
            }
        }
    }

    /// Books the end of `running`'s process. When it ended abnormally on a host, the run
    /// will prefer other hosts, and a host that no longer answers ssh takes no more runs;
    /// returns what was learnt about the host, for the run's error.
    pub fn ended(&mut self, name: &str, running: &Running, ended: &Ended) -> Option<String> {
        if let Some(used) = self.busy.get_mut(&running.slot) {
            *used = used.saturating_sub(1);
        }
        if let Kind::Slurm { index } = running.kind {
            self.task_ids.remove(&index);
        }
        let Slot::Host(i) = running.slot else {
            return None;
        };
        if ended.success {
            return None;
        }
        self.failed_on
            .entry(name.to_string())
            .or_default()
            .insert(i);
        let remote = self.remote()?;
        let host = remote.hosts[i].destination.clone();
        if hosts::answers(&remote.ssh, &host) {
            None
        } else {
            self.down.insert(i);
            Some(format!(
                "host {host} no longer answers ssh: it takes no more runs"
            ))
        }
    }
}

/// Opens a run's log for appending.
pub fn append_to(log: &Path) -> anyhow::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("cannot open {}", log.display()))
}

/// A run's process: on this machine, the local ssh client of a remote one, or a Slurm array
/// task. A process is killed when dropped unreaped (the experiment failed on its own), so
/// that no run outlives the `garla experiment` that placed it; the [`Placer`] cancels its
/// Slurm tasks when it is dropped.
#[derive(Debug)]
pub struct Running {
    /// Where it runs.
    pub slot: Slot,
    kind: Kind,
}

#[derive(Debug)]
enum Kind {
    Process {
        child: Child,
        pid_file: PathBuf,
        remote: Option<(Vec<String>, String)>,
    },
    Slurm {
        index: usize,
    },
}

impl Running {
    /// The pid of the run's own process: the local child, or the remote one once its shell
    /// has written it (none for a Slurm task).
    pub fn pid(&self) -> Option<u32> {
        match &self.kind {
            Kind::Process {
                remote: Some(_),
                pid_file,
                ..
            } => hosts::read_pid(pid_file),
            Kind::Process { child, .. } => Some(child.id()),
            Kind::Slurm { .. } => None,
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Kind::Process {
            child,
            pid_file,
            remote,
        } = &mut self.kind
            && let Ok(None) = child.try_wait()
        {
            if let Some((ssh, host)) = remote {
                hosts::signal(ssh, host, pid_file, "TERM");
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Drop for Placer {
    fn drop(&mut self) {
        for id in self.task_ids.values() {
            slurm::cancel(id, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn placer(slots: &[usize]) -> Placer {
        Placer::new(Slots::Hosts(Remote {
            hosts: slots
                .iter()
                .enumerate()
                .map(|(i, &slots)| Host {
                    destination: format!("h{i}"),
                    slots,
                })
                .collect(),
            ssh: vec!["ssh".into()],
        }))
    }

    #[test]
    fn runs_fill_the_freest_host_and_a_failed_run_moves_to_another() {
        let mut p = placer(&[1, 2]);
        assert_eq!(p.slot_for("a"), Some(Slot::Host(1)));
        *p.busy.entry(Slot::Host(1)).or_default() += 1;
        // One free slot on each: hostfile order.
        assert_eq!(p.slot_for("b"), Some(Slot::Host(0)));
        // `a` failed on h0: it waits for h1 rather than go back to h0.
        p.failed_on.entry("a".into()).or_default().insert(0);
        *p.busy.entry(Slot::Host(1)).or_default() += 1;
        assert_eq!(p.slot_for("a"), None);
        assert_eq!(p.slot_for("b"), Some(Slot::Host(0)));
        // Once it failed on every host that is up, any free slot will do.
        p.failed_on.entry("a".into()).or_default().insert(1);
        assert_eq!(p.slot_for("a"), Some(Slot::Host(0)));
        // A host that is down takes nothing; with every host down, nothing can run.
        p.down.insert(0);
        assert_eq!(p.slot_for("b"), None);
        assert!(!p.exhausted());
        p.down.insert(1);
        assert!(p.exhausted());
    }

    #[test]
    fn local_slots_are_counted() {
        let mut p = Placer::new(Slots::Local(2));
        assert_eq!(p.slot_for("a"), Some(Slot::Local));
        *p.busy.entry(Slot::Local).or_default() += 2;
        assert_eq!(p.slot_for("a"), None);
        assert_eq!(p.host_name(Slot::Local), "localhost");
    }
}
