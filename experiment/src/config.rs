//! An experiment file (`configs/experiments/*.toml`): the agents of the seed's §5.4 (garla,
//! unweighted, random, oracle, and the stability-prior agents of §6.2) on one task, for S
//! seeds and E episodes each, with the same seeds for every agent; what each run's config
//! is, and the order the runs are queued in.
//!
//! The oracle (§5.4: "the final 15 grasps that another agent was able to complete the task
//! from … in a previous run") takes its grasps from a file, or from a separate source run
//! `runs/oracle-source/`: the garla agent with a seed of its own ([`oracle_source_seed`],
//! none of the evaluated seeds), run to completion before any evaluated run and kept.

use std::path::{Path, PathBuf};

use crate::error::{Result, bail};

use garla_actors::logs::EpisodeRow;
use garla_learner::weight_grasp::Weighting;
use garla_learner::{GraspSelector, StabilityInput};
use garla_run::GarlaConfig;
use serde::{Deserialize, Serialize};

/// The agents of §5.4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Agent {
    /// TOGC with flipping-mass weights.
    Garla,
    /// TOGC with w = 1.
    Unweighted,
    /// Uniform over every feasible candidate.
    Random,
    /// Uniform over the final 15 grasps another run completed the task from.
    Oracle,
    /// GARLA whose classifier also reads the frozen ATOG branch's stability prior (the seed's
    /// §6.2; the branch is `experiment.stability_branch`).
    GarlaStability,
    /// The control of `garla_stability`: its classifier's eighth input is the same branch's
    /// mean prior over the task's candidates, one value for every grasp.
    GarlaMeanPrior,
}

impl Agent {
    /// Its name in run names, tables and configs.
    pub fn name(self) -> &'static str {
        match self {
            Agent::Garla => "garla",
            Agent::Unweighted => "unweighted",
            Agent::Random => "random",
            Agent::Oracle => "oracle",
            Agent::GarlaStability => "garla-stability",
            Agent::GarlaMeanPrior => "garla-mean-prior",
        }
    }
}

/// An experiment file (`configs/experiments/*.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// The `[experiment]` table.
    pub experiment: ExperimentConfig,
    /// Keys merged over the base config for every run (same shape as a config file, e.g.
    /// `[overrides.learner.td3]`); empty by default.
    #[serde(default)]
    pub overrides: toml::Table,
}

fn default_agents() -> Vec<Agent> {
    vec![
        Agent::Garla,
        Agent::Unweighted,
        Agent::Random,
        Agent::Oracle,
    ]
}

fn default_oracle_grasps() -> usize {
    15
}

/// The `[experiment]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// The task config every run starts from, relative to the experiment file.
    pub base: PathBuf,
    /// The agents, run in this order.
    #[serde(default = "default_agents")]
    pub agents: Vec<Agent>,
    /// Seeds per agent.
    pub seeds: u64,
    /// Episodes per run.
    pub episodes: u64,
    /// Root seed: seed k of every agent is split from it the same way.
    #[serde(default)]
    pub root_seed: u64,
    /// Rollout actors per run (default: the base config's `run.actors`).
    pub actors: Option<usize>,
    /// The oracle's grasp list (JSON list of ids), relative to the experiment file; default:
    /// the final grasps of the oracle's source run (see the module docs).
    pub oracle_file: Option<PathBuf>,
    /// How many final successful grasps make the oracle's list.
    #[serde(default = "default_oracle_grasps")]
    pub oracle_grasps: usize,
    /// The pre-trained stability branch (`garla atog pretrain`'s checkpoint) whose prior the
    /// `garla_stability` agent's classifier reads, relative to the experiment file; needed by
    /// that agent alone.
    pub stability_branch: Option<PathBuf>,
    /// Processes started per run (the first and its retries from the last checkpoint) before
    /// the run is reported failed.
    #[serde(default = "default_max_attempts")]
    pub max_attempts: u32,
    /// End every run with GIFs of a successful and a failed episode of its final policy
    /// (`run.final_videos`), linked from `summary.md`. Off by default: a few seconds per run,
    /// and the EGL packages of `scripts/setup.sh` on every host that runs one.
    #[serde(default)]
    pub videos: bool,
}

fn default_max_attempts() -> u32 {
    3
}

impl ExperimentConfig {
    /// Checks the table; the error names the bad key and what to do.
    pub fn validate(&self) -> Result<()> {
        if self.agents.is_empty() {
            bail!("config key `experiment.agents` is empty: name at least one agent");
        }
        if self.seeds == 0 || self.episodes == 0 || self.max_attempts == 0 {
            bail!(
                "config keys `experiment.seeds`, `experiment.episodes` and \
                 `experiment.max_attempts` must be ≥ 1"
            );
        }
        if let Some(agent) = self
            .agents
            .iter()
            .find(|a| matches!(a, Agent::GarlaStability | Agent::GarlaMeanPrior))
            .filter(|_| self.stability_branch.is_none())
        {
            bail!(
                "agent `{}` needs config key `experiment.stability_branch`: the pre-trained \
                 branch whose prior its classifier reads (`garla atog pretrain --out FILE`), \
                 relative to the experiment file",
                agent.name().replace('-', "_")
            );
        }
        let source = oracle_source_seed(self.root_seed);
        if let Some(k) = (0..self.seeds).find(|&k| run_seed(self.root_seed, k) == source) {
            bail!(
                "the oracle's source seed {source} equals evaluated seed {k}: choose another \
                 `experiment.root_seed`"
            );
        }
        Ok(())
    }
}

