//! Metric panels in the style of the seed's Figure 4.9: a grid with one panel per task domain
//! and metric (PoMS, accuracy, precision), each with one line per method (ATOG, Pose-Net,
//! PointConv) of the metric's mean over seeds against the training-set size, its
//! standard-error band, and a legend giving each method's average over all sizes.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{FONT, PlotError, draw_error, draw_grid, register_font, write_png};

/// One method's line in a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelLine {
    /// The method (the legend's entry; `ATOG`, `Pose-Net` and `PointConv` get the same
    /// colour in every picture).
    pub name: String,
    /// The metric per training-set size.
    pub points: Vec<PanelPoint>,
    /// The metric's average over all training-set sizes, in [0, 1] (shown in the legend as
    /// a percentage).
    pub average: f64,
}

/// A point: training-set size, mean over seeds (in [0, 1]), its standard error (≥ 0).
#[derive(Debug, Clone, PartialEq)]
pub struct PanelPoint {
    /// The training-set size (number of examples, from 1).
    pub x: f64,
    /// The metric's mean over seeds, in [0, 1].
    pub mean: f64,
    /// The mean's standard error over seeds (0 for one run).
    pub se: f64,
}

/// One panel: title (e.g. "door — PoMS"), y-axis name (e.g. "PoMS (%)"), lines.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// The panel's caption, e.g. `door — PoMS`.
    pub title: String,
    /// The y axis's name, e.g. `PoMS (%)`.
    pub y_label: String,
    /// One line per method.
    pub lines: Vec<PanelLine>,
}

/// A panel's width, pixels.
const PANEL_WIDTH: u32 = 520;
/// A panel's height, pixels.
const PANEL_HEIGHT: u32 = 380;

/// A method's colour: fixed for the seed's three methods, a palette for others.
fn method_colour(method: &str, index: usize) -> RGBColor {
    match method {
        "ATOG" => RGBColor(31, 119, 180),
        "Pose-Net" => RGBColor(255, 127, 14),
        "PointConv" => RGBColor(44, 160, 44),
        _ => [
            RGBColor(214, 39, 40),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(127, 127, 127),
        ][index % 4],
    }
}

/// Draws panels row by row, `columns` per row, to the PNG `path`; each panel ~520×380 px.
///
/// The picture is `min(columns, panels.len())` panels wide and as many rows high as the
/// panels need; a last row with fewer panels is left blank on the right. Means and standard
/// errors are fractions drawn as percent (0..100, the band clamped to that range); the x
/// axis runs from 1 to the largest training-set size.
pub fn draw_panels(panels: &[Panel], columns: usize, path: &Path) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err(PlotError::Empty("no panels were given".into()));
    }
    if columns == 0 {
        return Err(PlotError::Mismatch(
            "0 columns of panels: use at least 1".into(),
        ));
    }
    for panel in panels {
        validate(panel)?;
    }
    let columns = columns.min(panels.len());
    let rows = panels.len().div_ceil(columns);
    let too_big = || {
        PlotError::Mismatch(format!(
            "{} panels in {columns} columns make too large a picture",
            panels.len()
        ))
    };
    let width = u32::try_from(columns)
        .ok()
        .and_then(|c| c.checked_mul(PANEL_WIDTH))
        .ok_or_else(too_big)?;
    let height = u32::try_from(rows)
        .ok()
        .and_then(|r| r.checked_mul(PANEL_HEIGHT))
        .ok_or_else(too_big)?;
    let bytes = usize::try_from(u64::from(width) * u64::from(height) * 3).map_err(|_| too_big())?;
    register_font();
    let mut rgb = vec![255u8; bytes];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let areas = root.split_evenly((rows, columns));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present().map_err(draw_error)?;
    }
    write_png(path, width, height, &rgb)
}

