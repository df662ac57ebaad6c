//! Plans and their checks on the paper's site (regions on a 2.5 cm grid to keep debug tests
//! fast).

use super::*;
use crate::safety::{check_action, check_plan, check_segment};
use niryo_one::kinematics::ik_top_down;
use pillow_protocol::geometry::{PillowSize, PointInRobot3, wrap_half_turn_rad};
use pillow_protocol::host_to_edge::PillowRef;
use pillow_protocol::site::Site;
use proptest::prelude::*;
use std::sync::OnceLock;

pub(crate) fn workspace() -> &'static Workspace {
    static WS: OnceLock<Workspace> = OnceLock::new();
    WS.get_or_init(|| {
        let site = Site::paper_default();
        let regions = EdgeRegions::compute(&site.bed, Tool::Gripper1, 0.065, 0.025).unwrap();
        Workspace::new(
            site.bed,
            Tool::Gripper1,
            regions,
            MacroParams::default(),
            SafetyParams::default(),
        )
        .unwrap()
    })
}

fn orange() -> PillowSize {
    PillowSize {
        length_m: 0.20,
        width_m: 0.13,
        height_m: 0.065,
    }
}

fn pillow_move(from: BedPose, to: BedPose) -> PillowMove {
    PillowMove {
        pillow: PillowRef {
            id: 0,
            pose: from,
            size: orange(),
        },
        target: to,
        grasp_offset_m: [0.0, 0.0],
        via: None,
        speed_percent: 40,
    }
}

/// The finger yaw (the tool's y axis in the x-y plane) at joints `q`.
fn finger_yaw(q: &Joints) -> f64 {
    let y = forward(q).rotation * Vector3::y();
    y.y.atan2(y.x)
}

fn moves(plan: &Plan) -> Vec<(&str, Joints, Clearance)> {
    plan.steps
        .iter()
        .filter_map(|s| match &s.kind {
            StepKind::Move { target, clearance } => Some((s.what.as_str(), *target, *clearance)),
            StepKind::Gripper(_) => None,
        })
        .collect()
}

fn grippers(plan: &Plan) -> Vec<GripperAction> {
    plan.steps
        .iter()
        .filter_map(|s| match &s.kind {
            StepKind::Gripper(g) => Some(*g),
            StepKind::Move { .. } => None,
        })
        .collect()
}

#[test]
fn park_is_out_of_the_cameras_view_of_the_bed() {
    let ws = workspace();
    let site = Site::paper_default();
    let c = site.camera_mount;
    let camera = Vector3::new(c.x_m, c.y_m, c.z_m);
    assert!(ws.limits.contains(&PARK));
    // Points along the arm (link origins and between them, and the grasp point), inflated by
    // 4 cm for the arm's thickness, must not lie between the camera and the bed.
    let frames = niryo_one::kinematics::forward_all(&PARK);
    let mut points = Vec::new();
    let mut previous = frames[1].translation.vector;
    let grasp = ws.grasp_point(&PARK).coords;
    for p in frames.iter().skip(2).map(|f| f.translation.vector).chain([grasp]) {
        for k in 0..=4 {
            points.push(previous + (p - previous) * (k as f64 / 4.0));
        }
        previous = p;
    }
    let bed = &site.bed;
    for p in points {
        if p.z >= camera.z || p.x.hypot(p.y) < 0.06 && p.z < 0.25 {
            continue; // above the camera: no line of sight passes; the fixed base: not ours
        }
        let t = (camera.z - bed.top_z_m) / (camera.z - p.z);
        let q = camera + (p - camera) * t;
        let dx = (q.x - bed.centre_x_m).abs() - bed.width_m / 2.0;
        let dy = (q.y - bed.centre_y_m).abs() - bed.length_m / 2.0;
        let outside = dx.max(0.0).hypot(dy.max(0.0));
        assert!(outside / t > 0.04 + 0.02, "{p:?} is within the view of the bed");
    }
    assert!(ws.grasp_point(&PARK).z > 0.5);
}

