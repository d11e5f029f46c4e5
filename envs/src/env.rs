//! The goal-conditioned manipulation environment: MuJoCo physics, the operational-space
//! controller, the observation `S = {q_r, q̇_r, q_g, q̇_g, q_o, q̇_o, t}` and the sparse reward.

use std::sync::Arc;

use garla_types::{GoalEnv, GoalObs, GoalReward, StepOutcome};
use mujoco_rs::mujoco_c::{mj_forward, mj_resetData, mj_step1, mj_step2, mjtWarning};
use mujoco_rs::prelude::*;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::model::{RobotIndex, load_model};
use crate::osc::{OperationalSpaceController, Pose, euler_delta};
use crate::task::{GoalRule, TaskObjects, desired_goal};
use crate::{EnvConfig, EnvError};

/// Number of action entries: `Δp_x, Δp_y, Δp_z, Δo_x, Δo_y, Δo_z`.
pub const ACTION_DIM: usize = 6;

/// The arm posture the null-space term pulls towards and [`GoalEnv::reset`] starts from: the
/// grasp centre at (0.42, 0, 0.45) m, clear of both tasks' objects, approach axis along +x.
pub const HOME_ARM_QPOS: [f64; 6] = [0.0, -0.012, 2.338, 0.0, -0.756, 0.0];
/// Finger joint positions of an open hand.
pub const OPEN_FINGER_QPOS: [f64; 6] = [-0.3, 0.0, -0.3, 0.0, -0.3, 0.0];

/// A robot configuration to start an episode from (the grasp controller puts the arm on the
/// handle this way).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmStart {
    /// Arm joint positions, radians.
    pub arm_qpos: [f64; 6],
    /// Finger joint positions, radians.
    pub finger_qpos: [f64; 6],
    /// Finger command held during the episode, in [-1, 1] (1 closes).
    pub gripper_command: f64,
}

impl ArmStart {
    /// The home posture with an open hand that closes once the episode runs.
    pub fn home(gripper_command: f64) -> Self {
        ArmStart {
            arm_qpos: HOME_ARM_QPOS,
            finger_qpos: OPEN_FINGER_QPOS,
            gripper_command,
        }
    }
}

/// A MuJoCo door or switch task driven in end-effector space. Owns its model and data, so it
/// can live in a thread, a tokio task or an actor.
#[derive(Debug)]
pub struct ManipulationEnv {
    config: EnvConfig,
    /// The model, shared with `data`; held apart so the FFI calls can borrow it alongside a
    /// mutable `data`.
    model: Arc<MjModel>,
    data: MjData<Arc<MjModel>>,
    robot: RobotIndex,
    objects: TaskObjects,
    rule: GoalRule,
    desired_goal: Vec<f32>,
    controller: OperationalSpaceController,
    gripper_command: f64,
    steps: usize,
    episode_over: bool,
    clipped_action_entries: u64,
    input_log: Option<PhysicsInputLog>,
}

/// The inputs MuJoCo received on each physics sub-step (controls and equality-constraint
/// switches), recorded so that a benchmark can replay the very same trajectory with bare
/// `mj_step` calls and price the controller and observation exactly.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PhysicsInputLog {
    /// `nu` controls per sub-step, concatenated.
    pub ctrl: Vec<f64>,
    /// `neq` constraint switches per sub-step, concatenated.
    pub eq_active: Vec<bool>,
}

impl ManipulationEnv {
    /// Builds the task of `config` (which is validated first).
    pub fn new(config: EnvConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let model = load_model(&config)?;
        let robot = RobotIndex::new(&model)?;
        let objects = TaskObjects::new(&model, &config)?;
        let controller =
            OperationalSpaceController::new(&config.controller, robot.nv, HOME_ARM_QPOS);
        let data = MjData::new(model.clone());
        Ok(ManipulationEnv {
            model,
            rule: GoalRule::for_config(&config),
            desired_goal: desired_goal(&config),
            gripper_command: config.controller.gripper_command,
            config,
            data,
            robot,
            objects,
            controller,
            steps: 0,
            episode_over: true,
            clipped_action_entries: 0,
            input_log: None,
        })
    }

    /// The config the environment was built from.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The MuJoCo model.
    pub fn model(&self) -> &MjModel {
        &self.model
    }

