//! What every run command sets up the same way: the task's candidate table and dimensions,
//! logging of the zenoh session, and the run's transport and metrics.

use std::collections::BTreeMap;
use std::sync::Arc;

use garla_actors::feeds::{ControlWatch, RunControl, follow_control};
use garla_actors::system::{RolloutSide, RolloutSideConfig, start_rollouts};
use garla_actors::{
    GraspEntry, GraspTable, Metrics, MetricsServer, Role, Transport, TransportConfig,
};
use garla_envs::{CacheUse, ManipulationEnv, task_candidates, world_pose};
use garla_learner::{GraspSelector, StabilityInput, TogcInput, Weighting};
use garla_protocol::DropCounter;
use garla_replay::ReplayDims;
use garla_types::{GoalEnv, GoalReward};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::GarlaConfig;
use crate::error::{Context, Result, RunError};

/// The task as the runtime sees it.
pub struct TaskSetup {
    /// The feasible candidates (from the cache when it matches the config).
    pub table: Arc<GraspTable>,
    /// Observation, goal and action sizes.
    pub dims: ReplayDims,
}

/// Builds (or loads from the cache) the candidate set of the config's task.
pub fn task_setup(config: &GarlaConfig) -> Result<TaskSetup> {
    task_setup_with(config, CacheUse::LoadOrBuild)
}

