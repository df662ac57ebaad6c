//! R2O on frames rendered by the twin's camera.

use niryo_one::kinematics::Joints;
use pillow_protocol::geometry::BedPose;
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::camera::{CameraTwin, scene_meshes, true_mount};
use pillow_sim::params::PhysicsParams;
use pillow_sim::world::World;
use vision_host::r2o::{CameraPose, OverheadGrid, reproject, reproject_reference};

fn park() -> Joints {
    // arm folded and turned to the robot's right, off the bed
    Joints([-1.4, 0.5, -1.25, 0.0, 0.0, 0.0])
}

pub fn frame_of(world: &World, site: &Site) -> (CameraTwin, pillow_sim_render::Frame) {
    let mut camera = CameraTwin::new(true_mount(site, Some(3), 0.008, 1f64.to_radians()), 9);
    let meshes = scene_meshes(world, site, &park(), 1.0);
    let f = camera.render(&meshes).clone();
    (camera, f)
}

pub fn pose_of(camera: &CameraTwin) -> CameraPose {
    let i = camera.model.intrinsics;
    CameraPose {
        fx_px: i.fx_px,
        fy_px: i.fy_px,
        cx_px: i.cx_px,
        cy_px: i.cy_px,
        width_px: i.width_px as usize,
        height_px: i.height_px as usize,
        robot_from_camera: camera.model.robot_from_camera,
    }
}

pub fn grid(site: &Site) -> OverheadGrid {
    let corners: Vec<[f64; 2]> = site
        .bed
        .corners_in_robot()
        .iter()
        .map(|c| [c.x_m, c.y_m])
        .collect();
    OverheadGrid::covering(&corners, 0.02, 0.002, site.bed.top_z_m)
}

#[test]
fn bare_bed_heights_are_flat_within_3_mm_with_the_calibrated_pose() {
    let site = Site::paper_default();
    let world = World::new(&site, PhysicsParams::default());
    let (camera, f) = frame_of(&world, &site);
    let g = grid(&site);
    // the pose from the marker calibration, not the twin's true one
    let (calibrated, _) = crate::calibration::calibrate_twin(&site, 3);
    let calibrated = calibrated.robot_from_camera;
    let cam = CameraPose {
        robot_from_camera: calibrated,
        ..pose_of(&camera)
    };
    let o = reproject(&cam, &g, &f.rgb, &f.depth_mm, 0.001, 2).unwrap();
    let (mut sq, mut n) = (0.0f64, 0);
    for v in 0..g.height_px {
        for u in 0..g.width_px {
            let [x, y] = g.robot_from_pixel(u as f64, v as f64);
            if !site.bed.contains(x, y, 0.03) {
                continue;
            }
            if let Some(h) = o.height_at(u, v) {
                sq += (h as f64) * (h as f64);
                n += 1;
            }
        }
    }
    let rms_mm = 1000.0 * (sq / n as f64).sqrt();
    if std::env::var("R2O_DEBUG").is_ok() {
        for v in (0..g.height_px).step_by(20) {
            let row: Vec<String> = (0..g.width_px)
                .step_by(20)
                .map(|u| {
                    o.height_at(u, v)
                        .map_or("  .".into(), |h| format!("{:3.0}", h * 1000.0))
                })
                .collect();
            eprintln!("{}", row.join(""));
        }
    }
    eprintln!("bare-bed height RMS {rms_mm:.2} mm over {n} cells");
    assert!(n > 50_000, "{n} bed cells seen");
    assert!(rms_mm <= 3.0, "bare-bed height RMS {rms_mm:.2} mm over {n} cells");
}

#[test]
fn a_pillow_stands_out_at_its_height_and_the_reference_agrees() {
    let site = Site::paper_default();
    let mut world = World::new(&site, PhysicsParams::default());
    let pose = BedPose::new(0.33, 0.05, 0.6);
    world.add_pillow(0, &PillowKind::paper_green(), pose);
    world.settle(2.0);
    let (camera, f) = frame_of(&world, &site);
    let g = grid(&site);
    let cam = pose_of(&camera);
    let fast = reproject(&cam, &g, &f.rgb, &f.depth_mm, 0.001, 2).unwrap();
    let slow = reproject_reference(&cam, &g, &f.rgb, &f.depth_mm, 0.001).unwrap();
    let differ = fast
        .height_m
        .iter()
        .zip(&slow.height_m)
        .filter(|(a, b)| (**a - **b).abs() > 1e-4 && !(a.is_nan() && b.is_nan()))
        .count();
    assert!(
        differ < fast.height_m.len() / 1000,
        "{differ} cells differ from the reference"
    );
    let [u, v] = g.pixel_from_robot(pose.x_m, pose.y_m);
    let h = fast.height_at(u.round() as usize, v.round() as usize).unwrap();
    assert!((h - 0.075).abs() < 0.006, "height at the pillow centre {h}");
    // a pixel 15 cm beside it is the bed
    let [u2, v2] = g.pixel_from_robot(pose.x_m, pose.y_m + 0.16);
    assert!(
        fast.height_at(u2.round() as usize, v2.round() as usize)
            .unwrap()
            .abs()
            < 0.01
    );
    // the colour there is the pillow's green
    let i = 3 * (v.round() as usize * g.width_px + u.round() as usize);
    let rgb = &fast.rgb[i..i + 3];
    assert!(rgb[1] > rgb[0] && rgb[1] > rgb[2], "{rgb:?}");
}

#[test]
fn bad_frames_are_errors() {
    let site = Site::paper_default();
    let world = World::new(&site, PhysicsParams::default());
    let (camera, f) = frame_of(&world, &site);
    let g = grid(&site);
    let cam = pose_of(&camera);
    assert!(reproject(&cam, &g, &f.rgb[..100], &f.depth_mm, 0.001, 2).is_err());
    let zeros = vec![0u16; f.depth_mm.len()];
    let e = reproject(&cam, &g, &f.rgb, &zeros, 0.001, 2).unwrap_err();
    assert!(e.to_string().contains("no valid pixel"), "{e}");
}
