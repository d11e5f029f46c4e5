//! The env's own benchmark (`garla bench env`): control steps per second of a task against
//! bare `mj_step` calls that replay the very same trajectory (same states, same controls,
//! same contacts), measured in the same run, so the ratio prices exactly what the controller
//! and observation add.

use std::sync::Arc;
use std::time::{Duration, Instant};

use garla_types::GoalEnv;
use mujoco_rs::mujoco_c::mj_step;
use mujoco_rs::prelude::{MjData, MjModel};
use serde::Serialize;

use crate::scripted::{ScriptedTaskPolicy, grasp_by_hand, hand_placed_grasp};
use crate::{EnvConfig, EnvError, ManipulationEnv, PhysicsInputLog};

/// What `bench env` prints.
#[derive(Debug, Serialize)]
pub struct EnvBenchReport {
    /// Task name.
    pub task: &'static str,
    /// Env control steps per second (controller, physics and observation).
    pub control_steps_per_s: f64,
    /// Bare `mj_step` calls per second replaying the same trajectory.
    pub physics_steps_per_s: f64,
    /// Physics steps per control step.
    pub frame_skip: usize,
    /// (control steps/s × frame skip) / physics steps/s: 1.0 means the controller and the
    /// observation cost nothing.
    pub ratio: f64,
    /// Control steps measured (in whole scripted episodes from a grasp).
    pub control_steps: u64,
    /// Episodes measured.
    pub episodes: u64,
}

/// Runs scripted episodes of `config`'s task for about `seconds` of env time, replaying each with bare physics
/// right after it ran (so machine noise hits both figures alike).
pub fn measure(config: &EnvConfig, seconds: f64) -> Result<EnvBenchReport, EnvError> {
    let budget = Duration::from_secs_f64(seconds);
    let mut env = ManipulationEnv::new(config.clone())?;
    let policy = ScriptedTaskPolicy::default();
    let mut episodes = 0u64;
    let mut control_steps = 0u64;
    let mut physics_steps = 0u64;
    let mut env_time = Duration::ZERO;
    let mut physics_time = Duration::ZERO;
    while env_time < budget {
        env.reset(episodes)?;
        let grasp = hand_placed_grasp(&env)?;
        grasp_by_hand(&mut env, &grasp, episodes)?;
        let mut replay = env.data().clone();
        env.start_input_log();
        loop {
            let action = policy.act(&env);
            let t = Instant::now();
            let out = env.step(&action)?;
            env_time += t.elapsed();
            control_steps += 1;
            if out.terminated || out.truncated {
                break;
            }
        }
        let inputs = env.take_input_log().expect("the log was started above");
        let t = Instant::now();
        physics_steps += replay_physics(&mut replay, &inputs);
        physics_time += t.elapsed();
        episodes += 1;
    }
    let control_steps_per_s = control_steps as f64 / env_time.as_secs_f64();
    let physics_steps_per_s = physics_steps as f64 / physics_time.as_secs_f64();
    let frame_skip = config.frame_skip;
    Ok(EnvBenchReport {
        task: config.task.name(),
        control_steps_per_s,
        physics_steps_per_s,
        frame_skip,
        ratio: control_steps_per_s * frame_skip as f64 / physics_steps_per_s,
        control_steps,
        episodes,
    })
}

/// Steps `data` with bare `mj_step` through the recorded inputs; returns the steps taken.
fn replay_physics(data: &mut MjData<Arc<MjModel>>, inputs: &PhysicsInputLog) -> u64 {
    let model = data.model().clone();
    let nu = model.ffi().nu as usize;
    let neq = model.ffi().neq as usize;
    let substeps = inputs.ctrl.len() / nu.max(1);
    // SAFETY: the data belongs to this model; the log holds nu controls and neq switches per
    // sub-step.
    unsafe {
        let raw = data.ffi_mut();
        for i in 0..substeps {
            std::ptr::copy_nonoverlapping(inputs.ctrl.as_ptr().add(i * nu), raw.ctrl, nu);
            std::ptr::copy_nonoverlapping(
                inputs.eq_active.as_ptr().add(i * neq),
                raw.eq_active,
                neq,
            );
            mj_step(model.ffi(), raw);
        }
    }
    substeps as u64
}
