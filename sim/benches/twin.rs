//! The twin's speed targets: one second of simulated motion (arm sliding a pinched pillow,
//! a second pillow and clutter in the world) ≤ 25 ms wall, and one 1280 × 720 capture (mesh
//! build + render with the sensor model) ≤ 15 ms. Baselines in the same run: the arm
//! controller alone (no physics), and the renderer on the same meshes without the sensor model.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use niryo_one::kinematics::Joints;
use pillow_protocol::sim::{Placement, Scenario};
use pillow_protocol::site::Site;
use pillow_sim::arm::{Arm, ArmConfig, Origin};
use pillow_sim::camera::{CameraTwin, scene_meshes, true_mount};
use pillow_sim::params::PhysicsParams;
use pillow_sim::scenario::{build_world, plan, regions_for};

fn benches(c: &mut Criterion) {
    let site = Site::paper_default();
    let params = PhysicsParams::default();
    let scenario = Scenario {
        seed: 4,
        pillows: 2,
        kinds: vec![],
        clutter: 2,
        placement: Placement::PaperProtocol,
    };
    let layout = plan(&scenario, &site, &mut |h| regions_for(&site, h)).unwrap();
    let world = build_world(&site, params, &layout, 2, 4);
    let a = Joints([-0.4, -0.5, 0.2, 0.0, -1.2, 0.0]);
    let b = Joints([0.4, -0.7, 0.4, 0.0, -1.0, 1.0]);
    let steps = (1.0 / params.dt_s as f64).round() as usize;
    let dt = params.dt_s as f64;

    let mut g = c.benchmark_group("twin: 1 s of simulated motion");
    g.sample_size(20);
    g.bench_function("baseline: arm controller only", |bench| {
        bench.iter(|| {
            let mut arm = Arm::ready(ArmConfig::default(), a);
            arm.start_move(Origin::Modbus, b).unwrap();
            for _ in 0..steps {
                black_box(arm.step(dt));
            }
        })
    });
    g.bench_function("arm + physics (2 pillows, clutter 2)", |bench| {
        bench.iter_batched(
            || {
                let mut arm = Arm::ready(ArmConfig::default(), a);
                arm.start_move(Origin::Modbus, b).unwrap();
                (arm, build_world(&site, params, &layout, 2, 4))
            },
            |(mut arm, mut world)| {
                for _ in 0..steps {
                    arm.step(dt);
                    black_box(world.step(&mut arm));
                }
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();

    // The expensive case: a pillow pinched and slid 12 cm while turning, the other pillow and
    // the clutter awake around it. Reported per simulated second (the move's simulated length
    // is printed once).
    use pillow_protocol::geometry::BedPose;
    use pillow_protocol::sim::PillowKind;
    use pillow_sim::experiments::Bench;
    let start = BedPose::new(0.28, -0.06, 0.3);
    let target = BedPose::new(0.27, 0.06, -0.3);
    let mut probe = Bench::new(&site, params, start, &PillowKind::paper_orange());
    let t0 = probe.world.time_s();
    probe.naive_move(target, [0.0, 0.0]).unwrap();
    let sim_s = probe.world.time_s() - t0;
    eprintln!("a naive Pillow Move spans {sim_s:.2} s of simulated time");
    let mut g = c.benchmark_group("twin: naive Pillow Move");
    g.sample_size(20);
    g.bench_function(format!("whole move ({sim_s:.2} simulated s)"), |bench| {
        bench.iter_batched(
            || Bench::new(&site, params, start, &PillowKind::paper_orange()),
            |mut b| b.naive_move(target, [0.0, 0.0]).unwrap(),
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();

    let mut camera = CameraTwin::new(true_mount(&site, Some(1), 0.008, 1f64.to_radians()), 1);
    let mut g = c.benchmark_group("twin: one 1280x720 RGB-D capture");
    g.sample_size(30);
    let meshes = scene_meshes(&world, &site, &Joints::RESTING, 1.0);
    g.bench_function("baseline: render without the sensor model", |bench| {
        bench.iter(|| black_box(camera.render_ideal(&meshes)))
    });
    g.bench_function("mesh build + render with the sensor model", |bench| {
        bench.iter(|| {
            let meshes = scene_meshes(&world, &site, &Joints::RESTING, 1.0);
            black_box(camera.render(&meshes).depth_mm.len())
        })
    });
    g.finish();
}

criterion_group!(twin, benches);
criterion_main!(twin);