#[test]
fn pillow_move_slides_at_constant_height_turning_by_the_change() {
    let ws = workspace();
    let from = BedPose::new(0.30, -0.06, 0.3);
    let to = BedPose::new(0.28, 0.08, -0.3);
    let m = pillow_move(from, to);
    check_action(&Action::PillowMove(m), ws).unwrap();
    let plan = plan(&Action::PillowMove(m), PARK, ws).unwrap();
    let report = check_plan(&plan, ws).unwrap();
    assert!(report.samples > 50);
    assert_eq!(
        grippers(&plan),
        vec![GripperAction::Open, GripperAction::Close, GripperAction::Open]
    );
    assert_eq!(
        plan.steps.first().unwrap().kind,
        StepKind::Gripper(GripperAction::Open)
    );
    assert_eq!(plan.end(), PARK);
    assert_eq!(plan.speed_percent, 40);
    let z_grasp = ws.bed.top_z_m + 0.065 - 0.015;
    let all = moves(&plan);
    let descend = all.iter().position(|(w, ..)| w.starts_with("descend")).unwrap();
    let hover = all[descend - 1].1;
    let hover_point = ws.grasp_point(&hover);
    assert!((hover_point.z - (z_grasp + 0.05)).abs() < 1e-6);
    assert!((hover_point.x - 0.30).abs() < 1e-6 && (hover_point.y + 0.06).abs() < 1e-6);
    let yaw0 = finger_yaw(&all[descend].1);
    // fingers close across the pillow
    assert!(wrap_half_turn_rad(yaw0 - (from.theta_rad + FRAC_PI_2)).abs() < 1e-6);
    let slides: Vec<_> = all.iter().filter(|(w, ..)| w.starts_with("slide")).collect();
    assert!(slides.len() >= 7, "{} waypoints", slides.len());
    let mut previous = all[descend].1;
    for (k, (_, q, clearance)) in slides.iter().enumerate() {
        assert_eq!(*clearance, Clearance::Grasp);
        let p = ws.grasp_point(q);
        assert!((p.z - z_grasp).abs() < 1e-6, "slide {k} at z = {}", p.z);
        assert!(previous.max_abs_difference_rad(q) <= 0.6);
        previous = *q;
    }
    let last = slides.last().unwrap().1;
    let end = ws.grasp_point(&last);
    assert!((end.x - 0.28).abs() < 1e-6 && (end.y - 0.08).abs() < 1e-6);
    // turned by the shorter change, -0.6 rad (modulo a half turn: the gripper is symmetric)
    let turned = wrap_half_turn_rad(finger_yaw(&last) - yaw0);
    assert!((turned - (-0.6)).abs() < 1e-6, "turned {turned}");
    // the lift goes straight up
    let lift = all.iter().find(|(w, ..)| *w == "lift").unwrap().1;
    let lp = ws.grasp_point(&lift);
    assert!((lp.z - (z_grasp + 0.05)).abs() < 1e-6 && (lp.x - 0.28).abs() < 1e-6);
}

#[test]
fn grasp_offset_and_via_are_followed() {
    let ws = workspace();
    let from = BedPose::new(0.30, 0.0, 0.0);
    let via = BedPose::new(0.28, 0.12, 0.5);
    let to = BedPose::new(0.26, 0.10, 0.4);
    let m = PillowMove {
        grasp_offset_m: [0.03, -0.02],
        via: Some(via),
        ..pillow_move(from, to)
    };
    check_action(&Action::PillowMove(m), ws).unwrap();
    let plan = plan(&Action::PillowMove(m), PARK, ws).unwrap();
    check_plan(&plan, ws).unwrap();
    let all = moves(&plan);
    let descend = all.iter().find(|(w, ..)| w.starts_with("descend")).unwrap().1;
    let p = ws.grasp_point(&descend);
    assert!((p.x - 0.33).abs() < 1e-6 && (p.y + 0.02).abs() < 1e-6, "{p:?}");
    // the last waypoint of the via leg puts the offset grasp point where the via pose has it
    let via_end = all
        .iter()
        .rfind(|(w, ..)| w.starts_with("slide to the via"))
        .unwrap()
        .1;
    let (s, c) = 0.5f64.sin_cos();
    let expected = (0.28 + c * 0.03 + s * 0.02, 0.12 + s * 0.03 - c * 0.02);
    let p = ws.grasp_point(&via_end);
    assert!(
        (p.x - expected.0).abs() < 1e-6 && (p.y - expected.1).abs() < 1e-6,
        "{p:?}"
    );
    assert!(all.iter().any(|(w, ..)| w.starts_with("slide to the target")));
}

