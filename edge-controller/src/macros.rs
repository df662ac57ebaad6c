//! Macro-actions (paper Sec. 3.4) as plans: joint waypoints and gripper operations computed on
//! the edge from a command's pillow pose, size, height and target (robot frame), before the
//! first motion starts. Pure functions of the command, the arm's current joints and the
//! [`Workspace`]: no I/O; [`crate::safety::check_plan`] checks the whole plan afterwards.
//!
//! - **Pillow Move** ([`Action::PillowMove`]): open, hover above the grasp point (the centre,
//!   or `grasp_offset_m` from it in the pillow's frame), descend to the pillow's top minus the
//!   grasp depth, close on the top fabric, slide at that constant height to the target
//!   (through `via` first, if given) while turning the gripper by the orientation change, open,
//!   lift, park. A pillow is symmetric under a half turn, so each leg turns by the shorter of
//!   the two equivalent angles unless only the longer one keeps joint 6 inside its limits. The
//!   fingers close across the pillow (finger yaw = pillow angle + π/2).
//! - **Pillow Drag** ([`Action::PillowDrag`]): open, come down beside the pillow on the robot's
//!   side (3 cm from the grasp point), reach an edge that faces the robot square to that edge,
//!   at its middle or `grasp_shift_m` along it (or, if no such approach is reachable, along the
//!   line from the robot base through the centre, moved as far across it), horizontally or tilted (the first of `side_pitches_rad` that works),
//!   close on the side fabric ~1.25 cm inside that edge at mid-height, pull so the centre moves
//!   to the target at constant height and orientation, open, retreat, park. (Reaching in along
//!   the base line from the pillow's *extent* on that line put the fingers outside an oblique
//!   pillow's outline: they closed on nothing.)
//! - **Point move**: the gripper's grasp point (the marker) to a point above the bed, pointing
//!   down; it *stays* there so the camera can see the marker (calibration); Park afterwards.
//! - **Park**: the arm leaning back with the forearm up, out of the camera's view of the bed.
//!
//! Every IK solve is seeded with the previous waypoint, so each solution is the one nearest the
//! current joints; while the gripper holds the pillow, consecutive waypoints must stay close in
//! joint space (no wrist flip mid-slide). Travel moves that would bring the gripper too low
//! get a detour through a point above the target.

use crate::driver::GripperAction;
use crate::regions::EdgeRegions;
use crate::safety::{SafetyParams, check_segment};
use nalgebra::{Point3, Rotation3, Vector3};
use niryo_one::kinematics::{JointLimits, Joints, forward, ik_grasp, side_rotation, top_down_rotation};
use niryo_one::tool::Tool;
use pillow_protocol::edge_to_host::RejectReason;
use pillow_protocol::geometry::{BedPose, half_turn_difference_rad};
use pillow_protocol::host_to_edge::{Action, PillowDrag, PillowMove, PointMove};
use pillow_protocol::site::Bed;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_8, PI};

/// The park pose: leaning back with the forearm up, the gripper above the camera's height, so
/// the arm is out of the camera's view of the bed (pinned by a test against the site's mount).
pub const PARK: Joints = Joints([0.0, 0.62, 0.85, 0.0, -0.2, 0.0]);

