//! `garla render` and `run.final_videos`: a short run's episodes drawn headless through EGL
//! (Mesa's software device here), the videos read back, and the command's errors.

mod common;

use std::path::Path;

use common::{edit_config, failure_message, garla, json_report, small_switch_config};

fn frames_of(path: &Path) -> usize {
    garla_render::gif_frame_count(path)
        .unwrap_or_else(|e| panic!("{e}"))
        .0
}

fn render(run: &Path, more: &[&str]) -> std::process::Output {
    let mut args = vec!["render", "--run", run.to_str().unwrap()];
    args.extend_from_slice(more);
    garla(&args)
}

#[test]
fn a_run_ends_with_its_videos_and_render_draws_one_frame_per_step() {
    let tmp = tempfile::tempdir().unwrap();
    let config = small_switch_config(tmp.path(), "render-test");
    edit_config(
        &config,
        &[(&["run", "final_videos"], toml::Value::Boolean(true))],
    );
    let run = tmp.path().join("run");
    let summary = json_report(&garla(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--episodes",
        "4",
        "--actors",
        "1",
        "--run-dir",
        run.to_str().unwrap(),
        "--json",
    ]));
    assert!(summary["videos_error"].is_null(), "{summary}");
    let videos: Vec<&str> = summary["videos"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    // Four episodes of training: the final policy fails from some grasp of the 40 searched.
    assert!(
        videos.iter().any(|v| v.ends_with("episode-failure.gif")),
        "{summary}"
    );
    for video in &videos {
        assert!(
            Path::new(video).starts_with(&run),
            "{video} is in the run folder"
        );
        assert!(frames_of(Path::new(video)) >= 1, "{video}");
    }

    // One episode from the selector's grasp, with its frames as PNG files.
    let out = tmp.path().join("out").join("episode.gif");
    let frames = tmp.path().join("frames");
    let report = json_report(&render(
        &run,
        &[
            "--out",
            out.to_str().unwrap(),
            "--frames",
            frames.to_str().unwrap(),
            "--width",
            "160",
            "--height",
            "120",
        ],
    ));
    let rendered = &report["rendered"];
    let steps = rendered["episode"]["steps"].as_u64().unwrap() as usize;
    assert!(steps >= 1, "{report}");
    assert_eq!(
        rendered["frames"].as_u64().unwrap() as usize,
        steps,
        "{report}"
    );
    let (decoded, width, height) = garla_render::gif_frame_count(&out).unwrap();
    assert_eq!((decoded, width, height), (steps, 160, 120), "{report}");
    assert_eq!(std::fs::read_dir(&frames).unwrap().count(), steps);
    let grasp = rendered["episode"]["choice"]["grasp_id"].as_u64().unwrap();

    // The same grasp and seed, named: the same episode.
    let again = json_report(&render(
        &run,
        &[
            "--grasp",
            &grasp.to_string(),
            "--out",
            tmp.path().join("again.gif").to_str().unwrap(),
            "--width",
            "160",
            "--height",
            "120",
        ],
    ));
    assert_eq!(again["rendered"]["episode"], rendered["episode"], "{again}");

    // Every candidate as a glyph in the scene.
    let picture = tmp.path().join("grasps.png");
    let grasps = json_report(&garla(&[
        "render-grasps",
        "--run",
        run.to_str().unwrap(),
        "--max-glyphs",
        "0",
        "--out",
        picture.to_str().unwrap(),
    ]));
    assert!(grasps["grasps"].as_u64().unwrap() > 100, "{grasps}");
    assert_eq!(grasps["glyphs"], grasps["grasps"], "{grasps}");
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&picture).unwrap(),
    ));
    let info = decoder.read_info().unwrap();
    assert_eq!((info.info().width, info.info().height), (640, 480));

    // Bad input: each a clear error naming what was wrong.
    let unknown = failure_message(&render(&run, &["--grasp", "987654"]));
    assert!(unknown.contains("grasp 987654 is not among"), "{unknown}");
    let not_a_grasp = failure_message(&render(&run, &["--grasp", "middle"]));
    assert!(
        not_a_grasp.contains("selector, best, worst"),
        "{not_a_grasp}"
    );
    let no_truth = failure_message(&render(&run, &["--grasp", "best"]));
    assert!(no_truth.contains("--truth"), "{no_truth}");
    let camera = failure_message(&render(&run, &["--camera", "ceiling"]));
    assert!(
        camera.contains("\"ceiling\"") && camera.contains("task") && camera.contains("grasp"),
        "{camera}"
    );
    let blocker = tmp.path().join("a-file");
    std::fs::write(&blocker, b"x").unwrap();
    let unwritable = blocker.join("episode.gif");
    let write = failure_message(&render(&run, &["--out", unwritable.to_str().unwrap()]));
    assert!(write.contains(unwritable.to_str().unwrap()), "{write}");
}

#[test]
fn without_the_egl_drivers_render_fails_naming_the_packages_to_install() {
    let tmp = tempfile::tempdir().unwrap();
    let config = small_switch_config(tmp.path(), "render-no-egl");
    let run = tmp.path().join("run");
    json_report(&garla(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--episodes",
        "1",
        "--actors",
        "1",
        "--run-dir",
        run.to_str().unwrap(),
        "--json",
    ]));
    // glvnd's libEGL finds its vendor drivers (Mesa's) through this folder: an empty one is
    // a machine without libegl-mesa0.
    let empty = tmp.path().join("no-egl-vendors");
    std::fs::create_dir(&empty).unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_garla"))
        .args(["render", "--run", run.to_str().unwrap()])
        .env("__EGL_VENDOR_LIBRARY_DIRS", &empty)
        .env_remove("__EGL_VENDOR_LIBRARY_FILENAMES")
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap();
    let message = failure_message(&output);
    assert!(
        message.contains("cannot open a headless OpenGL context")
            && message.contains("libegl-mesa0")
            && message.contains("scripts/setup.sh"),
        "{message}"
    );
}