    /// The MuJoCo model, shared (a renderer of this environment's states holds it).
    pub fn shared_model(&self) -> Arc<MjModel> {
        Arc::clone(&self.model)
    }

    /// The MuJoCo data (read-only: change the state through the environment's methods).
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    /// Indices of the robot in the model.
    pub fn robot(&self) -> &RobotIndex {
        &self.robot
    }

    /// The task's object joints.
    pub fn objects(&self) -> &TaskObjects {
        &self.objects
    }

    /// How many action entries were outside [-1, 1] and clipped, since construction.
    pub fn clipped_action_entries(&self) -> u64 {
        self.clipped_action_entries
    }

    /// Starts recording the physics inputs of every sub-step (see [`PhysicsInputLog`]).
    pub fn start_input_log(&mut self) {
        self.input_log = Some(PhysicsInputLog::default());
    }

    /// Stops recording and returns what was recorded since [`ManipulationEnv::start_input_log`].
    pub fn take_input_log(&mut self) -> Option<PhysicsInputLog> {
        self.input_log.take()
    }

    /// Control steps taken in the current episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The end-effector (grasp centre) pose now.
    pub fn ee_pose(&self) -> Pose {
        Pose::of_site(self.data.ffi(), self.robot.ee_site)
    }

    /// Whether the door latch is engaged (always false for the switch).
    pub fn latched(&self) -> bool {
        self.objects.latched(self.data.ffi())
    }