/// The geometry of the macros.
#[derive(Debug, Clone, PartialEq)]
pub struct MacroParams {
    /// How far below the pillow's top the fingers close (they pinch the top fabric).
    pub grasp_depth_m: f64,
    /// Δ: the hover point above the grasp point, and the lift after release.
    pub approach_clearance_m: f64,
    /// The side grasp is at least this high above the bed top (else at mid-height).
    pub side_grasp_height_m: f64,
    /// Tilts (down from horizontal) tried for the side grasp, in order.
    pub side_pitches_rad: Vec<f64>,
    /// The side grasp point lies this far inside the pillow's near edge.
    pub drag_edge_inset_m: f64,
    /// Before and after the side grasp the gripper stands this far from the grasp point,
    /// towards the robot: it comes down there and reaches in. 3 cm (the fingertips 7.5 mm
    /// clear of the pillow's edge): coming down 6 cm away, the reaching gripper shoved blanket
    /// folds lying in front of the pillow into it and the fingers closed on nothing.
    pub drag_standoff_m: f64,
    /// Slides and pulls are cut into waypoints at most this far apart and turning at most
    /// this much each, up to `max_slide_steps`.
    pub slide_step_m: f64,
    pub slide_step_rad: f64,
    pub max_slide_steps: usize,
    /// Detours pass this high above the bed top.
    pub travel_height_m: f64,
    /// Where every macro ends.
    pub park: Joints,
    /// While the gripper holds the pillow, no joint may change more than this between
    /// consecutive waypoints (a larger jump is a wrist flip).
    pub max_joint_step_rad: f64,
}

impl Default for MacroParams {
    fn default() -> Self {
        MacroParams {
            grasp_depth_m: 0.015,
            approach_clearance_m: 0.05,
            side_grasp_height_m: 0.03,
            side_pitches_rad: vec![0.0, FRAC_PI_8, 2.0 * FRAC_PI_8, 3.0 * FRAC_PI_8],
            drag_edge_inset_m: niryo_one::regions::DRAG_EDGE_INSET_M,
            drag_standoff_m: 0.03,
            slide_step_m: 0.02,
            slide_step_rad: 10f64.to_radians(),
            max_slide_steps: 24,
            travel_height_m: 0.20,
            park: PARK,
            max_joint_step_rad: 0.6,
        }
    }
}

/// Everything planning and checking depend on besides the command: fixed at start.
#[derive(Debug, Clone)]
pub struct Workspace {
    pub bed: Bed,
    pub tool: Tool,
    pub grasp_offset_in_tool_m: Vector3<f64>,
    pub limits: JointLimits,
    pub regions: EdgeRegions,
    pub macros: MacroParams,
    pub safety: SafetyParams,
}

impl Workspace {
    /// `None` when `tool` has no known grasp point.
    pub fn new(
        bed: Bed,
        tool: Tool,
        regions: EdgeRegions,
        macros: MacroParams,
        safety: SafetyParams,
    ) -> Option<Workspace> {
        Some(Workspace {
            bed,
            tool,
            grasp_offset_in_tool_m: tool.grasp_offset_in_tool_m()?,
            limits: JointLimits::NIRYO_ONE_V2,
            regions,
            macros,
            safety,
        })
    }

    /// The grasp point at joints `q`.
    pub fn grasp_point(&self, q: &Joints) -> Point3<f64> {
        niryo_one::kinematics::forward_point(q, &self.grasp_offset_in_tool_m)
    }
}

/// What a move segment may come down to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clearance {
    /// The bed top plus the clearance.
    Travel,
    /// At the grasp (descend, slide, pull, retreat): down to the hard floor.
    Grasp,
}

#[derive(Debug, Clone, PartialEq)]
pub enum StepKind {
    Move { target: Joints, clearance: Clearance },
    Gripper(GripperAction),
}

/// One step of a plan, with what it does (reported as progress).
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub what: String,
    pub kind: StepKind,
}

/// A whole macro, computed before the first motion.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The joints the plan starts from.
    pub start: Joints,
    pub speed_percent: u8,
    pub steps: Vec<Step>,
}

impl Plan {
    /// The joints the plan ends at.
    pub fn end(&self) -> Joints {
        self.steps
            .iter()
            .rev()
            .find_map(|s| match &s.kind {
                StepKind::Move { target, .. } => Some(*target),
                StepKind::Gripper(_) => None,
            })
            .unwrap_or(self.start)
    }

    /// The joint targets, in order.
    pub fn waypoints(&self) -> Vec<Joints> {
        self.steps
            .iter()
            .filter_map(|s| match &s.kind {
                StepKind::Move { target, .. } => Some(*target),
                StepKind::Gripper(_) => None,
            })
            .collect()
    }
}

