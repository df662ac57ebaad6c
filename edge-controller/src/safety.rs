//! Safety: the checks a command and its plan must pass before the first motion starts. The
//! edge never trusts the network, so everything a host sends is checked here again.
//!
//! - [`check_action`]: the command itself: finite numbers, a real pillow size, the speed cap,
//!   and the regions (a Pillow Move's pillow, via and target in R_P; a Pillow Drag's pillow in
//!   R_A, or its grasp along the line to the base, unmoved or moved across by the command's
//!   grasp shift, within R_A's rule ([`niryo_one::regions::base_line_drag_test_point`]), and
//!   its target in R_P with a margin,
//!   closer to the robot; a point move over the bed);
//! - [`check_plan`]: the planned joint waypoints: each inside the URDF joint limits, and the
//!   gripper (grasp point and tool flange) never below the bed surface plus the clearance
//!   along the joint-space interpolation, sampled every ≤ 1 cm of tool travel; only the
//!   segments at the grasp (descend, slide, pull, retreat) may go lower, down to a hard floor;
//! - [`check_ttl`]: the time-to-live, counted from arrival.
//!
//! Each rejection names the violated constraint ([`RejectReason`]). Pure functions: no I/O.

use crate::macros::{Clearance, Plan, StepKind, Workspace};
use nalgebra::Vector3;
use niryo_one::kinematics::{Joints, sample_path};
use pillow_protocol::edge_to_host::RejectReason;
use pillow_protocol::geometry::{BedPose, PillowSize};
use pillow_protocol::host_to_edge::{Action, PillowMove, PillowRef};
use std::time::Duration;

/// The limits the edge enforces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyParams {
    /// Highest joint speed accepted, percent of the limits.
    pub speed_cap_percent: u8,
    /// The gripper stays this far above the bed top, except at the grasp.
    pub bed_clearance_m: f64,
    /// At the grasp the gripper may go lower, but never below the bed top plus this.
    pub grasp_floor_m: f64,
    /// Paths are checked at samples this far apart along the gripper's travel (at most).
    pub path_step_m: f64,
    /// A drag's target must lie this far inside R_P (each way along x and y).
    pub drag_target_margin_m: f64,
    /// A point move's point may be at most this high above the bed top.
    pub point_max_height_m: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            speed_cap_percent: 50,
            bed_clearance_m: 0.02,
            grasp_floor_m: 0.01,
            path_step_m: 0.01,
            drag_target_margin_m: 0.02,
            point_max_height_m: 0.45,
        }
    }
}

/// What a successful plan check saw (for logs and tests).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanCheck {
    pub samples: usize,
    /// Lowest gripper height above the bed top on travel segments, and at the grasp.
    pub min_travel_height_m: f64,
    pub min_grasp_height_m: f64,
    /// Length of the grasp point's path, summed over samples.
    pub path_length_m: f64,
}

/// The time-to-live, counted from arrival: the command may start only within `ttl_ms`.
pub fn check_ttl(ttl_ms: u32, waited: Duration) -> Result<(), RejectReason> {
    let waited_ms = u32::try_from(waited.as_millis()).unwrap_or(u32::MAX);
    if waited_ms > ttl_ms {
        Err(RejectReason::Expired { ttl_ms, waited_ms })
    } else {
        Ok(())
    }
}

/// A joint speed: 1 ..= the cap (the robot rejects 0).
pub fn check_speed(requested: u8, cap: u8) -> Result<(), RejectReason> {
    if requested == 0 {
        return Err(RejectReason::Invalid(
            "speed_percent is 0; give 1..=100".to_owned(),
        ));
    }
    if requested > cap {
        return Err(RejectReason::SpeedCap { requested, cap });
    }
    Ok(())
}

fn invalid(what: impl Into<String>) -> RejectReason {
    RejectReason::Invalid(what.into())
}

fn finite_pose(name: &str, pose: &BedPose) -> Result<(), RejectReason> {
    if pose.is_finite() {
        Ok(())
    } else {
        Err(invalid(format!("{name} {pose:?} is not finite")))
    }
}

fn check_size(size: &PillowSize) -> Result<(), RejectReason> {
    if !size.is_valid() {
        return Err(invalid(format!(
            "pillow size {size:?}: length, width and height must be positive, length ≥ width"
        )));
    }
    if size.length_m > 1.0 || size.height_m > 0.3 {
        return Err(invalid(format!(
            "pillow size {size:?} is larger than anything this arm can handle"
        )));
    }
    Ok(())
}

fn check_pillow(pillow: &PillowRef) -> Result<(), RejectReason> {
    finite_pose("pillow pose", &pillow.pose)?;
    check_size(&pillow.size)
}

fn in_region(ws: &Workspace, what: &str, placeable: bool, x_m: f64, y_m: f64) -> Result<(), RejectReason> {
    let inside = if placeable {
        ws.regions.in_placeable(x_m, y_m)
    } else {
        ws.regions.in_accessible(x_m, y_m)
    };
    if inside {
        Ok(())
    } else {
        Err(RejectReason::OutsideRegion {
            what: what.to_owned(),
            region: if placeable {
                "R_P (placeable)".to_owned()
            } else {
                "R_A (accessible)".to_owned()
            },
            x_m,
            y_m,
        })
    }
}

