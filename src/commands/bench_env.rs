//! `garla bench env` ([`garla_envs::bench`]): env control steps/s against bare physics
//! steps/s of the same trajectory.

use garla_envs::bench::{EnvBenchReport, measure};
use garla_run::GarlaConfig;

/// Measures for about `seconds` and prints the figures.
pub fn run(config: &GarlaConfig, seconds: f64, json: bool) -> anyhow::Result<EnvBenchReport> {
    let report = measure(&config.env, seconds)?;
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "bench env {}: {:.0} control steps/s, {:.0} physics steps/s, frame skip {}, ratio {:.3} ({} steps, {} episodes)",
            report.task,
            report.control_steps_per_s,
            report.physics_steps_per_s,
            report.frame_skip,
            report.ratio,
            report.control_steps,
            report.episodes
        );
    }
    Ok(report)
}