    /// Starts an episode from `start`, with the object at rest and uniform noise of
    /// `reset_noise` radians on the arm joints drawn from `seed`.
    pub fn reset_to(&mut self, start: &ArmStart, seed: u64) -> Result<GoalObs, EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let noise = self.config.reset_noise;
        let model = self.model.ffi();
        // SAFETY: `data` is this env's own mjData, borrowed only for this method.
        let data = unsafe { self.data.ffi_mut() };
        // SAFETY: model and data belong together; all addresses were looked up in this model.
        unsafe {
            mj_resetData(model, data);
            for (i, arm) in self.robot.arm.iter().enumerate() {
                let jitter = if noise > 0.0 {
                    rng.random_range(-noise..=noise)
                } else {
                    0.0
                };
                *data.qpos.add(arm.qpos) = start.arm_qpos[i] + jitter;
            }
            for (i, finger) in self.robot.fingers.iter().enumerate() {
                *data.qpos.add(finger.qpos) = start.finger_qpos[i];
            }
        }
        self.objects.update_latch(data);
        // SAFETY: as above.
        unsafe { mj_forward(model, data) };
        self.controller.reset_target(data, &self.robot);
        self.gripper_command = start.gripper_command;
        self.steps = 0;
        self.episode_over = false;
        Ok(self.observe())
    }

    /// Runs `control_steps` control steps that hold the end effector still while the fingers
    /// receive `gripper_command`, without counting them as episode steps (used to close the
    /// hand on a grasp before the policy takes over). The command stays for the episode.
    pub fn hold_and_close(
        &mut self,
        control_steps: usize,
        gripper_command: f64,
    ) -> Result<GoalObs, EnvError> {
        for _ in 0..control_steps {
            self.act_untimed(&[0.0; ACTION_DIM], gripper_command)?;
        }
        Ok(self.observe())
    }

    /// One control step of `action` with the fingers at `gripper_command`, not counted as an
    /// episode step (the grasp controller acts this way before the policy takes over). The
    /// command stays for the episode.
    pub fn act_untimed(&mut self, action: &[f32], gripper_command: f64) -> Result<(), EnvError> {
        let (delta_position, delta_euler) = self.decode_action(action)?;
        self.gripper_command = gripper_command.clamp(-1.0, 1.0);
        self.simulate(delta_position, delta_euler)
    }

    /// Number of contacts of the robot (with the task objects or the table) if the arm and
    /// fingers were at these positions, with the object at its current state; contacts the
    /// robot is not part of (a free object on its table) do not count. Leaves the episode
    /// ended.
    pub fn contacts_at(&mut self, arm_qpos: &[f64; 6], finger_qpos: &[f64; 6]) -> usize {
        self.episode_over = true;
        let model = self.model.ffi();
        // SAFETY: `data` is this env's own mjData, borrowed only for this method.
        let data = unsafe { self.data.ffi_mut() };
        // SAFETY: addresses from this model; mj_forward runs collision detection.
        unsafe {
            for (i, arm) in self.robot.arm.iter().enumerate() {
                *data.qpos.add(arm.qpos) = arm_qpos[i];
            }
            for (i, finger) in self.robot.fingers.iter().enumerate() {
                *data.qpos.add(finger.qpos) = finger_qpos[i];
            }
            mj_forward(model, data);
        }
        let robot_geom = |geom: i32| {
            // SAFETY: contact geom ids index this model's geoms and bodies.
            unsafe {
                let body = *model.geom_bodyid.add(geom as usize) as usize;
                *model.body_rootid.add(body) as usize == self.robot.base_body
            }
        };
        (0..data.ncon as usize)
            // SAFETY: the first ncon contacts are valid after mj_forward.
            .map(|i| unsafe { &*data.contact.add(i) })
            .filter(|c| robot_geom(c.geom[0]) || robot_geom(c.geom[1]))
            .count()
    }

    /// Touch readings of the 6 finger links now, newtons.
    pub fn touch(&self) -> [f64; 6] {
        let d = self.data.ffi();
        // SAFETY: sensor addresses from this model.
        self.robot
            .touch_adr
            .map(|a| unsafe { *d.sensordata.add(a) })
    }

    /// Number of fingers (of 3) with either link in contact now.
    pub fn fingers_in_contact(&self) -> usize {
        self.touch()
            .chunks(2)
            .filter(|links| links.iter().any(|&t| t > 0.0))
            .count()
    }

    /// Mutable MuJoCo data, for sensing calls (ray casting) that need scratch space.
    pub(crate) fn data_mut_for_sensing(&mut self) -> &mut MjData<Arc<MjModel>> {
        &mut self.data
    }

    /// The observation now.
    pub fn observe(&self) -> GoalObs {
        let d = self.data.ffi();
        let k = self.objects.dim();
        let mut observation = Vec::with_capacity(24 + 2 * k + 6);
        // SAFETY: all addresses were looked up in this model.
        unsafe {
            let qpos = |adr: usize| *d.qpos.add(adr) as f32;
            let qvel = |adr: usize| *d.qvel.add(adr) as f32;
            observation.extend(self.robot.arm.iter().map(|j| qpos(j.qpos)));
            observation.extend(self.robot.arm.iter().map(|j| qvel(j.dof)));
            observation.extend(self.robot.fingers.iter().map(|j| qpos(j.qpos)));
            observation.extend(self.robot.fingers.iter().map(|j| qvel(j.dof)));
            observation.extend(self.objects.coordinates(d));
            observation.extend(self.objects.velocities(d));
        }
        observation.extend(self.touch().map(|t| t as f32));
        GoalObs {
            achieved_goal: observation[24..24 + k].to_vec(),
            observation,
            desired_goal: self.desired_goal.clone(),
        }
    }

    /// Checks and clips an action, returning the pose change it asks for.
    fn decode_action(&mut self, action: &[f32]) -> Result<(Vector3<f64>, Vector3<f64>), EnvError> {
        if action.len() != ACTION_DIM {
            return Err(EnvError::WrongLength {
                what: "action",
                expected: ACTION_DIM,
                got: action.len(),
            });
        }
        if let Some((index, &value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::NonFiniteAction { index, value });
        }
        let mut clipped = [0.0f64; ACTION_DIM];
        for (c, &a) in clipped.iter_mut().zip(action) {
            if !(-1.0..=1.0).contains(&a) {
                self.clipped_action_entries += 1;
            }
            *c = f64::from(a.clamp(-1.0, 1.0));
        }
        let dp = self.config.max_delta_position;
        let dor = self.config.max_delta_orientation;
        Ok((
            Vector3::new(clipped[0], clipped[1], clipped[2]) * dp,
            Vector3::new(clipped[3], clipped[4], clipped[5]) * dor,
        ))
    }

    /// One control step of physics: `frame_skip` MuJoCo steps under the impedance controller.
    fn simulate(
        &mut self,
        delta_position: Vector3<f64>,
        delta_euler: Vector3<f64>,
    ) -> Result<(), EnvError> {
        let delta_rotation = euler_delta(&delta_euler);
        let frame_skip = self.config.frame_skip;
        let gripper = self.gripper_command;
        let model = self.model.ffi();
        // SAFETY: `data` is this env's own mjData, borrowed only for this method.
        let data = unsafe { self.data.ffi_mut() };
        for sub in 0..frame_skip {
            self.objects.update_latch(data);
            // SAFETY: model and data belong together; actuator ids come from this model.
            unsafe {
                mj_step1(model, data);
                if sub == 0 {
                    self.controller.begin_control_step(
                        model,
                        data,
                        &self.robot,
                        delta_position,
                        delta_rotation,
                    );
                }
                let torques = self.controller.arm_torques(data, &self.robot);
                for (i, &act) in self.robot.arm_actuators.iter().enumerate() {
                    *data.ctrl.add(act) = torques[i];
                }
                for &act in &self.robot.finger_actuators {
                    *data.ctrl.add(act) = gripper;
                }
                if let Some(log) = self.input_log.as_mut() {
                    let (nu, neq) = (model.nu as usize, model.neq as usize);
                    log.ctrl
                        .extend_from_slice(std::slice::from_raw_parts(data.ctrl, nu));
                    log.eq_active
                        .extend_from_slice(std::slice::from_raw_parts(data.eq_active, neq));
                }
                mj_step2(model, data);
            }
        }
        let warnings = &self.data.ffi().warning;
        for (kind, name) in [
            (mjtWarning::mjWARN_BADQACC, "bad qacc"),
            (mjtWarning::mjWARN_BADQPOS, "bad qpos"),
            (mjtWarning::mjWARN_BADQVEL, "bad qvel"),
        ] {
            if warnings[kind as usize].number > 0 {
                return Err(EnvError::Unstable {
                    step: self.steps,
                    warning: name,
                });
            }
        }
        Ok(())
    }
}

