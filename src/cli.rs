//! The `garla` command line: every subcommand and its options (clap), and the few option
//! groups that turn themselves into configs. `main.rs` dispatches them.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use garla_envs::TaskKind;

use garla_run::GarlaConfig;

pub(crate) use crate::commands::mmgpd::MmgpdCommand;

#[derive(Debug, Parser)]
#[command(
    name = "garla",
    version,
    about = "Grasp-Aware Reinforcement-Learning Agent"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

/// What `garla experiment` can do besides running one.
#[derive(Debug, Subcommand)]
pub(crate) enum ExperimentAction {
    /// Every run's state, episodes, success over its last 200 episodes and ETA, and the
    /// experiment's ETA.
    Status {
        /// The experiment folder.
        dir: PathBuf,
        /// Print it as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// One array task of `garla experiment --slurm` (what cluster/garla.slurm runs): becomes
    /// that run's `garla train`.
    Task {
        /// The experiment's slurm-tasks.json.
        #[arg(long)]
        tasks: PathBuf,
        /// The task index ($SLURM_ARRAY_TASK_ID).
        #[arg(long)]
        index: usize,
    },
}

#[derive(Debug, Subcommand)]
pub(crate) enum Command {
    /// Trains in one process: replay, learner, classifier and N rollout actors over an
    /// in-process zenoh session; writes a run folder.
    Train {
        #[command(flatten)]
        run: RunArgs,
        /// Rollout actors (default: the config's run.actors).
        #[arg(long)]
        actors: Option<usize>,
        /// Serve Prometheus metrics at this address (e.g. 127.0.0.1:9100).
        #[arg(long)]
        metrics: Option<String>,
        /// Allow --metrics in plain HTTP without a login on an address other machines reach.
        #[arg(long)]
        insecure_metrics: bool,
        /// No progress bar.
        #[arg(long)]
        no_progress: bool,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
        /// Time every role's work (TD3 updates, batches, env steps, the classifier…) and
        /// write the sums to the run folder's profile.csv and stderr (docs/benchmarks.md).
        #[arg(long)]
        profile: bool,
    },
    /// The learner process of a cluster run: replay, learner and classifier; its zenoh
    /// session is a router that actor processes connect to.
    Learner {
        #[command(flatten)]
        run: RunArgs,
        /// Endpoints to listen on (this machine only by default: tcp/0.0.0.0:7447, any
        /// interface, needs TLS from the config or --transport, or --insecure).
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: Vec<String>,
        /// Endpoints of a zenoh router to connect to (instead of, or besides, listening).
        #[arg(long)]
        connect: Vec<String>,
        #[command(flatten)]
        network: NetworkArgs,
        /// Serve Prometheus metrics at this address (e.g. 127.0.0.1:9100; another machine's
        /// Prometheus needs the [scrape] table's HTTPS and login, or --insecure-metrics).
        #[arg(long)]
        metrics: Option<String>,
        /// Allow --metrics in plain HTTP without a login on an address other machines reach.
        #[arg(long)]
        insecure_metrics: bool,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Rollout actors joining a running experiment (at any time).
    Actor {
        /// The run's config file (the same as the learner's).
        #[arg(long)]
        config: PathBuf,
        /// The learner's (or a router's) endpoint, e.g. tcp/learner-host:7447.
        #[arg(long, required = true)]
        connect: Vec<String>,
        #[command(flatten)]
        network: NetworkArgs,
        /// Rollout actors in this process (default: the config's run.actors).
        #[arg(long)]
        actors: Option<usize>,
        /// Serve this process's own Prometheus metrics at this address.
        #[arg(long)]
        metrics: Option<String>,
        /// Allow --metrics in plain HTTP without a login on an address other machines reach.
        #[arg(long)]
        insecure_metrics: bool,
        /// Base seed of this process's actors (default: from run.seed and the pid).
        #[arg(long)]
        seed: Option<u64>,
        /// Sender id of this process in logs and episodes.csv (default actor-<pid>).
        #[arg(long)]
        name: Option<String>,
    },
    /// The agents of the seed's §5.4 on one task, S seeds × E episodes each, same seeds for
    /// every agent, each run its own process; resumable; writes episodes.csv, curves.csv and
    /// summary.md. `garla experiment status DIR` shows a running or finished one.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Experiment {
        /// `status DIR`, or nothing to run an experiment.
        #[command(subcommand)]
        action: Option<ExperimentAction>,
        /// The experiment file (see configs/experiments/).
        #[arg(long, required = true)]
        config: Option<PathBuf>,
        /// The experiment folder.
        #[arg(long, required = true)]
        out: Option<PathBuf>,
        /// Runs at once, each its own `garla train` process (default: one per core: a run
        /// at the seed's update ratio is learner-bound and uses about one core whatever its
        /// actors; docs/benchmarks.md).
        #[arg(long, conflicts_with_all = ["hosts", "slurm"])]
        jobs: Option<usize>,
        /// Place the runs on these machines over ssh instead (lines `host DESTINATION
        /// [SLOTS]`; every host must see this checkout and DIR at the same paths: a shared
        /// filesystem). See cluster/README.md.
        #[arg(long, conflicts_with = "slurm")]
        hosts: Option<PathBuf>,
        /// Submit the runs to Slurm as one job array (one run per task) with sbatch, from
        /// cluster/garla.slurm; resubmits a task whose run ended short of its target.
        #[arg(long)]
        slurm: bool,
        /// sbatch --partition of the array.
        #[arg(long, requires = "slurm")]
        partition: Option<String>,
        /// sbatch --time of each task (a run that reaches it is resubmitted from its
        /// checkpoint).
        #[arg(long, requires = "slurm")]
        time: Option<String>,
        /// More sbatch options, one word each (repeatable): --slurm-arg=--account=lab.
        #[arg(long = "slurm-arg", requires = "slurm", allow_hyphen_values = true)]
        slurm_args: Vec<String>,
        /// The job script (default: the checkout's cluster/garla.slurm).
        #[arg(long, requires = "slurm")]
        slurm_template: Option<PathBuf>,
        /// The address each run serves /metrics on (a free port each; listed in
        /// DIR/prometheus-targets.json): 0.0.0.0 for a Prometheus on another machine, with
        /// the runs' [scrape] HTTPS and login or --insecure-metrics.
        #[arg(long, default_value = "127.0.0.1")]
        metrics_bind: String,
        /// Let every run serve /metrics in plain HTTP without a login on --metrics-bind.
        #[arg(long)]
        insecure_metrics: bool,
    },
    /// Redraws an experiment's curves.png from its curves.csv.
    Plot {
        /// The experiment folder.
        dir: PathBuf,
    },
    /// Makes a run's CA, the learner's and the actors' certificates and passwords, and the
    /// `[transport]` table that turns on TLS, logins and access control with them.
    Certs(garla_actors::transport::certs::CertsOptions),
    /// Ends every process of a run: publishes a stop on its control key.
    Stop {
        /// The run's config file (names the run id).
        #[arg(long)]
        config: PathBuf,
        /// The learner's (or a router's) endpoint.
        #[arg(long, required = true)]
        connect: Vec<String>,
        #[command(flatten)]
        network: NetworkArgs,
    },
    /// Checks of the simulated tasks.
    Env {
        #[command(subcommand)]
        command: EnvCommand,
    },
    /// The fixed grasp candidates of a task: depth views, GEN, reachability; optionally a
    /// label per candidate from the grasp controller and the scripted policy.
    Grasps {
        #[command(flatten)]
        task: TaskArgs,
        #[command(flatten)]
        options: crate::commands::grasps::GraspsOptions,
    },
    /// Chapter 4's ATOG: the stability dataset and the pre-training of its branch.
    Atog {
        #[command(subcommand)]
        command: AtogCommand,
    },
    /// Chapter 3's MMGPD: the labelled attempt dataset of the three-finger hand's five grasp
    /// types.
    Mmgpd {
        #[command(subcommand)]
        command: MmgpdCommand,
    },
    /// The ground truth of one policy: every feasible grasp executed R times with the
    /// policy's deterministic actions and R times with its training noise; writes each
    /// grasp's success rates as CSV.
    Truth(garla_studies::truth::TruthOptions),
    /// Draws one episode of a run's policy at a checkpoint, headless, as a GIF (and PNG
    /// frames): from a grasp id, the classifier's best grasp, or the best or worst grasp by
    /// the policy's ground truth; prints the episode and the video's path as JSON.
    Render(garla_studies::render::RenderOptions),
    /// Draws a run's grasp candidates in the task's scene as small grippers coloured by the
    /// classifier's predicted success at a checkpoint (or by a ground truth), the best-rated
    /// in blue; writes a PNG and prints the top grasps as JSON.
    RenderGrasps(garla_studies::render::grasps::GraspsPictureOptions),
    /// Are a run's critics in range? At a checkpoint, its critics against the discounted
    /// returns its newest stored episodes earned, and the parts of TD3's target on sampled
    /// batches; writes steps_to_end.csv and audit.json.
    CriticAudit(garla_studies::critic_audit::AuditOptions),
    /// Does flipping mass help? At each checkpoint a run kept, retrains the classifier on the
    /// dataset as it stood under each weighting variant and several seeds, and scores it
    /// against that policy's ground truth; writes study.csv, study.svg and summary.md.
    WeightingStudy(garla_studies::weighting::StudyOptions),
    /// Throughput benchmarks.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

/// How a process that talks to other machines is secured.
#[derive(Debug, clap::Args)]
pub(crate) struct NetworkArgs {
    /// A file with the [transport] and [scrape] tables, used instead of the config's: what
    /// `garla certs --out DIR` writes to DIR/transport.toml.
    #[arg(long, value_name = "FILE")]
    pub(crate) transport: Option<PathBuf>,
    /// Allow plain-text zenoh endpoints that other machines reach, on a network you trust.
    /// Without it, such an endpoint is refused unless TLS is on (protected mode).
    #[arg(long)]
    pub(crate) insecure: bool,
}

impl NetworkArgs {
    /// `config` secured by the --transport file, if one is given.
    pub(crate) fn secure(&self, config: GarlaConfig) -> anyhow::Result<GarlaConfig> {
        Ok(match &self.transport {
            Some(file) => config.secured_by(file)?,
            None => config,
        })
    }
}

/// Options of a training run: a config, or a run folder to resume.
#[derive(Debug, clap::Args)]
pub(crate) struct RunArgs {
    /// A garla TOML config file (see configs/); not needed with --resume.
    #[arg(long, required_unless_present = "resume")]
    pub(crate) config: Option<PathBuf>,
    /// Continue the run in this folder from its checkpoint (with the folder's config.toml).
    #[arg(long)]
    pub(crate) resume: Option<PathBuf>,
    /// The run folder to create (default: <run.runs_dir>/<run.id>-<unix time>).
    #[arg(long, conflicts_with = "resume")]
    pub(crate) run_dir: Option<PathBuf>,
    /// End after this many episodes (overrides run.episodes; 0: until stopped).
    #[arg(long)]
    pub(crate) episodes: Option<u64>,
    /// Root seed (overrides run.seed).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
}

impl RunArgs {
    pub(crate) fn load(&self) -> anyhow::Result<GarlaConfig> {
        let mut config = match (&self.resume, &self.config) {
            (Some(dir), _) => {
                let path = dir.join("config.toml");
                let config = GarlaConfig::load(&path)?;
                if self.config.is_some() {
                    eprintln!("--resume: using the run's own {}", path.display());
                }
                config
            }
            (None, Some(path)) => GarlaConfig::load(path)?,
            (None, None) => anyhow::bail!("pass --config FILE or --resume RUN_DIR"),
        };
        if let Some(e) = self.episodes {
            config.run.episodes = e;
        }
        if let Some(s) = self.seed {
            config.run.seed = s;
        }
        config.validate()?;
        Ok(config)
    }

