//! Grasp label maps in the style of the seed's Figure 4.7: the graspable part's point cloud
//! in light grey and every candidate as its grasp point with the last stretch of its approach
//! (where the hand comes from), coloured by what happened when it was tried; two viewpoints
//! one above the other (the cloud's first and second principal axes, then its first and
//! third: graspable parts are long, so each view is wide), both in metres from the cloud's
//! centroid at equal scale on both axes, with a legend of the counts.

use std::path::Path;

use garla_grasps::{Candidate, Label, PointCloud};
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{FONT, PlotError, draw_error, register_font, write_png};

/// The smallest picture side.
const MIN_SIDE: u32 = 200;
/// Legend band height, pixels.
const LEGEND: u32 = 44;
const CLOUD: RGBColor = RGBColor(200, 200, 200);

/// A label's colour, RGB.
pub fn label_colour(label: Label) -> [u8; 3] {
    match label {
        Label::Success => [0, 170, 0],
        Label::Failure => [220, 20, 20],
        Label::Unreachable => [30, 80, 255],
        Label::Unlabelled => [110, 110, 110],
    }
}

fn colour(label: Label) -> RGBColor {
    let [r, g, b] = label_colour(label);
    RGBColor(r, g, b)
}

/// One view: the cloud and the candidates in the plane of two principal axes.
struct View<'a> {
    title: &'a str,
    x_desc: &'a str,
    y_desc: &'a str,
    axes: (Vector3<f64>, Vector3<f64>),
}

/// Draws the label map of `candidates` (one label each) over `cloud` to the PNG `path`.
pub fn draw_label_map(
    cloud: &PointCloud,
    candidates: &[Candidate],
    labels: &[Label],
    path: &Path,
    width: u32,
    height: u32,
) -> Result<(), PlotError> {
    cloud
        .validate()
        .map_err(|e| PlotError::Mismatch(format!("the point cloud is unusable: {e}")))?;
    if candidates.len() != labels.len() {
        return Err(PlotError::Mismatch(format!(
            "{} labels for {} candidates: pass one label per candidate (Unlabelled for untried ones)",
            labels.len(),
            candidates.len()
        )));
    }
    if width < MIN_SIDE || height < 2 * MIN_SIDE {
        return Err(PlotError::TooSmall {
            width,
            height,
            min: MIN_SIDE,
        });
    }
    register_font();
    let centre = cloud.centroid();
    let [first, second, third] = cloud.principal_axes();
    // The approach segments are 7.5 % of the part's length.
    let extent = cloud
        .points
        .iter()
        .map(|p| (p - centre).dot(&first).abs())
        .fold(0.0, f64::max)
        .max(1e-3);
    let segment = 0.15 * extent;
    let views = [
        View {
            title: "front: principal axes 1 and 2",
            x_desc: "axis 1 (m)",
            y_desc: "axis 2 (m)",
            axes: (first, second),
        },
        View {
            title: "side: principal axes 1 and 3",
            x_desc: "axis 1 (m)",
            y_desc: "axis 3 (m)",
            axes: (first, third),
        },
    ];
    let mut rgb = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let (legend, body) = root.split_vertically(LEGEND);
        draw_legend(&legend, labels)?;
        let panels = body.split_evenly((2, 1));
        for (panel, view) in panels.iter().zip(&views) {
            draw_view(panel, view, cloud, candidates, labels, centre, segment)?;
        }
        root.present().map_err(draw_error)?;
    }
    write_png(path, width, height, &rgb)
}

/// A tick label in metres with as many decimals as a range of half-width `r` needs.
fn metres(value: f64, r: f64) -> String {
    let decimals = if r < 0.05 { 3 } else { 2 };
    format!("{value:.decimals$}")
}

fn draw_legend(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    labels: &[Label],
) -> Result<(), PlotError> {
    let mut x = 16;
    for label in Label::ALL {
        let n = labels.iter().filter(|l| **l == label).count();
        area.draw(&Rectangle::new(
            [(x, 14), (x + 16, 30)],
            colour(label).filled(),
        ))
        .map_err(draw_error)?;
        let text = format!("{} {n}", label.name());
        area.draw(&Text::new(text.clone(), (x + 22, 13), (FONT, 17)))
            .map_err(draw_error)?;
        x += 34 + 10 * text.len() as i32;
    }
    Ok(())
}