/// [`task_setup`], with a say over a missing candidate cache.
pub fn task_setup_with(config: &GarlaConfig, cache_use: CacheUse) -> Result<TaskSetup> {
    let mut env = ManipulationEnv::new(config.env.clone())?;
    let candidates = task_candidates(&mut env, &config.env, &config.grasps, None, cache_use)?;
    let priors = stability_priors(config, &candidates)?;
    let entries = candidates
        .feasible
        .candidates
        .iter()
        .enumerate()
        .map(|(k, c)| GraspEntry {
            id: c.id,
            togc_input: TogcInput {
                pose: c.togc_input(),
                stability: priors.as_ref().map(|p| p[k]),
            },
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

/// The stability prior of every feasible candidate when the classifier reads one
/// (`learner.togc.stability_branch`, the seed's §6.2), else `None`; with
/// `learner.togc.stability_input = "mean"` every candidate gets the priors' mean.
fn stability_priors(
    config: &GarlaConfig,
    candidates: &garla_envs::TaskCandidates,
) -> Result<Option<Vec<f32>>> {
    let Some(branch) = &config.learner.togc.stability_branch else {
        return Ok(None);
    };
    let started = std::time::Instant::now();
    let priors = garla_atog::stability_priors(candidates, branch).with_context(|| {
        format!(
            "config key `learner.togc.stability_branch`: the stability prior of the task's \
             candidates from {}",
            branch.display()
        )
    })?;
    let mean = priors.iter().map(|&p| f64::from(p)).sum::<f64>() / priors.len().max(1) as f64;
    tracing::info!(
        branch = %branch.display(),
        candidates = priors.len(),
        mean_prior = mean,
        seconds = started.elapsed().as_secs_f64(),
        "stability prior of the candidates ready"
    );
    Ok(Some(match config.learner.togc.stability_input {
        StabilityInput::PerGrasp => priors,
        StabilityInput::Mean => vec![mean as f32; priors.len()],
    }))
}

/// Refuses an oracle selector whose grasp ids are not all feasible candidates of the task:
/// its list was written for another object or candidate config.
fn check_oracle_ids(config: &GarlaConfig, table: &GraspTable) -> Result<()> {
    if let garla_learner::GraspSelector::Oracle { ids } = &config.learner.selector {
        let known = table.ids();
        let unknown: Vec<u64> = ids
            .iter()
            .copied()
            .filter(|id| !known.contains(id))
            .collect();
        if ids.is_empty() || !unknown.is_empty() {
            return Err(RunError::Invalid(format!(
                "config key `learner.selector.ids`: {} of the oracle's {} grasp ids are not \
                 among the task's {} feasible candidates ({unknown:?}): the list was written for \
                 another object or candidate config; give the ids of this one",
                if ids.is_empty() { 0 } else { unknown.len() },
                ids.len(),
                table.len()
            )));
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
    control: ControlWatch,
    local_metrics: Option<Metrics>,
) -> RolloutSideConfig {
    RolloutSideConfig {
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
        restarts: config.run.restart_policy(),
        policy_hidden: config.learner.td3.hidden,
        schedule: None,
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

/// The agent a config trains, by the names of the seed's §5.4 (`garla`, `unweighted`,
/// `random`, `oracle`): what its grasp selector and weighting make it.
pub fn agent_name(config: &GarlaConfig) -> &'static str {
    match (
        &config.learner.selector,
        config.learner.weight_grasp.weighting,
    ) {
        (GraspSelector::Togc, Weighting::FlippingMass) => "garla",
        (GraspSelector::Togc, Weighting::Unweighted) => "unweighted",
        (GraspSelector::Random, _) => "random",
        (GraspSelector::Oracle { .. }, _) => "oracle",
    }
}

/// The constant labels of a process's metrics: `run` (the run folder's name for `garla
/// train`; the run id for every process of a cluster run, so the learner's and its actors'
/// series join), `agent` and `seed`, so that a Prometheus scraping every run of an
/// experiment keeps their series apart.
pub fn metric_labels(config: &GarlaConfig, run: &str, seed: u64) -> BTreeMap<String, String> {
    [
        ("run", run.to_string()),
        ("agent", agent_name(config).to_string()),
        ("seed", seed.to_string()),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect()
}

/// Protected mode, checked before a process builds anything: refuses a plain-text zenoh
/// endpoint other machines reach (unless `transport.insecure`) and a `/metrics` address
/// they reach without HTTPS and a login (unless `insecure_metrics`), with a message that
/// says how to secure it.
pub fn check_exposure(
    transport: &TransportConfig,
    metrics: Option<&str>,
    insecure_metrics: bool,
    config: &GarlaConfig,
) -> Result<()> {
    transport.check_exposure()?;
    if let Some(addr) = metrics {
        config.scrape.check_exposure(addr, insecure_metrics)?;
    }
    Ok(())
}

/// Opens the zenoh session (the metrics, with their constant `labels`, are served later, by
/// [`RunIo::serve_metrics`]).
pub async fn open_io(
    transport: &TransportConfig,
    run_id: &str,
    sender: &str,
    labels: &BTreeMap<String, String>,
) -> Result<RunIo> {
    let transport = Arc::new(Transport::open(transport, run_id, sender).await?);
    let metrics = Metrics::with_labels(labels);
    transport.count_transports(metrics.clone()).await?;
    Ok(RunIo {
        transport,
        metrics,
        drops: Arc::new(DropCounter::new()),
        server: None,
    })
}

impl RunIo {
    /// Follows the run's control key (stop, pause, checkpoint) on this session, counting
    /// what it drops in this process's metrics.
    pub async fn follow_control(
        &self,
        expect: garla_protocol::Expectation,
    ) -> Result<(ControlWatch, watch::Sender<RunControl>, JoinHandle<()>)> {
        let metrics = Some(self.metrics.clone());
        Ok(follow_control(&self.transport, expect, self.drops.clone(), metrics).await?)
    }

    /// Starts the rollout actors of `config` on this session.
    pub async fn start_rollouts(&self, config: RolloutSideConfig) -> Result<RolloutSide> {
        let (transport, metrics) = (self.transport.clone(), self.metrics.clone());
        Ok(start_rollouts(transport, metrics, self.drops.clone(), config).await?)
    }

    /// Serves `/metrics` at `addr` (if given) from now on: called once the process's state is
    /// built (a resumed learner has restored its counters), so a scrape never sees a
    /// half-built process.
    /// Returns the endpoint as others reach it (`host:port`, see [`scrape_endpoint`]).
    /// `config`'s `[scrape]` table, with the `[transport]` identity of `role`, says whether it
    /// is HTTPS and asks for a login; an address other machines reach needs both, or
    /// `insecure` (`--insecure-metrics`).
    pub async fn serve_metrics(
        &mut self,
        addr: Option<&str>,
        insecure: bool,
        role: Role,
        config: &GarlaConfig,
    ) -> Result<Option<String>> {
        let Some(addr) = addr else {
            return Ok(None);
        };
        config.scrape.check_exposure(addr, insecure)?;
        let guard = config.scrape.load(role, &config.transport)?;
        let server = garla_actors::serve_metrics_with(
            addr,
            self.metrics.clone(),
            garla_actors::ScrapeLimits::default(),
            guard,
        )
        .await?;
        let endpoint = scrape_endpoint(server.local_addr());
        let scheme = if config.scrape.tls { "https" } else { "http" };
        eprintln!("metrics: {scheme}://{endpoint}/metrics");
        self.server = Some(server);
        Ok(Some(endpoint))
    }
}

/// The `host:port` a scraper on another machine uses for a server bound to `local`: the
/// machine's host name when it listens on every interface (`0.0.0.0` or `::`), else the
/// address itself.
pub fn scrape_endpoint(local: std::net::SocketAddr) -> String {
    if local.ip().is_unspecified() {
        format!("{}:{}", host_name(), local.port())
    } else {
        local.to_string()
    }
}

/// This machine's host name (`localhost` if it cannot be read).
pub fn host_name() -> String {
    let mut buffer = [0u8; 256];
    // SAFETY: gethostname(2) writes at most `len` bytes into the buffer it is given.
    let status = unsafe { libc::gethostname(buffer.as_mut_ptr().cast(), buffer.len()) };
    let end = buffer.iter().position(|&b| b == 0).unwrap_or(buffer.len());
    match (status, std::str::from_utf8(&buffer[..end])) {
        (0, Ok(name)) if !name.is_empty() => name.to_string(),
        _ => "localhost".into(),
    }
}

/// The default sender id of a process: its role and pid.
pub fn sender_id(role: &str, name: Option<&str>) -> String {
    name.map(str::to_string)
        .unwrap_or_else(|| format!("{role}-{}", std::process::id()))
}