fn check_pillow_move(m: &PillowMove, ws: &Workspace) -> Result<(), RejectReason> {
    check_pillow(&m.pillow)?;
    finite_pose("target", &m.target)?;
    if let Some(via) = &m.via {
        finite_pose("via", via)?;
    }
    let [ox, oy] = m.grasp_offset_m;
    let size = &m.pillow.size;
    if !(ox.is_finite() && oy.is_finite()) || ox.abs() > size.length_m / 2.0 || oy.abs() > size.width_m / 2.0
    {
        return Err(invalid(format!(
            "grasp_offset_m {:?} is not on the pillow's top ({} × {} m)",
            m.grasp_offset_m, size.length_m, size.width_m
        )));
    }
    check_speed(m.speed_percent, ws.safety.speed_cap_percent)?;
    // The top-down grasp must reach the point it grasps: with the paper's centre grasp that is
    // the centre (R_P is where centres can be grasped); an off-centre grasp of a pillow in R_A
    // needs its grasp point in R_P, and the centre at least in R_A.
    let p = &m.pillow.pose;
    let (s, c) = p.theta_rad.sin_cos();
    let (gx, gy) = (p.x_m + c * ox - s * oy, p.y_m + s * ox + c * oy);
    if ox == 0.0 && oy == 0.0 {
        in_region(ws, "pillow centre", true, p.x_m, p.y_m)?;
    } else {
        in_region(ws, "pillow centre", false, p.x_m, p.y_m)?;
        in_region(ws, "grasp point", true, gx, gy)?;
    }
    if let Some(via) = &m.via {
        in_region(ws, "via", true, via.x_m, via.y_m)?;
    }
    in_region(ws, "target", true, m.target.x_m, m.target.y_m)
}

/// The command's own checks (before any planning).
pub fn check_action(action: &Action, ws: &Workspace) -> Result<(), RejectReason> {
    match action {
        Action::PillowMove(m) => check_pillow_move(m, ws),
        Action::PillowDrag(d) => {
            check_pillow(&d.pillow)?;
            finite_pose("target", &d.target)?;
            let half =
                niryo_one::regions::max_drag_grasp_shift_m(d.pillow.size.length_m, d.pillow.size.width_m);
            if !(d.grasp_shift_m.is_finite() && d.grasp_shift_m.abs() <= half) {
                return Err(invalid(format!(
                    "grasp_shift_m {} is not along the pillow's edge (at most {half} m)",
                    d.grasp_shift_m
                )));
            }
            check_speed(d.speed_percent, ws.safety.speed_cap_percent)?;
            let (c, t) = (&d.pillow.pose, &d.target);
            // R_A's rule grasps 5.25 cm in from the centre along the line to the base; the
            // drag along that line grasps the outline where that line leaves it, which for a
            // pillow with a short side or a corner towards the robot lies further in: its
            // grasp is checked by the same rule (the IK of the plan has the last word); so is
            // that line moved across itself by the command's grasp shift, whose grasp lies
            // nearer the base when moved towards a nearer corner
            let along_line = |shift_m: f64| {
                niryo_one::regions::base_line_drag_test_point(
                    [c.x_m, c.y_m],
                    c.theta_rad,
                    d.pillow.size.length_m,
                    d.pillow.size.width_m,
                    ws.macros.drag_edge_inset_m,
                    ws.regions.params.drag_grasp_offset_m,
                    shift_m,
                )
            };
            let in_reach = |[x, y]: [f64; 2]| ws.regions.in_accessible(x, y);
            if !in_reach(along_line(0.0)) && !in_reach(along_line(d.grasp_shift_m)) {
                in_region(ws, "pillow centre", false, c.x_m, c.y_m)?;
            }
            let m = ws.safety.drag_target_margin_m;
            for (dx, dy, what) in [
                (0.0, 0.0, "target"),
                (m, 0.0, "target + margin (x)"),
                (-m, 0.0, "target - margin (x)"),
                (0.0, m, "target + margin (y)"),
                (0.0, -m, "target - margin (y)"),
            ] {
                in_region(ws, what, true, t.x_m + dx, t.y_m + dy)?;
            }
            // A drag pulls towards the robot: the centre must end closer to the base.
            let (rc, rt) = (c.x_m.hypot(c.y_m), t.x_m.hypot(t.y_m));
            let radial = if rc > 1e-9 {
                ((t.x_m - c.x_m) * c.x_m + (t.y_m - c.y_m) * c.y_m) / rc
            } else {
                0.0
            };
            if !(rt < rc && radial < 0.0) {
                return Err(invalid(format!(
                    "a drag pulls towards the robot: the target ({:.3}, {:.3}) m must be closer to the base than the pillow ({:.3}, {:.3}) m",
                    t.x_m, t.y_m, c.x_m, c.y_m
                )));
            }
            Ok(())
        }
        Action::PointMove(p) => {
            let m = &p.marker_in_robot;
            if !(m.x_m.is_finite() && m.y_m.is_finite() && m.z_m.is_finite()) {
                return Err(invalid(format!("marker point {m:?} is not finite")));
            }
            check_speed(p.speed_percent, ws.safety.speed_cap_percent)?;
            if !ws.bed.contains(m.x_m, m.y_m, 0.0) {
                return Err(RejectReason::OutsideRegion {
                    what: "marker point".to_owned(),
                    region: "the bed".to_owned(),
                    x_m: m.x_m,
                    y_m: m.y_m,
                });
            }
            let min_z_m = ws.bed.top_z_m + ws.safety.bed_clearance_m;
            if m.z_m < min_z_m {
                return Err(RejectReason::BedClearance { z_m: m.z_m, min_z_m });
            }
            let max_z_m = ws.bed.top_z_m + ws.safety.point_max_height_m;
            if m.z_m > max_z_m {
                return Err(invalid(format!(
                    "marker point z = {:.3} m is above the {max_z_m:.3} m the calibration uses",
                    m.z_m
                )));
            }
            Ok(())
        }
        Action::Park | Action::Claim | Action::Release | Action::Stop => Ok(()),
    }
}

