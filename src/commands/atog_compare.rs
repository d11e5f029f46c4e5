//! `garla atog domain` labels one of chapter 4's task domains (a grasp attempt and the task's
//! scripted policy at every feasible candidate of its shipped config), and `garla atog compare`
//! runs the seed's §4.5 comparison of ATOG, Pose-Net and PointConv on the domains, writing the
//! curves (CSV), their summary (JSON and Markdown) and the Figure 4.9-style picture.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use garla_atog::compare::{
    CompareConfig, CurvePoint, Job, Method, PreparedDomain, SeedRun, jobs, run_comparison, split,
};
use garla_atog::compare_summary::{
    MethodSummary, Metric, PairedDifference, curve, paired_differences, summarise,
};
use garla_atog::pretrain::auc;
use garla_atog::{AtogConfig, DomainData, DomainSpec, build_domain, load_frozen_branch};
use garla_envs::{CacheUse, DoorGoalRule, ManipulationEnv, TaskKind, task_candidates};
use garla_grasps::{CacheKey, Label};
use garla_learner::scores::poms;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::config::GarlaConfig;

/// The positive fraction of each domain's candidates in the seed (§4.4.1).
pub fn seed_positive_fraction(task: TaskKind) -> Option<f64> {
    match task {
        TaskKind::Door => Some(0.5176),
        TaskKind::Switch => Some(0.6304),
        TaskKind::Mug => Some(0.3540),
        TaskKind::Pitcher => Some(0.4000),
        TaskKind::Cylinder => None,
    }
}

/// A domain's config in chapter 4: the task's shipped config, with the door's success
/// criterion the seed's §4.4.1 one: done when its handle has turned past 0.6 rad (the door
/// need not open; chapter 5's door: the handle past the latch at 1.4 rad, then the door
/// 0.5 rad open). The switch keeps chapter 5's 3 rad, a departure from §4.4.1's 0.75 rad
/// forced by a measurement: at 0.75 rad 1,224 of its 1,228 feasible grasps succeed (99.7 %),
/// so the labels would say nothing; at 3 rad 56.8 % do (the seed's 63.04 %). The candidates
/// are the shipped ones.
pub fn chapter4_task(task: TaskKind) -> anyhow::Result<GarlaConfig> {
    let mut config = GarlaConfig::shipped(task)?;
    if task == TaskKind::Door {
        config.env.door_goal_rule = DoorGoalRule::HandleOnly;
        config.env.latch_angle = 0.6;
    }
    config.env.validate()?;
    Ok(config)
}

/// What `garla atog domain` prints, and each domain's line of the comparison's summary.
#[derive(Debug, Clone, Serialize)]
pub struct DomainReport {
    /// The task.
    pub task: TaskKind,
    /// GEN candidates after geometric pruning.
    pub generated: usize,
    /// Feasible candidates.
    pub feasible: usize,
    /// Labelled candidates.
    pub labelled: usize,
    /// Feasible candidates whose crop held too few points.
    pub too_few_points: usize,
    /// Fraction of labelled candidates the hand held.
    pub held_fraction: f64,
    /// Fraction from which the task succeeded.
    pub positive_fraction: f64,
    /// The seed's positive fraction for the domain.
    pub seed_positive_fraction: Option<f64>,
    /// Whether the labels came from the cache.
    pub from_cache: bool,
    /// Seconds the labelling took when it was built.
    pub label_seconds: f64,
    /// On the config's comparison splits (`[compare]` seeds and test fraction), also printed
    /// by `garla atog domain`: the test sets' positive fraction, mean over seeds (what always
    /// guessing "succeeds" scores in accuracy).
    pub test_positive_fraction: Option<f64>,
    /// On the comparison splits: the PoMS of random predictions on the test sets (100 draws per seed,
    /// mean), the level a classifier must beat for its top grasps to be worth anything.
    pub random_poms: Option<f64>,
    /// On the comparison splits: the PoMS of the test labels themselves as the predictions (every
    /// success ranked above every failure, ties in a random order; 100 draws per seed, mean):
    /// what a classifier that knows each test grasp's own outcome scores when nothing tells it
    /// one success from another. Below 100 % where grasps within ε of a success failed, i.e.
    /// where outcomes at one position differ by orientation. (Not a strict ceiling: top grasps
    /// chosen where the neighbours also succeed score more.)
    pub perfect_poms: Option<f64>,
    /// In a comparison: the frozen branch's stability probability alone as the prediction,
    /// untrained on the task: its PoMS on the test sets (mean over seeds) ...
    pub stability_poms: Option<f64>,
    /// ... and its ROC AUC for the task labels over the whole domain (0.5: the stability
    /// prior says nothing about the task).
    pub stability_auc: Option<f64>,
    /// The same two of the second branch (`--retrained`), when one was given.
    pub retrained_poms: Option<f64>,
    /// Its ROC AUC for the task labels.
    pub retrained_auc: Option<f64>,
}

