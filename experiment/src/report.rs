//! What `garla experiment` writes once runs have finished: `episodes.csv`, `curves.csv`,
//! `curves.png` and `summary.md` (the agents' table, one row per run, the paired comparisons
//! of every two agents, the failed runs and where the oracle's grasps came from).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result, read_json};
use garla_actors::logs::{EpisodeRow, read_episodes};
use garla_actors::metrics::SUCCESS_WINDOW;
use garla_support::serde_fmt::bool_digit;
use garla_support::stats::{compare_paired, mean_and_stderr, smoothed};
use serde::{Deserialize, Serialize};

use crate::config::{Agent, ExperimentConfig, oracle_source_seed};
use crate::curves::{CurveRow, write_curves_png};
use crate::state::ExperimentState;

/// One row of the experiment's `episodes.csv`: a run's episode, with its agent and seed.
#[derive(Debug, Serialize)]
struct ExperimentEpisode<'a> {
    agent: &'a str,
    seed: u64,
    episode: u64,
    grasp_id: u32,
    #[serde(with = "bool_digit")]
    success: bool,
    steps: u64,
    policy_version: u64,
}

/// The summary's paired comparisons of every two agents: per-seed differences of mean
/// smoothed success with Student-t and bootstrap 95 % intervals and the seeds for 80 % power.
fn comparisons(means_by_agent: &[(Agent, BTreeMap<u64, f64>)]) -> String {
    let mut text = String::from(
        "\nPaired by seed: differences of mean smoothed success (first − second), with 95 % \
         intervals (Student t, and percentile bootstrap of 10,000 resamples), and the seeds a \
         paired two-sided t-test at α = 0.05 would need for 80 % power at the observed \
         difference and spread.\n\n\
         | comparison | seeds | mean difference | 95 % t interval | 95 % bootstrap interval | \
         seeds for 80 % power |\n|---|---|---|---|---|---|\n",
    );
    let mut any = false;
    for (i, (a, ma)) in means_by_agent.iter().enumerate() {
        for (b, mb) in &means_by_agent[i + 1..] {
            let Some(c) = compare_paired(ma, mb, 0) else {
                continue;
            };
            any = true;
            let t = if c.t_half_width.is_finite() {
                format!(
                    "[{:.1}, {:.1}] %",
                    100.0 * (c.mean - c.t_half_width),
                    100.0 * (c.mean + c.t_half_width)
                )
            } else {
                "one seed".into()
            };
            let _ = writeln!(
                text,
                "| {} − {} | {} | {:+.1} % | {t} | [{:.1}, {:.1}] % | {} |",
                a.name(),
                b.name(),
                c.seeds,
                100.0 * c.mean,
                100.0 * c.bootstrap.0,
                100.0 * c.bootstrap.1,
                c.seeds_for_power
                    .map_or("no difference observed".into(), |n| n.to_string())
            );
        }
    }
    if any { text } else { String::new() }
}

/// The first episode (1-based) at which `curve` reaches `level` with a full smoothing
/// window: earlier points average fewer than `window` episodes and are too noisy to count.
pub fn episodes_to_reach(curve: &[f64], level: f64, window: usize) -> Option<usize> {
    let start = window.saturating_sub(1).min(curve.len());
    curve[start..]
        .iter()
        .position(|&m| m >= level)
        .map(|i| start + i + 1)
}

/// How many different grasps the last `window` episodes used: how far the selector has
/// narrowed its choice.
pub fn distinct_recent_grasps(rows: &[EpisodeRow], window: usize) -> usize {
    let start = rows.len().saturating_sub(window);
    let ids: std::collections::BTreeSet<u32> = rows[start..].iter().map(|r| r.grasp_id).collect();
    ids.len()
}

/// What a finished run's `summary.json` says about it, for the per-run table.
#[derive(Debug, Deserialize)]
struct RunFacts {
    classifier_trainings: u64,
    grasp_dataset: u64,
    /// Seconds of the process that finished the run (not counting earlier resumes).
    wall_seconds: f64,
    /// The GIFs of `run.final_videos` (none in summaries written before it existed).
    #[serde(default)]
    videos: Vec<String>,
}