/// The heights a segment's gripper points must stay above.
fn floor_z_m(clearance: Clearance, ws: &Workspace) -> f64 {
    match clearance {
        Clearance::Travel => ws.bed.top_z_m + ws.safety.bed_clearance_m,
        Clearance::Grasp => ws.bed.top_z_m + ws.safety.grasp_floor_m,
    }
}

/// One segment of joint-space interpolation: the lowest gripper height above the bed top and
/// the grasp point's travel, or the clearance it violates.
pub fn check_segment(
    from: &Joints,
    to: &Joints,
    clearance: Clearance,
    ws: &Workspace,
) -> Result<(f64, f64, usize), RejectReason> {
    let floor = floor_z_m(clearance, ws);
    let grasp = ws.grasp_offset_in_tool_m;
    let samples = sample_path(from, to, &grasp, ws.safety.path_step_m)
        .map_err(|e| RejectReason::Kinematics(format!("path cannot be checked: {e}")))?;
    let flange = Vector3::zeros();
    let mut lowest = f64::INFINITY;
    let mut travel = 0.0;
    let mut previous: Option<nalgebra::Point3<f64>> = None;
    for s in &samples {
        let flange_z = niryo_one::kinematics::forward_point(&s.joints, &flange).z;
        let z = s.point_in_robot_m.z.min(flange_z);
        if z < floor {
            return Err(RejectReason::BedClearance {
                z_m: z,
                min_z_m: floor,
            });
        }
        lowest = lowest.min(z);
        if let Some(p) = previous {
            travel += (s.point_in_robot_m - p).norm();
        }
        previous = Some(s.point_in_robot_m);
    }
    Ok((lowest - ws.bed.top_z_m, travel, samples.len()))
}

/// Every waypoint inside the joint limits, every segment clear of the bed, the speed capped.
pub fn check_plan(plan: &Plan, ws: &Workspace) -> Result<PlanCheck, RejectReason> {
    check_speed(plan.speed_percent, ws.safety.speed_cap_percent)?;
    let mut from = plan.start;
    if !from.is_finite() {
        return Err(RejectReason::NotReady(format!(
            "the arm's current joints {:?} are not known",
            from.0
        )));
    }
    let mut check = PlanCheck {
        samples: 0,
        min_travel_height_m: f64::INFINITY,
        min_grasp_height_m: f64::INFINITY,
        path_length_m: 0.0,
    };
    for (index, step) in plan.steps.iter().enumerate() {
        let StepKind::Move { target, clearance } = &step.kind else {
            continue;
        };
        ws.limits
            .check(target)
            .map_err(|v| RejectReason::Kinematics(format!("step {} ({}): {v}", index + 1, step.what)))?;
        let (lowest, travel, samples) = check_segment(&from, target, *clearance, ws)?;
        match clearance {
            Clearance::Travel => check.min_travel_height_m = check.min_travel_height_m.min(lowest),
            Clearance::Grasp => check.min_grasp_height_m = check.min_grasp_height_m.min(lowest),
        }
        check.path_length_m += travel;
        check.samples += samples;
        from = *target;
    }
    Ok(check)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ttl_is_counted_from_arrival() {
        assert!(check_ttl(100, Duration::from_millis(100)).is_ok());
        assert_eq!(
            check_ttl(100, Duration::from_millis(101)),
            Err(RejectReason::Expired {
                ttl_ms: 100,
                waited_ms: 101
            })
        );
        assert!(check_ttl(0, Duration::from_millis(1)).is_err());
    }

    #[test]
    fn speed_is_capped_and_never_zero() {
        assert!(check_speed(50, 50).is_ok());
        assert_eq!(
            check_speed(51, 50),
            Err(RejectReason::SpeedCap {
                requested: 51,
                cap: 50
            })
        );
        assert!(matches!(check_speed(0, 50), Err(RejectReason::Invalid(_))));
    }
}
