//! A Pillow Move and a Pillow Drag through the whole edge (Zenoh command → plan → Modbus) on
//! the twin's physics, judged by the twin's ground truth with the paper's ε = (3.7 cm, 15°).

use crate::host::*;
use crate::support::*;
use edge_controller::macros::PARK;
use edge_controller::regions::EdgeRegions;
use niryo_one::tool::Tool;
use pillow_protocol::edge_to_host::CommandState;
use pillow_protocol::geometry::{BedPose, PillowSize, Tolerance};
use pillow_protocol::host_to_edge::{Action, PillowDrag, PillowMove, PillowRef};
use pillow_protocol::site::Site;
use pillow_sim::arm::{Arm, ArmConfig};
use std::time::Duration;

fn orange(pose: BedPose) -> PillowRef {
    PillowRef {
        id: 0,
        pose,
        size: PillowSize {
            length_m: 0.20,
            width_m: 0.13,
            height_m: 0.065,
        },
    }
}

fn progress_is_in_order(states: &[CommandState]) {
    let steps: Vec<(u16, u16)> = states
        .iter()
        .filter_map(|s| match s {
            CommandState::Progress { step, of, .. } => Some((*step, *of)),
            _ => None,
        })
        .collect();
    assert!(!steps.is_empty());
    let of = steps[0].1;
    assert_eq!(steps, (1..=of).map(|k| (k, of)).collect::<Vec<_>>());
    assert_eq!(states.first(), Some(&CommandState::Accepted));
    assert_eq!(states.last(), Some(&CommandState::Done));
}