    /// The options of a `garla train` (no `network`) or `garla learner` run; the caller
    /// sets the embedded actors and whether metrics may be served insecurely.
    pub(crate) fn options(
        &self,
        transport: garla_actors::TransportConfig,
        network: Option<&NetworkArgs>,
        metrics: Option<String>,
        progress: bool,
    ) -> anyhow::Result<garla_run::TrainOptions> {
        let config = match network {
            Some(network) => network.secure(self.load()?)?,
            None => self.load()?,
        };
        // The learner's identity and the run's `[transport]` security, whatever the endpoints.
        let transport = garla_actors::TransportConfig {
            role: garla_actors::Role::Learner,
            security: config.transport.clone(),
            insecure: network.is_some_and(|n| n.insecure),
            ..transport
        };
        Ok(garla_run::TrainOptions {
            config,
            resume: self.resume.clone(),
            run_dir: self.run_dir.clone(),
            embedded_actors: None,
            transport,
            metrics,
            insecure_metrics: false,
            progress,
        })
    }
}

/// Options naming a task: a config file, a task name, or both.
#[derive(Debug, clap::Args)]
pub(crate) struct TaskArgs {
    /// The task (defaults to the config file's, else door).
    #[arg(long = "env")]
    pub(crate) task: Option<TaskKind>,
    /// A garla TOML config file (see configs/).
    #[arg(long)]
    pub(crate) config: Option<PathBuf>,
}

impl TaskArgs {
    pub(crate) fn load(&self) -> anyhow::Result<GarlaConfig> {
        Ok(GarlaConfig::for_task(self.config.as_deref(), self.task)?)
    }
}

#[derive(Debug, Subcommand)]
pub(crate) enum AtogCommand {
    /// Builds (or loads from its cache) the stability dataset: a grasp-and-lift attempt at
    /// every feasible candidate of every cylinder, with its crop; prints a JSON summary.
    Dataset {
        /// Chapter-4 config (default: the shipped configs/atog.toml).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Pre-trains the stability branch on the dataset (built first if need be), scoring the
    /// held-out cylinders after every epoch; writes the checkpoint and prints a JSON summary.
    Pretrain {
        /// Chapter-4 config (default: the shipped configs/atog.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The branch checkpoint to write.
        #[arg(long)]
        out: PathBuf,
        /// A CSV of the epochs (loss, accuracies, AUC, seconds).
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Labels a task domain (or loads its labels from the cache): at every feasible candidate
    /// of the task, the grasp controller and the task's scripted policy, with
    /// the candidate's crop; prints a JSON summary with the seed's positive fraction.
    Domain {
        /// Chapter-4 config (default: the shipped configs/atog.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The domain: door, switch, mug or pitcher.
        #[arg(long = "env")]
        task: TaskKind,
        /// The domain's garla config (default: what the comparison uses, the task's shipped
        /// configs/<task>.toml, the door's success the seed's chapter-4 one: the handle past
        /// 0.6 rad).
        #[arg(long)]
        task_config: Option<PathBuf>,
        /// Draw the label map (green: task done, red: failed, grey: pruned) to this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Runs the seed's §4.5 comparison (ATOG, Pose-Net, PointConv; §4.4.2's procedure) on the
    /// config's domains, or on those named by --env; writes curves.csv, summary.json,
    /// summary.md and figure.png to --out.
    Compare {
        /// Chapter-4 config (default: the shipped configs/atog.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The pre-trained branch checkpoint (`garla atog pretrain --out`).
        #[arg(long)]
        branch: PathBuf,
        /// A second branch, pre-trained on another stability dataset: adds the method
        /// `atog_retrained`, ATOG with this branch frozen in front of its tail (§4.6.1).
        #[arg(long)]
        retrained: Option<PathBuf>,
        /// Only these domains (repeatable; default: the config's `compare.domains`).
        #[arg(long = "env")]
        tasks: Vec<TaskKind>,
        /// The folder of the results.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub(crate) enum EnvCommand {
    /// A hand-placed grasp and a scripted end-effector policy must complete the task.
    Check {
        #[command(flatten)]
        task: TaskArgs,
        /// Reset seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Debug, Subcommand)]
pub(crate) enum BenchCommand {
    /// Full TD3 updates/s (both critics; the delayed actor and target updates amortised) at
    /// the seed's network sizes for the door policy input.
    Learner {
        /// Transitions per update.
        #[arg(long, default_value_t = 256)]
        batch: usize,
        /// Seconds to time.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Do not time the PyTorch reference (by default it runs when `python3`, or
        /// `GARLA_PYTHON`, can import torch).
        #[arg(long)]
        no_reference: bool,
    },
    /// Episode throughput and policy-broadcast latency between two processes over zenoh on
    /// loopback (this process and a peer it starts).
    Transport {
        /// Seconds of episode throughput.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The peer process of `bench transport` (started by it).
    #[command(hide = true)]
    TransportPeer {
        /// The benchmark's router endpoint.
        #[arg(long)]
        connect: String,
    },
    /// A training run's TD3 updates/s beside `bench learner`'s for the same update, in turn,
    /// with their ratio (each run a child `garla train --profile`: role profiles with it).
    Run(crate::commands::bench_run::BenchRunOptions),
    /// Env control steps/s against raw physics steps/s of the same model.
    Env {
        #[command(flatten)]
        task: TaskArgs,
        /// Seconds per measured figure.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_is_well_formed() {
        // clap's own checks (unique names, valid defaults) on every subcommand; a clash
        // otherwise shows only when that subcommand is run.
        <Cli as clap::CommandFactory>::command().debug_assert();
    }

    #[test]
    fn a_learner_listens_on_this_machine_only_unless_told_otherwise() {
        let cli = Cli::try_parse_from(["garla", "learner", "--config", "c.toml"]).unwrap();
        let Command::Learner {
            listen, network, ..
        } = cli.command
        else {
            panic!("not the learner command")
        };
        assert_eq!(listen, ["tcp/127.0.0.1:7447"]);
        assert!(!network.insecure && network.transport.is_none());
    }
}
