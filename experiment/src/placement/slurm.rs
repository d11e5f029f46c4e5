//! `garla experiment --slurm`: an experiment's runs as one Slurm job array, one run per task,
//! submitted with `sbatch` from the template `cluster/garla.slurm` (the one source of the job
//! script; with `GARLA_EXPERIMENT_TASKS` set it runs `garla experiment task`, which becomes
//! the task's `garla train`). `garla experiment` stays up on the submitting machine, watches
//! the tasks with `squeue`, resubmits a task whose run ended short of its target (it resumes
//! from its checkpoint) and writes the results when all are done. The runs' folders must be
//! on a filesystem the nodes share with the submitting machine, at the same paths.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write as _;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::error::{Context, Result, bail, invalid, read_json};
use serde::{Deserialize, Serialize};

use super::process::{append_to, garla_binary, quietly, unix_now};
use super::{Ended, Launch, Placement};

/// The tasks file in the experiment folder: each task's `garla` command line and log.
pub const TASKS_FILE: &str = "slurm-tasks.json";
/// The environment variable that puts the template in array-task mode.
pub const TASKS_ENV: &str = "GARLA_EXPERIMENT_TASKS";

/// What `--slurm` was given.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// `sbatch --partition`.
    pub partition: Option<String>,
    /// `sbatch --time` (a run's wall-clock limit; a run that reaches it is resubmitted).
    pub time: Option<String>,
    /// More `sbatch` options, each one word (`--account=lab`, `--mem=8G`).
    pub extra: Vec<String>,
    /// The job script template.
    pub template: PathBuf,
}

/// One task of the array.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SlurmTask {
    /// The `garla` arguments of its run's current attempt.
    pub args: Vec<String>,
    /// The run's `garla.log`, appended to.
    pub log: PathBuf,
}

/// Where a submitted task stands, from `squeue`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TaskState {
    /// Slurm's state name (`PENDING`, `RUNNING`, `COMPLETED`, `CANCELLED`, …).
    pub state: String,
    /// The node it runs on (empty while pending).
    pub node: String,
}

impl TaskState {
    /// Whether the task is over (Slurm will not run it again by itself).
    pub fn ended(&self) -> bool {
        matches!(
            self.state.as_str(),
            "COMPLETED"
                | "FAILED"
                | "CANCELLED"
                | "TIMEOUT"
                | "NODE_FAIL"
                | "PREEMPTED"
                | "OUT_OF_MEMORY"
                | "BOOT_FAIL"
                | "DEADLINE"
        )
    }
}

/// The template next to this binary's checkout (`target/*/garla` → `cluster/garla.slurm`),
/// else `cluster/garla.slurm` from the current folder.
pub fn default_template() -> PathBuf {
    garla_binary()
        .ok()
        .and_then(|exe| {
            let file = exe.ancestors().nth(3)?.join("cluster/garla.slurm");
            file.is_file().then_some(file)
        })
        .unwrap_or_else(|| PathBuf::from("cluster/garla.slurm"))
}

