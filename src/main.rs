//! `garla`: the one binary of the Grasp-Aware Reinforcement-Learning Agent. Each subcommand
//! drives one job: training (embedded or as cluster roles), checks and benchmarks.

mod cli;
mod commands;

use clap::Parser;
use garla_experiment::placement::slurm;
use garla_run::GarlaConfig;
use garla_studies::{atog, critic_audit, truth, weighting};

use crate::cli::{AtogCommand, BenchCommand, Cli, Command, EnvCommand, ExperimentAction};

fn print_summary(summary: &garla_run::Summary, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(summary)?);
    } else {
        println!("{}", serde_json::to_string_pretty(summary)?);
    }
    Ok(())
}

/// Bounds glibc malloc's retained memory before any thread starts: at most 2 arenas, and
/// allocations of 1 MiB or more (weights, checkpoints, replay snapshots) in their own
/// mappings, returned to the system when freed. With glibc's defaults (an arena per thread,
/// a mmap threshold that rises to the largest freed block) an embedded run's resident memory
/// grew from 124 to 150 MiB in 100 s after its replay was full while its heap stayed at
/// 50–58 MiB; with these it stays at 62–68 MiB (docs/benchmarks.md, "Memory over time").
/// A `MALLOC_ARENA_MAX` or `MALLOC_MMAP_THRESHOLD_` in the environment wins. Without
/// `mmap_threshold` (the chapter-4 commands: short-lived, their tensors allocated and freed
/// every step) glibc's own threshold stays: with 1 MiB two PointConv fine-tuning jobs side by
/// side spent 20 of 71 CPU seconds in the kernel mapping and zeroing pages and took 32–34 s
/// each, against 26–28 s and 3 s of kernel time without (one run each, same results).
fn bound_allocator(mmap_threshold: bool) {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let unset = |name: &str| std::env::var_os(name).is_none();
        // SAFETY: mallopt only sets allocator parameters; nothing else runs yet.
        unsafe {
            if unset("MALLOC_ARENA_MAX") {
                libc::mallopt(libc::M_ARENA_MAX, 2);
            }
            if mmap_threshold && unset("MALLOC_MMAP_THRESHOLD_") {
                libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 20);
            }
        }
    }
}

/// Logs to stderr at `RUST_LOG`'s level (info by default); with a role clock, the role
/// spans also go to it, whatever that level.
fn init_logs(profile: Option<&std::sync::Arc<garla_run::profile::RoleClock>>) {
    use tracing_subscriber::prelude::*;
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    let logs = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_filter(filter);
    tracing_subscriber::registry()
        .with(logs)
        .with(profile.map(|clock| clock.layer()))
        .init();
}

