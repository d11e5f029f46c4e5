//! `garla actor` and `garla stop`: rollout actors that join a running experiment over zenoh, at any time, and
//! end when the run's control key says stop (or on Ctrl-C).

use std::time::Duration;

use garla_actors::system::expectation;
use garla_actors::{Role, SessionMode, TransportConfig};

use crate::GarlaConfig;
use crate::error::{Result, RunError, runtime};
use crate::setup::{
    TaskSetup, check_exposure, metric_labels, open_io, rollout_config, sender_id, task_setup,
};

/// Options of `garla actor`.
#[derive(Debug, Clone)]
pub struct ActorOptions {
    /// The run's config (the same file as the learner's).
    pub config: GarlaConfig,
    /// The learner's (or a router's) endpoints.
    pub connect: Vec<String>,
    /// Rollout actors in this process.
    pub actors: usize,
    /// Serve this process's own `/metrics` here.
    pub metrics: Option<String>,
    /// Serve `/metrics` in plain text where other machines reach it (`--insecure-metrics`).
    pub insecure_metrics: bool,
    /// Connect in plain text to an endpoint other machines reach (`--insecure`).
    pub insecure: bool,
    /// Base seed of this process's actors (default: the config's `run.seed` mixed with the pid).
    pub seed: Option<u64>,
    /// Sender id (default `actor-<pid>`).
    pub name: Option<String>,
}

/// Runs the rollout actors until a stop.
pub fn run(options: ActorOptions) -> Result<()> {
    runtime()?.block_on(run_async(options))
}

async fn run_async(options: ActorOptions) -> Result<()> {
    let config = &options.config;
    let transport = TransportConfig {
        mode: SessionMode::Client,
        listen: vec![],
        connect: options.connect.clone(),
        role: Role::Actor,
        security: config.transport.clone(),
        insecure: options.insecure,
    };
    let metrics = options.metrics.as_deref();
    check_exposure(&transport, metrics, options.insecure_metrics, config)?;
    let task = tokio::task::block_in_place(|| task_setup(config))?;
    let sender = sender_id("actor", options.name.as_deref());
    let seed = options.seed.unwrap_or_else(|| {
        garla_actors::run_config::actor_seed(config.run.seed, u64::from(std::process::id()))
    });
    let labels = metric_labels(config, &config.run.id, config.run.seed);
    let mut io = open_io(&transport, &config.run.id, &sender, &labels).await?;
    let expect = expectation(&config.run.id, task.dims, config.env.max_episode_steps);
    check_learner_fingerprint(&io.transport, &expect, &task, config).await?;
    let (control, control_tx, _task) = io.follow_control(expect.clone()).await?;
    let local_metrics = Some(io.metrics.clone());
    let mut rollout = rollout_config(
        config,
        &task,
        options.actors,
        seed,
        control.clone(),
        local_metrics,
    );
    // Under the deterministic schedule the episodes to play, and their weights, come from
    // the learner's schedule ("tickets").
    rollout.schedule = crate::train::deterministic_schedule(config).map(|plan| {
        garla_actors::tickets::TicketSource::Remote(std::sync::Arc::new(
            garla_actors::tickets::RemoteTickets::new(
                io.transport.clone(),
                plan,
                expect.clone(),
                io.drops.clone(),
            ),
        ))
    });
    let rollouts = io.start_rollouts(rollout).await?;
    io.serve_metrics(
        options.metrics.as_deref(),
        options.insecure_metrics,
        garla_actors::Role::Actor,
        config,
    )
    .await?;
    eprintln!(
        "{sender}: {} rollout actors joined run {} at {:?}",
        options.actors, config.run.id, options.connect
    );
    let mut control_rx = control;
    let mut rollouts = rollouts;
    let reason = loop {
        tokio::select! {
            changed = control_rx.changed() => {
                if changed.is_err() || control_rx.borrow().stopped { break "stop message" }
            }
            _ = rollouts.stopped() => break "every rollout actor stopped",
            _ = tokio::signal::ctrl_c() => {
                control_tx.send_modify(|c| c.stopped = true);
                break "interrupted"
            }
        }
    };
    eprintln!("{sender}: stopping ({reason})");
    let gave_up = rollouts.failure.borrow().clone();
    let delivery = rollouts.join(Duration::from_secs(30)).await;
    eprintln!("{sender}: episode delivery: {delivery}");
    if let Some(why) = gave_up {
        return Err(RunError::Stopped(format!(
            "{sender}: the rollout actors stopped for good: {why}"
        )));
    }
    let m = &io.metrics;
    eprintln!(
        "{sender}: {} episodes, {} env steps, {} restarts",
        m.episodes.with_label_values(&["success"]).get()
            + m.episodes.with_label_values(&["failure"]).get(),
        m.env_steps.get(),
        m.actor_restarts.get()
    );
    Ok(())
}

/// Asks the run's learner for its hello and refuses to start when its task or candidate set
/// is not this config's (the learner would drop every episode). A learner that does not
/// answer within 10 s (not up yet) is not waited for: it drops mismatched episodes itself.
async fn check_learner_fingerprint(
    transport: &garla_actors::Transport,
    expect: &garla_protocol::Expectation,
    task: &TaskSetup,
    config: &GarlaConfig,
) -> Result<()> {
    let ours = task.table.fingerprint(config.env.task.name());
    let drops = garla_protocol::DropCounter::default();
    let answer = transport
        .fetch_latest(
            garla_protocol::MessageKind::Hello,
            expect,
            Duration::from_secs(10),
            &drops,
        )
        .await?;
    match answer.map(|d| d.message) {
        Some(garla_protocol::Message::Hello(hello))
            if hello.role == garla_protocol::Role::Learner =>
        {
            if let Some(difference) = ours.difference(&hello.fingerprint) {
                return Err(RunError::Invalid(format!(
                    "refused by run {}'s learner: {difference} (here = this actor's config, \
                     there = the learner's); start the actor with the run's config file",
                    config.run.id
                )));
            }
            tracing::info!(
                task = %ours.task,
                candidates = ours.candidates,
                "the learner runs the same task and candidate set"
            );
        }
        _ => tracing::warn!(
            "the learner did not say its task and candidates within 10 s; going on (it drops \
             episodes of another config, counted as `fingerprint`)"
        ),
    }
    Ok(())
}

/// `garla stop`: publishes a stop on the run's control key (`insecure`: over plain text to an
/// endpoint other machines reach).
pub fn stop(config: &GarlaConfig, connect: Vec<String>, insecure: bool) -> Result<()> {
    runtime()?.block_on(async {
        // A stop is a learner's command: with access control on, only its identity may send it.
        let transport = TransportConfig {
            mode: SessionMode::Client,
            listen: vec![],
            connect: connect.clone(),
            role: Role::Learner,
            security: config.transport.clone(),
            insecure,
        };
        let io = open_io(
            &transport,
            &config.run.id,
            &sender_id("stop", None),
            &Default::default(),
        )
        .await?;
        io.transport
            .publish(&garla_protocol::Message::Control(garla_protocol::Control {
                command: garla_protocol::ControlCommand::Stop,
            }))
            .await?;
        // Give the session a moment to hand the message to the router before it closes.
        tokio::time::sleep(Duration::from_millis(500)).await;
        eprintln!("stop published to run {} at {connect:?}", config.run.id);
        Ok(())
    })
}