/// The seed of seed index `k` (the same for every agent).
pub fn run_seed(root: u64, k: u64) -> u64 {
    garla_actors::run_config::actor_seed(root ^ 0x5EED_0FE4, k)
}

/// The seed of the oracle's source run: split from the root seed apart from the evaluated
/// seeds, so the oracle's grasps come from a run that shares no initial networks with any
/// evaluated run (`ExperimentConfig::validate` checks that it differs from each).
pub fn oracle_source_seed(root: u64) -> u64 {
    garla_actors::run_config::actor_seed(root ^ 0x0AC1_E5EE, 0)
}

/// The config of one agent and seed; `stability_branch` is the `garla_stability` agent's
/// branch (resolved against the experiment file).
pub(crate) fn agent_config(
    base: &GarlaConfig,
    agent: Agent,
    seed: u64,
    oracle: &[u64],
    stability_branch: Option<&Path>,
) -> GarlaConfig {
    let mut c = base.clone();
    c.run.seed = seed;
    c.learner.td3.seed = seed;
    c.learner.replay.seed = seed;
    c.learner.togc.seed = seed;
    if matches!(agent, Agent::GarlaStability | Agent::GarlaMeanPrior) {
        c.learner.togc.stability_branch = stability_branch.map(Path::to_path_buf);
    }
    if agent == Agent::GarlaMeanPrior {
        c.learner.togc.stability_input = StabilityInput::Mean;
    }
    let (selector, weighting) = match agent {
        Agent::Garla | Agent::GarlaStability | Agent::GarlaMeanPrior => {
            (GraspSelector::Togc, Weighting::FlippingMass)
        }
        Agent::Unweighted => (GraspSelector::Togc, Weighting::Unweighted),
        Agent::Random => (GraspSelector::Random, c.learner.weight_grasp.weighting),
        Agent::Oracle => (
            GraspSelector::Oracle {
                ids: oracle.to_vec(),
            },
            c.learner.weight_grasp.weighting,
        ),
    };
    c.learner.selector = selector;
    c.learner.weight_grasp.weighting = weighting;
    c
}

/// The final `n` distinct grasps the task was completed from, most recent first.
pub fn final_successful_grasps(rows: &[EpisodeRow], n: usize) -> Vec<u64> {
    let mut ids = Vec::new();
    for row in rows.iter().rev().filter(|r| r.success) {
        let id = u64::from(row.grasp_id);
        if !ids.contains(&id) {
            ids.push(id);
            if ids.len() == n {
                break;
            }
        }
    }
    ids
}