#[test]
fn turns_through_the_wrap_stay_continuous_and_inside_joint_limits() {
    let ws = workspace();
    // a change across ±π/2: the turn chosen (shorter, or longer where joint 6 needs it) ends
    // at the target's angle modulo π, and joint 6 turns smoothly, never wrapping mid-slide
    let from = BedPose::new(0.28, 0.0, 1.2);
    let to = BedPose::new(0.28, 0.0, -1.2); // shorter change: +0.74 rad through ±π/2
    let m = pillow_move(from, to);
    let plan = plan(&Action::PillowMove(m), PARK, ws).unwrap();
    check_plan(&plan, ws).unwrap();
    for q in plan.waypoints() {
        assert!(ws.limits.contains(&q));
    }
    let all = moves(&plan);
    let slides: Vec<_> = all.iter().filter(|(w, ..)| w.starts_with("slide")).collect();
    let first = all.iter().find(|(w, ..)| w.starts_with("descend")).unwrap().1;
    let last = slides.last().unwrap().1;
    let turned = wrap_half_turn_rad(finger_yaw(&last) - finger_yaw(&first));
    let short = half_turn_difference_rad(1.2, -1.2);
    assert!((wrap_half_turn_rad(turned - short)).abs() < 1e-6);
    // joint 6 moved continuously: the summed steps equal its total change
    let mut total = 0.0;
    let mut previous = first;
    for (_, q, _) in &slides {
        total += q.0[5] - previous.0[5];
        previous = *q;
    }
    assert!(total.abs() < PI + 0.3, "joint 6 turned {total}");
}

/// On the robot's axis: a point in the middle of R_A's band beyond R_P, and a target well
/// inside R_P.
fn drag_case() -> (BedPose, BedPose) {
    let ws = workspace();
    let xs: Vec<f64> = (0..100).map(|k| 0.12 + k as f64 * 0.005).collect();
    let band: Vec<f64> = xs
        .iter()
        .copied()
        .filter(|x| ws.regions.in_accessible(*x, 0.0) && !ws.regions.in_placeable(*x, 0.0))
        .collect();
    let last_p = xs
        .iter()
        .copied()
        .filter(|x| ws.regions.in_placeable(*x, 0.0))
        .fold(0.0, f64::max);
    let from = (band.first().unwrap() + band.last().unwrap()) / 2.0;
    (
        BedPose::new(from, 0.0, FRAC_PI_2),
        BedPose::new(last_p - 0.05, 0.0, FRAC_PI_2),
    )
}

/// The Pillow Drag of [`drag_case`] with its grasp moved `shift_m` along the edge, checked and
/// planned from the park pose (the plan checked too).
fn checked_drag(shift_m: f64) -> (BedPose, BedPose, PillowDrag, Plan) {
    let ws = workspace();
    let (from, to) = drag_case();
    let d = PillowDrag {
        pillow: PillowRef {
            id: 1,
            pose: from,
            size: orange(),
        },
        target: to,
        grasp_shift_m: shift_m,
        speed_percent: 30,
    };
    check_action(&Action::PillowDrag(d), ws).unwrap();
    let plan = plan(&Action::PillowDrag(d), PARK, ws).unwrap();
    check_plan(&plan, ws).unwrap();
    (from, to, d, plan)
}

#[test]
fn pillow_drag_grasps_the_near_side_and_pulls_at_constant_height() {
    let ws = workspace();
    let (from, to, _, plan) = checked_drag(0.0);
    assert_eq!(
        grippers(&plan),
        vec![GripperAction::Open, GripperAction::Close, GripperAction::Open]
    );
    assert_eq!(plan.end(), PARK);
    let all = moves(&plan);
    let grasp = all.iter().find(|(w, ..)| w.starts_with("reach")).unwrap().1;
    let g = ws.grasp_point(&grasp);
    // the near edge is the half-width (6.5 cm) from the centre; 1.25 cm inside it
    assert!((g.x - (from.x_m - 0.065 + 0.0125)).abs() < 1e-6, "{g:?}");
    let z = ws.bed.top_z_m + 0.065 / 2.0;
    assert!((g.z - z).abs() < 1e-6);
    // the gripper points away from the robot, not down
    let approach = forward(&grasp).rotation * Vector3::x();
    assert!(approach.x > 0.3 && approach.z > -0.93, "{approach:?}");
    let pulls: Vec<_> = all.iter().filter(|(w, ..)| w.starts_with("pull")).collect();
    // cut into steps of at most 2 cm
    let steps = ((from.x_m - to.x_m) / MacroParams::default().slide_step_m).ceil() as usize;
    assert!(
        steps >= 3 && pulls.len() >= steps,
        "{} pulls for {steps} steps",
        pulls.len()
    );
    let rotation0 = forward(&grasp).rotation;
    for (_, q, clearance) in &pulls {
        assert_eq!(*clearance, Clearance::Grasp);
        assert!((ws.grasp_point(q).z - z).abs() < 1e-6);
        assert!(forward(q).rotation.angle_to(&rotation0) < 1e-6);
    }
    let end = ws.grasp_point(&pulls.last().unwrap().1);
    assert!((end.x - (g.x - (from.x_m - to.x_m))).abs() < 1e-6);
}

