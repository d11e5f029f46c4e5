//! `garla experiment --slurm`: an experiment's runs as one Slurm job array, one run per task,
//! submitted with `sbatch` from the template `cluster/garla.slurm` (the one source of the job
//! script; with `GARLA_EXPERIMENT_TASKS` set it runs `garla experiment task`, which becomes
//! the task's `garla train`). `garla experiment` stays up on the submitting machine, watches
//! the tasks with `squeue`, resubmits a task whose run ended short of its target (it resumes
//! from its checkpoint) and writes the results when all are done. The runs' folders must be
//! on a filesystem the nodes share with the submitting machine, at the same paths.

use std::collections::BTreeMap;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::Context;
use serde::{Deserialize, Serialize};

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

/// Checks that Slurm's client commands are here, and finds the template.
pub fn check(options: &SlurmOptions) -> anyhow::Result<()> {
    for tool in ["sbatch", "squeue", "scancel"] {
        let found = Command::new(tool)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if !found {
            anyhow::bail!(
                "{tool} is not installed here: --slurm submits with Slurm's client commands \
                 (sbatch, squeue, scancel); run garla experiment on a machine of the cluster \
                 (a login node), or install them (Debian: apt-get install slurm-client)"
            );
        }
    }
    if !options.template.is_file() {
        anyhow::bail!(
            "the job script template {} is missing: pass --slurm-template FILE (the checkout's \
             cluster/garla.slurm)",
            options.template.display()
        );
    }
    Ok(())
}

/// The template next to this binary's checkout (`target/*/garla` → `cluster/garla.slurm`),
/// else `cluster/garla.slurm` from the current folder.
pub fn default_template() -> PathBuf {
    crate::commands::placement::garla_binary()
        .ok()
        .and_then(|exe| {
            let file = exe
                .parent()?
                .parent()?
                .parent()?
                .join("cluster/garla.slurm");
            file.is_file().then_some(file)
        })
        .unwrap_or_else(|| PathBuf::from("cluster/garla.slurm"))
}

/// Adds `tasks` (by task index) to the experiment's tasks file.
pub fn write_tasks(out: &Path, tasks: &BTreeMap<usize, SlurmTask>) -> anyhow::Result<()> {
    let path = out.join(TASKS_FILE);
    let mut all = read_tasks(&path).unwrap_or_default();
    all.extend(tasks.iter().map(|(i, t)| (i.to_string(), t.clone())));
    let partial = path.with_extension("json.partial");
    std::fs::write(&partial, serde_json::to_string_pretty(&all)?)
        .with_context(|| format!("cannot write {}", partial.display()))?;
    std::fs::rename(&partial, &path).with_context(|| format!("cannot write {}", path.display()))
}

fn read_tasks(path: &Path) -> anyhow::Result<BTreeMap<String, SlurmTask>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is malformed", path.display()))
}

/// Submits the tasks `indices` of the experiment in `out` as one array job; its job id.
pub fn submit(
    options: &SlurmOptions,
    out: &Path,
    indices: &[usize],
    cpus_per_task: usize,
) -> anyhow::Result<String> {
    let exe = crate::commands::placement::garla_binary()?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "experiment".into());
    let logs = out.join("slurm");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let list: Vec<String> = indices.iter().map(usize::to_string).collect();
    let mut command = Command::new("sbatch");
    command
        .arg("--parsable")
        .arg(format!("--array={}", list.join(",")))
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
        anyhow::bail!(
            "sbatch refused the array ({}): {}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    // --parsable prints `jobid` or `jobid;cluster`.
    let text = String::from_utf8_lossy(&output.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        anyhow::bail!("sbatch printed no job id: {text:?}");
    }
    Ok(id)
}

/// The states of every task of `jobs` that Slurm still knows (`squeue -t all`), by task id
/// (`JOB_INDEX`).
pub fn query(jobs: &[String]) -> anyhow::Result<BTreeMap<String, TaskState>> {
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
        anyhow::bail!("squeue failed ({}): {}", output.status, stderr.trim());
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
    let _ = command
        .arg(task)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
}

/// `garla experiment task --tasks FILE --index I`: becomes task `I`'s `garla` command line,
/// its output appended to its run's log. Only returns on error.
pub fn run_task(tasks: &Path, index: usize) -> anyhow::Result<()> {
    let all = read_tasks(tasks)?;
    let task = all.get(&index.to_string()).with_context(|| {
        format!(
            "{} has no task {index}: was it written by this experiment?",
            tasks.display()
        )
    })?;
    let log = crate::commands::placement::append_to(&task.log)?;
    let exe = crate::commands::placement::garla_binary()?;
    let error = Command::new(exe)
        .args(&task.args)
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log)
        .exec();
    Err(error).context("cannot become the task's garla train")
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
        let all = read_tasks(&dir.path().join(TASKS_FILE)).unwrap();
        assert_eq!(all["0"].args[1], "a");
        assert_eq!(all["1"].args[1], "--resume");
    }
}
