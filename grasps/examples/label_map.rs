//! Draws a label map for a synthetic noisy bar, with made-up labels, to show the picture.
//!
//! `cargo run -p garla-grasps --example label_map -- OUT.png`

use garla_grasps::synthetic::noisy_cylinder;
use garla_grasps::{GenConfig, Label, generate_candidates, render_labels};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "label-map.png".into());
    let (cloud, _) = noisy_cylinder(0.012, 0.13, 3000, 0.0005, 1);
    let set = generate_candidates(
        &cloud,
        &GenConfig {
            num_centroids: 150,
            ..GenConfig::default()
        },
        0,
    )?;
    // Pretend grasps near the bar's middle succeed and those near its ends fail.
    let labels: Vec<Label> = set
        .candidates
        .iter()
        .map(|c| match c.position.y.abs() {
            y if y < 0.03 => Label::Success,
            y if y < 0.05 => Label::Failure,
            y if y < 0.06 => Label::Unreachable,
            _ => Label::Unlabelled,
        })
        .collect();
    render_labels(
        &cloud,
        &set.candidates,
        &labels,
        std::path::Path::new(&out),
        800,
        400,
    )?;
    println!(
        "{} candidates of {} generated drawn to {out}",
        set.stats.feasible, set.stats.generated
    );
    Ok(())
}
