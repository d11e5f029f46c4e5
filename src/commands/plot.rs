//! `garla plot DIR`: the learning curves of an experiment (`DIR/curves.csv`) as
//! `DIR/curves.png`, in the style of the seed's Figure 5.3: success over the last 200
//! episodes against episodes, one line per agent with its standard-error band over seeds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use garla_grasps::raster::{BLACK, Canvas};

/// One agent's curve: per episode, mean and standard error over seeds.
pub type Curve = Vec<(f64, f64)>;

/// Image size of `curves.png`.
pub const WIDTH: u32 = 960;
/// Image height.
pub const HEIGHT: u32 = 600;

const GRID: [u8; 3] = [225, 225, 225];

fn colour(agent: &str, i: usize) -> [u8; 3] {
    match agent {
        "garla" => [31, 119, 180],
        "unweighted" => [255, 127, 14],
        "random" => [44, 160, 44],
        "oracle" => [214, 39, 40],
        _ => [[148, 103, 189], [140, 86, 75], [127, 127, 127]][i % 3],
    }
}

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

/// A round step of about `span / 6`.
fn tick_step(span: f64) -> f64 {
    let raw = span / 6.0;
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// Draws `curves` to `path`.
pub fn draw(curves: &[(String, Curve)], path: &Path) -> anyhow::Result<()> {
    let mut c = Canvas::new(WIDTH, HEIGHT);
    let (left, right, top, bottom) = (80.0, 24.0, 56.0, 60.0);
    let (w, h) = (
        f64::from(WIDTH) - left - right,
        f64::from(HEIGHT) - top - bottom,
    );
    let episodes = curves
        .iter()
        .map(|(_, c)| c.len())
        .max()
        .unwrap_or(1)
        .max(2);
    let x_of = |e: usize| left + w * (e as f64) / ((episodes - 1) as f64);
    let y_of = |v: f64| top + h * (1.0 - v.clamp(0.0, 1.0));
    for k in 0..=5 {
        let v = k as f64 / 5.0;
        let y = y_of(v).round() as i64;
        c.rect(left as i64, y, w as i64 + 1, 1, GRID);
        c.text(&format!("{}%", k * 20), 24, y - 5, 2, BLACK);
    }
    let step = tick_step(episodes as f64);
    let mut tick = 0.0;
    while tick <= episodes as f64 {
        let x = x_of((tick as usize).saturating_sub(1)).round() as i64;
        c.rect(x, (top + h) as i64, 1, 6, BLACK);
        let label = format!("{}", tick as u64);
        c.text(
            &label,
            x - 4 * label.len() as i64,
            (top + h) as i64 + 12,
            2,
            BLACK,
        );
        tick += step;
    }
    c.rect(left as i64, (top + h) as i64, w as i64 + 1, 2, BLACK);
    c.rect(left as i64 - 1, top as i64, 2, h as i64 + 1, BLACK);
    c.text(
        "EPISODES",
        (left + w / 2.0) as i64 - 32,
        f64::from(HEIGHT) as i64 - 22,
        2,
        BLACK,
    );
    c.text(
        "SUCCESS OVER THE LAST 200 EPISODES",
        left as i64,
        16,
        2,
        BLACK,
    );
    for (i, (agent, curve)) in curves.iter().enumerate() {
        let col = colour(agent, i);
        // The standard-error band, one pixel column at a time.
        for px in left as i64..=(left + w) as i64 {
            let e = (((px as f64 - left) / w) * (episodes - 1) as f64).round() as usize;
            if let Some(&(mean, se)) = curve.get(e) {
                c.fill_span(px, y_of(mean - se), y_of(mean + se), col, 0.2);
            }
        }
    }
    for (i, (agent, curve)) in curves.iter().enumerate() {
        let col = colour(agent, i);
        for e in 1..curve.len() {
            c.line(
                (x_of(e - 1), y_of(curve[e - 1].0)),
                (x_of(e), y_of(curve[e].0)),
                2.0,
                col,
            );
        }
        let y = top as i64 + 10 + 22 * i as i64;
        c.rect(left as i64 + 16, y, 20, 10, col);
        c.text(agent, left as i64 + 44, y, 2, BLACK);
    }
    c.write_png(path)?;
    Ok(())
}

/// `garla plot DIR`: redraws `DIR/curves.png` from `DIR/curves.csv`.
pub fn run(dir: &Path) -> anyhow::Result<PathBuf> {
    let curves = read_curves(&dir.join("curves.csv"))?;
    let path = dir.join("curves.png");
    draw(&curves, &path)?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round() {
        assert_eq!(tick_step(20_000.0), 5_000.0);
        assert_eq!(tick_step(6.0), 1.0);
        assert_eq!(tick_step(130.0), 50.0);
    }
}
