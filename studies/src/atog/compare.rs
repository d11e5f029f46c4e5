//! `garla atog compare` runs the seed's §4.5 comparison of ATOG, Pose-Net and PointConv (and
//! §4.6.1's ATOG Retrained) on the domains `garla atog domain` labels, writing the curves
//! (CSV), their summary (JSON and Markdown) and the Figure 4.9-style picture; finished
//! (domain, seed) jobs are saved, so an interrupted comparison resumes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::error::{Context, Result, bail};
use garla_atog::compare::{
    CompareConfig, CurvePoint, Job, Method, PreparedDomain, SeedRun, jobs, positions_and_truth,
    run_comparison, split,
};
use garla_atog::compare_summary::{
    MethodSummary, Metric, PairedDifference, curve, paired_differences, summarise,
};
use garla_atog::pretrain::auc;
use garla_atog::{AtogConfig, load_frozen_branch};
use garla_envs::TaskKind;
use garla_grasps::CacheKey;
use garla_nets::scores::poms;
use serde::{Deserialize, Serialize};

use super::domain::{DomainReport, chapter4_task, label, report_of};

/// What `compare` writes to summary.json.
#[derive(Debug, Serialize)]
struct Summary<'a> {
    domains: Vec<DomainReport>,
    methods: Vec<MethodSummary>,
    paired: Vec<PairedDifference>,
    /// Wall seconds: labelling (or loading) the domains, planning and scoring their crops
    /// with the frozen branch, and the comparison's jobs.
    seconds_labels: f64,
    seconds_prepare: f64,
    seconds_compare: f64,
    /// Per method, CPU seconds summed over its jobs (training and scoring).
    method_seconds: Vec<(Method, f64)>,
    config: &'a CompareConfig,
    branch: String,
    retrained: Option<String>,
}

/// Runs `garla atog compare`; `retrained`, a second branch, adds ATOG Retrained.
pub fn compare(
    config: &AtogConfig,
    branch: &Path,
    retrained: Option<&Path>,
    out: &Path,
) -> Result<()> {
    let mut config = config.clone();
    let methods = &mut config.compare.methods;
    match retrained {
        Some(_) if !methods.contains(&Method::AtogRetrained) => methods.push(Method::AtogRetrained),
        None if methods.contains(&Method::AtogRetrained) => {
            bail!("compare.methods lists atog_retrained: give its branch with --retrained FILE")
        }
        _ => {}
    }
    let config = &config;
    let expected = Some((&config.pretrain.branch, &config.dataset.crop));
    let (net, branch_config, _) = load_frozen_branch(branch, expected)?;
    let second = retrained
        .map(|file| -> Result<_> {
            let (net, branch, _) = load_frozen_branch(file, expected)?;
            Ok((net, branch, file_hash(file)?))
        })
        .transpose()?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let started = Instant::now();
    let mut labelled = Vec::new();
    for &task in &config.compare.domains {
        let domain = label(config, &chapter4_task(task)?)?;
        tracing::info!(
            task = task.name(),
            labelled = domain.data.examples.len(),
            positive_fraction = domain.data.positive_fraction(),
            cached = domain.cached,
            "domain ready"
        );
        labelled.push(domain);
    }
    let seconds_labels = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let branch_hash = file_hash(branch)?;
    let mut domains = Vec::new();
    let mut reports = Vec::new();
    let mut keys = Vec::new();
    let retrained_hash = second.as_ref().map(|s| s.2);
    for domain in labelled {
        let key = job_key(&config.compare, branch_hash, retrained_hash, &domain.file);
        keys.push(key);
        let mut report = report_of(&domain.data, domain.cached, &config.compare);
        let mut prepared = PreparedDomain::new(domain.data, &net, &branch_config)?;
        (report.stability_poms, report.stability_auc) =
            stability_alone(&prepared, &prepared.stability, &config.compare);
        if let Some((second_net, second_branch, _)) = &second {
            prepared = prepared.with_retrained(second_net, second_branch)?;
            let probabilities = prepared.retrained.as_deref().expect("just scored");
            (report.retrained_poms, report.retrained_auc) =
                stability_alone(&prepared, probabilities, &config.compare);
        }
        domains.push(prepared);
        reports.push(report);
    }
    let seconds_prepare = started.elapsed().as_secs_f64();
    let started = Instant::now();
    // Jobs saved by an earlier call with the same settings are read back, not run again.
    let all = jobs(domains.len(), &config.compare);
    let mut saved: HashMap<Job, SeedRun> = HashMap::new();
    for &job in &all {
        let file = job_file(out, domains[job.domain].data.task, job.seed);
        if let Some(run) = read_job(&file, &keys[job.domain])? {
            saved.insert(job, run);
        }
    }
    let todo: Vec<Job> = all
        .iter()
        .filter(|j| !saved.contains_key(j))
        .copied()
        .collect();
    tracing::info!(saved = saved.len(), to_run = todo.len(), "comparison jobs");
    let write_error = std::sync::Mutex::new(None);
    let ran = run_comparison(&domains, &todo, &config.compare, branch, &|job, run| {
        let task = domains[job.domain].data.task;
        tracing::info!(
            task = task.name(),
            seed = job.seed,
            seconds = ?run.seconds,
            "comparison job done"
        );
        let file = job_file(out, task, job.seed);
        if let Err(e) = write_job(&file, &keys[job.domain], run) {
            write_error.lock().expect("not poisoned").get_or_insert(e);
        }
    })?;
    if let Some(e) = write_error.into_inner().expect("not poisoned") {
        return Err(e);
    }
    saved.extend(todo.into_iter().zip(ran));
    let runs: Vec<SeedRun> = all.iter().map(|j| saved[j].clone()).collect();
    let seconds_compare = started.elapsed().as_secs_f64();
    let points: Vec<CurvePoint> = runs.iter().flat_map(|r| r.points.clone()).collect();
    crate::write_csv(&out.join("curves.csv"), &points)?;
    let summary = Summary {
        domains: reports,
        methods: summarise(&points),
        paired: paired_differences(&points),
        seconds_labels,
        seconds_prepare,
        seconds_compare,
        method_seconds: method_seconds(&runs, &config.compare.methods),
        config: &config.compare,
        branch: branch.display().to_string(),
        retrained: retrained.map(|r| r.display().to_string()),
    };
    let json = serde_json::to_string_pretty(&summary)?;
    std::fs::write(out.join("summary.json"), json)?;
    std::fs::write(out.join("summary.md"), markdown(&summary))?;
    draw_figure(&points, &config.compare, &out.join("figure.png"))?;
    println!("{}", markdown(&summary));
    Ok(())
}

