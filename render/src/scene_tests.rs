use super::*;
use garla_envs::model::load_model;
use garla_envs::{EnvConfig, TaskKind};

use crate::frame::PixelRegion;
use crate::glyph::Glyph;

fn switch_model() -> Arc<MjModel> {
    load_model(&EnvConfig::for_task(TaskKind::Switch)).unwrap()
}

/// The switch at rest, and with the lever turned by `angle` radians.
fn switch_state(model: &Arc<MjModel>, angle: f64) -> MjData<Arc<MjModel>> {
    let mut data = MjData::new(model.clone());
    let joint = model
        .name_to_id(MjtObjBase::mjOBJ_JOINT, "lever_hinge")
        .unwrap();
    let adr = model.jnt_qposadr()[joint] as usize;
    data.qpos_mut()[adr] = angle;
    data.forward();
    data
}

/// The pixel where world point `p` appears through fixed camera `cam` of `data`.
fn project(data: &MjData<Arc<MjModel>>, cam: usize, p: [f64; 3], view: &View) -> (u32, u32) {
    let pos = &data.cam_xpos()[cam];
    let m = &data.cam_xmat()[cam];
    let d = [p[0] - pos[0], p[1] - pos[1], p[2] - pos[2]];
    // Camera axes are the columns of cam_xmat (row-major): x right, y up, -z forward.
    let along = |c: usize| d[0] * m[c] + d[1] * m[3 + c] + d[2] * m[6 + c];
    let (x, y, z) = (along(0), along(1), -along(2));
    let fovy = data.model().cam_fovy()[cam].to_radians();
    let f = f64::from(view.height) / 2.0 / (fovy / 2.0).tan();
    let u = f64::from(view.width) / 2.0 + f * x / z;
    let v = f64::from(view.height) / 2.0 - f * y / z;
    (u.round() as u32, v.round() as u32)
}

fn lever_tip(data: &MjData<Arc<MjModel>>) -> [f64; 3] {
    let body = data
        .model()
        .name_to_id(MjtObjBase::mjOBJ_BODY, "lever")
        .unwrap();
    let pos = data.xpos()[body];
    let m = data.xmat()[body];
    // The bar runs 0.24 m along the body's -z.
    [0, 1, 2].map(|r| pos[r] - 0.2 * m[3 * r + 2])
}

#[test]
fn a_frame_of_the_switch_is_not_blank_and_turning_the_lever_changes_it_where_the_lever_is() {
    let model = switch_model();
    let view = View::camera("task", 320, 240);
    let mut renderer = SceneRenderer::new(model.clone(), view.clone()).unwrap();
    let rest = switch_state(&model, 0.0);
    let turned = switch_state(&model, 1.6);
    let before = renderer.frame(&rest).unwrap();
    let after = renderer.frame(&turned).unwrap();
    if let Ok(dir) = std::env::var("GARLA_RENDER_PROBE") {
        before
            .save_png(&Path::new(&dir).join("before.png"))
            .unwrap();
        after.save_png(&Path::new(&dir).join("after.png")).unwrap();
    }
    assert_eq!(before.rgb.len(), 320 * 240 * 3);
    let variance = before.grey_variance();
    assert!(
        variance > 100.0,
        "grey variance {variance}: the frame is blank"
    );
    let cam = model.name_to_id(MjtObjBase::mjOBJ_CAMERA, "task").unwrap();
    let tip_before = project(&rest, cam, lever_tip(&rest), &view);
    let tip_after = project(&turned, cam, lever_tip(&turned), &view);
    let near_before = after.changed_share(
        &before,
        PixelRegion::around(tip_before.0, tip_before.1, 3),
        40,
    );
    let near_after = after.changed_share(
        &before,
        PixelRegion::around(tip_after.0, tip_after.1, 3),
        40,
    );
    let corner = after.changed_share(
        &before,
        PixelRegion {
            x0: 0,
            x1: 24,
            y0: 216,
            y1: 240,
        },
        40,
    );
    assert!(
        near_before > 0.5 && near_after > 0.5,
        "where the lever's tip was ({tip_before:?}) and went ({tip_after:?}), {near_before:.2} \
         and {near_after:.2} of the pixels changed"
    );
    assert!(
        corner < 0.01,
        "{corner:.3} of a corner of the floor changed"
    );
}

