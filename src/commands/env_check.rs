//! `garla env check`: a hand-placed grasp and the scripted end-effector policy must complete
//! the task in simulation.

use garla_envs::ManipulationEnv;
use garla_envs::scripted::check_task;
use serde::Serialize;

use garla_run::GarlaConfig;

/// What `env check` prints with `--json`.
#[derive(Debug, Serialize)]
pub struct CheckReport {
    /// Task name.
    pub task: &'static str,
    /// Whether the scripted policy completed the task.
    pub success: bool,
    /// Control steps it took.
    pub steps: usize,
    /// Object coordinates at the end.
    pub final_q_o: Vec<f32>,
    /// Largest touch reading per finger link, newtons.
    pub max_touch: [f32; 6],
}

/// Runs the check; fails when the task is not completed.
pub fn run(config: &GarlaConfig, seed: u64, json: bool) -> anyhow::Result<CheckReport> {
    let mut env = ManipulationEnv::new(config.env.clone())?;
    let outcome = check_task(&mut env, seed)?;
    let report = CheckReport {
        task: config.env.task.name(),
        success: outcome.success,
        steps: outcome.steps,
        final_q_o: outcome.final_q_o,
        max_touch: outcome.max_touch,
    };
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "env check {}: {} in {} control steps (q_o = {:?}, max touch per finger link = {:?} N)",
            report.task,
            if report.success {
                "task completed"
            } else {
                "task NOT completed"
            },
            report.steps,
            report.final_q_o,
            report.max_touch
        );
    }
    if !report.success {
        anyhow::bail!(
            "the scripted policy did not complete the {} task within {} steps",
            report.task,
            config.env.max_episode_steps
        );
    }
    Ok(report)
}
