//! Cross-process tests of `garla grasps`: real MuJoCo depth views, GEN, IK pruning, the grasp
//! controller and the scripted policy, run as the user runs them.

mod common;

use common::{garla, json_report as report, shipped_config as config};
use std::path::Path;

/// `garla grasps --config <task> --cache <cache> --json`, run to completion.
fn grasps_output(task: &str, cache: &Path) -> std::process::Output {
    garla(&[
        "grasps",
        "--config",
        &config(task),
        "--cache",
        cache.to_str().unwrap(),
        "--json",
    ])
}

fn png_size(path: &Path) -> (u32, u32) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = decoder.read_info().expect("a valid PNG");
    (reader.info().width, reader.info().height)
}

/// `garla grasps --env <task>` (the task's shipped config): at least the 1,000 feasible
/// candidates per domain of the seed's §4.4.1, most of which the grasp controller holds, with
/// both labels well represented.
#[test]
fn both_tasks_have_enough_feasible_candidates_that_mostly_hold_and_mix_labels() {
    let dir = tempfile::tempdir().unwrap();
    for task in ["door", "switch"] {
        let cache = dir.path().join(format!("{task}.json"));
        let png = dir.path().join(format!("{task}.png"));
        let scene = dir.path().join(format!("{task}-scene.png"));
        let out = garla(&[
            "grasps",
            "--env",
            task,
            "--cache",
            cache.to_str().unwrap(),
            "--label",
            "--png",
            png.to_str().unwrap(),
            "--scene",
            scene.to_str().unwrap(),
            "--json",
        ]);
        let r = report(&out);
        let feasible = r["candidates_feasible"].as_u64().unwrap();
        assert!(feasible >= 1000, "{task}: {feasible} feasible");
        assert!(r["candidates_generated"].as_u64().unwrap() > feasible);
        let hold = r["hold_fraction"].as_f64().unwrap();
        assert!(hold >= 0.8, "{task}: the grasp controller held {hold}");
        let positive = r["positive_fraction"].as_f64().unwrap();
        assert!(
            (0.2..=0.8).contains(&positive),
            "{task}: positive fraction {positive}"
        );
        assert_eq!(png_size(&png), (1200, 760));
        // The same labels as glyphs in the scene: green successes, and blue unreachable
        // candidates (the lever and the panel are neither colour).
        let (green, blue) = scene_colours(&scene);
        assert!(
            green > 200 && blue > 50,
            "{task}: {green} green and {blue} blue pixels"
        );
        assert_eq!(r["from_cache"], false);
    }
}

/// Pixels of `garla grasps --scene`'s picture that are clearly green and clearly blue.
fn scene_colours(path: &std::path::Path) -> (usize, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (640, 480));
    let (mut green, mut blue) = (0, 0);
    for p in buf[..info.buffer_size()].chunks_exact(3) {
        let (r, g, b) = (f32::from(p[0]), f32::from(p[1]), f32::from(p[2]));
        green += usize::from(g > 80.0 && g > 1.8 * r && g > 1.8 * b);
        blue += usize::from(b > 100.0 && b > 2.0 * r && b > 2.0 * g);
    }
    (green, blue)
}

#[test]
fn the_candidate_set_is_the_same_every_time_and_is_cached() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("a.json");
    let second = dir.path().join("b.json");
    let a = report(&grasps_output("switch", &first));
    let b = report(&grasps_output("switch", &second));
    assert_eq!(a["candidates_feasible"], b["candidates_feasible"]);
    assert_eq!(
        std::fs::read(&first).unwrap(),
        std::fs::read(&second).unwrap(),
        "two runs, two identical sets"
    );
    let again = report(&grasps_output("switch", &first));
    assert_eq!(again["from_cache"], true);
    assert_eq!(again["candidates_feasible"], a["candidates_feasible"]);
}

#[test]
fn a_cache_from_another_config_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache.json");
    report(&grasps_output("switch", &cache));
    let out = grasps_output("door", &cache);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("another config") && stderr.contains("cache.json"),
        "{stderr}"
    );
    assert!(out.stdout.is_empty());
}
