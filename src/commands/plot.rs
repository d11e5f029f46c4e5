//! `garla plot DIR`: the learning curves of an experiment (`DIR/curves.csv`) as
//! `DIR/curves.png`, in the style of the seed's Figure 5.3: success over the last 200
//! episodes against episodes, one line per agent with its standard-error band over seeds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// One agent's curve: per episode, mean and standard error over seeds.
pub type Curve = Vec<(f64, f64)>;

/// Reads `curves.csv` (agent, episode, mean, stderr, seeds), agents in file order.
pub fn read_curves(path: &Path) -> anyhow::Result<Vec<(String, Curve)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut order: Vec<String> = Vec::new();
    let mut curves: BTreeMap<String, Curve> = BTreeMap::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| -> anyhow::Result<f64> {
            f.get(k)
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .with_context(|| {
                    format!(
                        "{} line {}: field {k} is not a number",
                        path.display(),
                        i + 1
                    )
                })
        };
        let agent = f[0].to_string();
        if !curves.contains_key(&agent) {
            order.push(agent.clone());
        }
        curves.entry(agent).or_default().push((num(2)?, num(3)?));
    }
    if order.is_empty() {
        anyhow::bail!(
            "{} holds no curve: run the experiment first",
            path.display()
        );
    }
    Ok(order
        .into_iter()
        .map(|a| {
            let c = curves.remove(&a).unwrap_or_default();
            (a, c)
        })
        .collect())
}

/// Draws `curves` (agent, per-episode mean and standard error) to `path` with
/// `garla-plots`.
pub fn draw(curves: &[(String, Curve)], path: &Path) -> anyhow::Result<()> {
    let curves: Vec<garla_plots::Curve> = curves
        .iter()
        .map(|(name, points)| garla_plots::Curve {
            name: name.clone(),
            points: points.clone(),
        })
        .collect();
    garla_plots::draw_curves(&curves, path)
        .with_context(|| format!("cannot draw {}", path.display()))
}

/// `garla plot DIR`: redraws `DIR/curves.png` from `DIR/curves.csv`.
pub fn run(dir: &Path) -> anyhow::Result<PathBuf> {
    let curves = read_curves(&dir.join("curves.csv"))?;
    let path = dir.join("curves.png");
    draw(&curves, &path)?;
    Ok(path)
}
