//! Calibration on the twin: the marker at known points, found in rendered frames, PnP against
//! the camera's true (perturbed) mount.

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use niryo_one::kinematics::{Joints, ik_pose, top_down_rotation};
use pillow_protocol::site::Site;
use pillow_sim::camera::{CameraTwin, MARKER_IN_TOOL_M, marker_in_robot, scene_meshes, true_mount};
use pillow_sim::params::PhysicsParams;
use pillow_sim::world::World;
use vision_host::calibration::{
    Calibration, CalibrationError, PinholeIntrinsics, find_marker, load, save, solve,
};

/// The calibration poses: a 3 × 3 × 2 grid of marker positions above the bed.
pub fn calibration_points() -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    for x in [0.20, 0.29, 0.38] {
        for y in [-0.15, 0.0, 0.15] {
            for z in [0.04, 0.14] {
                out.push(Point3::new(x, y, z));
            }
        }
    }
    out
}

/// Joints that put the marker at `p` with the gripper pointing down and the marker's face
/// (the tool's +z side) turned towards `camera_xy`.
pub fn joints_for_marker(p: &Point3<f64>, camera_xy: [f64; 2], seed: &Joints) -> Option<Joints> {
    // top-down, tool z = (sin yaw, −cos yaw, 0): point it at the camera, or as near as the
    // wrist's limits allow
    let (dx, dy) = (camera_xy[0] - p.x, camera_xy[1] - p.y);
    let facing = dx.atan2(-dy);
    let m = Vector3::from(MARKER_IN_TOOL_M);
    (0..12).flat_map(|k| [k, -k]).find_map(|k| {
        let r = top_down_rotation(facing + k as f64 * 15f64.to_radians());
        let tool = Isometry3::from_parts(Translation3::from(p.coords - r * m), r.into());
        ik_pose(&tool, seed).ok()
    })
}

/// Calibrates the twin's camera (true mount drawn from `mount_seed`) by the marker procedure:
/// the calibration and the true mount it should recover.
pub fn calibrate_twin(site: &Site, mount_seed: u64) -> (Calibration, Isometry3<f64>) {
    let world = World::new(site, PhysicsParams::default());
    let truth = true_mount(site, Some(mount_seed), 0.008, 1f64.to_radians());
    let mut camera = CameraTwin::new(truth, 11);
    let i = camera.model.intrinsics;
    let k = PinholeIntrinsics {
        fx_px: i.fx_px,
        fy_px: i.fy_px,
        cx_px: i.cx_px,
        cy_px: i.cy_px,
    };
    let (mut pts, mut px) = (Vec::new(), Vec::new());
    let mut seed = Joints::RESTING;
    let eye = truth.translation.vector;
    for p in calibration_points() {
        let Some(q) = joints_for_marker(&p, [eye.x, eye.y], &seed) else {
            continue;
        };
        seed = q;
        let frame = camera.render(&scene_meshes(&world, site, &q, 1.0)).clone();
        if let (Some(uv), _) = find_marker(&frame.rgb, frame.width_px as usize, frame.height_px as usize) {
            pts.push(marker_in_robot(&q));
            px.push(uv);
        }
    }
    assert!(pts.len() >= 15, "marker seen at {} of 18 points", pts.len());
    (solve(&pts, &px, &k, 2.0).unwrap(), truth)
}

#[test]
fn the_marker_pnp_recovers_the_true_mount() {
    let site = Site::paper_default();
    let (c, truth) = calibrate_twin(&site, 3);
    let dt = (c.robot_from_camera.translation.vector - truth.translation.vector).norm();
    let da = c
        .robot_from_camera
        .rotation
        .angle_to(&truth.rotation)
        .to_degrees();
    eprintln!(
        "calibration: {dt:.4} m, {da:.3}°, RMS {:.2} px over {} points",
        c.rms_px, c.inliers
    );
    assert!(dt <= 0.005, "translation {dt:.4} m from the truth");
    assert!(da <= 0.5, "rotation {da:.3}° from the truth");
    // the nominal mount is farther from the truth than the calibration
    let nominal = pillow_sim::camera::iso_from_pose3(&site.camera_mount);
    assert!((nominal.translation.vector - truth.translation.vector).norm() > dt);
    // saved and loaded back
    let path = std::env::temp_dir().join(format!("vh-calib-{}.toml", std::process::id()));
    save(&path, &c).unwrap();
    let back = load(&path).unwrap();
    assert!((back.translation.vector - c.robot_from_camera.translation.vector).norm() < 1e-9);
    std::fs::remove_file(&path).ok();
}

#[test]
fn calibration_failures_say_what_to_do() {
    let k = PinholeIntrinsics {
        fx_px: 920.0,
        fy_px: 925.0,
        cx_px: 639.5,
        cy_px: 359.5,
    };
    let e = solve(&[Point3::new(0.3, 0.0, 0.1); 3], &[[1.0, 2.0]; 3], &k, 2.0).unwrap_err();
    assert_eq!(e, CalibrationError::TooFewPoints(3));
    assert!(e.to_string().contains("more calibration points"));
    let (found, n) = find_marker(&vec![0u8; 3 * 64 * 48], 64, 48);
    assert!(found.is_none() && n == 0);
    let missing = load(std::path::Path::new("/nonexistent/calibration.toml"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("/nonexistent/calibration.toml"), "{missing}");
}