fn kinematics(what: &str, point: &Point3<f64>, e: impl std::fmt::Display) -> RejectReason {
    RejectReason::Kinematics(format!(
        "{what} at ({:.3}, {:.3}, {:.3}) m: {e}",
        point.x, point.y, point.z
    ))
}

/// The grasp point with the tool oriented by `rotation`, nearest `seed`.
fn solve(
    ws: &Workspace,
    what: &str,
    point: Point3<f64>,
    rotation: &Rotation3<f64>,
    seed: &Joints,
) -> Result<Joints, RejectReason> {
    ik_grasp(&point, rotation, ws.tool, seed).map_err(|e| kinematics(what, &point, e))
}

fn check_step(what: &str, from: &Joints, to: &Joints, max_rad: f64) -> Result<(), RejectReason> {
    let jump = from.max_abs_difference_rad(to);
    if jump > max_rad {
        return Err(RejectReason::Kinematics(format!(
            "{what}: a joint would turn {jump:.2} rad between waypoints while holding the pillow (at most {max_rad:.2})"
        )));
    }
    Ok(())
}

fn steps_for(distance_m: f64, turn_rad: f64, mp: &MacroParams) -> usize {
    let by_distance = distance_m / mp.slide_step_m.max(1e-3);
    let by_turn = turn_rad.abs() / mp.slide_step_rad.max(1e-3);
    let n = by_distance.max(by_turn).ceil();
    if n.is_finite() {
        (n as usize).clamp(1, mp.max_slide_steps.max(1))
    } else {
        mp.max_slide_steps.max(1)
    }
}

/// Builds a plan step by step from the current joints.
struct Builder<'a> {
    ws: &'a Workspace,
    start: Joints,
    last: Joints,
    steps: Vec<Step>,
}

