//! What every run command sets up the same way: the task's candidate table and dimensions,
//! logging of the zenoh session, and the run's transport and metrics.

use std::sync::Arc;

use garla_actors::{GraspEntry, GraspTable, Metrics, MetricsServer, Transport, TransportConfig};
use garla_envs::ManipulationEnv;
use garla_protocol::DropCounter;
use garla_replay::ReplayDims;
use garla_types::{GoalEnv, GoalReward};

use crate::commands::grasps::{CacheUse, task_candidates, world_pose};
use crate::config::GarlaConfig;

/// The task as the runtime sees it.
pub struct TaskSetup {
    /// The feasible candidates (from the cache when it matches the config).
    pub table: Arc<GraspTable>,
    /// Observation, goal and action sizes.
    pub dims: ReplayDims,
}

/// Builds (or loads from the cache) the candidate set of the config's task.
pub fn task_setup(config: &GarlaConfig) -> anyhow::Result<TaskSetup> {
    task_setup_with(config, CacheUse::LoadOrBuild)
}

/// [`task_setup`], with a say over a missing candidate cache.
pub fn task_setup_with(config: &GarlaConfig, cache_use: CacheUse) -> anyhow::Result<TaskSetup> {
    let mut env = ManipulationEnv::new(config.env.clone())?;
    let candidates = task_candidates(&mut env, config, None, cache_use)?;
    let entries = candidates
        .feasible
        .candidates
        .iter()
        .map(|c| GraspEntry {
            id: c.id,
            togc_pose: c.togc_input(),
            world_pose: world_pose(&candidates.cloud, c),
        })
        .collect();
    let table = Arc::new(GraspTable::new(entries));
    check_oracle_ids(config, &table)?;
    tracing::info!(
        task = config.env.task.name(),
        candidates = table.len(),
        from_cache = candidates.from_cache,
        "grasp candidates ready"
    );
    Ok(TaskSetup {
        table,
        dims: ReplayDims {
            obs_dim: env.obs_dim(),
            goal_dim: env.goal_dim(),
            action_dim: env.action_dim(),
        },
    })
}

/// Refuses an oracle selector whose grasp ids are not all feasible candidates of the task:
/// its list was written for another object or candidate config.
fn check_oracle_ids(config: &GarlaConfig, table: &GraspTable) -> anyhow::Result<()> {
    if let garla_learner::GraspSelector::Oracle { ids } = &config.learner.selector {
        let known = table.ids();
        let unknown: Vec<u64> = ids
            .iter()
            .copied()
            .filter(|id| !known.contains(id))
            .collect();
        if ids.is_empty() || !unknown.is_empty() {
            anyhow::bail!(
                "config key `learner.selector.ids`: {} of the oracle's {} grasp ids are not \
                 among the task's {} feasible candidates ({unknown:?}): the list was written for \
                 another object or candidate config; give the ids of this one",
                if ids.is_empty() { 0 } else { unknown.len() },
                ids.len(),
                table.len()
            );
        }
    }
    Ok(())
}

/// The rollout half of a process for `config`'s task: `actors` actors seeded from `seed`.
pub fn rollout_config(
    config: &GarlaConfig,
    task: &TaskSetup,
    actors: usize,
    seed: u64,
    control: garla_actors::feeds::ControlWatch,
    local_metrics: Option<Metrics>,
) -> garla_actors::system::RolloutSideConfig {
    garla_actors::system::RolloutSideConfig {
        env: config.env.clone(),
        controller: config.grasps.controller.clone(),
        table: task.table.clone(),
        selector: config.learner.selector.clone(),
        togc: config.learner.togc.clone(),
        actors,
        seed,
        dims: task.dims,
        control,
        local_metrics,
    }
}

/// One process's session, metrics and drop counter.
pub struct RunIo {
    /// The zenoh session.
    pub transport: Arc<Transport>,
    /// This process's metrics.
    pub metrics: Metrics,
    /// Dropped messages, logged once per sender and reason.
    pub drops: Arc<DropCounter>,
    /// The `/metrics` endpoint, if asked for (served while this lives).
    server: Option<MetricsServer>,
}

/// Opens the zenoh session (the metrics are served later, by [`RunIo::serve_metrics`]).
pub async fn open_io(
    transport: &TransportConfig,
    run_id: &str,
    sender: &str,
) -> anyhow::Result<RunIo> {
    let transport = Arc::new(Transport::open(transport, run_id, sender).await?);
    Ok(RunIo {
        transport,
        metrics: Metrics::new(),
        drops: Arc::new(DropCounter::new()),
        server: None,
    })
}

impl RunIo {
    /// Serves `/metrics` at `addr` (if given) from now on: called once the process's state is
    /// built (a resumed learner has restored its counters), so a scrape never sees a
    /// half-built process.
    pub async fn serve_metrics(&mut self, addr: Option<&str>) -> anyhow::Result<()> {
        if let Some(addr) = addr {
            let server = garla_actors::serve_metrics(addr, self.metrics.clone()).await?;
            eprintln!("metrics: http://{}/metrics", server.local_addr());
            self.server = Some(server);
        }
        Ok(())
    }
}

/// The default sender id of a process: its role and pid.
pub fn sender_id(role: &str, name: Option<&str>) -> String {
    name.map(str::to_string)
        .unwrap_or_else(|| format!("{role}-{}", std::process::id()))
}