async fn run(start: BedPose, action: impl FnOnce(BedPose) -> Action, target: BedPose) {
    let r = robot_with(false, Arm::ready(ArmConfig::default(), PARK), &[start]).await;
    let truth = r.truth()[0].pose;
    assert!(truth.distance_m(&start) < 0.005);
    let edge = edge(&r, 1000).await;
    let mut h = Host::join(&edge, "host", Token::Named).await;
    h.claim().await;
    let (beats, _) = h.heartbeat(Duration::from_millis(50));
    tokio::time::sleep(Duration::from_millis(150)).await;
    // the host's estimate is the true pose, as a perfect camera would give
    let seq = h.send(action(truth)).await;
    let state = h.outcome(seq, 120).await;
    assert_eq!(state, CommandState::Done, "{:?}", h.states(seq));
    progress_is_in_order(&h.states(seq));
    // let the pillow settle, then judge it
    tokio::time::sleep(Duration::from_millis(300)).await;
    r.twin.advance(1.0);
    let end = r.truth()[0].pose;
    let (d, a) = (end.distance_m(&target), end.angle_error_rad(&target).to_degrees());
    eprintln!("start {start:?} target {target:?} end {end:?}: {d:.4} m, {a:.2}°");
    assert!(
        Tolerance::default().accepts(&end, &target),
        "ended {end:?}: {d:.3} m and {a:.1}° from the target"
    );
    assert!(end.distance_m(&start) > 0.09, "the pillow hardly moved");
    assert!(
        r.joints().max_abs_difference_rad(&PARK) < 0.002,
        "the macro ends parked"
    );
    beats.abort();
    edge.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn pillow_move_on_the_twin_lands_within_epsilon() {
    let _serial = serial();
    // 14 cm and 34° (0.6 rad)
    let start = BedPose::new(0.30, -0.06, 0.3);
    let target = BedPose::new(0.28, 0.08, -0.3);
    run(
        start,
        |truth| {
            Action::PillowMove(PillowMove {
                pillow: orange(truth),
                target,
                grasp_offset_m: [0.0, 0.0],
                via: None,
                speed_percent: 50,
            })
        },
        target,
    )
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn pillow_drag_on_the_twin_lands_within_epsilon() {
    let _serial = serial();
    // a pillow in R_A beyond R_P, on the robot's axis, pulled 14 cm into R_P
    let site = Site::paper_default();
    let regions = EdgeRegions::compute(&site.bed, Tool::Gripper1, 0.065, 0.02).unwrap();
    let start = BedPose::new(0.49, 0.0, std::f64::consts::FRAC_PI_2);
    assert!(regions.in_accessible(0.49, 0.0) && !regions.in_placeable(0.49, 0.0));
    let target = BedPose::new(0.35, 0.0, std::f64::consts::FRAC_PI_2);
    assert!(regions.in_placeable(0.35, 0.0));
    run(
        start,
        |truth| {
            Action::PillowDrag(PillowDrag {
                pillow: orange(truth),
                target,
                grasp_shift_m: 0.0,
                speed_percent: 40,
            })
        },
        target,
    )
    .await;
}

/// Pulls each start radially into R_P, 3 cm inside its boundary (as the host's `drag_target`).
fn radial_target(pose: &BedPose, regions: &EdgeRegions) -> Option<BedPose> {
    let r0 = pose.x_m.hypot(pose.y_m);
    let (ux, uy) = (pose.x_m / r0, pose.y_m / r0);
    let mut r = r0;
    while r > 0.05 {
        if regions.in_placeable(ux * r, uy * r) {
            let t = r - 0.03;
            return regions
                .in_placeable(ux * t, uy * t)
                .then(|| BedPose::new(ux * t, uy * t, pose.theta_rad));
        }
        r -= 0.005;
    }
    None
}

/// The edge's workspace on the paper's site, its regions on a 1 cm grid.
fn fine_workspace(site: &Site) -> edge_controller::macros::Workspace {
    use edge_controller::macros::{MacroParams, Workspace};
    use edge_controller::safety::SafetyParams;
    let regions = EdgeRegions::compute(&site.bed, Tool::Gripper1, 0.065, 0.01).unwrap();
    Workspace::new(
        site.bed,
        Tool::Gripper1,
        regions,
        MacroParams::default(),
        SafetyParams::default(),
    )
    .unwrap()
}

/// The twin's arm and physics in-process (no servers): one orange pillow at `start`, the arm
/// parked.
fn twin_bench(site: &Site, start: BedPose) -> pillow_sim::experiments::Bench {
    use pillow_protocol::sim::PillowKind;
    use pillow_sim::params::PhysicsParams;
    let mut bench = pillow_sim::experiments::Bench::new(
        site,
        PhysicsParams::default(),
        start,
        &PillowKind::paper_orange(),
    );
    bench.arm = Arm::ready(ArmConfig::default(), PARK);
    bench
}

/// Plans `action` from the park pose, executes it step by step on `bench`, lets the world
/// settle and returns the pillow's pose.
fn run_on_twin(
    bench: &mut pillow_sim::experiments::Bench,
    action: &Action,
    ws: &edge_controller::macros::Workspace,
) -> BedPose {
    use edge_controller::driver::GripperAction;
    use edge_controller::macros::{StepKind, plan};
    let p = plan(action, PARK, ws).unwrap_or_else(|e| panic!("{action:?}: {e:?}"));
    for step in &p.steps {
        match &step.kind {
            StepKind::Move { target, .. } => bench.go_to(*target),
            StepKind::Gripper(g) => bench.gripper(matches!(g, GripperAction::Close)),
        }
        .unwrap_or_else(|e| panic!("{action:?} at {}: {e}", step.what));
    }
    bench.world.settle(3.0);
    bench.pose()
}

/// The edge's Pillow Drag plan for pillows all over R_A \ R_P, at orientations every 30°,
/// executed step by step on the twin's arm and physics in-process (no servers, so a sweep
/// stays fast): every one must end within ε of its target. Before the fix, pillows oblique to
/// the line from the base (e.g. 60° on the axis, 90° off it) got the fingers outside their
/// outline: 44 of these 72 drags closed on nothing.
/// `cargo test -p edge-controller --release --test tests drag_sweep -- --nocapture` prints each.
#[test]
fn drag_sweep_over_the_accessible_region_lands_within_epsilon() {
    let site = Site::paper_default();
    let ws = fine_workspace(&site);
    let mut misses = Vec::new();
    let mut total = 0;
    for y in [-0.30, -0.2, -0.1, 0.0, 0.1, 0.2, 0.30] {
        for x in [0.44, 0.50] {
            if !ws.regions.in_accessible(x, y) || ws.regions.in_placeable(x, y) {
                continue;
            }
            for a in [0.0f64, 30.0, 60.0, 90.0, 120.0, 150.0] {
                let start = BedPose::new(x, y, a.to_radians());
                let mut bench = twin_bench(&site, start);
                let truth = bench.pose();
                let target = radial_target(&truth, &ws.regions).expect("a target in R_P");
                let action = Action::PillowDrag(PillowDrag {
                    pillow: orange(truth),
                    target,
                    grasp_shift_m: 0.0,
                    speed_percent: 40,
                });
                let end = run_on_twin(&mut bench, &action, &ws);
                let ok = Tolerance::default().accepts(&end, &target);
                total += 1;
                eprintln!(
                    "{x:.2} {y:+.2} {a:5.0}°: {} moved {:.3} m; {:.3} m / {:.1}° from the target; {:?}",
                    if ok { "ok  " } else { "MISS" },
                    end.distance_m(&truth),
                    end.distance_m(&target),
                    end.angle_error_rad(&target).to_degrees(),
                    bench.events
                );
                if !ok {
                    misses.push((start, end, bench.events.clone()));
                }
            }
        }
    }
    assert!(total >= 60, "the sweep covers R_A \\ R_P ({total} starts)");
    assert!(
        misses.is_empty(),
        "{} of {total} drags missed: {misses:?}",
        misses.len()
    );
}

/// A pillow just beyond R_A with a short side towards the robot: R_A's rule grasps 5.25 cm in
/// from the centre, the drag along the line to the base grasps 8.75 cm in, within reach, so
/// the edge accepts it (`base_line_drag_test_point`) and, executed on the twin's arm and
/// physics, it lands within ε of its target; turned a quarter (a long side towards the robot,
/// R_A's own case) it is refused as outside R_A.
#[test]
fn a_pillow_beyond_r_a_with_a_short_side_to_the_robot_is_dragged_along_the_line() {
    use edge_controller::safety::check_action;
    use pillow_protocol::edge_to_host::RejectReason;

    let site = Site::paper_default();
    let ws = fine_workspace(&site);
    let mut tried = 0;
    for bearing in [-0.4f64, 0.0, 0.4] {
        let (ux, uy) = (bearing.cos(), bearing.sin());
        // 1.5 cm beyond the last centre in R_A along this line from the base
        let last = (30..80)
            .map(|k| k as f64 * 0.01)
            .filter(|r| ws.regions.in_accessible(ux * r, uy * r))
            .fold(0.0, f64::max);
        let r = last + 0.015;
        let (x, y) = (ux * r, uy * r);
        if !site.bed.contains(x + 0.1 * ux, y + 0.1 * uy, 0.0) {
            continue;
        }
        assert!(!ws.regions.in_accessible(x, y));
        let target = radial_target(&BedPose::new(x, y, bearing), &ws.regions).expect("a target in R_P");
        let turned = Action::PillowDrag(PillowDrag {
            pillow: orange(BedPose::new(x, y, bearing + std::f64::consts::FRAC_PI_2)),
            target,
            grasp_shift_m: 0.0,
            speed_percent: 40,
        });
        match check_action(&turned, &ws) {
            Err(RejectReason::OutsideRegion { what, .. }) => assert_eq!(what, "pillow centre"),
            other => panic!("a long side towards the robot at {r:.3} m: {other:?}"),
        }
        let start = BedPose::new(x, y, bearing);
        let mut bench = twin_bench(&site, start);
        let truth = bench.pose();
        let target = BedPose::new(target.x_m, target.y_m, truth.theta_rad);
        let action = Action::PillowDrag(PillowDrag {
            pillow: orange(truth),
            target,
            grasp_shift_m: 0.0,
            speed_percent: 40,
        });
        check_action(&action, &ws).unwrap_or_else(|e| panic!("{truth:?}: {e:?}"));
        let end = run_on_twin(&mut bench, &action, &ws);
        assert!(
            Tolerance::default().accepts(&end, &target),
            "{truth:?} → {end:?}, target {target:?}: {:?}",
            bench.events
        );
        tried += 1;
    }
    assert!(tried >= 2, "{tried} lines had room on the bed");
}

/// Pillows by the bed's far corners where four-pillow runs left them (held-out seeds 218 and
/// 342, seed 140), beyond the reach of the drag along the line from the base: the edge
/// refuses that drag as outside R_A, and accepts it with the line moved across itself towards
/// the nearer corner (`PillowDrag::grasp_shift_m`, the shift whose grasp lies nearest the
/// base, as the host picks it), whose grasp lies within R_A's rule. Executed on the twin's arm
/// and physics, each brings its pillow back within R_A, at least half the pull nearer the
/// base.
#[test]
fn a_pillow_by_a_far_corner_is_dragged_with_its_grasp_moved_towards_the_nearer_corner() {
    use edge_controller::safety::check_action;
    use niryo_one::regions::{
        DRAG_GRASP_OFFSET_M, base_line_drag_test_point, max_drag_grasp_shift_m, reaching_drag_shift_m,
    };
    use pillow_protocol::edge_to_host::RejectReason;

    let site = Site::paper_default();
    let ws = fine_workspace(&site);
    for (x, y, deg) in [
        (0.511, 0.259, 85.0f64),
        (0.521, -0.222, -78.0),
        (0.491, 0.257, -51.0),
    ] {
        let start = BedPose::new(x, y, deg.to_radians());
        let pillow = orange(start);
        let test_point = |shift: f64| {
            base_line_drag_test_point(
                [x, y],
                start.theta_rad,
                0.20,
                0.13,
                ws.macros.drag_edge_inset_m,
                DRAG_GRASP_OFFSET_M,
                shift,
            )
        };
        let in_reach = |[px, py]: [f64; 2]| ws.regions.in_accessible(px, py);
        let shift = reaching_drag_shift_m(test_point, in_reach, max_drag_grasp_shift_m(0.20, 0.13))
            .unwrap_or_else(|| panic!("{start:?}: no shift brings the grasp within reach"));
        let target = radial_target(&start, &ws.regions).expect("a target in R_P");
        let drag = |grasp_shift_m: f64| {
            Action::PillowDrag(PillowDrag {
                pillow,
                target,
                grasp_shift_m,
                speed_percent: 40,
            })
        };
        match check_action(&drag(0.0), &ws) {
            Err(RejectReason::OutsideRegion { what, .. }) => assert_eq!(what, "pillow centre"),
            other => panic!("{start:?} unshifted: {other:?}"),
        }
        check_action(&drag(shift), &ws).unwrap_or_else(|e| panic!("{start:?} shifted {shift}: {e:?}"));
        let mut bench = twin_bench(&site, start);
        let truth = bench.pose();
        let end = run_on_twin(&mut bench, &drag(shift), &ws);
        let pull = truth.x_m.hypot(truth.y_m) - target.x_m.hypot(target.y_m);
        let nearer = truth.x_m.hypot(truth.y_m) - end.x_m.hypot(end.y_m);
        assert!(
            ws.regions.in_accessible(end.x_m, end.y_m) && nearer >= pull / 2.0,
            "{truth:?} shifted {shift} → {end:?} ({nearer:.3} of {pull:.3} m nearer): {:?}",
            bench.events
        );
    }
}

/// The first drag of every pillow that starts in R_A \ R_P in the four-pillow bench's first
/// 12 scenarios (`pillowctl bench --pillows 4 --clutter 3`: toys, and blanket folds draped over
/// pillows' edges), from the pillow's true pose, on the twin's world for that scenario
/// in-process. Coming down 6 cm from the grasp point, the gripper met what lay in front of the
/// pillow on its way in: in seeds 2 and 5 it shoved a fold into the pillow, which moved
/// outward, and the fingers closed on nothing (seen in traced four-pillow runs: drag after
/// drag, each pushing the pillow 2-3 cm further out, until it was out of reach); in seed 0 the
/// edge found no path. Coming down 3 cm from it (the default), every one is planned and held.
/// `cargo test -p edge-controller --release --test tests first_drags -- --nocapture` prints
/// each.
#[test]
fn the_first_drags_of_cluttered_scenes_hold_their_pillow_where_the_gripper_comes_down_near() {
    use edge_controller::macros::plan;
    use pillow_protocol::sim::Scenario;
    use pillow_sim::params::PhysicsParams;
    use pillow_sim::world::GraspEvent;
    let site = Site::paper_default();
    let mut ws = fine_workspace(&site);
    let default_standoff = ws.macros.drag_standoff_m;
    let standoffs = [0.06, default_standoff];
    let mut twin_regions = std::collections::HashMap::new();
    let mut held = [0usize; 2];
    let mut total = 0;
    for seed in 0..12u64 {
        let scenario = Scenario::paper_protocol(seed, 4, 3);
        let layout = pillow_sim::scenario::plan(
            &scenario,
            &site,
            &mut pillow_sim::scenario::regions_cached(&site, &mut twin_regions),
        )
        .unwrap();
        for (i, start) in layout.starts.iter().enumerate() {
            if ws.regions.in_placeable(start.x_m, start.y_m)
                || !ws.regions.in_accessible(start.x_m, start.y_m)
            {
                continue;
            }
            total += 1;
            for (k, standoff) in standoffs.iter().enumerate() {
                ws.macros.drag_standoff_m = *standoff;
                let world =
                    pillow_sim::scenario::build_world(&site, PhysicsParams::default(), &layout, 3, seed);
                let mut bench = pillow_sim::experiments::Bench {
                    arm: Arm::ready(ArmConfig::default(), PARK),
                    world,
                    events: Vec::new(),
                };
                let truth = bench.world.truth()[i].pose;
                let target = radial_target(&truth, &ws.regions).expect("a target in R_P");
                let mut pillow = orange(truth);
                pillow.id = i as u32;
                let action = Action::PillowDrag(PillowDrag {
                    pillow,
                    target,
                    grasp_shift_m: 0.0,
                    speed_percent: 40,
                });
                let outcome = match plan(&action, PARK, &ws) {
                    Err(e) => format!("no plan ({e:?})"),
                    Ok(_) => {
                        run_on_twin(&mut bench, &action, &ws);
                        let h = bench.events.iter().any(
                            |e| matches!(e, GraspEvent::Pinched { pillow_id } if *pillow_id == i as u32),
                        );
                        held[k] += usize::from(h);
                        format!("{:?}", bench.events)
                    }
                };
                eprintln!("seed {seed} pillow {i}, standoff {standoff:.2} m: {outcome}");
            }
        }
    }
    eprintln!(
        "{total} first drags; held at 6 cm: {}; at the default: {}",
        held[0], held[1]
    );
    assert!(total >= 20, "{total} first drags");
    assert_eq!(held[1], total, "the default holds every one");
    assert!(
        held[0] < total,
        "6 cm: {} of {total} (the case this guards)",
        held[0]
    );
}

/// Seed 137 of the four-pillow set, replayed in-process on the twin's world for that scenario:
/// the commands the host sent before its drag of the pillow beyond R_P (a traced run), then
/// that drag. Earlier slides had left a blanket fold heaped against the middle of the pillow's
/// near side: grasping there, the gripper shoves the fold into the pillow and closes on nothing,
/// pushing it 2 cm further out (in the traced run, three drags in a row, until it left R_A);
/// moved 4 or 6 cm along the side (where the host's height map showed nothing raised:
/// `clutter::drag_landing`), the drag holds it and brings it within ε of its target.
/// `cargo test -p edge-controller --release --test tests heaped_fold -- --nocapture` prints each.
#[test]
fn a_drag_moved_along_its_side_clear_of_a_heaped_fold_holds_the_pillow_the_middle_does_not() {
    use edge_controller::macros::plan;
    use pillow_protocol::sim::Scenario;
    use pillow_sim::params::PhysicsParams;
    use pillow_sim::world::GraspEvent;
    let site = Site::paper_default();
    let ws = fine_workspace(&site);
    let seed = 137;
    let layout = pillow_sim::scenario::plan(
        &Scenario::paper_protocol(seed, 4, 3),
        &site,
        &mut pillow_sim::scenario::regions_cached(&site, &mut std::collections::HashMap::new()),
    )
    .unwrap();
    // kind, host id, [pose x, y, θ, length, width, height, target x, y, θ], grasp offset
    let before: [(&str, u32, [f64; 9], [f64; 2]); 4] = [
        (
            "D",
            1,
            [
                0.4910, -0.1723, 0.4424, 0.2020, 0.1332, 0.0758, 0.3095, -0.2226, 0.4424,
            ],
            [0.0000, 0.0000],
        ),
        (
            "M",
            1,
            [
                0.3127, -0.2205, 0.4424, 0.2019, 0.1294, 0.0761, 0.2648, -0.3112, -0.0269,
            ],
            [0.0000, 0.0000],
        ),
        (
            "M",
            0,
            [
                0.3965, -0.0218, 0.0768, 0.1948, 0.1278, 0.0661, 0.2875, -0.1362, 0.0012,
            ],
            [0.0000, 0.0000],
        ),
        (
            "M",
            2,
            [
                0.2879, 0.1579, -1.3648, 0.1987, 0.1280, 0.0664, 0.1867, 0.0664, -1.4780,
            ],
            [0.0000, 0.0000],
        ),
    ];
    let pillow = |id: u32, v: &[f64]| {
        let mut p = orange(BedPose::new(v[0], v[1], v[2]));
        p.id = id;
        p.size = PillowSize {
            length_m: v[3],
            width_m: v[4],
            height_m: v[5],
        };
        p
    };
    let drag = |shift: f64| {
        let v = [
            0.4666, 0.2447, 0.7266, 0.2011, 0.1310, 0.0761, 0.3737, 0.0751, 0.7266,
        ];
        PillowDrag {
            pillow: pillow(3, &v),
            target: BedPose::new(v[6], v[7], v[8]),
            grasp_shift_m: shift,
            speed_percent: 40,
        }
    };
    for shift in [0.0, 0.04, 0.06] {
        let mut bench = pillow_sim::experiments::Bench {
            arm: Arm::ready(ArmConfig::default(), PARK),
            world: pillow_sim::scenario::build_world(&site, PhysicsParams::default(), &layout, 3, seed),
            events: Vec::new(),
        };
        for (kind, id, v, offset) in &before {
            let target = BedPose::new(v[6], v[7], v[8]);
            let action = if *kind == "D" {
                Action::PillowDrag(PillowDrag {
                    pillow: pillow(*id, v),
                    target,
                    grasp_shift_m: 0.0,
                    speed_percent: 40,
                })
            } else {
                Action::PillowMove(PillowMove {
                    pillow: pillow(*id, v),
                    target,
                    grasp_offset_m: *offset,
                    via: None,
                    speed_percent: 40,
                })
            };
            plan(&action, PARK, &ws).unwrap();
            run_on_twin(&mut bench, &action, &ws);
        }
        // the pillow the drag is for: the twin's nearest to the host's estimate
        let d = drag(shift);
        let truth = bench.world.truth();
        let mine = truth
            .iter()
            .min_by(|a, b| {
                a.pose
                    .distance_m(&d.pillow.pose)
                    .total_cmp(&b.pose.distance_m(&d.pillow.pose))
            })
            .unwrap()
            .pillow_id;
        bench.events.clear();
        run_on_twin(&mut bench, &Action::PillowDrag(d), &ws);
        let held = bench
            .events
            .iter()
            .any(|e| matches!(e, GraspEvent::Pinched { pillow_id } if *pillow_id == mine));
        let end = bench.world.truth()[mine as usize].pose;
        let off = end.distance_m(&d.target);
        eprintln!(
            "shift {shift}: held {held}, {:.1} cm from the target ({:?})",
            100.0 * off,
            bench.events
        );
        if shift == 0.0 {
            assert!(
                !held && end.x_m.hypot(end.y_m) > d.pillow.pose.x_m.hypot(d.pillow.pose.y_m),
                "the middle's grasp held beside the heaped fold"
            );
        } else {
            assert!(held && off < 0.037, "moved {shift}: held {held}, {off:.3} m off");
        }
    }
}