#[test]
fn a_drag_moved_along_its_edge_grasps_there_and_one_off_the_edge_is_refused() {
    let ws = workspace();
    let (from, to, d, plan) = checked_drag(0.04);
    let all = moves(&plan);
    let g = ws.grasp_point(&all.iter().find(|(w, ..)| w.starts_with("reach")).unwrap().1);
    // the near (long) side faces the base square: anticlockwise along it is towards -y
    assert!((g.x - (from.x_m - 0.065 + 0.0125)).abs() < 1e-6, "{g:?}");
    assert!((g.y + 0.04).abs() < 1e-6, "{g:?}");
    // the pull keeps the grasp's offset
    let end = ws.grasp_point(&all.iter().rfind(|(w, ..)| w.starts_with("pull")).unwrap().1);
    assert!((end.y - (g.y + to.y_m - from.y_m)).abs() < 1e-6, "{end:?}");
    for bad in [0.11, -0.2, f64::NAN, f64::INFINITY] {
        let e = check_action(
            &Action::PillowDrag(PillowDrag {
                grasp_shift_m: bad,
                ..d
            }),
            ws,
        )
        .unwrap_err();
        assert!(matches!(e, RejectReason::Invalid(_)), "{bad}: {e:?}");
    }
}

#[test]
fn point_move_and_park_and_recovery() {
    let ws = workspace();
    let marker = PointInRobot3 {
        x_m: 0.30,
        y_m: -0.10,
        z_m: 0.05,
    };
    let action = Action::PointMove(PointMove {
        marker_in_robot: marker,
        speed_percent: 20,
    });
    check_action(&action, ws).unwrap();
    let plan_p = plan(&action, PARK, ws).unwrap();
    check_plan(&plan_p, ws).unwrap();
    // the marker (not the grasp point) is at the point, its face (tool +z) within 60° of the
    // direction to the base (as near as the wrist allows)
    let p = niryo_one::tool::calibration_marker_in_robot(&plan_p.end());
    assert!((p - Point3::new(0.30, -0.10, 0.05)).norm() < 1e-6, "{p:?}");
    let z = niryo_one::kinematics::forward(&plan_p.end()).rotation * nalgebra::Vector3::z();
    assert!(
        z.x * -0.30 + z.y * 0.10 > 0.5 * 0.30f64.hypot(0.10),
        "marker faces {z:?}"
    );
    // park from there, and from far away
    let park = plan(&Action::Park, plan_p.end(), ws).unwrap();
    check_plan(&park, ws).unwrap();
    assert_eq!(park.end(), PARK);
    assert_eq!(park.speed_percent, ws.safety.speed_cap_percent);
    let far = Joints([-2.5, 0.62, 0.85, 0.0, -0.2, 0.0]);
    check_plan(&plan(&Action::Park, far, ws).unwrap(), ws).unwrap();
    // recovery from the grasp height: release, lift straight up first, then park
    let m = pillow_move(BedPose::new(0.30, 0.0, 0.0), BedPose::new(0.30, 0.1, 0.0));
    let move_plan = plan(&Action::PillowMove(m), PARK, ws).unwrap();
    let low = moves(&move_plan)
        .into_iter()
        .find(|(w, ..)| w.starts_with("slide"))
        .unwrap()
        .1;
    let recovery = plan_recovery(low, ws).unwrap();
    check_plan(&recovery, ws).unwrap();
    assert_eq!(recovery.steps[0].kind, StepKind::Gripper(GripperAction::Open));
    let lift = moves(&recovery)[0].1;
    let (a, b) = (ws.grasp_point(&low), ws.grasp_point(&lift));
    // up to the clearance plus Δ above the bed top
    assert!(
        (a.x - b.x).abs() < 1e-6 && b.z >= ws.bed.top_z_m + 0.07,
        "{a:?} -> {b:?}"
    );
    assert_eq!(recovery.end(), PARK);
    assert!(plan(&Action::Stop, PARK, ws).is_err());
}

