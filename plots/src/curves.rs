//! Learning curves: success over the last 200 episodes against episodes, one line per agent
//! with its standard-error band over seeds (the seed's Figure 5.3).

use std::path::Path;

use plotters::prelude::*;

use crate::{FONT, PlotError, draw_error, draw_grid, register_font, write_png};

/// One agent's curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The agent (the legend's entry; `garla`, `unweighted`, `random` and `oracle` get the
    /// same colour in every picture).
    pub name: String,
    /// Per episode (the first is episode 1): mean success over the window, in [0, 1], and
    /// its standard error over seeds (0 for one run).
    pub points: Vec<(f64, f64)>,
}

/// The picture's size.
pub const WIDTH: u32 = 960;
/// The picture's height.
pub const HEIGHT: u32 = 600;

/// An agent's colour: fixed for the seed's four agents, a palette for others.
pub fn agent_colour(agent: &str, index: usize) -> RGBColor {
    match agent {
        "garla" => RGBColor(31, 119, 180),
        "unweighted" => RGBColor(255, 127, 14),
        "random" => RGBColor(44, 160, 44),
        "oracle" => RGBColor(214, 39, 40),
        _ => [
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(127, 127, 127),
        ][index % 3],
    }
}

/// Draws `curves` to the PNG `path` (960 × 600).
pub fn draw_curves(curves: &[Curve], path: &Path) -> Result<(), PlotError> {
    let episodes = curves.iter().map(|c| c.points.len()).max().unwrap_or(0);
    if episodes == 0 {
        return Err(PlotError::Empty("every curve is empty".into()));
    }
    if let Some(bad) = curves.iter().find(|c| {
        c.points
            .iter()
            .any(|(m, s)| !m.is_finite() || !s.is_finite())
    }) {
        return Err(PlotError::Mismatch(format!(
            "the curve of {} holds a value that is not a number",
            bad.name
        )));
    }
    register_font();
    let mut rgb = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let x_max = episodes.max(2) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption("Success over the last 200 episodes", (FONT, 24))
            .margin(18)
            .x_label_area_size(52)
            .y_label_area_size(70)
            .build_cartesian_2d(1.0..x_max, 0.0..100.0)
            .map_err(draw_error)?;
        draw_grid(&mut chart, "episode", "success (%)", 16, 18)?;
        let pct = |v: f64| (100.0 * v).clamp(0.0, 100.0);
        for (i, curve) in curves.iter().enumerate() {
            let colour = agent_colour(&curve.name, i);
            let x = |e: usize| (e + 1) as f64;
            let upper = curve
                .points
                .iter()
                .enumerate()
                .map(|(e, (m, s))| (x(e), pct(m + s)));
            let lower = curve
                .points
                .iter()
                .enumerate()
                .rev()
                .map(|(e, (m, s))| (x(e), pct(m - s)));
            let band: Vec<(f64, f64)> = upper.chain(lower).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    band,
                    colour.mix(0.18).filled(),
                )))
                .map_err(draw_error)?;
        }
        for (i, curve) in curves.iter().enumerate() {
            let colour = agent_colour(&curve.name, i);
            let line = curve
                .points
                .iter()
                .enumerate()
                .map(|(e, (m, _))| ((e + 1) as f64, pct(*m)));
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                .map_err(draw_error)?
                .label(curve.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font((FONT, 16))
            .draw()
            .map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    write_png(path, WIDTH, HEIGHT, &rgb)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{count, dark_in_rows, decode};

    #[test]
    fn each_agent_is_drawn_in_its_colour_with_axes_and_text() {
        let rise: Vec<(f64, f64)> = (0..500).map(|e| (e as f64 / 500.0, 0.05)).collect();
        let flat: Vec<(f64, f64)> = (0..300).map(|_| (0.3, 0.0)).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plots").join("curves.png");
        draw_curves(
            &[
                Curve {
                    name: "garla".into(),
                    points: rise,
                },
                Curve {
                    name: "random".into(),
                    points: flat,
                },
            ],
            &path,
        )
        .unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (WIDTH, HEIGHT));
        for agent in ["garla", "random"] {
            let RGBColor(r, g, b) = agent_colour(agent, 0);
            assert!(count(&rgb, [r, g, b]) > 200, "{agent}'s line is missing");
        }
        let RGBColor(r, g, b) = agent_colour("oracle", 0);
        assert_eq!(count(&rgb, [r, g, b]), 0, "no oracle was given");
        // The caption at the top and the tick labels at the bottom are text.
        assert!(dark_in_rows(&rgb, w, 0..50) > 100, "no caption");
        assert!(
            dark_in_rows(&rgb, w, HEIGHT - 60..HEIGHT) > 100,
            "no x labels"
        );
    }

    #[test]
    fn empty_or_broken_curves_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        let empty = Curve {
            name: "garla".into(),
            points: vec![],
        };
        assert!(matches!(
            draw_curves(&[empty], &path),
            Err(PlotError::Empty(_))
        ));
        let nan = Curve {
            name: "garla".into(),
            points: vec![(f64::NAN, 0.0)],
        };
        let err = draw_curves(&[nan], &path).unwrap_err();
        assert!(err.to_string().contains("garla"), "{err}");
        assert!(!path.exists());
    }
}