/// A frozen branch's stability probabilities (one per example) alone as a task prediction:
/// their mean PoMS on the seeds' test sets, and their ROC AUC for the task labels over the
/// whole domain (both `Some`, as the report holds them).
fn stability_alone(
    domain: &PreparedDomain,
    stability: &[f32],
    config: &CompareConfig,
) -> (Option<f64>, Option<f64>) {
    let examples = &domain.data.examples;
    let poms_config = config.poms(domain.data.task);
    let mut total = 0.0;
    for &seed in &config.seeds {
        let test = split(examples.len(), config.test_fraction, seed).test;
        let (positions, truth) = positions_and_truth(examples, &test);
        let predictions: Vec<f32> = test.iter().map(|&i| stability[i]).collect();
        total += poms(&positions, &predictions, &truth, &poms_config);
    }
    let labels: Vec<bool> = examples.iter().map(|e| e.success).collect();
    let poms = total / config.seeds.len() as f64;
    (Some(poms), Some(auc(stability, &labels)))
}

/// The file of a finished job.
fn job_file(out: &Path, task: TaskKind, seed: u64) -> PathBuf {
    out.join("jobs")
        .join(format!("{}-seed{seed}.json", task.name()))
}

/// The hash of a checkpoint's bytes.
fn file_hash(file: &Path) -> Result<u64> {
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    Ok(CacheKey::of(&bytes).0)
}

/// What shapes one job's result: the settings a single (domain, seed) run reads, the
/// branches' bytes and the domain's labels (their cache file's name hashes their settings).
/// Without a second branch the key is what it was before ATOG Retrained existed, so saved
/// jobs stay valid.
fn job_key(
    config: &CompareConfig,
    branch_hash: u64,
    retrained_hash: Option<u64>,
    labels: &Path,
) -> String {
    let shaping = serde_json::to_vec(&(
        &config.methods,
        config.max_examples,
        config.test_fraction,
        &config.tail,
        &config.finetune,
        (
            config.poms_m,
            config.poms_epsilon,
            config.poms_spacing,
            config.poms_spacing_mug,
        ),
        branch_hash,
        labels.file_name().map(|n| n.to_string_lossy().into_owned()),
    ))
    .expect("configs serialise");
    match retrained_hash {
        None => CacheKey::of(&shaping).to_string(),
        Some(hash) => {
            let both = serde_json::to_vec(&(shaping, hash)).expect("bytes serialise");
            CacheKey::of(&both).to_string()
        }
    }
}

#[derive(Serialize, Deserialize)]
struct SavedJob {
    key: String,
    run: SeedRun,
}

/// A saved job's result if the file exists and was made with `key`; a file of other
/// settings is left for this call to overwrite (it is logged).
fn read_job(file: &Path, key: &str) -> Result<Option<SeedRun>> {
    let Ok(text) = std::fs::read_to_string(file) else {
        return Ok(None);
    };
    let shown = file.display();
    let saved: SavedJob = serde_json::from_str(&text)
        .with_context(|| format!("{shown} is not a saved comparison job; delete it"))?;
    if saved.key != key {
        tracing::warn!(file = %file.display(), "saved job of other settings: running it again");
        return Ok(None);
    }
    Ok(Some(saved.run))
}