#[test]
fn plan_checks_name_the_violated_constraint() {
    let ws = workspace();
    let m = pillow_move(BedPose::new(0.30, -0.06, 0.3), BedPose::new(0.28, 0.08, -0.3));
    let good = plan(&Action::PillowMove(m), PARK, ws).unwrap();
    // a waypoint beyond a joint limit
    let mut bad = good.clone();
    if let Some(StepKind::Move { target, .. }) = bad.steps.get_mut(1).map(|s| &mut s.kind) {
        target.0[1] = -1.6;
    }
    let err = check_plan(&bad, ws).unwrap_err();
    assert!(
        matches!(&err, RejectReason::Kinematics(s) if s.contains("joint 2") && s.contains("step 2")),
        "{err:?}"
    );
    // a travel move that would take the gripper to 5 mm above the bed
    let low_point = Point3::new(0.30, 0.0, ws.bed.top_z_m + 0.005);
    let low = ik_top_down(&low_point, 0.0, Tool::Gripper1, &PARK).unwrap();
    let err = check_segment(&PARK, &low, Clearance::Travel, ws).unwrap_err();
    assert!(
        matches!(err, RejectReason::BedClearance { min_z_m, .. } if (min_z_m - (ws.bed.top_z_m + 0.02)).abs() < 1e-9),
        "{err:?}"
    );
    // at the grasp it may go lower, but not below the floor
    let ok_point = Point3::new(0.30, 0.0, ws.bed.top_z_m + 0.015);
    let above = ik_top_down(&Point3::new(0.30, 0.0, 0.1), 0.0, Tool::Gripper1, &PARK).unwrap();
    let grasp = ik_top_down(&ok_point, 0.0, Tool::Gripper1, &above).unwrap();
    check_segment(&above, &grasp, Clearance::Grasp, ws).unwrap();
    assert!(check_segment(&above, &grasp, Clearance::Travel, ws).is_err());
    assert!(check_segment(&above, &low, Clearance::Grasp, ws).is_err());
    // the sampling is at most 1 cm apart along the tool's travel
    let (_, travel, samples) = check_segment(&PARK, &above, Clearance::Travel, ws).unwrap();
    assert!(
        samples as f64 >= travel / 0.01,
        "{samples} samples over {travel} m"
    );
    // the speed is checked again on the plan
    let fast = Plan {
        speed_percent: 90,
        ..good
    };
    assert!(matches!(
        check_plan(&fast, ws),
        Err(RejectReason::SpeedCap {
            requested: 90,
            cap: 50
        })
    ));
}