/// Adds `tasks` (by task index) to the experiment's tasks file.
pub fn write_tasks(out: &Path, tasks: &BTreeMap<usize, SlurmTask>) -> Result<()> {
    let path = out.join(TASKS_FILE);
    let mut all: BTreeMap<String, SlurmTask> = read_json(&path).unwrap_or_default();
    all.extend(tasks.iter().map(|(i, t)| (i.to_string(), t.clone())));
    garla_support::fs::write_atomic(&path, serde_json::to_string_pretty(&all)?.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The task indices as Slurm lists them: `0,3,4`.
fn comma_list(indices: &[usize]) -> String {
    let list: Vec<String> = indices.iter().map(usize::to_string).collect();
    list.join(",")
}

/// Submits the tasks `indices` of the experiment in `out` as one array job; its job id.
pub fn submit(
    options: &SlurmOptions,
    out: &Path,
    indices: &[usize],
    cpus_per_task: usize,
    exe: &Path,
) -> Result<String> {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "experiment".into());
    let logs = out.join("slurm");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let mut command = Command::new("sbatch");
    command
        .arg("--parsable")
        .arg(format!("--array={}", comma_list(indices)))
        .arg(format!("--job-name=garla-{name}"))
        .args(["--nodes=1", "--ntasks=1"])
        .arg(format!("--cpus-per-task={}", cpus_per_task.max(1)))
        .arg(format!("--output={}/%A_%a.out", logs.display()))
        // Five minutes before a time limit the task's garla train gets SIGINT, checkpoints
        // and exits; the experiment resubmits it.
        .arg("--signal=B:INT@300")
        .arg(format!(
            "--export=ALL,{TASKS_ENV}={},GARLA_BIN={}",
            out.join(TASKS_FILE).display(),
            exe.display()
        ));
    if let Some(partition) = &options.partition {
        command.arg(format!("--partition={partition}"));
    }
    if let Some(time) = &options.time {
        command.arg(format!("--time={time}"));
    }
    command.args(&options.extra).arg(&options.template);
    let output = command
        .stdin(Stdio::null())
        .output()
        .context("cannot run sbatch")?;
    if !output.status.success() {
        bail!(
            "sbatch refused the array ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    // --parsable prints `jobid` or `jobid;cluster`.
    let text = String::from_utf8_lossy(&output.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed no job id: {text:?}");
    }
    Ok(id)
}

/// The states of every task of `jobs` that Slurm still knows (`squeue -t all`), by task id
/// (`JOB_INDEX`).
pub fn query(jobs: &[String]) -> Result<BTreeMap<String, TaskState>> {
    if jobs.is_empty() {
        return Ok(BTreeMap::new());
    }
    let output = Command::new("squeue")
        .args(["-h", "-r", "-t", "all", "-o", "%i|%T|%N"])
        .arg(format!("--jobs={}", jobs.join(",")))
        .stdin(Stdio::null())
        .output()
        .context("cannot run squeue")?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        // Jobs that aged out of the controller's memory: none of them is known any more.
        if stderr.contains("Invalid job id") {
            return Ok(BTreeMap::new());
        }
        bail!("squeue failed ({}): {}", output.status, stderr.trim());
    }
    Ok(parse_squeue(&String::from_utf8_lossy(&output.stdout)))
}

/// Parses `squeue -o "%i|%T|%N"` lines.
pub fn parse_squeue(text: &str) -> BTreeMap<String, TaskState> {
    text.lines()
        .filter_map(|line| {
            let mut f = line.trim().split('|');
            let id = f.next()?.to_string();
            let state = f.next()?.to_string();
            let node = f.next().unwrap_or("").to_string();
            (!id.is_empty()).then_some((id, TaskState { state, node }))
        })
        .collect()
}

/// Signals the batch shell of a task (its `garla train`: `INT` checkpoints and stops it), or
/// cancels it outright with `signal` `None`. Best effort.
pub fn cancel(task: &str, signal: Option<&str>) {
    let mut command = Command::new("scancel");
    if let Some(signal) = signal {
        command.args(["--batch", "--signal", signal]);
    }
    quietly(command.arg(task));
}

/// `garla experiment task --tasks FILE --index I`: becomes task `I`'s `garla` command line,
/// its output appended to its run's log. Only returns on error.
pub fn run_task(tasks: &Path, index: usize) -> Result<()> {
    let all: BTreeMap<String, SlurmTask> = read_json(tasks)?;
    let task = all.get(&index.to_string()).ok_or_else(|| {
        invalid!(
            "{} has no task {index}: was it written by this experiment?",
            tasks.display()
        )
    })?;
    let log = append_to(&task.log)?;
    let exe = garla_binary()?;
    let error = Command::new(exe)
        .args(&task.args)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .exec();
    Err(error).context("cannot become the task's garla train")
}

/// The tasks of Slurm job arrays, as many at once as the cluster gives: runs started between
/// two polls are submitted together as one array ([`Placement::flush`]), and the queue is
/// read at most every 2 s.
#[derive(Debug)]
pub struct Slurm {
    options: SlurmOptions,
    /// The garla binary the tasks run (`GARLA_BIN`).
    program: Option<PathBuf>,
    /// Tasks started since the last flush, by task index.
    unsubmitted: BTreeMap<usize, SlurmTask>,
    /// The task id (`JOB_INDEX`) of each submitted task index.
    task_ids: BTreeMap<usize, String>,
    /// The last `squeue` reading, and when it was taken.
    task_states: BTreeMap<String, TaskState>,
    last_query: Option<Instant>,
    cpus_per_task: usize,
}

/// A run's Slurm array task, by its index in the experiment.
#[derive(Debug)]
pub struct SlurmProcess {
    index: usize,
}

impl Slurm {
    /// Checks that Slurm's client commands are here and the template exists.
    pub fn new(options: SlurmOptions) -> Result<Self> {
        for tool in ["sbatch", "squeue", "scancel"] {
            if !quietly(Command::new(tool).arg("--version")) {
                bail!(
                    "{tool} is not installed here: --slurm submits with Slurm's client commands \
                     (sbatch, squeue, scancel); run garla experiment on a machine of the cluster \
                     (a login node), or install them (Debian: apt-get install slurm-client)"
                );
            }
        }
        if !options.template.is_file() {
            bail!(
                "the job script template {} is missing: pass --slurm-template FILE (the checkout's \
                 cluster/garla.slurm)",
                options.template.display()
            );
        }
        Ok(Self {
            options,
            program: None,
            unsubmitted: BTreeMap::new(),
            task_ids: BTreeMap::new(),
            task_states: BTreeMap::new(),
            last_query: None,
            cpus_per_task: 1,
        })
    }
}

impl Placement for Slurm {
    type Slot = ();
    type Process = SlurmProcess;

    fn slot_for(&self, _run: &str) -> Option<()> {
        Some(())
    }

    fn host_name(&self, _slot: ()) -> String {
        "slurm".into()
    }

    fn start(&mut self, _slot: (), launch: &Launch<'_>) -> Result<SlurmProcess> {
        writeln!(
            append_to(launch.log)?,
            "== attempt {} as Slurm array task {} at unix {:.0}: garla {}",
            launch.attempt,
            launch.task,
            unix_now(),
            launch.args.join(" ")
        )?;
        self.program = Some(launch.program.to_path_buf());
        self.cpus_per_task = self.cpus_per_task.max(launch.cpus);
        self.task_ids.remove(&launch.task);
        self.unsubmitted.insert(
            launch.task,
            SlurmTask {
                args: launch.args.to_vec(),
                log: launch.log.to_path_buf(),
            },
        );
        Ok(SlurmProcess { index: launch.task })
    }

    fn pid(&self, _process: &SlurmProcess) -> Option<u32> {
        None
    }

    /// Its node once it runs (with its task id).
    fn host_of(&self, process: &SlurmProcess) -> String {
        match self.task_ids.get(&process.index) {
            Some(id) => match self.task_states.get(id) {
                Some(state) if !state.node.is_empty() => format!("{} (slurm {id})", state.node),
                _ => format!("slurm {id}, pending"),
            },
            None => "slurm, unsubmitted".into(),
        }
    }

    /// Submits the tasks started since the last call as one job array.
    fn flush(&mut self, out: &Path) -> Result<()> {
        if self.unsubmitted.is_empty() {
            return Ok(());
        }
        write_tasks(out, &self.unsubmitted)?;
        let indices: Vec<usize> = self.unsubmitted.keys().copied().collect();
        let program = self.program.clone().map_or_else(garla_binary, Ok)?;
        let job = submit(&self.options, out, &indices, self.cpus_per_task, &program)?;
        eprintln!(
            "submitted Slurm array job {job} (tasks {})",
            comma_list(&indices)
        );
        self.task_ids
            .extend(indices.into_iter().map(|i| (i, format!("{job}_{i}"))));
        self.unsubmitted.clear();
        // Read the queue at the next poll.
        self.last_query = None;
        Ok(())
    }

    /// Reads the Slurm queue (at most every 2 s).
    fn refresh(&mut self) -> Result<()> {
        if self.task_ids.is_empty()
            || self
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
        self.task_states = query(&jobs.into_iter().collect::<Vec<_>>())?;
        self.last_query = Some(Instant::now());
        Ok(())
    }

    fn try_wait(&self, process: &mut SlurmProcess) -> Result<Option<Ended>> {
        let (Some(id), Some(_)) = (self.task_ids.get(&process.index), self.last_query) else {
            return Ok(None);
        };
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

    /// Signals the task's batch shell (its `garla train` checkpoints and stops).
    fn interrupt(&self, process: &SlurmProcess) {
        if let Some(id) = self.task_ids.get(&process.index) {
            cancel(id, Some("INT"));
        }
    }

    fn ended(&mut self, _run: &str, process: SlurmProcess, _ended: &Ended) -> Option<String> {
        self.task_ids.remove(&process.index);
        None
    }
}

/// The experiment's tasks are cancelled when it ends without them (it failed on its own).
impl Drop for Slurm {
    fn drop(&mut self) {
        for id in self.task_ids.values() {
            cancel(id, None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines_give_each_task_its_state_and_node() {
        let states = parse_squeue("12_0|RUNNING|node01\n12_1|PENDING|\n13_2|CANCELLED|node02\n");
        assert_eq!(states.len(), 3);
        assert_eq!(states["12_0"].node, "node01");
        assert!(!states["12_0"].ended());
        assert!(!states["12_1"].ended());
        assert!(states["13_2"].ended());
        assert!(
            !TaskState {
                state: "COMPLETING".into(),
                node: String::new()
            }
            .ended(),
            "a completing task still holds its run"
        );
    }

    #[test]
    fn the_tasks_file_keeps_earlier_tasks_when_some_are_rewritten() {
        let dir = tempfile::tempdir().unwrap();
        let task = |arg: &str| SlurmTask {
            args: vec!["train".into(), arg.into()],
            log: dir.path().join("garla.log"),
        };
        write_tasks(dir.path(), &[(0, task("a")), (1, task("b"))].into()).unwrap();
        write_tasks(dir.path(), &[(1, task("--resume"))].into()).unwrap();
        let all: BTreeMap<String, SlurmTask> = read_json(&dir.path().join(TASKS_FILE)).unwrap();
        assert_eq!(all["0"].args[1], "a");
        assert_eq!(all["1"].args[1], "--resume");
    }
}
