//! R2O of one 1280 × 720 frame rendered by the twin (target ≤ 5 ms), against the
//! straightforward single-threaded version in the same run.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use niryo_one::kinematics::Joints;
use pillow_protocol::geometry::BedPose;
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::camera::{CameraTwin, scene_meshes, true_mount};
use pillow_sim::params::PhysicsParams;
use pillow_sim::world::World;
use vision_host::r2o::{CameraPose, OverheadGrid, reproject, reproject_reference};

fn benches(c: &mut Criterion) {
    let site = Site::paper_default();
    let mut world = World::new(&site, PhysicsParams::default());
    world.add_pillow(0, &PillowKind::paper_orange(), BedPose::new(0.3, -0.1, 0.4));
    world.add_pillow(1, &PillowKind::paper_green(), BedPose::new(0.42, 0.12, -0.9));
    world.settle(2.0);
    let mut camera = CameraTwin::new(true_mount(&site, Some(3), 0.008, 1f64.to_radians()), 9);
    let meshes = scene_meshes(&world, &site, &Joints([-1.4, 0.5, -1.25, 0.0, 0.0, 0.0]), 1.0);
    let frame = camera.render(&meshes).clone();
    let i = camera.model.intrinsics;
    let cam = CameraPose {
        fx_px: i.fx_px,
        fy_px: i.fy_px,
        cx_px: i.cx_px,
        cy_px: i.cy_px,
        width_px: i.width_px as usize,
        height_px: i.height_px as usize,
        robot_from_camera: camera.model.robot_from_camera,
    };
    let corners: Vec<[f64; 2]> = site
        .bed
        .corners_in_robot()
        .iter()
        .map(|c| [c.x_m, c.y_m])
        .collect();
    let grid = OverheadGrid::covering(&corners, 0.02, 0.002, site.bed.top_z_m);
    let mut g = c.benchmark_group("R2O 1280x720 -> 2 mm overhead grid");
    g.sample_size(40);
    g.bench_function("baseline: straightforward, 1 thread", |b| {
        b.iter(|| black_box(reproject_reference(&cam, &grid, &frame.rgb, &frame.depth_mm, 0.001).unwrap()))
    });
    g.bench_function("reproject, 1 thread", |b| {
        b.iter(|| black_box(reproject(&cam, &grid, &frame.rgb, &frame.depth_mm, 0.001, 1).unwrap()))
    });
    g.bench_function("reproject, 2 threads", |b| {
        b.iter(|| black_box(reproject(&cam, &grid, &frame.rgb, &frame.depth_mm, 0.001, 2).unwrap()))
    });
    g.finish();
}

criterion_group!(r2o, benches);
criterion_main!(r2o);