impl GoalReward for ManipulationEnv {
    fn compute_reward(&self, achieved_goal: &[f32], desired_goal: &[f32]) -> f32 {
        self.rule.compute_reward(achieved_goal, desired_goal)
    }

    fn goal_dim(&self) -> usize {
        self.rule.goal_dim()
    }
}

impl GoalEnv for ManipulationEnv {
    type Error = EnvError;

    fn reset(&mut self, seed: u64) -> Result<GoalObs, EnvError> {
        let start = ArmStart::home(self.config.controller.gripper_command);
        self.reset_to(&start, seed)
    }

    fn step(&mut self, action: &[f32]) -> Result<StepOutcome, EnvError> {
        if self.episode_over {
            return Err(EnvError::EpisodeOver);
        }
        let (delta_position, delta_euler) = self.decode_action(action)?;
        self.simulate(delta_position, delta_euler)?;
        self.steps += 1;
        let obs = self.observe();
        let reward = self.compute_reward(&obs.achieved_goal, &obs.desired_goal);
        let terminated = reward > 0.5;
        let truncated = !terminated && self.steps >= self.config.max_episode_steps;
        self.episode_over = terminated || truncated;
        Ok(StepOutcome {
            obs,
            reward,
            terminated,
            truncated,
        })
    }

    fn obs_dim(&self) -> usize {
        24 + 2 * self.objects.dim() + 6
    }

    fn action_dim(&self) -> usize {
        ACTION_DIM
    }

    fn max_episode_steps(&self) -> usize {
        self.config.max_episode_steps
    }
}

impl ManipulationEnv {
    /// Arm joint positions that put the end effector at `target`, by damped least squares
    /// from `initial`. Ends the current episode (the solver moves the arm); call
    /// [`ManipulationEnv::reset_to`] with the result.
    pub fn solve_ik(
        &mut self,
        target: &Pose,
        initial: [f64; 6],
        options: &crate::ik::IkOptions,
    ) -> Result<[f64; 6], EnvError> {
        self.episode_over = true;
        let model = self.model.ffi();
        // SAFETY: `data` is this env's own mjData, borrowed only for this method.
        let data = unsafe { self.data.ffi_mut() };
        crate::ik::solve(
            model,
            data,
            &crate::ik::ArmChain::of_robot(&self.robot),
            target,
            initial,
            options,
        )
    }
}