impl<'a> Builder<'a> {
    fn new(ws: &'a Workspace, current: Joints) -> Builder<'a> {
        Builder {
            ws,
            start: current,
            last: current,
            steps: Vec::new(),
        }
    }

    fn push_move(&mut self, what: impl Into<String>, target: Joints, clearance: Clearance) {
        self.steps.push(Step {
            what: what.into(),
            kind: StepKind::Move { target, clearance },
        });
        self.last = target;
    }

    fn push_gripper(&mut self, what: &str, action: GripperAction) {
        self.steps.push(Step {
            what: what.to_owned(),
            kind: StepKind::Gripper(action),
        });
    }

    /// When the gripper is below `height_m` above the bed top (after a stop at the grasp),
    /// first lift it straight up, keeping its orientation.
    fn lift_if_below(&mut self, height_m: f64) -> Result<(), RejectReason> {
        let pose = forward(&self.last);
        let grasp = self.ws.grasp_point(&self.last);
        let floor = self.ws.bed.top_z_m + height_m;
        if grasp.z.min(pose.translation.vector.z) >= floor - 1e-6 {
            return Ok(());
        }
        let point = Point3::new(grasp.x, grasp.y, floor + 0.01);
        let rotation = pose.rotation.to_rotation_matrix();
        let q = solve(
            self.ws,
            "lift from the current pose",
            point,
            &rotation,
            &self.last,
        )?;
        self.push_move("lift clear of the bed", q, Clearance::Grasp);
        Ok(())
    }

    /// A travel move to `target`, with a detour above it (and, if needed, a rise first) when
    /// the straight joint-space path would bring the gripper too low. When no detour helps
    /// the direct move stays in the plan, and the plan check names the violation.
    fn transit(&mut self, what: &str, target: Joints) -> Result<(), RejectReason> {
        let ws = self.ws;
        let clear = |a: &Joints, b: &Joints| check_segment(a, b, Clearance::Travel, ws).is_ok();
        if clear(&self.last, &target) {
            self.push_move(what, target, Clearance::Travel);
            return Ok(());
        }
        let travel_z = ws.bed.top_z_m + ws.macros.travel_height_m;
        let above = |q: &Joints| -> Option<Joints> {
            let grasp = ws.grasp_point(q);
            let rotation = forward(q).rotation.to_rotation_matrix();
            let point = Point3::new(grasp.x, grasp.y, travel_z.max(grasp.z));
            ik_grasp(&point, &rotation, ws.tool, q).ok()
        };
        if let Some(over_target) = above(&target) {
            if clear(&self.last, &over_target) && clear(&over_target, &target) {
                self.push_move(format!("{what}: from above"), over_target, Clearance::Travel);
                self.push_move(what, target, Clearance::Travel);
                return Ok(());
            }
            if let Some(risen) = above(&self.last)
                && clear(&self.last, &risen)
                && clear(&risen, &over_target)
                && clear(&over_target, &target)
            {
                self.push_move(format!("{what}: rise"), risen, Clearance::Travel);
                self.push_move(format!("{what}: from above"), over_target, Clearance::Travel);
                self.push_move(what, target, Clearance::Travel);
                return Ok(());
            }
        }
        self.push_move(what, target, Clearance::Travel);
        Ok(())
    }

    fn finish(self, speed_percent: u8) -> Plan {
        Plan {
            start: self.start,
            speed_percent,
            steps: self.steps,
        }
    }
}

/// Plans a motion command from the arm's `current` joints. `Claim`, `Release` and `Stop` have
/// no plan (an `Invalid` rejection).
pub fn plan(action: &Action, current: Joints, ws: &Workspace) -> Result<Plan, RejectReason> {
    if !current.is_finite() {
        return Err(RejectReason::NotReady(
            "the arm's joints are not known".to_owned(),
        ));
    }
    match action {
        Action::PillowMove(m) => plan_pillow_move(m, current, ws),
        Action::PillowDrag(d) => plan_pillow_drag(d, current, ws),
        Action::PointMove(p) => plan_point_move(p, current, ws),
        Action::Park => {
            let mut b = Builder::new(ws, current);
            b.lift_if_below(ws.safety.bed_clearance_m)?;
            b.transit("park", ws.macros.park)?;
            Ok(b.finish(ws.safety.speed_cap_percent))
        }
        Action::Claim | Action::Release | Action::Stop => Err(RejectReason::Invalid(
            "claim, release and stop are not motions".to_owned(),
        )),
    }
}

/// After a robot failure mid-macro: open the gripper, lift clear of the pillow, park.
pub fn plan_recovery(current: Joints, ws: &Workspace) -> Result<Plan, RejectReason> {
    let mut b = Builder::new(ws, current);
    b.push_gripper("release", GripperAction::Open);
    b.lift_if_below(ws.safety.bed_clearance_m + ws.macros.approach_clearance_m)?;
    b.transit("park", ws.macros.park)?;
    Ok(b.finish(ws.safety.speed_cap_percent))
}

/// Where the grasp point is when the pillow's centre is at `(x, y)` turned to `angle_rad`.
fn grasp_point_xy(x_m: f64, y_m: f64, angle_rad: f64, offset_m: [f64; 2]) -> (f64, f64) {
    let (s, c) = angle_rad.sin_cos();
    let [ox, oy] = offset_m;
    (x_m + c * ox - s * oy, y_m + s * ox + c * oy)
}

/// One feasible Pillow Move: the joints of the hover, descent, slide and lift.
struct MoveWaypoints {
    hover: Joints,
    descend: Joints,
    slide: Vec<(String, Joints)>,
    lift: Joints,
}

fn plan_pillow_move(m: &PillowMove, current: Joints, ws: &Workspace) -> Result<Plan, RejectReason> {
    let mp = &ws.macros;
    let z_grasp = ws.bed.top_z_m + m.pillow.size.height_m - mp.grasp_depth_m;
    let z_hover = z_grasp + mp.approach_clearance_m;
    let start = m.pillow.pose;
    let stops: Vec<(&str, BedPose)> = match m.via {
        Some(via) => vec![("via", via), ("target", m.target)],
        None => vec![("target", m.target)],
    };
    // Each leg turns by the shorter equivalent angle or by the longer one the other way.
    let mut combos: Vec<Vec<f64>> = vec![Vec::new()];
    let mut from = start;
    for (_, to) in &stops {
        let short = half_turn_difference_rad(from.theta_rad, to.theta_rad);
        let long = if short >= 0.0 { short - PI } else { short + PI };
        combos = combos
            .into_iter()
            .flat_map(|c| {
                [short, long].map(|t| {
                    let mut c = c.clone();
                    c.push(t);
                    c
                })
            })
            .collect();
        from = *to;
    }
    combos.sort_by(|a, b| {
        let total = |c: &Vec<f64>| c.iter().map(|t| t.abs()).sum::<f64>();
        total(a).total_cmp(&total(b))
    });

    let mut b = Builder::new(ws, current);
    b.lift_if_below(ws.safety.bed_clearance_m)?;
    b.push_gripper("open the gripper", GripperAction::Open);

    // The two finger yaws that close across the pillow, nearest the current joints first.
    let (gx, gy) = grasp_point_xy(start.x_m, start.y_m, start.theta_rad, m.grasp_offset_m);
    let hover_point = Point3::new(gx, gy, z_hover);
    let yaw_across = start.theta_rad + FRAC_PI_2;
    let mut grasps: Vec<(f64, Joints)> = Vec::new();
    let mut last_error = None;
    for yaw in [yaw_across, yaw_across + PI] {
        match solve(
            ws,
            "hover above the grasp point",
            hover_point,
            &top_down_rotation(yaw),
            &b.last,
        ) {
            Ok(q) => grasps.push((yaw, q)),
            Err(e) => last_error = Some(e),
        }
    }
    grasps.sort_by(|a, b_| a.1.distance_rad(&current).total_cmp(&b_.1.distance_rad(&current)));

    for turns in &combos {
        for (yaw, hover) in &grasps {
            let waypoints = move_waypoints(m, ws, &stops, turns, *yaw, *hover, z_grasp, z_hover);
            match waypoints {
                Ok(w) => {
                    b.transit("hover above the grasp point", w.hover)?;
                    b.push_move("descend onto the pillow", w.descend, Clearance::Grasp);
                    b.push_gripper("close on the top fabric", GripperAction::Close);
                    for (what, q) in w.slide {
                        b.push_move(what, q, Clearance::Grasp);
                    }
                    b.push_gripper("release", GripperAction::Open);
                    b.push_move("lift", w.lift, Clearance::Grasp);
                    b.transit("park", ws.macros.park)?;
                    return Ok(b.finish(m.speed_percent));
                }
                Err(e) => last_error = Some(e),
            }
        }
    }
    Err(last_error.unwrap_or_else(|| RejectReason::Kinematics("no Pillow Move path found".to_owned())))
}

#[allow(clippy::too_many_arguments)]
fn move_waypoints(
    m: &PillowMove,
    ws: &Workspace,
    stops: &[(&str, BedPose)],
    turns: &[f64],
    yaw: f64,
    hover: Joints,
    z_grasp: f64,
    z_hover: f64,
) -> Result<MoveWaypoints, RejectReason> {
    let mp = &ws.macros;
    let start = m.pillow.pose;
    let (gx, gy) = grasp_point_xy(start.x_m, start.y_m, start.theta_rad, m.grasp_offset_m);
    let descend = solve(
        ws,
        "descend onto the pillow",
        Point3::new(gx, gy, z_grasp),
        &top_down_rotation(yaw),
        &hover,
    )?;
    check_step("descend", &hover, &descend, mp.max_joint_step_rad)?;
    let mut slide = Vec::new();
    let mut previous = descend;
    let (mut x0, mut y0, mut angle0) = (start.x_m, start.y_m, start.theta_rad);
    for ((name, to), turn) in stops.iter().zip(turns) {
        let distance = (to.x_m - x0).hypot(to.y_m - y0);
        let n = steps_for(distance, *turn, mp);
        for k in 1..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (x0 + t * (to.x_m - x0), y0 + t * (to.y_m - y0));
            let angle = angle0 + t * turn;
            let (px, py) = grasp_point_xy(x, y, angle, m.grasp_offset_m);
            let what = format!("slide to the {name} {k}/{n}");
            let rotation = top_down_rotation(yaw + (angle - start.theta_rad));
            let q = solve(ws, &what, Point3::new(px, py, z_grasp), &rotation, &previous)?;
            check_step(&what, &previous, &q, mp.max_joint_step_rad)?;
            slide.push((what, q));
            previous = q;
        }
        (x0, y0, angle0) = (to.x_m, to.y_m, angle0 + turn);
    }
    let (px, py) = grasp_point_xy(x0, y0, angle0, m.grasp_offset_m);
    let rotation = top_down_rotation(yaw + (angle0 - start.theta_rad));
    let lift = solve(ws, "lift", Point3::new(px, py, z_hover), &rotation, &previous)?;
    check_step("lift", &previous, &lift, mp.max_joint_step_rad)?;
    Ok(MoveWaypoints {
        hover,
        descend,
        slide,
        lift,
    })
}

