use super::*;
use garla_envs::model::load_model;
use garla_envs::{EnvConfig, TaskKind};

use crate::frame::PixelRegion;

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
