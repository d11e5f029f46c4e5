//! `garla train --profile`: where a run's time goes, role by role. The roles open `tracing`
//! spans around their work ([`garla_actors::roles`]); [`RoleProfileLayer`] times each span
//! from its creation to its close and sums the times by span name, and [`RoleClock::report`]
//! sets the sums beside the run's wall time and the process's CPU time (`profile.csv`).
//!
//! A span's time is wall time, not CPU time: a TD3 update on two shards counts once though
//! both cores work, and an actor waiting for the outbox counts while it uses no core. So the
//! learner's roles (`batch_wait`, `td3_update`, `rate_limit_idle`, `checkpoint`) add up to
//! about the run's wall time (the learner does one thing at a time), and each actor's
//! likewise; `policy_export` runs beside the learner (asynchronous schedule) or inside it
//! (deterministic); the process's CPU seconds say how busy the cores were.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use garla_actors::roles::ROLE_SPAN_TARGET;
use serde::Serialize;
use tracing::span::{Attributes, Id};
use tracing::{Level, Subscriber};
use tracing_subscriber::Layer;
use tracing_subscriber::filter::{Filtered, Targets};
use tracing_subscriber::layer::Context as LayerContext;
use tracing_subscriber::registry::LookupSpan;

use crate::error::{Context, Result, RunError};

/// Which part of a run each role span belongs to (the order of the report).
const PARTS: &[(&str, &str)] = &[
    ("td3_update", "learner"),
    ("batch_wait", "learner"),
    ("rate_limit_idle", "learner"),
    ("checkpoint", "learner"),
    ("policy_export", "exporter"),
    ("sample_batch", "replay"),
    ("store_episode", "replay"),
    ("weightgrasp", "classifier"),
    ("classifier_train", "classifier"),
    ("env_step", "actors"),
    ("policy_act", "actors"),
    ("grasp_execute", "actors"),
    ("classifier_predict", "actors"),
    ("policy_load", "actors"),
    ("episode_send", "actors"),
    ("actor_idle", "actors"),
];

/// The sums of a process's role spans.
#[derive(Debug, Default)]
pub struct RoleClock {
    totals: Mutex<BTreeMap<&'static str, RoleTotal>>,
    /// The process's CPU seconds when the first role span opened.
    cpu_at_first_span: OnceLock<f64>,
}

#[derive(Debug, Default, Clone, Copy)]
struct RoleTotal {
    spans: u64,
    seconds: f64,
}

/// When a span opened (kept in its extensions).
struct Opened(Instant);

impl RoleClock {
    /// A clock with nothing counted yet.
    pub fn new() -> Arc<Self> {
        Arc::new(Self::default())
    }

    /// The layer that feeds this clock, filtered to the role spans (TRACE, target
    /// [`ROLE_SPAN_TARGET`]) whatever the log filter of the other layers.
    pub fn layer<S>(self: &Arc<Self>) -> Filtered<RoleProfileLayer, Targets, S>
    where
        S: Subscriber + for<'a> LookupSpan<'a>,
    {
        RoleProfileLayer {
            clock: Arc::clone(self),
        }
        .with_filter(Targets::new().with_target(ROLE_SPAN_TARGET, Level::TRACE))
    }

    fn add(&self, name: &'static str, seconds: f64) {
        let mut totals = self.totals.lock().unwrap_or_else(|p| p.into_inner());
        let total = totals.entry(name).or_default();
        total.spans += 1;
        total.seconds += seconds;
    }

    /// The sums so far beside `wall_seconds` of training on `cores` cores.
    pub fn report(&self, wall_seconds: f64, cores: usize) -> RoleProfile {
        let totals = self
            .totals
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone();
        let part_of = |name: &str| {
            PARTS
                .iter()
                .position(|(n, _)| *n == name)
                .map_or((PARTS.len(), "other"), |i| (i, PARTS[i].1))
        };
        let mut rows: Vec<RoleRow> = totals
            .into_iter()
            .map(|(role, t)| RoleRow {
                part: part_of(role).1,
                role,
                spans: t.spans,
                seconds: t.seconds,
                share_of_wall: t.seconds / wall_seconds.max(f64::MIN_POSITIVE),
                mean_ms: 1e3 * t.seconds / t.spans.max(1) as f64,
            })
            .collect();
        rows.sort_by_key(|r| (part_of(r.role).0, r.role));
        let cpu_seconds = process_cpu_seconds()
            .zip(self.cpu_at_first_span.get())
            .map(|(now, then)| now - then);
        RoleProfile {
            wall_seconds,
            cores,
            cpu_seconds,
            rows,
        }
    }
}

/// The `tracing` layer of a [`RoleClock`] (built by [`RoleClock::layer`]).
pub struct RoleProfileLayer {
    clock: Arc<RoleClock>,
}

impl<S> Layer<S> for RoleProfileLayer
where
    S: Subscriber + for<'a> LookupSpan<'a>,
{
    fn on_new_span(&self, _attrs: &Attributes<'_>, id: &Id, ctx: LayerContext<'_, S>) {
        self.clock
            .cpu_at_first_span
            .get_or_init(|| process_cpu_seconds().unwrap_or(0.0));
        if let Some(span) = ctx.span(id) {
            span.extensions_mut().insert(Opened(Instant::now()));
        }
    }

    fn on_close(&self, id: Id, ctx: LayerContext<'_, S>) {
        if let Some(span) = ctx.span(&id)
            && let Some(Opened(at)) = span.extensions().get::<Opened>()
        {
            self.clock.add(span.name(), at.elapsed().as_secs_f64());
        }
    }
}