/// One feasible Pillow Drag.
struct DragWaypoints {
    above: Joints,
    beside: Joints,
    grasp: Joints,
    pull: Vec<(String, Joints)>,
    retreat: Joints,
}

fn plan_pillow_drag(d: &PillowDrag, current: Joints, ws: &Workspace) -> Result<Plan, RejectReason> {
    let mp = &ws.macros;
    let c = d.pillow.pose;
    let size = d.pillow.size;
    let z = ws.bed.top_z_m + mp.side_grasp_height_m.max(size.height_m / 2.0);
    let (dx, dy) = (d.target.x_m - c.x_m, d.target.y_m - c.y_m);
    let standoff = mp.drag_standoff_m;
    let n = steps_for(dx.hypot(dy), 0.0, mp);

    let mut b = Builder::new(ws, current);
    b.lift_if_below(ws.safety.bed_clearance_m)?;
    b.push_gripper("open the gripper", GripperAction::Open);
    let mut last_error = None;
    let approaches = niryo_one::regions::drag_approaches(
        [c.x_m, c.y_m],
        c.theta_rad,
        size.length_m,
        size.width_m,
        mp.drag_edge_inset_m,
        d.grasp_shift_m,
    );
    for niryo_one::regions::DragApproach {
        yaw_rad: approach_yaw,
        grasp_m: [gx, gy],
        ..
    } in approaches
    {
        let (ux, uy) = (approach_yaw.cos(), approach_yaw.sin());
        let beside = Point3::new(gx - ux * standoff, gy - uy * standoff, z);
        let above = Point3::new(beside.x, beside.y, z + mp.approach_clearance_m);
        let grasp = Point3::new(gx, gy, z);
        let (ex, ey) = (gx + dx, gy + dy);
        let retreat = Point3::new(
            ex - ux * standoff,
            ey - uy * standoff,
            z + mp.approach_clearance_m,
        );
        for pitch in &mp.side_pitches_rad {
            let base = side_rotation(approach_yaw, *pitch);
            let flipped = base * Rotation3::from_axis_angle(&Vector3::x_axis(), PI);
            let mut options: Vec<(Rotation3<f64>, Joints)> = Vec::new();
            for rotation in [base, flipped] {
                match solve(ws, "above the pillow's near side", above, &rotation, &b.last) {
                    Ok(q) => options.push((rotation, q)),
                    Err(e) => last_error = Some(e),
                }
            }
            options.sort_by(|x, y| x.1.distance_rad(&current).total_cmp(&y.1.distance_rad(&current)));
            for (rotation, above_q) in options {
                let attempt = (|| -> Result<DragWaypoints, RejectReason> {
                    let beside_q = solve(ws, "beside the pillow", beside, &rotation, &above_q)?;
                    check_step("beside the pillow", &above_q, &beside_q, mp.max_joint_step_rad)?;
                    let grasp_q = solve(ws, "reach the near side", grasp, &rotation, &beside_q)?;
                    check_step("reach the near side", &beside_q, &grasp_q, mp.max_joint_step_rad)?;
                    let mut pull = Vec::new();
                    let mut previous = grasp_q;
                    for k in 1..=n {
                        let t = k as f64 / n as f64;
                        let what = format!("pull towards the robot {k}/{n}");
                        let point = Point3::new(gx + t * dx, gy + t * dy, z);
                        let q = solve(ws, &what, point, &rotation, &previous)?;
                        check_step(&what, &previous, &q, mp.max_joint_step_rad)?;
                        pull.push((what, q));
                        previous = q;
                    }
                    let retreat_q = solve(ws, "retreat", retreat, &rotation, &previous)?;
                    check_step("retreat", &previous, &retreat_q, mp.max_joint_step_rad)?;
                    Ok(DragWaypoints {
                        above: above_q,
                        beside: beside_q,
                        grasp: grasp_q,
                        pull,
                        retreat: retreat_q,
                    })
                })();
                match attempt {
                    Ok(w) => {
                        b.transit("above the pillow's near side", w.above)?;
                        b.push_move("lower beside the pillow", w.beside, Clearance::Grasp);
                        b.push_move("reach the pillow's near side", w.grasp, Clearance::Grasp);
                        b.push_gripper("close on the side fabric", GripperAction::Close);
                        for (what, q) in w.pull {
                            b.push_move(what, q, Clearance::Grasp);
                        }
                        b.push_gripper("release", GripperAction::Open);
                        b.push_move("retreat", w.retreat, Clearance::Grasp);
                        b.transit("park", ws.macros.park)?;
                        return Ok(b.finish(d.speed_percent));
                    }
                    Err(e) => last_error = Some(e),
                }
            }
        }
    }
    Err(last_error.unwrap_or_else(|| RejectReason::Kinematics("no Pillow Drag path found".to_owned())))
}