fn write_job(file: &Path, key: &str, run: &SeedRun) -> Result<()> {
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let saved = SavedJob {
        key: key.to_string(),
        run: run.clone(),
    };
    garla_support::fs::write_atomic(file, &serde_json::to_vec(&saved)?)
        .with_context(|| format!("cannot write {}", file.display()))
}

fn method_seconds(runs: &[SeedRun], methods: &[Method]) -> Vec<(Method, f64)> {
    methods
        .iter()
        .map(|&m| {
            let total = runs
                .iter()
                .flat_map(|r| &r.seconds)
                .filter(|(method, _)| *method == m)
                .map(|(_, s)| s)
                .sum();
            (m, total)
        })
        .collect()
}

fn points(v: f64) -> String {
    if v.is_finite() {
        format!("{:+.1}", 100.0 * v)
    } else {
        "–".into()
    }
}

fn percent(v: f64) -> String {
    if v.is_finite() {
        format!("{:.1}", 100.0 * v)
    } else {
        "–".into()
    }
}

fn markdown(summary: &Summary<'_>) -> String {
    let mut s = String::from(
        "| domain | feasible | labelled | positive | seed's positive | test sets' positive | PoMS of random picks | PoMS of perfect picks | PoMS of the stability prior alone | its task AUC | the retrained prior's PoMS / AUC | labels (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for d in &summary.domains {
        s += &format!(
            "| {} | {} | {} | {} % | {} % | {} % | {} % | {} % | {} % | {} | {} | {:.0}{} |\n",
            d.task.name(),
            d.feasible,
            d.labelled,
            percent(d.positive_fraction),
            d.seed_positive_fraction.map_or("–".into(), percent),
            d.test_positive_fraction.map_or("–".into(), percent),
            d.random_poms.map_or("–".into(), percent),
            d.perfect_poms.map_or("–".into(), percent),
            d.stability_poms.map_or("–".into(), percent),
            d.stability_auc.map_or("–".into(), |a| format!("{a:.3}")),
            match (d.retrained_poms, d.retrained_auc) {
                (Some(p), Some(a)) => format!("{} % / {a:.3}", percent(p)),
                _ => "–".into(),
            },
            d.label_seconds,
            if d.from_cache { " (cached)" } else { "" }
        );
    }
    s += "\nAverages over training-set sizes of the mean over seeds (the seed's Figure 4.9 legends), mean PoMS ± SE at 5/10/20/50 examples, and the fewest examples at which mean PoMS reaches 60/70/80 %:\n\n| domain | method | seeds | PoMS | accuracy | precision | PoMS @5 | @10 | @20 | @50 | reaches 60/70/80 % at |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
    for m in &summary.methods {
        let at = |n: usize| {
            m.poms_at
                .iter()
                .find(|p| p.examples == n)
                .map_or("–".into(), |p| {
                    format!("{} ± {}", percent(p.mean), percent(p.se))
                })
        };
        let reaches: Vec<String> = m
            .poms_reaches
            .iter()
            .map(|(_, n)| n.map_or("never".into(), |n| n.to_string()))
            .collect();
        s += &format!(
            "| {} | {} | {} | {} % | {} % | {} % | {} | {} | {} | {} | {} |\n",
            m.task.name(),
            m.method.label(),
            m.seeds,
            percent(m.average[0].1),
            percent(m.average[1].1),
            percent(m.average[2].1),
            at(5),
            at(10),
            at(20),
            at(50),
            reaches.join(" / ")
        );
    }
    s += "\nATOG minus each baseline, paired by seed (per seed the difference of the averages over sizes), in points:\n\n| domain | baseline | metric | seeds | mean | SE | 95 % interval |\n|---|---|---|---|---|---|---|\n";
    for d in &summary.paired {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | [{}, {}] |\n",
            d.task.name(),
            d.baseline.label(),
            d.metric.label(),
            d.seeds,
            points(d.mean),
            percent(d.se),
            points(d.ci95[0]),
            points(d.ci95[1])
        );
    }
    s
}

fn draw_figure(points: &[CurvePoint], config: &CompareConfig, path: &Path) -> Result<()> {
    let mut panels = Vec::new();
    for &task in &config.domains {
        for metric in Metric::ALL {
            let lines = config
                .methods
                .iter()
                .map(|&method| {
                    let c = curve(points, task, method, metric);
                    let average = c.iter().map(|p| p.mean).sum::<f64>() / c.len().max(1) as f64;
                    garla_plots::PanelLine {
                        name: method.label().to_string(),
                        points: c
                            .iter()
                            .map(|p| garla_plots::PanelPoint {
                                x: p.examples as f64,
                                mean: p.mean,
                                se: p.se,
                            })
                            .collect(),
                        average,
                    }
                })
                .filter(|line| !line.points.is_empty())
                .collect();
            panels.push(garla_plots::Panel {
                title: format!("{} — {}", task.name(), metric.label()),
                y_label: format!("{} (%)", metric.label()),
                lines,
            });
        }
    }
    garla_plots::draw_panels(&panels, Metric::ALL.len(), path)
        .with_context(|| format!("cannot draw {}", path.display()))
}