/// One role's line of the profile.
#[derive(Debug, Clone, Serialize)]
pub struct RoleRow {
    /// The part of the run: learner, exporter, replay, classifier, actors.
    pub part: &'static str,
    /// The span's name.
    pub role: &'static str,
    /// Spans closed.
    pub spans: u64,
    /// Their summed wall time.
    pub seconds: f64,
    /// `seconds` over the run's wall time.
    pub share_of_wall: f64,
    /// Mean milliseconds a span.
    pub mean_ms: f64,
}

/// A run's profile: the roles' times beside the wall and CPU time.
#[derive(Debug, Clone, Serialize)]
pub struct RoleProfile {
    /// Seconds the run trained.
    pub wall_seconds: f64,
    /// Cores of the machine.
    pub cores: usize,
    /// CPU seconds the process used from the first role span on (`None` off Linux).
    pub cpu_seconds: Option<f64>,
    /// One row per role that opened a span.
    pub rows: Vec<RoleRow>,
}

impl RoleProfile {
    /// The row of `role`, if it opened a span.
    pub fn row(&self, role: &str) -> Option<&RoleRow> {
        self.rows.iter().find(|r| r.role == role)
    }

    /// Writes the rows as CSV (`part,role,spans,seconds,share_of_wall,mean_ms`).
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let write = || -> std::result::Result<(), csv::Error> {
            let mut out = csv::Writer::from_path(path)?;
            for row in &self.rows {
                out.serialize(row)?;
            }
            Ok(out.flush()?)
        };
        write()
            .map_err(|e| RunError::Io(std::io::Error::other(e)))
            .context(format!("cannot write {}", path.display()))
    }

    /// The table printed at the end of a profiled run.
    pub fn table(&self) -> String {
        let mut text = format!(
            "role profile: {:.1} s of training on {} cores{}\n{:<11} {:<19} {:>9} {:>9} {:>8} {:>9}\n",
            self.wall_seconds,
            self.cores,
            self.cpu_seconds.map_or(String::new(), |cpu| format!(
                ", {cpu:.1} CPU seconds ({:.0} % of the cores)",
                100.0 * cpu / (self.wall_seconds * self.cores as f64).max(f64::MIN_POSITIVE)
            )),
            "part",
            "role",
            "spans",
            "seconds",
            "of wall",
            "mean ms"
        );
        for r in &self.rows {
            text += &format!(
                "{:<11} {:<19} {:>9} {:>9.2} {:>7.1}% {:>9.3}\n",
                r.part,
                r.role,
                r.spans,
                r.seconds,
                100.0 * r.share_of_wall,
                r.mean_ms
            );
        }
        text
    }
}

/// The process's user + system CPU seconds so far.
fn process_cpu_seconds() -> Option<f64> {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes the struct it is given and nothing else.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) } == 0;
    if !ok {
        return None;
    }
    // SAFETY: initialised by the successful call above.
    let usage = unsafe { usage.assume_init() };
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    Some(seconds(usage.ru_utime) + seconds(usage.ru_stime))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    #[test]
    fn role_spans_are_timed_by_name_and_other_spans_are_not() {
        let clock = RoleClock::new();
        let subscriber = tracing_subscriber::registry().with(clock.layer());
        tracing::subscriber::with_default(subscriber, || {
            for _ in 0..3 {
                let _span = garla_actors::role_span!("td3_update");
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            let _other = tracing::info_span!("td3_update_elsewhere").entered();
            let _busy = garla_actors::role_span!("env_step");
        });
        let profile = clock.report(1.0, 2);
        let update = profile.row("td3_update").expect("three update spans");
        assert_eq!((update.part, update.spans), ("learner", 3));
        assert!(
            (0.06..0.5).contains(&update.seconds),
            "three spans of 20 ms: {}",
            update.seconds
        );
        assert!(profile.row("td3_update_elsewhere").is_none());
        assert_eq!(profile.row("env_step").map(|r| r.spans), Some(1));
        assert_eq!(
            profile.rows.iter().map(|r| r.role).collect::<Vec<_>>(),
            ["td3_update", "env_step"],
            "in the order of the parts"
        );
        assert!(profile.table().contains("td3_update"));
    }

    #[test]
    fn the_macro_uses_the_role_target() {
        let span = garla_actors::role_span!("env_step");
        if let Some(meta) = span.metadata() {
            assert_eq!(meta.target(), ROLE_SPAN_TARGET);
        }
        // Without a subscriber the span is disabled; check the target on a live one too.
        let clock = RoleClock::new();
        let subscriber = tracing_subscriber::registry().with(clock.layer());
        tracing::subscriber::with_default(subscriber, || {
            let span = garla_actors::role_span!("env_step");
            assert_eq!(span.metadata().map(|m| m.target()), Some(ROLE_SPAN_TARGET));
        });
    }
}
