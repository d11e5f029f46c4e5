//! Grouped bar charts: one group per category (a grasp type, a system), one bar per series
//! (garla, the seed) in each, with an optional 95 % interval per bar; for chapter 3's per-type
//! accuracies and clutter outcomes.

use std::path::Path;

use plotters::prelude::*;

use crate::{FONT, PlotError, draw_error, register_font, write_png};

/// One series: its name (the legend's entry) and a value per category, `None` where it has
/// none (the seed reports no geometric baseline).
#[derive(Debug, Clone, PartialEq)]
pub struct BarSeries {
    /// The legend's entry.
    pub name: String,
    /// One value per category.
    pub values: Vec<Option<f64>>,
    /// An interval (low, high) per category, drawn as a whisker, if any.
    pub intervals: Vec<Option<(f64, f64)>>,
}

/// A chart: title, y axis name and range, the categories along x, the series.
#[derive(Debug, Clone, PartialEq)]
pub struct BarChart {
    /// The caption.
    pub title: String,
    /// The y axis's name.
    pub y_label: String,
    /// The y axis's top (its bottom is 0).
    pub y_max: f64,
    /// The categories, left to right.
    pub categories: Vec<String>,
    /// The series, drawn side by side in each category.
    pub series: Vec<BarSeries>,
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(190, 190, 190),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
];

/// Draws `chart` to the PNG `path`, `width` × `height` pixels.
pub fn draw_bars(chart: &BarChart, width: u32, height: u32, path: &Path) -> Result<(), PlotError> {
    if chart.categories.is_empty() || chart.series.is_empty() {
        return Err(PlotError::Empty(
            "a bar chart needs categories and series".into(),
        ));
    }
    if width < 200 || height < 150 {
        return Err(PlotError::TooSmall {
            width,
            height,
            min: 200,
        });
    }
    for s in &chart.series {
        if s.values.len() != chart.categories.len()
            || (!s.intervals.is_empty() && s.intervals.len() != chart.categories.len())
        {
            return Err(PlotError::Mismatch(format!(
                "series `{}` has {} values for {} categories",
                s.name,
                s.values.len(),
                chart.categories.len()
            )));
        }
        if s.values.iter().flatten().any(|v| !v.is_finite()) {
            return Err(PlotError::Mismatch(format!(
                "series `{}` holds a value that is not a number",
                s.name
            )));
        }
    }
    if !(chart.y_max.is_finite() && chart.y_max > 0.0) {
        return Err(PlotError::Mismatch(format!(
            "y_max {} must be above 0",
            chart.y_max
        )));
    }
    register_font();
    let mut rgb = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let n = chart.categories.len();
        let mut c = ChartBuilder::on(&root)
            .caption(&chart.title, (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(0.0..n as f64, 0.0..chart.y_max)
            .map_err(draw_error)?;
        let categories = chart.categories.clone();
        c.configure_mesh()
            .disable_x_mesh()
            .x_labels(n * 2 + 1)
            .x_label_formatter(&|x| {
                let i = x.floor() as usize;
                if (x - x.floor() - 0.5).abs() < 1e-6 && i < categories.len() {
                    categories[i].clone()
                } else {
                    String::new()
                }
            })
            .y_desc(&chart.y_label)
            .label_style((FONT, 13))
            .draw()
            .map_err(draw_error)?;
        let k = chart.series.len() as f64;
        let width_of_bar = 0.8 / k;
        for (si, s) in chart.series.iter().enumerate() {
            let colour = COLOURS[si % COLOURS.len()];
            let bars = s.values.iter().enumerate().filter_map(|(ci, v)| {
                v.map(|v| {
                    let x0 = ci as f64 + 0.1 + si as f64 * width_of_bar;
                    Rectangle::new(
                        [(x0, 0.0), (x0 + width_of_bar * 0.92, v.min(chart.y_max))],
                        colour.filled(),
                    )
                })
            });
            c.draw_series(bars)
                .map_err(draw_error)?
                .label(&s.name)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
            let whiskers = s.intervals.iter().enumerate().filter_map(|(ci, iv)| {
                iv.map(|(lo, hi)| {
                    let x = ci as f64 + 0.1 + (si as f64 + 0.46) * width_of_bar;
                    PathElement::new(
                        vec![(x, lo.max(0.0)), (x, hi.min(chart.y_max))],
                        BLACK.stroke_width(2),
                    )
                })
            });
            c.draw_series(whiskers).map_err(draw_error)?;
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(draw_error)?;
        root.present().map_err(draw_error)?;
    }
    write_png(path, width, height, &rgb)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support as test_png;

    fn chart() -> BarChart {
        BarChart {
            title: "accuracy per type".into(),
            y_label: "accuracy".into(),
            y_max: 1.0,
            categories: vec!["T1".into(), "T2".into()],
            series: vec![
                BarSeries {
                    name: "garla".into(),
                    values: vec![Some(0.9), Some(0.5)],
                    intervals: vec![Some((0.85, 0.95)), None],
                },
                BarSeries {
                    name: "seed".into(),
                    values: vec![Some(0.6), None],
                    intervals: Vec::new(),
                },
            ],
        }
    }

    #[test]
    fn a_taller_value_draws_more_of_its_colour_and_a_missing_one_none() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bars.png");
        draw_bars(&chart(), 480, 320, &path).unwrap();
        let (w, h, rgb) = test_png::decode(&path);
        assert_eq!((w, h), (480, 320));
        let blue = test_png::count(&rgb, [31, 119, 180]);
        let grey = test_png::count(&rgb, [190, 190, 190]);
        assert!(blue > 0 && grey > 0, "blue {blue}, grey {grey}");
        // garla's bars (0.9 + 0.5) cover more than the seed's one bar of 0.6 (plus legends).
        assert!(blue > grey, "blue {blue}, grey {grey}");
        let mut taller = chart();
        taller.series[1].values[1] = Some(0.8);
        let path2 = dir.path().join("taller.png");
        draw_bars(&taller, 480, 320, &path2).unwrap();
        let (_, _, rgb2) = test_png::decode(&path2);
        assert!(test_png::count(&rgb2, [190, 190, 190]) > grey);
    }

    #[test]
    fn a_series_of_the_wrong_length_or_a_nan_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut short = chart();
        short.series[0].values.pop();
        let err = draw_bars(&short, 480, 320, &dir.path().join("a.png")).unwrap_err();
        assert!(
            err.to_string().contains("1 values for 2 categories"),
            "{err}"
        );
        let mut nan = chart();
        nan.series[1].values[0] = Some(f64::NAN);
        let err = draw_bars(&nan, 480, 320, &dir.path().join("b.png")).unwrap_err();
        assert!(err.to_string().contains("not a number"), "{err}");
    }
}