/// Regions of magenta pixels (of at least 5 pixels), pixels within 2 of each other joined:
/// a glyph's thin capsules are one region even where a pixel between them is shaded.
fn magenta_blobs(frame: &Frame) -> usize {
    let (w, h) = (frame.width as i64, frame.height as i64);
    let magenta = |x: i64, y: i64| {
        let i = 3 * (y * w + x) as usize;
        let p = &frame.rgb[i..i + 3];
        let (r, g, b) = (f32::from(p[0]), f32::from(p[1]), f32::from(p[2]));
        r > 60.0 && b > 60.0 && r > 1.6 * g && b > 1.6 * g
    };
    let mut seen = vec![false; (w * h) as usize];
    let mut blobs = 0;
    for start in 0..w * h {
        let (sx, sy) = (start % w, start / w);
        if seen[start as usize] || !magenta(sx, sy) {
            continue;
        }
        let (mut stack, mut size) = (vec![(sx, sy)], 0);
        seen[start as usize] = true;
        while let Some((x, y)) = stack.pop() {
            size += 1;
            for (dx, dy) in (-2..=2).flat_map(|dx| (-2..=2).map(move |dy| (dx, dy))) {
                let (nx, ny) = (x + dx, y + dy);
                if (0..w).contains(&nx) && (0..h).contains(&ny) {
                    let j = (ny * w + nx) as usize;
                    if !seen[j] && magenta(nx, ny) {
                        seen[j] = true;
                        stack.push((nx, ny));
                    }
                }
            }
        }
        blobs += usize::from(size >= 5);
    }
    blobs
}

#[test]
fn a_picture_shows_one_glyph_per_grasp() {
    use nalgebra::Vector3;
    let model = switch_model();
    let view = View {
        max_glyphs: 4,
        ..View::camera("task", 480, 360)
    };
    let mut renderer = SceneRenderer::new(model.clone(), view).unwrap();
    let state = switch_state(&model, 0.0);
    assert_eq!(magenta_blobs(&renderer.frame(&state).unwrap()), 0);
    let glyph = |y: f64| Glyph {
        centre: Vector3::new(0.42, y, 0.72),
        closing: Vector3::y(),
        approach: Vector3::x(),
        rgba: [1.0, 0.0, 1.0, 1.0],
    };
    for n in [1usize, 4] {
        let glyphs: Vec<Glyph> = [-0.24, -0.08, 0.08, 0.24][..n]
            .iter()
            .map(|&y| glyph(y))
            .collect();
        renderer.set_glyphs(&glyphs).unwrap();
        let frame = renderer.frame(&state).unwrap();
        if let Ok(dir) = std::env::var("GARLA_RENDER_PROBE") {
            frame
                .save_png(&Path::new(&dir).join(format!("glyphs-{n}.png")))
                .unwrap();
        }
        assert_eq!(magenta_blobs(&frame), n, "{n} glyphs drawn");
    }
    let five = vec![glyph(0.0); 5];
    let err = renderer.set_glyphs(&five).unwrap_err().to_string();
    assert!(
        err.contains("20 glyph geoms") && err.contains("room for 16"),
        "{err}"
    );
}

#[test]
fn an_unknown_camera_and_a_frame_too_large_are_refused_by_name() {
    let model = switch_model();
    let err = SceneRenderer::new(model.clone(), View::camera("ceiling", 64, 48)).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("\"ceiling\"") && text.contains("task, grasp"),
        "{text}"
    );
    let err = SceneRenderer::new(model, View::camera("task", 4000, 48)).unwrap_err();
    assert!(err.to_string().contains("1280x960"), "{err}");
}
