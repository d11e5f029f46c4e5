//! `garla experiment`: runs (or continues) an experiment file into its folder, resumable run
//! by run (a finished run is kept, an interrupted one resumes from its checkpoint), queued
//! seed by seed, the oracle's runs after its source run.
//!
//! Outputs in the experiment folder: `runs/<agent>-seed<k>/` (one run folder each),
//! `configs/<run>.toml`, `episodes.csv` (agent, seed, episode, grasp id, success, steps,
//! policy version), `curves.csv` (success over the last 200 episodes: mean and standard error
//! over seeds, per agent and episode), `curves.png`, `oracle-grasps.json` and `summary.md`
//! (written by [`crate::report`]), `experiment-state.json` ([`crate::state`]) and
//! `prometheus-targets.json` ([`crate::targets`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result, bail, invalid};
use garla_actors::logs::read_episodes;
use garla_run::GarlaConfig;

use crate::config::{
    Agent, ExperimentFile, agent_config, final_successful_grasps, oracle_source_seed, run_order,
    run_seed,
};
use crate::placement::Placement;
use crate::placement::hosts::Hosts;
use crate::placement::local::Local;
use crate::placement::slurm::{Slurm, SlurmOptions};
use crate::queue::{JobOptions, MetricsBind, RunJob, run_jobs};
use crate::report::write_outputs;
use crate::state::{FolderLock, STATE_FILE};

/// Where an experiment's runs go, from the command line.
#[derive(Debug, Clone)]
pub enum Where {
    /// `--jobs N` processes at once on this machine.
    Local(usize),
    /// The machines of a hostfile (`--hosts FILE`), over ssh.
    Hosts(PathBuf),
    /// Slurm job arrays (`--slurm`).
    Slurm(SlurmOptions),
}

/// Runs (or continues) the experiment of `file` into `out`, its runs placed as `place` says
/// with `/metrics` of each served as `metrics` says; the path of its `summary.md`.
pub fn run(file: &Path, out: &Path, place: &Where, metrics: &MetricsBind) -> Result<PathBuf> {
    let program = crate::placement::process::garla_binary()?;
    match place {
        Where::Local(slots) => run_with(file, out, Local::new(*slots)?, &program, metrics),
        Where::Hosts(hostfile) => {
            let hosts = Hosts::from_hostfile(hostfile, &program)?;
            run_with(file, out, hosts, &program, metrics)
        }
        Where::Slurm(options) => {
            let slurm = Slurm::new(options.clone())?;
            run_with(file, out, slurm, &program, metrics)
        }
    }
}

/// Name of the oracle's source run in `runs/`.
const ORACLE_SOURCE: &str = "oracle-source";