fn plan_point_move(p: &PointMove, current: Joints, ws: &Workspace) -> Result<Plan, RejectReason> {
    let m = &p.marker_in_robot;
    let point = Point3::new(m.x_m, m.y_m, m.z_m);
    let mut b = Builder::new(ws, current);
    b.lift_if_below(ws.safety.bed_clearance_m)?;
    // Gripper pointing down with the marker (on the tool's +z side) turned towards the robot
    // base, where the over-the-shoulder camera is, or as near to that as the wrist allows; the
    // marker itself, not the grasp point, goes to the point.
    let facing = (-m.x_m).atan2(m.y_m);
    let marker = Vector3::from(niryo_one::tool::CALIBRATION_MARKER_IN_TOOL_M);
    let q = (0..12)
        .flat_map(|k| [k, -k])
        .find_map(|k| {
            let r = top_down_rotation(facing + k as f64 * 15f64.to_radians());
            let tool = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::from(point.coords - r * marker),
                nalgebra::UnitQuaternion::from_rotation_matrix(&r),
            );
            niryo_one::kinematics::ik_pose(&tool, &b.last).ok()
        })
        .ok_or_else(|| {
            RejectReason::Kinematics(format!(
                "no joint solution puts the marker at ({:.3}, {:.3}, {:.3}) m",
                m.x_m, m.y_m, m.z_m
            ))
        })?;
    b.transit("move the marker to the point", q)?;
    Ok(b.finish(p.speed_percent))
}

#[cfg(test)]
mod tests;