fn report_of(data: &DomainData, from_cache: bool) -> DomainReport {
    let held = data.examples.iter().filter(|e| e.held).count();
    DomainReport {
        task: data.task,
        generated: data.generated,
        feasible: data.feasible,
        labelled: data.examples.len(),
        too_few_points: data.too_few_points,
        held_fraction: held as f64 / data.examples.len().max(1) as f64,
        positive_fraction: data.positive_fraction(),
        seed_positive_fraction: seed_positive_fraction(data.task),
        from_cache,
        label_seconds: data.seconds,
        test_positive_fraction: None,
        random_poms: None,
        perfect_poms: None,
        stability_poms: None,
        stability_auc: None,
        retrained_poms: None,
        retrained_auc: None,
    }
}

/// A domain's labels, whether they came from the cache, and the cache file (its name
/// hashes everything that shaped them).
struct Labelled {
    data: DomainData,
    cached: bool,
    file: PathBuf,
}

/// Labels the task of `task_config` with the branch's crop (or loads the labels).
fn label(config: &AtogConfig, task_config: &GarlaConfig) -> anyhow::Result<Labelled> {
    let task = task_config.env.task;
    let spec = DomainSpec {
        env: &task_config.env,
        grasps: &task_config.grasps,
        crop: &config.dataset.crop,
        slip_limit: config
            .compare
            .door_slip_limit
            .filter(|_| task == TaskKind::Door),
    };
    let cache_dir = Path::new(&config.compare.cache_dir);
    let (data, cached) = build_domain(spec, config.compare.workers, cache_dir, &|done, total| {
        if done % 200 == 0 || done == total {
            tracing::info!(task = task.name(), done, total, "labelling the domain");
        }
    })
    .with_context(|| format!("labelling the {} domain", task.name()))?;
    Ok(Labelled {
        data,
        cached,
        file: spec.cache_file(cache_dir),
    })
}