/// Writes the experiment's outputs from the finished `runs` (and the `failed` ones' errors);
/// `partial_of` (the number of runs in all) marks them partial.
pub fn write_outputs(
    out: &Path,
    exp: &ExperimentConfig,
    runs: &BTreeMap<(Agent, u64), PathBuf>,
    failed: &BTreeMap<String, String>,
    file: &Path,
    overrides: &toml::Table,
    partial_of: Option<usize>,
) -> Result<()> {
    let mut episodes = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    let mut curves = Vec::new();
    let mut summary = format!(
        "# Experiment {}\n\nCommand: `garla experiment --config {} --out {}`\n\n\
         {} seeds × {} episodes per agent, seeds split from root seed {}.\n\n",
        file.display(),
        file.display(),
        out.display(),
        exp.seeds,
        exp.episodes,
        exp.root_seed
    );
    if let Some(total) = partial_of {
        let _ = write!(
            summary,
            "**Partial**: {} of {total} runs finished so far; this file is rewritten as runs \
             finish (`garla experiment status {}` shows the others).\n\n",
            runs.len(),
            out.display()
        );
    }
    if !overrides.is_empty() {
        let _ = write!(
            summary,
            "Overrides over the base config `{}`:\n\n```toml\n{}```\n\n",
            exp.base.display(),
            toml::to_string(overrides)?
        );
    }
    summary.push_str(
        "Success is smoothed over the last 200 episodes of each run, then averaged over seeds \
         (± standard error over seeds); episodes to 60 % counts from the first full \
         window.\n\n\
         | agent | mean smoothed success | final smoothed success | episodes to 60 % |\n\
         |---|---|---|---|\n",
    );
    let mut per_run = String::from(
        "\n| run | successes | final smoothed success | classifier trainings | grasps tried | \
         distinct grasps in the last 200 | wall seconds |\n|---|---|---|---|---|---|---|\n",
    );
    let mut videos = String::new();
    let mut means_by_agent: Vec<(Agent, BTreeMap<u64, f64>)> = Vec::new();
    for &agent in &exp.agents {
        let mut per_seed = Vec::new();
        let seeds: Vec<u64> = (0..exp.seeds)
            .filter(|&k| runs.contains_key(&(agent, k)))
            .collect();
        for &k in &seeds {
            let rows = read_episodes(&runs[&(agent, k)])?;
            for r in &rows {
                episodes.serialize(ExperimentEpisode {
                    agent: agent.name(),
                    seed: k,
                    episode: r.episode,
                    grasp_id: r.grasp_id,
                    success: r.success,
                    steps: r.steps,
                    policy_version: r.policy_version,
                })?;
            }
            let s: Vec<bool> = rows.iter().map(|r| r.success).collect();
            let curve = smoothed(&s, SUCCESS_WINDOW);
            let run: RunFacts = read_json(&runs[&(agent, k)].join("summary.json"))?;
            let _ = writeln!(
                per_run,
                "| {}-seed{k} | {} / {} | {:.1} % | {} | {} | {} | {:.0} |",
                agent.name(),
                s.iter().filter(|&&x| x).count(),
                s.len(),
                100.0 * curve.last().copied().unwrap_or(0.0),
                run.classifier_trainings,
                run.grasp_dataset,
                distinct_recent_grasps(&rows, SUCCESS_WINDOW),
                run.wall_seconds
            );
            for video in &run.videos {
                let video = Path::new(video);
                let name = video.file_name().map(Path::new).unwrap_or(video);
                let dir = &runs[&(agent, k)];
                let link = dir.strip_prefix(out).unwrap_or(dir).join(name);
                let _ = writeln!(
                    videos,
                    "- {}-seed{k}: [{}]({})",
                    agent.name(),
                    name.display(),
                    link.display()
                );
            }
            per_seed.push(curve);
        }
        if per_seed.is_empty() {
            let _ = writeln!(summary, "| {} | no finished run | | |", agent.name());
            continue;
        }
        let len = per_seed.iter().map(Vec::len).min().unwrap_or(0);
        let mut means = Vec::with_capacity(len);
        for e in 0..len {
            let at: Vec<f64> = per_seed.iter().map(|c| c[e]).collect();
            let (mean, stderr) = mean_and_stderr(&at);
            means.push(mean);
            curves.push(CurveRow {
                agent: agent.name().to_string(),
                episode: e as u64 + 1,
                mean,
                stderr,
                seeds: at.len(),
            });
        }
        let seed_means: Vec<f64> = per_seed
            .iter()
            .map(|c| c[..len].iter().sum::<f64>() / len.max(1) as f64)
            .collect();
        let (overall, overall_se) = mean_and_stderr(&seed_means);
        means_by_agent.push((agent, seeds.into_iter().zip(seed_means).collect()));
        let seed_lasts: Vec<f64> = per_seed
            .iter()
            .map(|c| c[..len].last().copied().unwrap_or(0.0))
            .collect();
        let (last, last_se) = mean_and_stderr(&seed_lasts);
        let to60 = episodes_to_reach(&means, 0.6, SUCCESS_WINDOW)
            .map_or("not reached".to_string(), |e| e.to_string());
        let _ = writeln!(
            summary,
            "| {} | {:.1} ± {:.1} % | {:.1} ± {:.1} % | {to60} |",
            agent.name(),
            100.0 * overall,
            100.0 * overall_se,
            100.0 * last,
            100.0 * last_se
        );
    }
    summary.push_str(&per_run);
    if !videos.is_empty() {
        summary.push_str(
            "\nVideos of each run's final policy (`experiment.videos`: a successful and a \
             failed episode where both were found):\n\n",
        );
        summary.push_str(&videos);
    }
    summary.push_str(&comparisons(&means_by_agent));
    if !failed.is_empty() {
        summary.push_str("\nRuns that failed every attempt (not in the tables above):\n\n");
        for (name, error) in failed {
            let _ = writeln!(summary, "- `{name}`:\n\n```text\n{error}\n```\n");
        }
    }
    let state = ExperimentState::read(out)?;
    let retried: Vec<_> = state
        .runs
        .iter()
        .filter(|(_, r)| !r.retries.is_empty())
        .collect();
    if !retried.is_empty() {
        summary.push_str(
            "\nRuns whose process ended before its target and was started again from its last \
             checkpoint (`experiment-state.json` has the whole record, `runs/NAME/garla.log` \
             every attempt's output):\n\n",
        );
        for (name, record) in retried {
            let last_host = record.host.as_deref().unwrap_or("?");
            let n = record.retries.len();
            let plural = if n == 1 { "y" } else { "ies" };
            let _ = writeln!(
                summary,
                "- `{name}`: {n} retr{plural}, last process on {last_host}:"
            );
            for retry in &record.retries {
                let first = retry.lines().next().unwrap_or("");
                let _ = writeln!(summary, "  - {first}");
            }
        }
    }
    if exp.agents.contains(&Agent::Oracle) {
        let source = match &exp.oracle_file {
            Some(p) => format!("the file `{}`", p.display()),
            None => format!(
                "the final {} distinct grasps that the separate source run `runs/oracle-source` \
                 (garla, seed {}, not an evaluated seed) completed the task from",
                exp.oracle_grasps,
                oracle_source_seed(exp.root_seed)
            ),
        };
        let _ = write!(
            summary,
            "\nThe oracle's grasps (`oracle-grasps.json`): {source}.\n"
        );
    }
    let episodes = episodes.into_inner().map_err(|e| e.into_error())?;
    for (name, bytes) in [
        ("episodes.csv", episodes),
        ("curves.csv", crate::curves::to_csv(&curves)?),
        ("summary.md", summary.into_bytes()),
    ] {
        let path = out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    }
    write_curves_png(out)?;
    Ok(())
}