/// [`run`] with a placement backend; `program` is the garla binary every run executes.
pub fn run_with<P: Placement>(
    file: &Path,
    out: &Path,
    placer: P,
    program: &Path,
    metrics: &MetricsBind,
) -> Result<PathBuf> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let ExperimentFile {
        experiment: exp,
        overrides,
    } = toml::from_str(&text).map_err(|e| invalid!("{}: {e}", file.display()))?;
    exp.validate()
        .with_context(|| format!("in {}", file.display()))?;
    let here = file.parent().unwrap_or(Path::new("."));
    let mut base = GarlaConfig::load_with_overrides(
        &here.join(&exp.base),
        &overrides,
        &format!("the [overrides] of {}", file.display()),
    )?;
    base.run.final_videos |= exp.videos;
    std::fs::create_dir_all(out.join("runs"))
        .with_context(|| format!("cannot create {}", out.display()))?;
    let _lock = FolderLock::take(out)?;
    let mut file_oracle: Option<Vec<u64>> = None;
    if let Some(p) = &exp.oracle_file {
        let path = here.join(p);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read the oracle file {}", path.display()))?;
        let ids = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a JSON list of grasp ids", path.display()))?;
        file_oracle = Some(ids);
    }
    let branch = exp.stability_branch.as_ref().map(|p| here.join(p));
    let actors = exp.actors.unwrap_or(base.run.actors);
    let job = |name: String, config: Option<GarlaConfig>| RunJob {
        dir: out.join("runs").join(&name),
        name,
        config,
        episodes: exp.episodes,
        actors,
        blocked: None,
    };
    let mut jobs = Vec::new();
    let needs_source = exp.agents.contains(&Agent::Oracle) && file_oracle.is_none();
    if needs_source {
        let seed = oracle_source_seed(exp.root_seed);
        jobs.push(job(
            ORACLE_SOURCE.into(),
            Some(agent_config(&base, Agent::Garla, seed, &[], None)),
        ));
    }
    let mut runs: BTreeMap<(Agent, u64), PathBuf> = BTreeMap::new();
    let mut names: BTreeMap<String, (Agent, u64)> = BTreeMap::new();
    for (agent, k) in run_order(&exp.agents, exp.seeds) {
        let seed = run_seed(exp.root_seed, k);
        let name = format!("{}-seed{k}", agent.name());
        let config = match (agent, &file_oracle) {
            (Agent::Oracle, None) => None,
            (Agent::Oracle, Some(ids)) => Some(agent_config(&base, agent, seed, ids, None)),
            _ => Some(agent_config(&base, agent, seed, &[], branch.as_deref())),
        };
        runs.insert((agent, k), out.join("runs").join(&name));
        names.insert(name.clone(), (agent, k));
        jobs.push(job(name, config));
    }
    let source_dir = out.join("runs").join(ORACLE_SOURCE);
    let mut finished_runs: BTreeMap<(Agent, u64), PathBuf> = BTreeMap::new();
    let mut unblock = |done: &str, jobs: &mut [RunJob]| -> Result<()> {
        if let Some(key) = names.get(done) {
            // The outputs so far, marked partial, rewritten as each run finishes.
            finished_runs.insert(*key, runs[key].clone());
            if finished_runs.len() < runs.len() {
                let partial = Some(runs.len());
                let none = BTreeMap::new();
                write_outputs(out, &exp, &finished_runs, &none, file, &overrides, partial)?;
            }
        }
        if done != ORACLE_SOURCE {
            return Ok(());
        }
        let oracle = oracle_from_source_run(&source_dir, exp.oracle_grasps, out);
        for job in jobs.iter_mut() {
            if let Some(&(Agent::Oracle, k)) = names.get(&job.name) {
                match &oracle {
                    Ok(ids) => {
                        let seed = run_seed(exp.root_seed, k);
                        job.config = Some(agent_config(&base, Agent::Oracle, seed, ids, None));
                    }
                    Err(e) => job.blocked = Some(format!("{e:#}")),
                }
            }
        }
        Ok(())
    };
    let outcome = run_jobs(
        out,
        jobs,
        placer,
        &JobOptions {
            program: program.to_path_buf(),
            max_attempts: exp.max_attempts,
            metrics: metrics.clone(),
        },
        &mut unblock,
    )?;
    if outcome.interrupted {
        bail!(
            "interrupted: {} of {} runs finished; every other run stopped at a checkpoint. Run \
             the same command again to resume them ({} has each run's state)",
            outcome.done.len(),
            runs.len() + usize::from(needs_source),
            out.join(STATE_FILE).display()
        );
    }
    let failed: BTreeMap<String, String> = outcome.failed.into_iter().collect();
    runs.retain(|(agent, k), _| !failed.contains_key(&format!("{}-seed{k}", agent.name())));
    write_outputs(out, &exp, &runs, &failed, file, &overrides, None)?;
    if !failed.is_empty() {
        bail!(
            "{} runs failed ({}); summary.md summarises the others. Run the same command again \
             to retry the failed runs (the finished ones are kept)",
            failed.len(),
            failed.keys().cloned().collect::<Vec<_>>().join(", ")
        );
    }
    Ok(out.join("summary.md"))
}

/// The oracle's grasps from its finished source run `dir`, written to
/// `out/oracle-grasps.json`; an error when the source never completed the task.
fn oracle_from_source_run(dir: &Path, n: usize, out: &Path) -> Result<Vec<u64>> {
    let oracle = final_successful_grasps(&read_episodes(dir)?, n);
    if oracle.is_empty() {
        bail!(
            "the oracle's source run ({}) never completed the task: the oracle has no grasps \
             to choose from; give `experiment.oracle_file` or more episodes",
            dir.display()
        );
    }
    let path = out.join("oracle-grasps.json");
    garla_support::fs::write_atomic(&path, (serde_json::to_string(&oracle)? + "\n").as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(oracle)
}