/// Runs `garla atog domain` on a task config: the labels, and the label map if `png` is
/// given.
pub fn domain(
    config: &AtogConfig,
    task_config: &GarlaConfig,
    png: Option<&Path>,
) -> anyhow::Result<DomainReport> {
    if task_config.env.task == TaskKind::Cylinder {
        anyhow::bail!("--env cylinder is the stability dataset's task: use `garla atog dataset`");
    }
    let Labelled { data, cached, .. } = label(config, task_config)?;
    if let Some(png) = png {
        let mut env = ManipulationEnv::new(task_config.env.clone())?;
        let candidates = task_candidates(
            &mut env,
            &task_config.env,
            &task_config.grasps,
            None,
            CacheUse::LoadOrBuild,
        )?;
        let by_id: HashMap<u32, bool> = data
            .examples
            .iter()
            .map(|e| (e.candidate, e.success))
            .collect();
        let feasible: std::collections::HashSet<u32> = candidates
            .feasible
            .candidates
            .iter()
            .map(|c| c.id)
            .collect();
        let labels: Vec<Label> = candidates
            .geometric
            .candidates
            .iter()
            .map(|c| match by_id.get(&c.id) {
                Some(true) => Label::Success,
                Some(false) => Label::Failure,
                None if feasible.contains(&c.id) => Label::Unlabelled,
                None => Label::Unreachable,
            })
            .collect();
        garla_plots::draw_label_map(
            &candidates.point_cloud,
            &candidates.geometric.candidates,
            &labels,
            png,
            1200,
            760,
        )
        .with_context(|| format!("cannot draw the label map to {}", png.display()))?;
    }
    let mut report = report_of(&data, cached);
    let levels = references(&data, &config.compare);
    report.test_positive_fraction = Some(levels.positive);
    report.random_poms = Some(levels.random_poms);
    report.perfect_poms = Some(levels.perfect_poms);
    Ok(report)
}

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
) -> anyhow::Result<()> {
    let mut config = config.clone();
    let methods = &mut config.compare.methods;
    match retrained {
        Some(_) if !methods.contains(&Method::AtogRetrained) => methods.push(Method::AtogRetrained),
        None if methods.contains(&Method::AtogRetrained) => anyhow::bail!(
            "compare.methods lists atog_retrained: give its branch with --retrained FILE"
        ),
        _ => {}
    }
    let config = &config;
    let expected = Some((&config.pretrain.branch, &config.dataset.crop));
    let (net, branch_config, _) = load_frozen_branch(branch, expected)?;
    let second = match retrained {
        Some(file) => {
            let (net, branch, _) = load_frozen_branch(file, expected)?;
            Some((net, branch, file_hash(file)?))
        }
        None => None,
    };
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let started = Instant::now();
    let mut labelled = Vec::new();
    for &task in &config.compare.domains {
        let domain = label(config, &chapter4_task(task)?)?;
        let report = report_of(&domain.data, domain.cached);
        tracing::info!(
            task = task.name(),
            labelled = report.labelled,
            positive_fraction = report.positive_fraction,
            cached = domain.cached,
            "domain ready"
        );
        labelled.push((domain, report));
    }
    let seconds_labels = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let branch_hash = file_hash(branch)?;
    let mut domains = Vec::new();
    let mut reports = Vec::new();
    let mut keys = Vec::new();
    for (domain, mut report) in labelled {
        keys.push(job_key(
            &config.compare,
            branch_hash,
            second.as_ref().map(|s| s.2),
            &domain.file,
        ));
        let levels = references(&domain.data, &config.compare);
        report.test_positive_fraction = Some(levels.positive);
        report.random_poms = Some(levels.random_poms);
        report.perfect_poms = Some(levels.perfect_poms);
        let mut prepared = PreparedDomain::new(domain.data, &net, &branch_config)?;
        let (stability_poms, stability_auc) =
            stability_alone(&prepared, &prepared.stability, &config.compare);
        report.stability_poms = Some(stability_poms);
        report.stability_auc = Some(stability_auc);
        if let Some((second_net, second_branch, _)) = &second {
            prepared = prepared.with_retrained(second_net, second_branch)?;
            let probabilities = prepared.retrained.as_deref().expect("just scored");
            let (poms, auc) = stability_alone(&prepared, probabilities, &config.compare);
            report.retrained_poms = Some(poms);
            report.retrained_auc = Some(auc);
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
    let write_error: std::sync::Mutex<Option<anyhow::Error>> = std::sync::Mutex::new(None);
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
    write_curves(&out.join("curves.csv"), &points)?;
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
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    std::fs::write(out.join("summary.md"), markdown(&summary))?;
    draw_figure(&points, &config.compare, &out.join("figure.png"))?;
    println!("{}", markdown(&summary));
    Ok(())
}

/// The object-frame positions and 0/1 task outcomes of the examples `indices`.
fn positions_and_truth(
    examples: &[garla_atog::DomainExample],
    indices: &[usize],
) -> (Vec<[f32; 3]>, Vec<f64>) {
    indices
        .iter()
        .map(|&i| {
            let p = examples[i].pose;
            ([p[0], p[1], p[2]], f64::from(u8::from(examples[i].success)))
        })
        .unzip()
}

/// A domain's reference levels, each a mean over the config's seeds' test sets.
struct References {
    /// The positive fraction.
    positive: f64,
    /// The PoMS of random predictions.
    random_poms: f64,
    /// The PoMS of the true labels as predictions, ties at random.
    perfect_poms: f64,
}

/// [`References`] of `data`: random and perfect predictions drawn 100 times per seed (the
/// perfect ones break their ties with a random offset below 10⁻³).
fn references(data: &DomainData, config: &CompareConfig) -> References {
    let poms_config = config.poms(data.task);
    let (mut positive, mut random, mut perfect) = (0.0, 0.0, 0.0);
    let draws = 100;
    for &seed in &config.seeds {
        let test = split(data.examples.len(), config.test_fraction, seed).test;
        let (positions, truth) = positions_and_truth(&data.examples, &test);
        positive += truth.iter().sum::<f64>() / truth.len() as f64;
        // Two streams, so the random picks are those of the reports before perfect picks were
        // added.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut ties = ChaCha8Rng::seed_from_u64(seed ^ 0x7135);
        for _ in 0..draws {
            let predictions: Vec<f32> = test.iter().map(|_| rng.random()).collect();
            random += poms(&positions, &predictions, &truth, &poms_config) / f64::from(draws);
            let labels: Vec<f32> = truth
                .iter()
                .map(|&t| t as f32 + 1e-3 * ties.random::<f32>())
                .collect();
            perfect += poms(&positions, &labels, &truth, &poms_config) / f64::from(draws);
        }
    }
    let seeds = config.seeds.len() as f64;
    References {
        positive: positive / seeds,
        random_poms: random / seeds,
        perfect_poms: perfect / seeds,
    }
}

/// A frozen branch's stability probabilities (one per example) alone as a task prediction:
/// their mean PoMS on the seeds' test sets, and their ROC AUC for the task labels over the
/// whole domain.
fn stability_alone(
    domain: &PreparedDomain,
    stability: &[f32],
    config: &CompareConfig,
) -> (f64, f64) {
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
    (total / config.seeds.len() as f64, auc(stability, &labels))
}

/// The file of a finished job.
fn job_file(out: &Path, task: TaskKind, seed: u64) -> PathBuf {
    out.join("jobs")
        .join(format!("{}-seed{seed}.json", task.name()))
}

/// The hash of a checkpoint's bytes.
fn file_hash(file: &Path) -> anyhow::Result<u64> {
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
fn read_job(file: &Path, key: &str) -> anyhow::Result<Option<SeedRun>> {
    let Ok(text) = std::fs::read_to_string(file) else {
        return Ok(None);
    };
    let saved: SavedJob = serde_json::from_str(&text).with_context(|| {
        format!(
            "{} is not a saved comparison job; delete it",
            file.display()
        )
    })?;
    if saved.key != key {
        tracing::warn!(file = %file.display(), "saved job of other settings: running it again");
        return Ok(None);
    }
    Ok(Some(saved.run))
}

fn write_job(file: &Path, key: &str, run: &SeedRun) -> anyhow::Result<()> {
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let partial = file.with_extension("partial");
    let saved = SavedJob {
        key: key.to_string(),
        run: run.clone(),
    };
    std::fs::write(&partial, serde_json::to_vec(&saved)?)
        .with_context(|| format!("cannot write {}", partial.display()))?;
    std::fs::rename(&partial, file).with_context(|| format!("cannot write {}", file.display()))?;
    Ok(())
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

fn write_curves(path: &Path, points: &[CurvePoint]) -> anyhow::Result<()> {
    let mut writer =
        csv::Writer::from_path(path).with_context(|| format!("cannot write {}", path.display()))?;
    for p in points {
        writer.serialize(p)?;
    }
    writer.flush()?;
    Ok(())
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

fn draw_figure(points: &[CurvePoint], config: &CompareConfig, path: &Path) -> anyhow::Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use garla_atog::DomainExample;

    /// A domain of `sites` positions 10 cm apart, each with one grasp per entry of `outcomes`
    /// at the very same point (grasps that differ only in orientation).
    fn domain(sites: usize, outcomes: &[bool]) -> DomainData {
        let examples = (0..sites)
            .flat_map(|s| {
                outcomes
                    .iter()
                    .enumerate()
                    .map(move |(k, &success)| DomainExample {
                        candidate: (s * outcomes.len() + k) as u32,
                        pose: [0.1 * s as f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
                        crop: Vec::new(),
                        held: success,
                        success,
                    })
            })
            .collect();
        DomainData {
            task: TaskKind::Switch,
            generated: 0,
            feasible: 0,
            too_few_points: 0,
            examples,
            seconds: 0.0,
        }
    }

    /// Perfect predictions score 100 % where every grasp at a position shares its outcome,
    /// and only the success share of a position where the orientations' outcomes differ:
    /// PoMS pools every grasp within ε of a top one, whatever its orientation.
    #[test]
    fn perfect_predictions_score_the_success_share_where_orientations_disagree() {
        let config = CompareConfig::default();
        let pure = references(&domain(40, &[true, true]), &config);
        assert!(
            (pure.perfect_poms - 1.0).abs() < 1e-9,
            "{}",
            pure.perfect_poms
        );
        assert!((pure.positive - 1.0).abs() < 1e-9);
        // One success and nine failures per position: the test set keeps about two of each
        // position's failures, which the perfect top grasps' ε-balls pool with them (about
        // 3 / (3 + 5.4) ≈ 0.36); random picks score near the positive share, 0.1.
        let mut outcomes = vec![false; 10];
        outcomes[0] = true;
        let mixed = references(&domain(40, &outcomes), &config);
        assert!(
            mixed.perfect_poms > 0.15 && mixed.perfect_poms < 0.8,
            "{}",
            mixed.perfect_poms
        );
        assert!((mixed.positive - 0.1).abs() < 0.05, "{}", mixed.positive);
        assert!(mixed.perfect_poms > mixed.random_poms + 0.1);
    }
}