/// The order runs are queued in: seed by seed, every agent of a seed together, so an
/// experiment cut short holds whole pairs (every agent on the same seeds) to compare, not
/// all of one agent's seeds and none of another's.
pub(crate) fn run_order(agents: &[Agent], seeds: u64) -> Vec<(Agent, u64)> {
    (0..seeds)
        .flat_map(|k| agents.iter().map(move |&agent| (agent, k)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{distinct_recent_grasps, episodes_to_reach};
    use garla_support::stats::smoothed;

    #[test]
    fn smoothing_and_standard_error() {
        let s = [true, false, true, true];
        let c = smoothed(&s, 2);
        assert_eq!(c, vec![1.0, 0.5, 0.5, 1.0]);
        let (m, se) = garla_support::stats::mean_and_stderr(&[0.2, 0.4, 0.6]);
        assert!((m - 0.4).abs() < 1e-12 && (se - (0.04f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_shipped_presets_parse_and_validate() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/experiments");
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .expect("configs/experiments")
            .map(|e| e.expect("an entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert!(names.len() >= 16, "every preset is found: {names:?}");
        for name in &names {
            let path = dir.join(format!("{name}.toml"));
            let text = std::fs::read_to_string(&path).expect("preset");
            let file: ExperimentFile =
                toml::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
            file.experiment
                .validate()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            if name.starts_with("paper") {
                // The seed's hyper-parameters: nothing overridden but what a run keeps on
                // disk and how its update is computed (the engine and its threads, which
                // change floats at 1e-7, not the algorithm); and, but for the probes of the
                // seed's regime, the seed's scale.
                for (table, keys) in &file.overrides {
                    let keys = keys.as_table().expect("a table");
                    let allowed = match table.as_str() {
                        "run" => keys.keys().all(|k| k == "keep_checkpoint_every_episodes"),
                        "learner" => keys.iter().all(|(k, v)| {
                            k == "td3"
                                && v.as_table().is_some_and(|t| {
                                    t.keys().all(|k| k == "engine" || k == "threads")
                                })
                        }),
                        _ => false,
                    };
                    assert!(allowed, "{name} overrides {table}: {keys:?}");
                }
                if !name.starts_with("paper-probe") {
                    assert_eq!(
                        (file.experiment.seeds, file.experiment.episodes),
                        (5, 20_000)
                    );
                }
            }
            let base = std::path::Path::new(&path)
                .parent()
                .unwrap()
                .join(&file.experiment.base);
            GarlaConfig::load_with_overrides(&base, &file.overrides, name)
                .expect("the base config loads with the overrides");
        }
    }

    /// Only the `garla_stability` agent's classifier reads the prior, from the experiment's
    /// branch; naming the agent without a branch is refused by the key.
    #[test]
    fn the_stability_agent_alone_reads_the_experiment_branch() {
        let base = GarlaConfig::default();
        let branch = Path::new("configs/experiments/../branch.bin");
        let stable = agent_config(&base, Agent::GarlaStability, 3, &[], Some(branch));
        assert_eq!(
            stable.learner.togc.stability_branch.as_deref(),
            Some(branch)
        );
        assert_eq!(
            stable.learner.weight_grasp.weighting,
            Weighting::FlippingMass
        );
        assert_eq!(stable.learner.togc.seed, 3);
        let plain = agent_config(&base, Agent::Garla, 3, &[], Some(branch));
        assert_eq!(plain.learner.togc.stability_branch, None);
        assert_eq!(
            stable.learner.togc.stability_input,
            StabilityInput::PerGrasp
        );
        // The control reads the same branch, as one mean value for every grasp.
        let control = agent_config(&base, Agent::GarlaMeanPrior, 3, &[], Some(branch));
        assert_eq!(
            control.learner.togc.stability_branch.as_deref(),
            Some(branch)
        );
        assert_eq!(control.learner.togc.stability_input, StabilityInput::Mean);
        assert_eq!(control.learner.selector, GraspSelector::Togc);
        for agents in ["\"garla_stability\"", "\"garla_mean_prior\""] {
            let text = format!(
                "base = \"../switch.toml\"\nagents = [\"garla\", {agents}]\nseeds = 2\n\
                 episodes = 10\n"
            );
            let exp: ExperimentConfig = toml::from_str(&text).expect("parses");
            let err = exp.validate().expect_err("no branch").to_string();
            assert!(
                err.contains("experiment.stability_branch")
                    && err.contains(agents.trim_matches('"')),
                "{err}"
            );
        }
    }

    #[test]
    fn runs_are_queued_seed_by_seed_so_a_cut_experiment_keeps_pairs() {
        let order = run_order(&[Agent::Garla, Agent::GarlaStability], 3);
        assert_eq!(
            order,
            vec![
                (Agent::Garla, 0),
                (Agent::GarlaStability, 0),
                (Agent::Garla, 1),
                (Agent::GarlaStability, 1),
                (Agent::Garla, 2),
                (Agent::GarlaStability, 2),
            ]
        );
    }

    #[test]
    fn the_oracle_source_seed_is_none_of_the_evaluated_seeds() {
        for root in 0..50 {
            let source = oracle_source_seed(root);
            assert!((0..100).all(|k| run_seed(root, k) != source), "root {root}");
            assert_ne!(source, oracle_source_seed(root + 1));
        }
    }

    #[test]
    fn the_oracle_takes_the_final_distinct_successes() {
        let row = |episode, grasp_id, success| EpisodeRow {
            episode,
            sender: "actor-1".into(),
            grasp_id,
            success,
            steps: 1,
            policy_version: 0,
            classifier_version: 0,
            staleness: 0,
            wall_seconds: 0.0,
        };
        let rows = [
            row(1, 5, true),
            row(2, 6, false),
            row(3, 7, true),
            row(4, 5, true),
            row(5, 8, true),
        ];
        assert_eq!(final_successful_grasps(&rows, 2), vec![8, 5]);
        assert_eq!(final_successful_grasps(&rows, 9), vec![8, 5, 7]);
        assert_eq!(
            episodes_to_reach(&[0.9, 0.1, 0.5, 0.7, 0.8], 0.6, 3),
            Some(4)
        );
        assert_eq!(episodes_to_reach(&[0.9, 0.1], 0.6, 3), None);
        assert_eq!(episodes_to_reach(&[0.1, 0.7], 0.6, 1), Some(2));
        assert_eq!(distinct_recent_grasps(&rows, 3), 3);
        assert_eq!(distinct_recent_grasps(&rows, 2), 2);
        assert_eq!(distinct_recent_grasps(&rows, 100), 4);
    }
}
