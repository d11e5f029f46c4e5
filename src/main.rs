//! `garla`: the one binary of the Grasp-Aware Reinforcement-Learning Agent. Each subcommand
//! drives one job (checks, benchmarks; training in later versions).

mod commands;
mod config;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use garla_envs::TaskKind;

use crate::config::GarlaConfig;

#[derive(Debug, Parser)]
#[command(
    name = "garla",
    version,
    about = "Grasp-Aware Reinforcement-Learning Agent"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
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
        /// Execute every feasible candidate and record whether the task succeeds.
        #[arg(long)]
        label: bool,
        /// Draw the label map (cloud and candidates coloured by label) to this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Candidate cache file (default: one file per config under grasps.cache_dir).
        #[arg(long)]
        cache: Option<PathBuf>,
    },
    /// Throughput benchmarks.
    Bench {
        #[command(subcommand)]
        command: BenchCommand,
    },
}

/// Options naming a task: a config file, a task name, or both.
#[derive(Debug, clap::Args)]
struct TaskArgs {
    /// The task (defaults to the config file's, else door).
    #[arg(long = "env")]
    task: Option<TaskKind>,
    /// A garla TOML config file (see configs/).
    #[arg(long)]
    config: Option<PathBuf>,
}

impl TaskArgs {
    fn load(&self) -> anyhow::Result<GarlaConfig> {
        GarlaConfig::for_task(self.config.as_deref(), self.task)
    }
}

#[derive(Debug, Subcommand)]
enum EnvCommand {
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
enum BenchCommand {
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
    },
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

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Env {
            command: EnvCommand::Check { task, seed, json },
        } => {
            commands::env_check::run(&task.load()?, seed, json)?;
        }
        Command::Grasps {
            task,
            label,
            png,
            json,
            cache,
        } => {
            let options = commands::grasps::GraspsOptions {
                label,
                png,
                json,
                cache,
            };
            commands::grasps::run(&task.load()?, &options)?;
        }
        Command::Bench {
            command:
                BenchCommand::Learner {
                    batch,
                    seconds,
                    json,
                },
        } => {
            commands::bench_learner::run(batch, seconds, json)?;
        }
        Command::Bench {
            command:
                BenchCommand::Env {
                    task,
                    seconds,
                    json,
                },
        } => {
            commands::bench_env::run(&task.load()?, seconds, json)?;
        }
    }
    Ok(())
}