#[test]
fn commands_outside_regions_or_nonsense_are_rejected_by_name() {
    let ws = workspace();
    let inside = BedPose::new(0.30, 0.0, 0.0);
    let far = BedPose::new(0.60, 0.33, 0.0);
    let outside = |r: Result<(), RejectReason>, name: &str, region: &str| match r {
        Err(RejectReason::OutsideRegion {
            what, region: got, ..
        }) => {
            assert_eq!(what, name);
            assert!(got.starts_with(region), "{got}");
        }
        other => panic!("expected {name} outside {region}, got {other:?}"),
    };
    outside(
        check_action(&Action::PillowMove(pillow_move(inside, far)), ws),
        "target",
        "R_P",
    );
    outside(
        check_action(&Action::PillowMove(pillow_move(far, inside)), ws),
        "pillow centre",
        "R_P",
    );
    let via = PillowMove {
        via: Some(far),
        ..pillow_move(inside, inside)
    };
    outside(check_action(&Action::PillowMove(via), ws), "via", "R_P");
    let drag = |from: BedPose, to: BedPose| {
        Action::PillowDrag(PillowDrag {
            pillow: PillowRef {
                id: 0,
                pose: from,
                size: orange(),
            },
            target: to,
            grasp_shift_m: 0.0,
            speed_percent: 30,
        })
    };
    outside(check_action(&drag(far, inside), ws), "pillow centre", "R_A");
    let (from, to) = drag_case();
    outside(check_action(&drag(from, far), ws), "target", "R_P");
    // a "drag" that pushes away from the robot
    let err = check_action(&drag(from, BedPose::new(0.30, 0.0, 0.0)), ws);
    assert!(err.is_ok() || matches!(err, Err(RejectReason::Invalid(_))));
    let away = check_action(
        &drag(BedPose::new(0.26, 0.0, 0.0), BedPose::new(0.30, 0.0, 0.0)),
        ws,
    );
    assert!(matches!(away, Err(RejectReason::Invalid(s)) if s.contains("towards the robot")));
    check_action(&drag(from, to), ws).unwrap();
    // speed, NaN, impossible sizes and offsets
    let fast = PillowMove {
        speed_percent: 51,
        ..pillow_move(inside, inside)
    };
    assert!(matches!(
        check_action(&Action::PillowMove(fast), ws),
        Err(RejectReason::SpeedCap {
            requested: 51,
            cap: 50
        })
    ));
    let nan = pillow_move(BedPose::new(f64::NAN, 0.0, 0.0), inside);
    assert!(matches!(
        check_action(&Action::PillowMove(nan), ws),
        Err(RejectReason::Invalid(_))
    ));
    let mut flat = pillow_move(inside, inside);
    flat.pillow.size.height_m = -0.01;
    assert!(matches!(
        check_action(&Action::PillowMove(flat), ws),
        Err(RejectReason::Invalid(_))
    ));
    let off = PillowMove {
        grasp_offset_m: [0.2, 0.0],
        ..pillow_move(inside, inside)
    };
    assert!(
        matches!(check_action(&Action::PillowMove(off), ws), Err(RejectReason::Invalid(s)) if s.contains("grasp_offset_m"))
    );
    // point moves: on the bed, above the clearance
    let point = |x_m, y_m, z_m| {
        Action::PointMove(PointMove {
            marker_in_robot: PointInRobot3 { x_m, y_m, z_m },
            speed_percent: 20,
        })
    };
    outside(check_action(&point(0.0, 0.0, 0.1), ws), "marker point", "the bed");
    assert!(matches!(
        check_action(&point(0.3, 0.0, -0.01), ws),
        Err(RejectReason::BedClearance { .. })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x3ac_c5eed),
        ..ProptestConfig::default()
    })]

    /// Any Pillow Move between two poses in R_P is either planned (and then passes every check,
    /// slides at one height and ends parked) or refused with a kinematic reason, never a panic.
    #[test]
    fn pillow_moves_inside_placeable_plan_or_refuse_by_name(
        x0 in 0.15f64..0.40, y0 in -0.30f64..0.30, a0 in -1.5f64..1.5,
        x1 in 0.15f64..0.40, y1 in -0.30f64..0.30, a1 in -1.5f64..1.5,
    ) {
        let ws = workspace();
        let m = pillow_move(BedPose::new(x0, y0, a0), BedPose::new(x1, y1, a1));
        prop_assume!(check_action(&Action::PillowMove(m), ws).is_ok());
        match plan(&Action::PillowMove(m), PARK, ws) {
            Ok(p) => {
                check_plan(&p, ws).unwrap();
                prop_assert_eq!(p.end(), PARK);
                let z = ws.bed.top_z_m + 0.05;
                for (w, q, _) in moves(&p) {
                    if w.starts_with("slide") {
                        prop_assert!((ws.grasp_point(&q).z - z).abs() < 1e-6);
                    }
                }
            }
            Err(RejectReason::Kinematics(_)) => {}
            Err(other) => prop_assert!(false, "{other:?}"),
        }
    }
}

#[test]
fn off_centre_move_of_a_pillow_beyond_rp_needs_its_grasp_point_in_rp() {
    let ws = workspace();
    // on the robot's axis, just beyond R_P, lying along x: grasp 6 cm nearer the robot
    let mut x = 0.30;
    while ws.regions.in_placeable(x, 0.0) {
        x += 0.005;
    }
    let start = BedPose::new(x + 0.02, 0.0, 0.0);
    assert!(ws.regions.in_accessible(start.x_m, 0.0) && !ws.regions.in_placeable(start.x_m, 0.0));
    let centred = pillow_move(start, BedPose::new(0.28, 0.05, 0.3));
    let e = check_action(&Action::PillowMove(centred), ws).unwrap_err();
    assert!(
        matches!(&e, RejectReason::OutsideRegion { what, .. } if what == "pillow centre"),
        "{e:?}"
    );
    let off = PillowMove {
        grasp_offset_m: [-0.06, 0.0],
        ..centred
    };
    check_action(&Action::PillowMove(off), ws).unwrap();
    let p = plan(&Action::PillowMove(off), PARK, ws).unwrap();
    check_plan(&p, ws).unwrap();
    // grasping the far half instead puts the grasp point outside R_P
    let far = PillowMove {
        grasp_offset_m: [0.06, 0.0],
        ..centred
    };
    let e = check_action(&Action::PillowMove(far), ws).unwrap_err();
    assert!(
        matches!(&e, RejectReason::OutsideRegion { what, .. } if what == "grasp point"),
        "{e:?}"
    );
}