fn main() -> anyhow::Result<()> {
    // Parsing starts no thread, so the allocator is still set before any does.
    let cli = Cli::parse();
    bound_allocator(!matches!(
        cli.command,
        Command::Atog { .. } | Command::Mmgpd { .. }
    ));
    let profile = matches!(cli.command, Command::Train { profile: true, .. })
        .then(garla_run::profile::RoleClock::new);
    init_logs(profile.as_ref());
    match cli.command {
        Command::Train {
            run,
            actors,
            metrics,
            insecure_metrics,
            no_progress,
            json,
            profile: _,
        } => {
            let mut options = run.options(Default::default(), None, metrics, !no_progress)?;
            options.embedded_actors = Some(actors.unwrap_or(options.config.run.actors));
            options.insecure_metrics = insecure_metrics;
            let summary = garla_run::train::run(options)?;
            if let Some(clock) = &profile {
                let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
                let report = clock.report(summary.wall_seconds, cores);
                report.write_csv(&std::path::Path::new(&summary.run_dir).join("profile.csv"))?;
                eprint!("{}", report.table());
            }
            print_summary(&summary, json)?;
        }
        Command::Learner {
            run,
            listen,
            connect,
            network,
            metrics,
            insecure_metrics,
            json,
        } => {
            let transport = garla_actors::TransportConfig {
                mode: garla_actors::SessionMode::Router,
                listen,
                connect,
                ..Default::default()
            };
            let mut options = run.options(transport, Some(&network), metrics, false)?;
            options.insecure_metrics = insecure_metrics;
            print_summary(&garla_run::train::run(options)?, json)?;
        }
        Command::Actor {
            config,
            connect,
            network,
            actors,
            metrics,
            insecure_metrics,
            seed,
            name,
        } => {
            let config = network.secure(GarlaConfig::load(&config)?)?;
            let actors = actors.unwrap_or(config.run.actors);
            garla_run::actor::run(garla_run::actor::ActorOptions {
                config,
                connect,
                actors,
                metrics,
                insecure_metrics,
                insecure: network.insecure,
                seed,
                name,
            })?;
        }
        Command::Experiment {
            action: Some(ExperimentAction::Task { tasks, index }),
            ..
        } => slurm::run_task(&tasks, index)?,
        Command::Experiment {
            action: Some(ExperimentAction::Status { dir, json }),
            ..
        } => {
            let progress = garla_experiment::status::progress(&dir)?;
            if json {
                println!("{}", serde_json::to_string(&progress)?);
            } else {
                print!("{}", garla_experiment::status::table(&progress));
            }
        }
        Command::Experiment {
            action: None,
            config,
            out,
            jobs,
            hosts,
            slurm,
            partition,
            time,
            slurm_args,
            slurm_template,
            metrics_bind,
            insecure_metrics,
        } => {
            let (Some(config), Some(out)) = (config, out) else {
                anyhow::bail!("garla experiment needs --config FILE and --out DIR");
            };
            let place = match (slurm, hosts) {
                (true, _) => garla_experiment::Where::Slurm(slurm::SlurmOptions {
                    partition,
                    time,
                    extra: slurm_args,
                    template: slurm_template.unwrap_or_else(slurm::default_template),
                }),
                (false, Some(hostfile)) => garla_experiment::Where::Hosts(hostfile),
                (false, None) => garla_experiment::Where::Local(
                    jobs.unwrap_or_else(|| garla_support::parallel::threads_or_cores(None)),
                ),
            };
            let metrics = garla_experiment::MetricsBind {
                address: metrics_bind,
                insecure: insecure_metrics,
            };
            let summary = garla_experiment::run(&config, &out, &place, &metrics)?;
            print!("{}", std::fs::read_to_string(summary)?);
        }
        Command::Plot { dir } => {
            println!(
                "{}",
                garla_experiment::curves::write_curves_png(&dir)?.display()
            );
        }
        Command::Certs(options) => {
            let table = garla_actors::transport::certs::run(&options)?;
            let out = options.out.display();
            if !options.learner_hosts.is_empty() {
                eprintln!(
                    "wrote {out}: pass its transport.toml to every process of the run with \
                     --transport (or add it, below, to the run's config), and copy the files \
                     to the machines it names"
                );
            }
            for name in &options.actors {
                eprintln!(
                    "wrote {out}/actors/{name}.toml and its files: copy them and ca.pem to \
                     {name} and start its actors with --transport {out}/actors/{name}.toml; \
                     {out}/transport.toml admits {name} from the learner's next start"
                );
            }
            print!("{table}");
        }
        Command::Stop {
            config,
            connect,
            network,
        } => {
            let config = network.secure(GarlaConfig::load(&config)?)?;
            garla_run::actor::stop(&config, connect, network.insecure)?;
        }
        Command::Env {
            command: EnvCommand::Check { task, seed, json },
        } => {
            commands::env_check::run(&task.load()?, seed, json)?;
        }
        Command::Grasps { task, options } => {
            commands::grasps::run(&task.load()?, &options)?;
        }
        Command::Mmgpd { command } => commands::mmgpd::run(command)?,
        Command::Atog {
            command: AtogCommand::Dataset { config },
        } => {
            let config = atog::load_config(config.as_deref())?;
            let (_, report) = atog::dataset(&config)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::Atog {
            command: AtogCommand::Pretrain { config, out, csv },
        } => {
            let config = atog::load_config(config.as_deref())?;
            let report = atog::pretrain_branch(&config, &out, csv.as_ref())?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::Atog {
            command:
                AtogCommand::Domain {
                    config,
                    task,
                    task_config,
                    png,
                },
        } => {
            let config = atog::load_config(config.as_deref())?;
            let task_config = match task_config {
                Some(file) => GarlaConfig::for_task(Some(&file), Some(task))?,
                None => atog::domain::chapter4_task(task)?,
            };
            let report = atog::domain::domain(&config, &task_config, png.as_deref())?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::Atog {
            command:
                AtogCommand::Compare {
                    config,
                    branch,
                    retrained,
                    tasks,
                    out,
                },
        } => {
            let mut config = atog::load_config(config.as_deref())?;
            if !tasks.is_empty() {
                config.compare.domains = tasks;
            }
            atog::compare::compare(&config, &branch, retrained.as_deref(), &out)?;
        }
        Command::Truth(options) => {
            let report = truth::run(&options)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::Render(options) => {
            let report = garla_studies::render::run(&options)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::RenderGrasps(options) => {
            let report = garla_studies::render::grasps::run(&options)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::CriticAudit(options) => {
            let report = critic_audit::run(&options)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::WeightingStudy(options) => {
            let summary = weighting::run(&options)?;
            print!("{}", std::fs::read_to_string(summary)?);
        }
        Command::Bench {
            command:
                BenchCommand::Learner {
                    batch,
                    seconds,
                    json,
                    no_reference,
                },
        } => {
            commands::bench_learner::run(batch, seconds, json, !no_reference)?;
        }
        Command::Bench {
            command: BenchCommand::Run(options),
        } => {
            commands::bench_run::run(&options)?;
        }
        Command::Bench {
            command: BenchCommand::Transport { seconds, json },
        } => commands::bench_transport::run(seconds, json)?,
        Command::Bench {
            command: BenchCommand::TransportPeer { connect },
        } => commands::bench_transport::peer(connect)?,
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