fn draw_view(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    view: &View<'_>,
    cloud: &PointCloud,
    candidates: &[Candidate],
    labels: &[Label],
    centre: Vector3<f64>,
    segment: f64,
) -> Result<(), PlotError> {
    let (u, v) = view.axes;
    let project = |p: &Vector3<f64>| ((p - centre).dot(&u), (p - centre).dot(&v));
    let (mut reach_u, mut reach_v): (f64, f64) = (1e-3, 1e-3);
    for p in cloud
        .points
        .iter()
        .chain(candidates.iter().map(|c| &c.position))
    {
        let (a, b) = project(p);
        reach_u = reach_u.max(a.abs());
        reach_v = reach_v.max(b.abs());
    }
    let (need_u, need_v) = (1.08 * (reach_u + segment), 1.08 * (reach_v + segment));
    // Equal metres per pixel on both axes: the range that needs more pixels per metre sets
    // the scale, the other is widened to fill its side.
    let (w, h) = area.dim_in_pixel();
    let (label_x, label_y, caption, margin) = (44.0, 72.0, 30.0, 12.0);
    let plot_w = (f64::from(w) - label_y - 2.0 * margin).max(1.0);
    let plot_h = (f64::from(h) - label_x - caption - 2.0 * margin).max(1.0);
    let per_pixel = (need_u / plot_w).max(need_v / plot_h);
    let (rx, ry) = (per_pixel * plot_w, per_pixel * plot_h);
    let mut chart = ChartBuilder::on(area)
        .caption(view.title, (FONT, 18))
        .margin(margin as u32)
        .x_label_area_size(label_x as u32)
        .y_label_area_size(label_y as u32)
        .build_cartesian_2d(-rx..rx, -ry..ry)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc(view.x_desc)
        .y_desc(view.y_desc)
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&|x| metres(*x, rx))
        .y_label_formatter(&|y| metres(*y, ry))
        .light_line_style(RGBColor(242, 242, 242))
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(draw_error)?;
    chart
        .draw_series(
            cloud
                .points
                .iter()
                .map(|p| Circle::new(project(p), 1, CLOUD.filled())),
        )
        .map_err(draw_error)?;
    // Successes last, on top.
    for label in [
        Label::Unlabelled,
        Label::Unreachable,
        Label::Failure,
        Label::Success,
    ] {
        let style = colour(label);
        let chosen: Vec<&Candidate> = candidates
            .iter()
            .zip(labels)
            .filter(|(_, l)| **l == label)
            .map(|(c, _)| c)
            .collect();
        chart
            .draw_series(chosen.iter().map(|c| {
                let from = c.position - segment * c.approach();
                PathElement::new(
                    vec![project(&from), project(&c.position)],
                    style.mix(0.45).stroke_width(1),
                )
            }))
            .map_err(draw_error)?;
        chart
            .draw_series(
                chosen
                    .iter()
                    .map(|c| Circle::new(project(&c.position), 3, style.filled())),
            )
            .map_err(draw_error)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{count, dark_in_rows, decode};
    use garla_grasps::{GenConfig, generate_candidates, synthetic::noisy_cylinder};

    fn candidates(cloud: &PointCloud, centroids: usize) -> Vec<Candidate> {
        generate_candidates(
            cloud,
            &GenConfig {
                num_centroids: centroids,
                ..GenConfig::default()
            },
            1,
        )
        .unwrap()
        .candidates
    }

    #[test]
    fn every_label_is_drawn_in_its_colour_in_both_views_with_axes() {
        let (cloud, _) = noisy_cylinder(0.012, 0.13, 3000, 0.0005, 3);
        let set = candidates(&cloud, 60);
        let labels: Vec<Label> = (0..set.len()).map(|i| Label::ALL[i % 4]).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("img").join("labels.png");
        draw_label_map(&cloud, &set, &labels, &path, 1200, 760).unwrap();
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (1200, 760));
        for label in Label::ALL {
            assert!(count(&rgb, label_colour(label)) > 20, "{label:?} missing");
        }
        let RGBColor(r, g, b) = CLOUD;
        assert!(count(&rgb, [r, g, b]) > 100, "no cloud");
        // Each half holds candidates: the two views, one above the other.
        let success = label_colour(Label::Success);
        let half = |top: bool| {
            rgb.chunks_exact(3)
                .enumerate()
                .filter(|(i, p)| ((*i as u32 / w) < h / 2) == top && **p == success)
                .count()
        };
        assert!(
            half(true) > 10 && half(false) > 10,
            "{} {}",
            half(true),
            half(false)
        );
        assert!(dark_in_rows(&rgb, w, 0..LEGEND) > 50, "no legend text");
        assert!(dark_in_rows(&rgb, w, h - 40..h) > 50, "no axis labels");
    }

    #[test]
    fn bad_arguments_are_refused_and_write_nothing() {
        let (cloud, _) = noisy_cylinder(0.012, 0.13, 300, 0.0005, 3);
        let set = candidates(&cloud, 10);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.png");
        let err = draw_label_map(&cloud, &set, &[Label::Success], &path, 800, 400).unwrap_err();
        assert!(err.to_string().contains("1 labels for"), "{err}");
        let err = draw_label_map(&cloud, &[], &[], &path, 100, 100).unwrap_err();
        assert!(matches!(err, PlotError::TooSmall { .. }), "{err}");
        let empty = PointCloud {
            points: vec![],
            viewpoints: vec![],
        };
        assert!(draw_label_map(&empty, &[], &[], &path, 800, 400).is_err());
        assert!(!path.exists());
    }
}