/// Refuses a line without points and values that are not numbers (or a negative standard
/// error). A panel without lines is drawn empty, its title saying so (e.g. a precision
/// panel where no method ever predicted a positive).
fn validate(panel: &Panel) -> Result<(), PlotError> {
    for line in &panel.lines {
        if line.points.is_empty() {
            return Err(PlotError::Empty(format!(
                "the line {} of the panel {} has no point",
                line.name, panel.title
            )));
        }
        let finite = line.average.is_finite()
            && line
                .points
                .iter()
                .all(|p| p.x.is_finite() && p.mean.is_finite() && p.se.is_finite());
        if !finite {
            return Err(PlotError::Mismatch(format!(
                "the line {} of the panel {} holds a value that is not a number",
                line.name, panel.title
            )));
        }
        if line.points.iter().any(|p| p.se < 0.0) {
            return Err(PlotError::Mismatch(format!(
                "the line {} of the panel {} has a negative standard error",
                line.name, panel.title
            )));
        }
    }
    Ok(())
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
) -> Result<(), PlotError> {
    let x_max = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter().map(|p| p.x))
        .fold(1.0, f64::max)
        .max(2.0);
    let title = if panel.lines.is_empty() {
        format!("{} (no value)", panel.title)
    } else {
        panel.title.clone()
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&title, (FONT, 18))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(1.0..x_max, 0.0..100.0)
        .map_err(draw_error)?;
    draw_grid(&mut chart, "training examples", &panel.y_label, 13, 15)?;
    let pct = |v: f64| (100.0 * v).clamp(0.0, 100.0);
    // Each line's points in the order of x.
    let sorted: Vec<Vec<&PanelPoint>> = panel
        .lines
        .iter()
        .map(|l| {
            let mut points: Vec<&PanelPoint> = l.points.iter().collect();
            points.sort_by(|a, b| a.x.total_cmp(&b.x));
            points
        })
        .collect();
    for (i, (line, points)) in panel.lines.iter().zip(&sorted).enumerate() {
        let colour = method_colour(&line.name, i);
        let upper = points.iter().map(|p| (p.x, pct(p.mean + p.se)));
        let lower = points.iter().rev().map(|p| (p.x, pct(p.mean - p.se)));
        let band: Vec<(f64, f64)> = upper.chain(lower).collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                band,
                colour.mix(0.18).filled(),
            )))
            .map_err(draw_error)?;
    }
    for (i, (line, points)) in panel.lines.iter().zip(&sorted).enumerate() {
        let colour = method_colour(&line.name, i);
        let series = points.iter().map(|p| (p.x, pct(p.mean)));
        chart
            .draw_series(LineSeries::new(series, colour.stroke_width(2)))
            .map_err(draw_error)?
            .label(format!("{} (avg {:.1} %)", line.name, 100.0 * line.average))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    if panel.lines.is_empty() {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font((FONT, 13))
        .draw()
        .map_err(draw_error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{count, dark_in_rows, decode};

    /// A rising curve from `start` towards `end` over 50 training-set sizes.
    fn line(name: &str, start: f64, end: f64) -> PanelLine {
        let points: Vec<PanelPoint> = (1..=50)
            .map(|n| {
                let t = f64::from(n - 1) / 49.0;
                PanelPoint {
                    x: f64::from(n),
                    mean: start + (end - start) * t.sqrt(),
                    se: 0.04 * (1.0 - t) + 0.01,
                }
            })
            .collect();
        let average = points.iter().map(|p| p.mean).sum::<f64>() / points.len() as f64;
        PanelLine {
            name: name.into(),
            points,
            average,
        }
    }

    fn grid() -> Vec<Panel> {
        let mut panels = Vec::new();
        for domain in ["door", "switch"] {
            for metric in ["PoMS", "accuracy", "precision"] {
                panels.push(Panel {
                    title: format!("{domain} — {metric}"),
                    y_label: format!("{metric} (%)"),
                    lines: vec![
                        line("ATOG", 0.3, 0.9),
                        line("Pose-Net", 0.2, 0.6),
                        line("PointConv", 0.1, 0.45),
                    ],
                });
            }
        }
        panels
    }

    #[test]
    fn panels_draw_a_grid_with_each_method_in_its_colour() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plots").join("panels.png");
        draw_panels(&grid(), 3, &path).unwrap();
        assert!(path.exists());
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (3 * PANEL_WIDTH, 2 * PANEL_HEIGHT));
        for method in ["ATOG", "Pose-Net", "PointConv"] {
            let RGBColor(r, g, b) = method_colour(method, 0);
            assert!(count(&rgb, [r, g, b]) > 600, "{method}'s lines are missing");
        }
        // ATOG's line is drawn in every panel, so also in the bottom right one.
        let RGBColor(r, g, b) = method_colour("ATOG", 0);
        let in_last = rgb
            .chunks_exact(3)
            .enumerate()
            .filter(|(i, p)| {
                let (x, y) = ((*i as u32) % w, (*i as u32) / w);
                x >= 2 * PANEL_WIDTH && y >= PANEL_HEIGHT && *p == [r, g, b]
            })
            .count();
        assert!(in_last > 100, "the last panel has no ATOG line");
        // Captions at the top of each row.
        assert!(dark_in_rows(&rgb, w, 0..40) > 100, "no captions in row 1");
        assert!(
            dark_in_rows(&rgb, w, PANEL_HEIGHT..PANEL_HEIGHT + 40) > 100,
            "no captions in row 2"
        );
    }

    #[test]
    fn a_short_last_row_keeps_the_grid_width() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let panels = grid();
        draw_panels(&panels[..4], 3, &path).unwrap();
        let (w, h, _) = decode(&path);
        assert_eq!((w, h), (3 * PANEL_WIDTH, 2 * PANEL_HEIGHT));
        draw_panels(&panels[..2], 3, &path).unwrap();
        let (w, h, _) = decode(&path);
        assert_eq!((w, h), (2 * PANEL_WIDTH, PANEL_HEIGHT));
    }

    #[test]
    fn a_nan_is_an_error_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        let mut panels = grid();
        panels[4].lines[1].points[7].mean = f64::NAN;
        let err = draw_panels(&panels, 3, &path).unwrap_err();
        assert!(matches!(err, PlotError::Mismatch(_)), "{err:?}");
        let message = err.to_string();
        assert!(message.contains("Pose-Net"), "{message}");
        assert!(message.contains("switch — accuracy"), "{message}");
        assert!(!path.exists());
    }

    #[test]
    fn empty_inputs_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.png");
        assert!(matches!(
            draw_panels(&[], 3, &path),
            Err(PlotError::Empty(_))
        ));
        assert!(matches!(
            draw_panels(&grid(), 0, &path),
            Err(PlotError::Mismatch(_))
        ));
        // A panel without lines is drawn, empty.
        let mut panels = grid();
        panels[2].lines.clear();
        let drawn = dir.path().join("empty-panel.png");
        draw_panels(&panels, 3, &drawn).unwrap();
        assert!(drawn.exists());
        let mut panels = grid();
        panels[0].lines[2].points.clear();
        let err = draw_panels(&panels, 3, &path).unwrap_err();
        assert!(matches!(err, PlotError::Empty(_)), "{err:?}");
        assert!(err.to_string().contains("PointConv"), "{err}");
        let mut panels = grid();
        panels[0].lines[0].points[0].se = -0.1;
        assert!(matches!(
            draw_panels(&panels, 3, &path),
            Err(PlotError::Mismatch(_))
        ));
        assert!(!path.exists());
    }
}
