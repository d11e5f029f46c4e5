//! Where an experiment's run processes go and how they are started, watched, signalled and
//! killed: one interface, [`Placement`], with three backends behind it: [`local::Local`]
//! (`--jobs N` slots on this machine), [`hosts::Hosts`] (the slots of a hostfile's machines
//! over ssh) and [`slurm::Slurm`] (the tasks of Slurm job arrays). The experiment's queue
//! ([`crate::queue`]) drives any of them the same way; what a run's process is (a child, an
//! ssh client with a remote pid, an array task) is the backend's own type.

use std::path::Path;

use crate::error::Result;

pub mod hosts;
pub mod local;
pub mod process;
pub mod slurm;

/// One attempt of a run, as the queue asks a backend to start it.
#[derive(Debug, Clone, Copy)]
pub struct Launch<'a> {
    /// The run's index in the experiment (its Slurm array index).
    pub task: usize,
    /// The cores it needs (its Slurm `--cpus-per-task`).
    pub cpus: usize,
    /// The program (the garla binary; any program in a backend's tests).
    pub program: &'a Path,
    /// Its arguments.
    pub args: &'a [String],
    /// The run folder.
    pub dir: &'a Path,
    /// The log its output is appended to, after a header line naming the attempt.
    pub log: &'a Path,
    /// Which attempt of the run this is (1 for the first).
    pub attempt: u32,
}

/// How a run's process ended.
#[derive(Debug, Clone)]
pub struct Ended {
    /// Whether it exited with status 0.
    pub success: bool,
    /// Its exit status or final Slurm state, for the run's error.
    pub description: String,
}

/// A place for run processes. The queue asks for a slot, starts a process in it, polls it
/// until it ends and books the end; everything in between (the hosts, the ssh commands, the
/// Slurm queue) is the backend's.
pub trait Placement {
    /// Where one process goes (a host of a hostfile; nothing to choose for the others).
    type Slot: Copy;
    /// A started process.
    type Process;

    /// A free slot for run `run`, if one may take it now; `None`: wait.
    fn slot_for(&self, run: &str) -> Option<Self::Slot>;
    /// The name of a slot's machine, as the state file records it.
    fn host_name(&self, slot: Self::Slot) -> String;
    /// Starts `launch` in `slot`.
    fn start(&mut self, slot: Self::Slot, launch: &Launch<'_>) -> Result<Self::Process>;
    /// The pid of the run's own process, once known (none for a Slurm task).
    fn pid(&self, process: &Self::Process) -> Option<u32>;
    /// The machine the process is on, as far as is known now.
    fn host_of(&self, process: &Self::Process) -> String;
    /// Hands over what was started since the last call (Slurm submits its array here).
    fn flush(&mut self, _out: &Path) -> Result<()> {
        Ok(())
    }
    /// Reads the state of the processes anew (Slurm's queue).
    fn refresh(&mut self) -> Result<()> {
        Ok(())
    }
    /// How the process ended, if it has.
    fn try_wait(&self, process: &mut Self::Process) -> Result<Option<Ended>>;
    /// Asks the process to checkpoint and stop (SIGINT).
    fn interrupt(&self, process: &Self::Process);
    /// Books the end of a process of run `run`; returns what was learnt about its machine,
    /// for the run's error.
    fn ended(&mut self, run: &str, process: Self::Process, ended: &Ended) -> Option<String>;
    /// Whether no run can be placed any more (every host of a hostfile is down).
    fn exhausted(&self) -> bool {
        false
    }
}
