//! An experiment's learning curves: `curves.csv` (per agent and episode, the mean over seeds
//! of success over the last 200 episodes and its standard error) and `curves.png`, in the
//! style of the seed's Figure 5.3 (`garla plot DIR` redraws it).

use std::path::{Path, PathBuf};

use crate::error::{Context, Result, bail};
use garla_support::serde_fmt::fixed6;
use serde::{Deserialize, Serialize};

/// One row of `curves.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    /// The agent.
    pub agent: String,
    /// The episode (1-based).
    pub episode: u64,
    /// Mean over seeds of the smoothed success.
    #[serde(serialize_with = "fixed6")]
    pub mean: f64,
    /// Its standard error over seeds.
    #[serde(serialize_with = "fixed6")]
    pub stderr: f64,
    /// Seeds averaged.
    pub seeds: usize,
}

/// The rows as the text of `curves.csv`.
pub fn to_csv(rows: &[CurveRow]) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(Vec::new());
    if rows.is_empty() {
        w.write_record(["agent", "episode", "mean", "stderr", "seeds"])?;
    }
    for row in rows {
        w.serialize(row)?;
    }
    Ok(w.into_inner().map_err(|e| e.into_error())?)
}

/// Reads `curves.csv`: each agent's curve, agents in file order.
pub fn read_curves(path: &Path) -> Result<Vec<garla_plots::Curve>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut curves: Vec<garla_plots::Curve> = Vec::new();
    for (i, row) in reader.deserialize::<CurveRow>().enumerate() {
        let at = || format!("{} line {}", path.display(), i + 2);
        let row = row.with_context(at)?;
        if !(row.mean.is_finite() && row.stderr.is_finite()) {
            bail!("{}: mean and stderr must be numbers", at());
        }
        match curves.iter_mut().find(|c| c.name == row.agent) {
            Some(curve) => curve.points.push((row.mean, row.stderr)),
            None => curves.push(garla_plots::Curve {
                name: row.agent,
                points: vec![(row.mean, row.stderr)],
            }),
        }
    }
    if curves.is_empty() {
        bail!(
            "{} holds no curve: run the experiment first",
            path.display()
        );
    }
    Ok(curves)
}

/// `garla plot DIR`: (re)draws `DIR/curves.png` from `DIR/curves.csv`; its path.
pub fn write_curves_png(dir: &Path) -> Result<PathBuf> {
    let curves = read_curves(&dir.join("curves.csv"))?;
    let path = dir.join("curves.png");
    garla_plots::draw_curves(&curves, &path)
        .with_context(|| format!("cannot draw {}", path.display()))?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_are_written_with_six_decimals_and_read_back_by_agent() {
        let dir = tempfile::tempdir().unwrap();
        let row = |agent: &str, episode, mean| CurveRow {
            agent: agent.into(),
            episode,
            mean,
            stderr: 0.0,
            seeds: 2,
        };
        let rows = [
            row("garla", 1, 0.5),
            row("random", 1, 0.25),
            row("garla", 2, 0.75),
        ];
        let text = String::from_utf8(to_csv(&rows).unwrap()).unwrap();
        assert_eq!(
            text,
            "agent,episode,mean,stderr,seeds\ngarla,1,0.500000,0.000000,2\n\
             random,1,0.250000,0.000000,2\ngarla,2,0.750000,0.000000,2\n"
        );
        let path = dir.path().join("curves.csv");
        std::fs::write(&path, text).unwrap();
        let curves = read_curves(&path).unwrap();
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].name, "garla");
        assert_eq!(curves[0].points, vec![(0.5, 0.0), (0.75, 0.0)]);
        std::fs::write(&path, "agent,episode,mean,stderr,seeds\ngarla,1,x,0,1\n").unwrap();
        let err = format!("{:#}", read_curves(&path).unwrap_err());
        assert!(err.contains("curves.csv line 2"), "{err}");
        std::fs::write(&path, "agent,episode,mean,stderr,seeds\n").unwrap();
        assert!(
            read_curves(&path)
                .unwrap_err()
                .to_string()
                .contains("no curve")
        );
    }
}
