//! The placement loop (paper Sec. 3.3-3.4): with the arm parked, a fresh frame → DOE → the same
//! ids for the same pillows from one iteration to the next → assignment of pillows to goals →
//! which pillows are placed (within ε on the estimates) → the next pillow → Pillow Move when its
//! centre is in R_P, Pillow Drag when it is in R_A only, unreachable otherwise → the command,
//! followed to its end → again. Bounded by actions per pillow and per task.
//!
//! The decisions ([`decide`]) are a pure function of the estimates, the goals and the regions,
//! tested on their own; [`run_task`] adds the robot and the camera.

use crate::assign::{CostWeights, brute_force, cost_matrix, hungarian};
use crate::clutter::{Clutter, ClutterParams, clutter_of};
use crate::edge_link::{EdgeLink, LinkError};
use crate::frames::capture;
use crate::orientation::PillowFit;
use crate::pipeline::{Perceived, Perception};
use pillow_protocol::edge_to_host::{CommandState, Regions};
use pillow_protocol::geometry::{BedPose, PillowSize, Tolerance};
use pillow_protocol::host_to_edge::{Action, PillowDrag, PillowMove, PillowRef};
use pillow_protocol::operator::{
    PillowOutcome, PillowProgress, Strategy, TaskProgress, TaskRequest, TaskState,
};
use pillow_protocol::site::Bed;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// One pillow as the host sees it in this iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub id: u32,
    pub pose: BedPose,
    pub size: PillowSize,
    pub confidence: f32,
}

/// Keeps a pillow's id from one iteration to the next: each new estimate takes the id of the
/// nearest previous pillow within `gate_m` (each id at most once), else a new id.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    last: Vec<(u32, BedPose)>,
    next_id: u32,
    pub gate_m: f64,
}

impl Tracker {
    pub fn new(gate_m: f64) -> Tracker {
        Tracker {
            last: Vec::new(),
            next_id: 0,
            gate_m,
        }
    }

    /// Where a pillow should be after a command moved it (the target), so the next look finds
    /// it under the same id.
    /// The previous pose stays a candidate too: a grasp that slipped leaves the pillow there.
    pub fn moved(&mut self, id: u32, to: BedPose) {
        if self.last.iter().any(|(i, _)| *i == id) {
            self.last.push((id, to));
        }
    }

    /// Ids for `poses`, in order.
    pub fn update(&mut self, poses: &[BedPose]) -> Vec<u32> {
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, p) in poses.iter().enumerate() {
            for (j, (_, q)) in self.last.iter().enumerate() {
                let d = p.distance_m(q);
                if d <= self.gate_m {
                    pairs.push((d, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut ids: Vec<Option<u32>> = vec![None; poses.len()];
        let mut taken: Vec<u32> = Vec::new();
        for (_, i, j) in pairs {
            let id = self.last[j].0;
            if ids[i].is_none() && !taken.contains(&id) {
                ids[i] = Some(id);
                taken.push(id);
            }
        }
        let ids: Vec<u32> = ids
            .into_iter()
            .map(|id| {
                id.unwrap_or_else(|| {
                    let id = self.next_id;
                    self.next_id += 1;
                    id
                })
            })
            .collect();
        self.last = ids.iter().copied().zip(poses.iter().copied()).collect();
        ids
    }
}

/// What to do next.
#[derive(Debug, Clone, PartialEq)]
pub enum Decision {
    /// Every goal has a pillow within ε (or every pillow is placed).
    Finished,
    Act {
        pillow: u32,
        goal: usize,
        action: Action,
    },
    /// Default strategy: slide `pillow` (meant for `goal`) aside, out of the way of the
    /// others' actions, before they act ([`Tried::made_way`]).
    MakeWay {
        pillow: u32,
        goal: usize,
        action: Action,
    },
    /// Nothing left that could be done: these pillows stay where they are.
    Stuck,
}

/// The per-task tuning of the decisions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Policy {
    pub strategy: Strategy,
    pub tolerance: Tolerance,
    pub speed_percent: u8,
    /// Default strategy: residuals below these use the overshoot-and-return fine move.
    pub fine_position_m: f64,
    pub fine_angle_rad: f64,
    pub overshoot_m: f64,
    pub overshoot_rad: f64,
    /// A drag's target lies this far inside R_P along the pull.
    pub drag_margin_m: f64,
    /// The share of ε a pillow is first aimed at, on the estimates ([`is_placed`]): 0.85 for
    /// the default strategy, 1 (ε itself) for the paper's.
    pub aim: f64,
    /// The bed (from the edge's hello): default strategy, a drag's target keeps the whole
    /// pillow on it ([`free_drag_target`]). `None`: not checked.
    pub bed: Option<Bed>,
}

impl Policy {
    pub fn new(strategy: Strategy, tolerance: Tolerance) -> Policy {
        Policy {
            strategy,
            tolerance,
            speed_percent: 40,
            fine_position_m: 0.03,
            fine_angle_rad: 20f64.to_radians(),
            overshoot_m: 0.03,
            overshoot_rad: 12f64.to_radians(),
            drag_margin_m: 0.04,
            aim: match strategy {
                Strategy::Paper => 1.0,
                Strategy::Default => 0.85,
            },
            bed: None,
        }
    }

    /// ε scaled by [`Policy::aim`]: where a pillow is first aimed ([`is_placed`]).
    pub fn aim_tolerance(&self) -> Tolerance {
        Tolerance {
            position_m: self.tolerance.position_m * self.aim,
            angle_rad: self.tolerance.angle_rad * self.aim,
        }
    }
}

/// How the pillows are assigned to goals: `goal_of[i]` for `estimates[i]` (None: no goal).
pub fn assign_goals(
    estimates: &[Estimate],
    goals: &[BedPose],
    regions: &Regions,
    strategy: Strategy,
) -> Vec<Option<usize>> {
    if estimates.is_empty() || goals.is_empty() {
        return vec![None; estimates.len()];
    }
    let poses: Vec<BedPose> = estimates.iter().map(|e| e.pose).collect();
    let movable: Vec<bool> = estimates
        .iter()
        .map(|e| drag_shift_m(regions, e, strategy).is_some())
        .collect();
    let w = CostWeights::default();
    let solve = |c: &[Vec<f64>]| match strategy {
        Strategy::Paper => brute_force(c).or_else(|_| hungarian(c)),
        Strategy::Default => hungarian(c),
    };
    if poses.len() <= goals.len() {
        let c = cost_matrix(&poses, goals, &movable, &w);
        match solve(&c) {
            Ok(a) => a.goal_of.into_iter().map(Some).collect(),
            Err(_) => vec![None; estimates.len()],
        }
    } else {
        // more pillows than goals: choose a pillow for each goal
        let c = cost_matrix(&poses, goals, &movable, &w);
        let t: Vec<Vec<f64>> = (0..goals.len())
            .map(|g| c.iter().map(|row| row[g]).collect())
            .collect();
        let mut out = vec![None; estimates.len()];
        if let Ok(a) = solve(&t) {
            for (g, p) in a.goal_of.into_iter().enumerate() {
                out[p] = Some(g);
            }
        }
        out
    }
}

/// The point where a drag towards the robot base should leave the pillow's centre: on the
/// line from the base through the pillow, `margin_m` inside R_P.
pub fn drag_target(pose: &BedPose, regions: &Regions, margin_m: f64) -> Option<BedPose> {
    let r0 = pose.x_m.hypot(pose.y_m);
    let (ux, uy) = (pose.x_m / r0, pose.y_m / r0);
    let mut r = r0;
    while r > 0.05 {
        if regions.in_placeable(ux * r, uy * r) {
            let t = r - margin_m;
            return regions
                .in_placeable(ux * t, uy * t)
                .then(|| BedPose::new(ux * t, uy * t, pose.theta_rad));
        }
        r -= 0.005;
    }
    None
}

/// The point and the four `margin_m` away from it along x and y are all in R_P (the edge checks
/// its targets the same way).
fn placeable_within(regions: &Regions, x: f64, y: f64, margin_m: f64) -> bool {
    [
        (0.0, 0.0),
        (margin_m, 0.0),
        (-margin_m, 0.0),
        (0.0, margin_m),
        (0.0, -margin_m),
    ]
    .iter()
    .all(|(dx, dy)| regions.in_placeable(x + dx, y + dy))
}

/// The drag target for `mover` clear of the other pillows: where [`drag_target`] puts it, or
/// up to 10 cm further in along the same line, 1 cm at a time, while in R_P, or else the
/// nearest clear place within 20 cm of it; `None` when there is none (the caller then drags as
/// the paper). Among those that end clear, the one whose straight pull sweeps through the
/// least of the other pillows (none, if there is such a target). (Seen on the twin: a pillow dragged onto one already placed
/// knocked it off the bed; one dragged through another pushed that one off the near edge.)
#[allow(clippy::too_many_arguments)]
pub fn free_drag_target(
    mover: &Estimate,
    regions: &Regions,
    margin_m: f64,
    estimates: &[Estimate],
    then_to: Option<&BedPose>,
    line_only: bool,
    bed: Option<&Bed>,
    clutter: &[Clutter],
) -> Option<BedPose> {
    let first = drag_target(&mover.pose, regions, margin_m)?;
    let r0 = first.x_m.hypot(first.y_m);
    let (ux, uy) = (first.x_m / r0, first.y_m / r0);
    let ends_clear = |p: &BedPose| ends_clear(mover, p, estimates);
    // the edge wants the target 2 cm inside R_P along each axis (its grid; the hello's
    // polygon is simplified to 1 cm): 3 cm here
    // and the whole pillow 1 cm inside the bed (seen on the twin: targets 20 cm off the line,
    // by the near edge, left a third of the pillow over it, out of view, or pushed others off)
    let inside = |p: &BedPose| {
        placeable_within(regions, p.x_m, p.y_m, 0.03)
            && bed.is_none_or(|b| footprint_on_bed(b, p, &mover.size, 0.01))
    };
    let mut candidates: Vec<BedPose> = Vec::new();
    let mut r = r0;
    while r > (r0 - 0.10).max(0.05) {
        let p = BedPose::new(ux * r, uy * r, first.theta_rad);
        if !regions.in_placeable(p.x_m, p.y_m) {
            break;
        }
        if inside(&p) {
            candidates.push(p);
        }
        r -= 0.01;
    }
    // off the line: places in R_P within 20 cm of the first target, nearest first (the pull
    // need not be radial; the edge checks every step of it); none when `line_only` (the edge
    // refused one off the line)
    if !line_only {
        let mut grid: Vec<(f64, BedPose)> = Vec::new();
        for i in -10i32..=10 {
            for j in -10i32..=10 {
                let p = BedPose::new(
                    first.x_m + 0.02 * i as f64,
                    first.y_m + 0.02 * j as f64,
                    first.theta_rad,
                );
                let d = p.distance_m(&first);
                if d <= 0.20 + 1e-9 && inside(&p) {
                    grid.push((d, p));
                }
            }
        }
        grid.sort_by(|a, b| a.0.total_cmp(&b.0));
        candidates.extend(grid.into_iter().map(|(_, p)| p));
    }
    // the first that ends clear and pushes nothing on the way, nor on the slide from there to
    // `then_to` (the pillow's goal); else the one ending clear that pushes least (a long pull
    // through a pillow just placed drove it off the bed; a drag to the near side of a placed
    // pillow left a slide through it); when none ends clear, the one that pushes least, ending
    // on another pillow included (before: the radial target regardless; seen on the twin
    // dropping a dragged pillow on one placed); the first of equals
    // and fewer pillows lost ([`slides_lose`]) on the pull and the slide from there to
    // `then_to` beats any of that
    candidates
        .iter()
        .map(|p| {
            let at_p = Estimate { pose: *p, ..*mover };
            let after = then_to.map_or(0.0, |goal| sweep_overlap_m(&at_p, goal, estimates, clutter));
            let push = drag_overlap_m(mover, p, estimates, clutter) + after;
            // each slide on the estimates as they are now, as the push is
            let loses = slides_lose(mover, &[*p], estimates, regions, bed, clutter)
                + then_to.map_or(0, |goal| {
                    slides_lose(&at_p, &[*goal], estimates, regions, bed, &[])
                });
            (loses, !ends_clear(p), push, *p)
        })
        .fold(
            None,
            |best: Option<(usize, bool, f64, BedPose)>, (loses, lands_on, o, p)| match best {
                // losing fewer pillows beats any other (seen on the twin: the clear target
                // chosen carried a pillow placed on the pull's line over the near edge);
                // then a clear end; then less push; the earlier of equals
                Some((b_loses, b_lands_on, b, _))
                    if b_loses < loses
                        || (b_loses == loses
                            && ((!b_lands_on && lands_on) || (b_lands_on == lands_on && b <= o + 1e-9))) =>
                {
                    best
                }
                _ => Some((loses, lands_on, o, p)),
            },
        )
        .map(|(_, _, _, p)| p)
}

/// `tried` with pillow `id` to be dragged in before it is moved ([`Tried::drag_first`]).
fn drag_now(tried: &Tried, id: u32) -> Tried {
    let mut t = tried.clone();
    t.drag_first.push(id);
    t
}

/// Whether `mover` at `p` keeps 2 cm from every other pillow (a drag target's test).
fn ends_clear(mover: &Estimate, p: &BedPose, estimates: &[Estimate]) -> bool {
    estimates
        .iter()
        .filter(|e| e.id != mover.id)
        .all(|other| !meets(p, mover, other, 1.0, 0.02))
}

/// Whether a pillow of `size` at `pose` lies wholly on the bed, `margin_m` inside its edges.
fn footprint_on_bed(bed: &Bed, pose: &BedPose, size: &PillowSize, margin_m: f64) -> bool {
    let (s, c) = pose.theta_rad.sin_cos();
    let (hl, hw) = (size.length_m / 2.0, size.width_m / 2.0);
    [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .iter()
        .all(|(a, b)| bed.contains(pose.x_m + c * a - s * b, pose.y_m + s * a + c * b, margin_m))
}

/// Default strategy, for a pillow in R_A beyond R_P: a top-down grasp of its near part instead
/// of a drag, when that point is in R_P (1 cm inside) at the start and at the goal. Offsets
/// along the long axis up to 6 cm and the short axis up to 4 cm (the twin's off-centre grasps
/// hold 89% of the time at 7 cm, docs/twin.md), the smallest that works; in the pillow's frame.
pub fn off_centre_grasp(
    pose: &BedPose,
    size: &PillowSize,
    goal: &BedPose,
    regions: &Regions,
) -> Option<[f64; 2]> {
    near_part_grasp(pose, size, goal, regions, false)
}

/// [`off_centre_grasp`] for a short slide into R_P (to a drag's target, not the goal): also
/// towards a corner, 3-4.5 cm along and 3-4 cm across at once, at most 6 cm from the centre.
/// (Tried for every Move from beyond R_P, corner grasps slipped on slides of 40 cm to the goal.)
pub fn move_in_grasp(pose: &BedPose, size: &PillowSize, to: &BedPose, regions: &Regions) -> Option<[f64; 2]> {
    near_part_grasp(pose, size, to, regions, true)
}

fn near_part_grasp(
    pose: &BedPose,
    size: &PillowSize,
    goal: &BedPose,
    regions: &Regions,
    corners: bool,
) -> Option<[f64; 2]> {
    let inside = |x: f64, y: f64| placeable_within(regions, x, y, 0.01);
    let at = |p: &BedPose, o: [f64; 2]| {
        let (s, c) = p.theta_rad.sin_cos();
        (p.x_m + c * o[0] - s * o[1], p.y_m + s * o[0] + c * o[1])
    };
    let mut candidates: Vec<[f64; 2]> = Vec::new();
    for a in [0.03, 0.045, 0.06] {
        if a <= size.length_m / 2.0 - 0.03 {
            candidates.extend([[a, 0.0], [-a, 0.0]]);
        }
    }
    for b in [0.03, 0.04] {
        if b <= size.width_m / 2.0 - 0.025 {
            candidates.extend([[0.0, b], [0.0, -b]]);
        }
    }
    if corners {
        for a in [0.03, 0.045] {
            for b in [0.03, 0.04] {
                if a <= size.length_m / 2.0 - 0.03 && b <= size.width_m / 2.0 - 0.025 && a.hypot(b) <= 0.06 {
                    candidates.extend([[a, b], [a, -b], [-a, b], [-a, -b]]);
                }
            }
        }
    }
    candidates.sort_by(|p, q| p[0].hypot(p[1]).total_cmp(&q[0].hypot(q[1])));
    candidates.into_iter().find(|o| {
        let (sx, sy) = at(pose, *o);
        let (tx, ty) = at(goal, *o);
        inside(sx, sy) && inside(tx, ty)
    })
}

/// The goal a pillow is meant for is blocked while another pillow lies on it: its centre near
/// the goal or (default strategy) its footprint over the mover's footprint at the goal (seen
/// on the twin: a turned neighbour's corner reached over a goal, and the Move pushed it off
/// the bed).
fn blocked(goal: &BedPose, mover: &Estimate, estimates: &[Estimate], strategy: Strategy) -> bool {
    estimates.iter().filter(|e| e.id != mover.id).any(|e| {
        e.pose.distance_m(goal) < 0.5 * e.size.width_m.max(0.08) + 0.05
            || (strategy == Strategy::Default && meets(goal, mover, e, 0.9, 0.0))
    })
}

/// Whether `mover`, at `at`, meets `other`: both footprints taken as the larger of the two
/// pillows' sizes, scaled by `scale` and grown by `grow_m` (below 1 and 0: overlapping well
/// past touching; above: coming within that distance).
fn meets(at: &BedPose, mover: &Estimate, other: &Estimate, scale: f64, grow_m: f64) -> bool {
    let size = (
        scale * mover.size.length_m.max(other.size.length_m) + grow_m,
        scale * mover.size.width_m.max(other.size.width_m) + grow_m,
    );
    crate::serve::footprints_overlap(at, &other.pose, size)
}

/// Whether sliding `mover` straight to `goal` (turning on the way) sweeps its footprint
/// through another pillow's: that pillow would be pushed along (seen on the twin: a pillow
/// pushed off its place to the bed's edge, out of view).
fn path_crosses(mover: &Estimate, goal: &BedPose, estimates: &[Estimate], clutter: &[Clutter]) -> bool {
    sweep_overlap_m(mover, goal, estimates, clutter) > 0.0
}

/// The poses of `mover` sliding straight to `goal` (turning on the way), in steps of at most
/// 2 cm and 10° (the start left out), and the step's length.
fn sweep_poses(mover: &Estimate, goal: &BedPose) -> (Vec<BedPose>, f64) {
    let turn = pillow_protocol::geometry::half_turn_difference_rad(mover.pose.theta_rad, goal.theta_rad);
    let steps = (mover.pose.distance_m(goal) / 0.02)
        .ceil()
        .max((turn.abs() / 10f64.to_radians()).ceil())
        .max(1.0) as usize;
    let step_m = mover.pose.distance_m(goal) / steps as f64;
    let poses = (1..=steps)
        .map(|k| {
            let t = k as f64 / steps as f64;
            BedPose::new(
                mover.pose.x_m + t * (goal.x_m - mover.pose.x_m),
                mover.pose.y_m + t * (goal.y_m - mover.pose.y_m),
                mover.pose.theta_rad + t * turn,
            )
        })
        .collect();
    (poses, step_m.max(1e-3))
}

/// How far (metres of the slide, in 2 cm steps) `mover`'s footprint overlaps another pillow's
/// while sliding straight to `goal`: about how far that pillow would be pushed.
fn sweep_overlap_m(mover: &Estimate, goal: &BedPose, estimates: &[Estimate], clutter: &[Clutter]) -> f64 {
    weighted_overlap_m(mover, goal, estimates, clutter, &|_| 1.0, false)
}

/// [`sweep_overlap_m`] for a drag's pull: the flat folds it meets are carried too
/// ([`Clutter::is_flat`]).
fn drag_overlap_m(mover: &Estimate, goal: &BedPose, estimates: &[Estimate], clutter: &[Clutter]) -> f64 {
    weighted_overlap_m(mover, goal, estimates, clutter, &|_| 1.0, true)
}

/// [`sweep_overlap_m`] with each step (of the slide, or of a carried blob's path) counted at
/// the largest `weight` among the pillows it pushes; flat folds carried only `with_flat` (a
/// drag's pull, [`carried_push_m`]).
fn weighted_overlap_m(
    mover: &Estimate,
    goal: &BedPose,
    estimates: &[Estimate],
    clutter: &[Clutter],
    weight: &dyn Fn(&Estimate) -> f64,
    with_flat: bool,
) -> f64 {
    let (poses, step_m) = sweep_poses(mover, goal);
    let overlapping: f64 = poses
        .iter()
        .map(|at| {
            // a little smaller than the pillows: touching is not crossing
            estimates
                .iter()
                .filter(|e| e.id != mover.id && meets(at, mover, e, 0.9, 0.0))
                .map(weight)
                .fold(0.0, f64::max)
        })
        .sum();
    overlapping * step_m + carried_push_m(mover, &poses, estimates, clutter, weight, with_flat)
}

/// How far the clutter that `mover` meets on its slide through `poses` (from
/// [`sweep_poses`]) would push other pillows: each blob the footprint reaches is carried at its
/// leading edge for the rest of the slide, and its straight path then counts, 1 cm at a time,
/// where its centre lies inside another pillow's footprint (at the largest `weight` of those).
/// Seen on the twin: a drag carried toys 20 cm into a pillow on the pull's line and pushed it
/// over the bed's near edge. The flat blanket folds ([`Clutter::is_flat`]) count only
/// `with_flat`, for a drag's pull: seen on the twin (four-pillow seed 194), a drag carried one
/// 16 cm and it pushed a pillow placed by the near edge over it.
fn carried_push_m(
    mover: &Estimate,
    poses: &[BedPose],
    estimates: &[Estimate],
    clutter: &[Clutter],
    weight: &dyn Fn(&Estimate) -> f64,
    with_flat: bool,
) -> f64 {
    carried_paths(mover, poses, clutter, with_flat)
        .iter()
        .map(|(c, dx, dy)| {
            let steps = (dx.hypot(*dy) / 0.01).ceil() as usize;
            if steps == 0 {
                return 0.0;
            }
            let step_m = dx.hypot(*dy) / steps as f64;
            (1..=steps)
                .map(|j| {
                    let t = j as f64 / steps as f64;
                    let at = Clutter {
                        x_m: c.x_m + t * dx,
                        y_m: c.y_m + t * dy,
                        ..*c
                    };
                    estimates
                        .iter()
                        .filter(|e| e.id != mover.id && clutter_in_footprint(&e.pose, &at, e, 0.0))
                        .map(weight)
                        .fold(0.0, f64::max)
                })
                .sum::<f64>()
                * step_m
        })
        .sum()
}

/// Whether blob `c`'s centre lies within `e`'s footprint at `at`, grown by `grow_m`.
fn clutter_in_footprint(at: &BedPose, c: &Clutter, e: &Estimate, grow_m: f64) -> bool {
    let (dx, dy) = (c.x_m - at.x_m, c.y_m - at.y_m);
    let (s, co) = at.theta_rad.sin_cos();
    let (along, across) = (co * dx + s * dy, -s * dx + co * dy);
    along.abs() <= 0.5 * e.size.length_m + grow_m && across.abs() <= 0.5 * e.size.width_m + grow_m
}

/// The clutter `mover` carries on its slide through `poses` ([`carried_push_m`]): each blob its
/// footprint reaches (grown by the blob's radius), with how far it is carried from where it
/// lies (the rest of the slide from the pose before it was reached).
fn carried_paths(
    mover: &Estimate,
    poses: &[BedPose],
    clutter: &[Clutter],
    with_flat: bool,
) -> Vec<(Clutter, f64, f64)> {
    let Some(end) = poses.last() else {
        return Vec::new();
    };
    clutter
        .iter()
        .filter(|c| with_flat || !c.is_flat())
        .filter_map(|c| {
            let k = poses
                .iter()
                .position(|at| clutter_in_footprint(at, c, mover, c.radius_m))?;
            let from = if k == 0 { &mover.pose } else { &poses[k - 1] };
            Some((*c, end.x_m - from.x_m, end.y_m - from.y_m))
        })
        .collect()
}

/// `estimates` after the blobs a drag of `mover` through `poses` carries ([`carried_paths`],
/// the flat folds included) push the pillows their centres come into: each such pillow moved on
/// by the rest of the blob's carry, from where its centre first lies in the footprint. Seen on
/// the twin (four-pillow held-out seed 381): a drag carried a flat fold 12 cm towards the near
/// edge, into a pillow placed there, and pushed it 5 cm, off the bed.
fn carried_pushed(
    mover: &Estimate,
    poses: &[BedPose],
    estimates: &[Estimate],
    clutter: &[Clutter],
) -> Vec<Estimate> {
    let mut out = estimates.to_vec();
    for (c, dx, dy) in carried_paths(mover, poses, clutter, true) {
        let steps = (dx.hypot(dy) / 0.01).ceil() as usize;
        for e in out.iter_mut().filter(|e| e.id != mover.id) {
            let entered = (1..=steps).find(|&j| {
                let t = j as f64 / steps as f64;
                let at = Clutter {
                    x_m: c.x_m + t * dx,
                    y_m: c.y_m + t * dy,
                    ..c
                };
                clutter_in_footprint(&e.pose, &at, e, 0.0)
            });
            if let Some(j) = entered {
                let rest = 1.0 - j as f64 / steps as f64;
                e.pose.x_m += rest * dx;
                e.pose.y_m += rest * dy;
            }
        }
    }
    out
}

/// How far `mover`'s footprint (grown by 1 cm) touches other pillows while sliding straight
/// to `goal`, summed over the pillows it touches, each weighted by how much a nudge costs it:
/// 3 for one outside R_P (a nudge can take it out of R_A, or off the bed), 1 otherwise. Seen
/// on the twin: pillows placed beside one waiting in R_A's outer band pushed it 3 cm out of
/// R_A (unreachable), or over the bed's side, although no footprint crossed another's.
fn sweep_contact_m(mover: &Estimate, goal: &BedPose, estimates: &[Estimate], regions: &Regions) -> f64 {
    let (poses, step_m) = sweep_poses(mover, goal);
    estimates
        .iter()
        .filter(|e| e.id != mover.id)
        .map(|other| {
            let touching = poses
                .iter()
                .filter(|at| meets(at, mover, other, 1.0, 0.01))
                .count();
            nudge_weight(regions, other) * touching as f64 * step_m
        })
        .sum()
}

/// How far (metres of cost) the look-ahead counts a pillow that an action would push off
/// the bed or out of reach ([`pushes_lost`]): more than any plan's slides through others.
const LOST_COST_M: f64 = 1.0;

/// How far (metres of cost) the look-ahead counts a drag whose gripper would come down on
/// another pillow ([`drag_lands_on_pillow`]).
const LANDING_COST_M: f64 = 0.3;

/// Whether a drag of `mover` would bring the gripper down on another pillow at every grasp
/// shift the host may choose ([`crate::clutter::LandingParams::shifts_m`]): the middle of the
/// patch in front of the grasp ([`crate::clutter::landing_height_m`]'s) inside another's
/// footprint grown by 1 cm, on the first approach the edge would take. Seen on the twin: the
/// gripper came down on the pillow lying in front, pushed both away and closed on nothing,
/// drag after drag, until the dragged one was out of reach.
fn drag_lands_on_pillow(mover: &Estimate, estimates: &[Estimate]) -> bool {
    let params = crate::clutter::LandingParams::default();
    let inset = niryo_one::regions::DRAG_EDGE_INSET_M;
    let back = inset + 0.5 * (params.from_edge_m + params.to_edge_m);
    params.shifts_m.iter().all(|&shift| {
        niryo_one::regions::drag_approaches(
            [mover.pose.x_m, mover.pose.y_m],
            mover.pose.theta_rad,
            mover.size.length_m,
            mover.size.width_m,
            inset,
            shift,
        )
        .first()
        .is_some_and(|a| {
            let (x, y) = (
                a.grasp_m[0] - a.yaw_rad.cos() * back,
                a.grasp_m[1] - a.yaw_rad.sin() * back,
            );
            estimates
                .iter()
                .filter(|o| o.id != mover.id)
                .any(|o| crate::clutter::near_pillow(o, x, y, 0.01))
        })
    })
}

/// How far (metres) a pushed pillow's footprint may hang over the bed's edge before it
/// counts as lost. Seen on the twin: pillows pushed until 5-6 cm hung over the near edge fell
/// off (a push goes on while the slide does).
const LOST_OVERHANG_M: f64 = 0.03;

/// The friction cone's half-angle of fabric on fabric (μ ≈ 0.6, as the twin's blanket and
/// pillowcases), for [`pushed`].
const PUSH_CONE_RAD: f64 = 0.54;

/// The footprint [`meets`] compares at 0.9 scale, for [`pushed`].
fn mover_size(mover: &Estimate, other: &Estimate) -> (f64, f64) {
    (
        0.9 * mover.size.length_m.max(other.size.length_m),
        0.9 * mover.size.width_m.max(other.size.width_m),
    )
}

/// The normal (radians, pointing from the mover at `at` to the pillow at `other`, both of
/// footprint `size`) of the contact a motion along `motion_rad` made: of the four
/// separating-axis directions (each footprint's two axes), the one the motion crossed last
/// into overlap, that is the least overlap per unit of motion along it; where the motion
/// approaches along none, or the two overlapped before the slide's `travelled_m` began, the
/// least overlap (the separating-axis normal).
fn contact_normal_rad(
    at: &BedPose,
    other: &BedPose,
    size: (f64, f64),
    motion_rad: f64,
    travelled_m: f64,
) -> f64 {
    let half = (size.0 / 2.0, size.1 / 2.0);
    let (mx, my) = (motion_rad.cos(), motion_rad.sin());
    let (dx, dy) = (other.x_m - at.x_m, other.y_m - at.y_m);
    // the half extent along axis (ux, uy) of a footprint at angle theta
    let extent = |theta: f64, ux: f64, uy: f64| {
        let (s, c) = theta.sin_cos();
        half.0 * (c * ux + s * uy).abs() + half.1 * (-s * ux + c * uy).abs()
    };
    let mut by_motion: Option<(f64, f64)> = None;
    let mut by_overlap: Option<(f64, f64)> = None;
    for theta in [at.theta_rad, other.theta_rad] {
        for a in [theta, theta + std::f64::consts::FRAC_PI_2] {
            let (mut ux, mut uy) = (a.cos(), a.sin());
            if ux * dx + uy * dy < 0.0 {
                (ux, uy) = (-ux, -uy);
            }
            let overlap =
                extent(at.theta_rad, ux, uy) + extent(other.theta_rad, ux, uy) - (ux * dx + uy * dy);
            let angle = uy.atan2(ux);
            if by_overlap.is_none_or(|(o, _)| overlap < o) {
                by_overlap = Some((overlap, angle));
            }
            let approach = mx * ux + my * uy;
            if approach > 1e-6 {
                let t = overlap.max(0.0) / approach;
                if by_motion.is_none_or(|(b, _)| t < b) {
                    by_motion = Some((t, angle));
                }
            }
        }
    }
    by_motion
        .filter(|(t, _)| *t <= travelled_m + 1e-9)
        .or(by_overlap)
        .map_or(dy.atan2(dx), |(_, a)| a)
}

/// Where the others end after `mover` slides through `poses` (from [`sweep_poses`]): a
/// quasi-static push. At each step a pillow the footprint meets (as [`weighted_overlap_m`]) is
/// moved 5 mm at a time until they no longer meet (10 cm a step at most): along the mover's
/// motion while that lies within the friction cone of the contact's normal, else along the
/// cone's edge nearest the motion. The normal is that of the face the motion met first
/// ([`contact_normal_rad`]), so a pillow met by the mover's leading face rides ahead of it for
/// the rest of the slide, even where the two overlap by a corner, and one met by the mover's
/// side is pushed aside and let go (one met by a turn in place, along the line between the
/// centres). Seen on the twin: a drag met a pillow placed near its line and carried it 20 cm,
/// over the bed's near edge, where the two footprints overlapped for half that; and in
/// `sim/examples/clip_push.rs`, a 20 × 13 cm pillow slid 23 cm across its long axis carried a
/// pillow whose end it overlapped by 0.5-6.5 cm 25-38 cm along, over the near edge, where the
/// centre-to-centre normal this model used before let it go after 1-4 cm.
///
/// `reach_m(e)` above 0: pillow `e` is met, and pushed until clear, while the footprints come
/// within that of each other (one already that near the mover where it starts is met as
/// above: sliding away from a neighbour does not push it). `reach_m` is asked once per pillow,
/// where the slide starts.
fn pushed(
    mover: &Estimate,
    poses: &[BedPose],
    estimates: &[Estimate],
    reach_m: &dyn Fn(&Estimate) -> f64,
) -> Vec<Estimate> {
    let reach: Vec<f64> = estimates
        .iter()
        .map(|e| match reach_m(e) {
            r if r > 0.0 && !meets(&mover.pose, mover, e, 1.0, r) => r,
            _ => 0.0,
        })
        .collect();
    let meet = |at: &BedPose, e: &Estimate, r: f64| {
        if r > 0.0 {
            meets(at, mover, e, 1.0, r)
        } else {
            meets(at, mover, e, 0.9, 0.0)
        }
    };
    let mut out = estimates.to_vec();
    let mut prev = mover.pose;
    for at in poses {
        let motion = (at.y_m - prev.y_m).atan2(at.x_m - prev.x_m);
        let moves = (at.x_m - prev.x_m).hypot(at.y_m - prev.y_m) > 1e-6;
        prev = *at;
        for (e, &r) in out.iter_mut().zip(&reach).filter(|(e, _)| e.id != mover.id) {
            if !meet(at, e, r) {
                continue;
            }
            let normal = if moves {
                contact_normal_rad(
                    at,
                    &e.pose,
                    mover_size(mover, e),
                    motion,
                    mover.pose.distance_m(at),
                )
            } else {
                (e.pose.y_m - at.y_m).atan2(e.pose.x_m - at.x_m)
            };
            let off = pillow_protocol::geometry::wrap_full_turn_rad(motion - normal);
            let dir = if !moves || off.abs() >= std::f64::consts::FRAC_PI_2 {
                normal
            } else if off.abs() <= PUSH_CONE_RAD {
                motion
            } else {
                normal + PUSH_CONE_RAD.copysign(off)
            };
            let (s, c) = dir.sin_cos();
            for _ in 0..20 {
                if !meet(at, e, r) {
                    break;
                }
                e.pose.x_m += 0.005 * c;
                e.pose.y_m += 0.005 * s;
            }
        }
    }
    out
}

/// How many pillows `action` on `mover` would push off the bed or out of the arm's reach
/// ([`slides_lose`], through a Move's via if it has one).
fn pushes_lost(
    mover: &Estimate,
    action: &Action,
    estimates: &[Estimate],
    regions: &Regions,
    bed: Option<&Bed>,
    clutter: &[Clutter],
) -> usize {
    let carried = if carries_flat_folds(action) { clutter } else { &[] };
    slides_lose(mover, &action_legs(action), estimates, regions, bed, carried)
}

/// How near (m) a slide's footprint may come to a pillow outside R_P before [`slides_lose`]
/// counts it pushed, as far as keeps it that far clear. Seen on the twin (four-pillow seeds 183,
/// 266 and 342): pillows slid to goals whose footprints came within 1-3 mm of one waiting in
/// R_A's outer band, not overlapping, pushed it 2-5 cm out of R_A.
const OUTER_BAND_REACH_M: f64 = 0.03;

/// The reach [`slides_lose`] gives pillow `e` in [`pushed`]: [`OUTER_BAND_REACH_M`] outside R_P,
/// none (past touching) inside it.
fn outer_band_reach_m(regions: &Regions, e: &Estimate) -> f64 {
    if regions.in_placeable(e.pose.x_m, e.pose.y_m) {
        0.0
    } else {
        OUTER_BAND_REACH_M
    }
}

/// How many pillows sliding `mover` straight through `legs` in turn ([`pushed`]: one
/// outside R_P met within [`OUTER_BAND_REACH_M`], the others past touching) would leave
/// hanging more than [`LOST_OVERHANG_M`] over the bed's edge (off the near edge it falls out of
/// view) or out of the arm's reach ([`reachable`]) that were on the bed and in reach before.
/// `bed` `None`: only reach is checked.
fn slides_lose(
    mover: &Estimate,
    legs: &[BedPose],
    estimates: &[Estimate],
    regions: &Regions,
    bed: Option<&Bed>,
    carried: &[Clutter],
) -> usize {
    let mut now = estimates.to_vec();
    let mut from = *mover;
    let reach_m = |e: &Estimate| outer_band_reach_m(regions, e);
    for to in legs {
        let poses = sweep_poses(&from, to).0;
        now = pushed(&from, &poses, &now, &reach_m);
        now = carried_pushed(&from, &poses, &now, carried);
        from = Estimate { pose: *to, ..from };
    }
    let kept = |e: &Estimate| {
        bed.is_none_or(|b| footprint_on_bed(b, &e.pose, &e.size, -LOST_OVERHANG_M))
            && reachable(regions, e, Strategy::Default)
    };
    estimates
        .iter()
        .zip(&now)
        .filter(|(before, after)| before.id != mover.id && kept(before) && !kept(after))
        .count()
}

/// What a nudge costs pillow `e` in the look-ahead: 3 outside R_P (it can take it out of R_A,
/// or off the bed), 1 otherwise.
fn nudge_weight(regions: &Regions, e: &Estimate) -> f64 {
    if regions.in_placeable(e.pose.x_m, e.pose.y_m) {
        1.0
    } else {
        3.0
    }
}

/// A via point for sliding `mover` to `goal` round the other pillows: both legs (the first
/// turning it halfway) sweep through none, the via 3 cm inside R_P (the edge's grid wants 2); the shortest such detour
/// within 16 cm of the straight path's middle, or `None`.
pub fn detour(
    mover: &Estimate,
    goal: &BedPose,
    estimates: &[Estimate],
    regions: &Regions,
    clutter: &[Clutter],
) -> Option<BedPose> {
    let turn = pillow_protocol::geometry::half_turn_difference_rad(mover.pose.theta_rad, goal.theta_rad);
    let (mx, my) = (
        (mover.pose.x_m + goal.x_m) / 2.0,
        (mover.pose.y_m + goal.y_m) / 2.0,
    );
    // the angle at the via: halfway, as at the start, as at the goal, or the long side along
    // the way (narrowest to pass between pillows); the first that clears, in that order
    let (dx, dy) = (goal.x_m - mover.pose.x_m, goal.y_m - mover.pose.y_m);
    let along = dy.atan2(dx);
    let angles = [
        mover.pose.theta_rad + turn / 2.0,
        mover.pose.theta_rad,
        goal.theta_rad,
        along,
    ];
    let mut best: Option<(f64, BedPose)> = None;
    for i in -8i32..=8 {
        for j in -8i32..=8 {
            let (x, y) = (mx + 0.02 * i as f64, my + 0.02 * j as f64);
            let length = (x - mover.pose.x_m).hypot(y - mover.pose.y_m) + (x - goal.x_m).hypot(y - goal.y_m);
            if best.as_ref().is_some_and(|(b, _)| length >= *b) || !placeable_within(regions, x, y, 0.03) {
                continue;
            }
            let clear = angles.iter().map(|a| BedPose::new(x, y, *a)).find(|via| {
                let at_via = Estimate { pose: *via, ..*mover };
                !path_crosses(mover, via, estimates, clutter)
                    && !path_crosses(&at_via, goal, estimates, clutter)
            });
            if let Some(via) = clear {
                best = Some((length, via));
            }
        }
    }
    best.map(|(_, v)| v)
}

/// Whether `mover`'s footprint (its own size, grown by 5 mm) meets another pillow's anywhere
/// on the straight slide, turning on the way, to `to`.
fn sweep_touches(mover: &Estimate, to: &BedPose, estimates: &[Estimate]) -> bool {
    let (poses, _) = sweep_poses(mover, to);
    poses.iter().any(|at| {
        estimates
            .iter()
            .filter(|e| e.id != mover.id)
            .any(|other| meets(at, mover, other, 1.0, 0.005))
    })
}

/// A via where `mover` turns to the goal's angle clear of every other pillow: the slide
/// there, turning on the way, touches none ([`sweep_touches`]), and the slide on to `goal`
/// at that angle pushes none ([`path_crosses`]); the via 3 cm inside R_P, within 16 cm of the
/// pillow and at least [`TURN_LEG_AFTER_NO_PROGRESS_M`] (and 1 cm per 20° of the turn,
/// [`TURN_SLIDE_M_PER_RAD`]) from it; the shortest such way. For a pillow whose Move left it
/// where it was ([`Tried::no_progress`]).
pub fn turn_room_via(
    mover: &Estimate,
    goal: &BedPose,
    estimates: &[Estimate],
    regions: &Regions,
    clutter: &[Clutter],
) -> Option<BedPose> {
    let (_, leg_m) = turn_and_leg(mover, goal, TURN_LEG_AFTER_NO_PROGRESS_M);
    let mut best: Option<(f64, BedPose)> = None;
    for i in -8i32..=8 {
        for j in -8i32..=8 {
            let via = BedPose::new(
                mover.pose.x_m + 0.02 * i as f64,
                mover.pose.y_m + 0.02 * j as f64,
                goal.theta_rad,
            );
            let length = mover.pose.distance_m(&via) + via.distance_m(goal);
            if best.as_ref().is_some_and(|(b, _)| length >= *b)
                || via.distance_m(&mover.pose) < leg_m - 1e-9
                || !placeable_within(regions, via.x_m, via.y_m, 0.03)
            {
                continue;
            }
            let at_via = Estimate { pose: via, ..*mover };
            if !sweep_touches(mover, &via, estimates) && !path_crosses(&at_via, goal, estimates, clutter) {
                best = Some((length, via));
            }
        }
    }
    best.map(|(_, v)| v)
}

/// A slide turns its pillow fully only while it also moves it at least this far per radian
/// of the turn (1 cm per 20°). Measured on the twin in isolation (`sim/examples/turn_fold.rs`):
/// a 60° turn in place turned the pillow 32-35°, 16-39° with a blanket fold against it; the
/// same turn on a 4 cm slide 56°, and on the way to a via 2-10 cm off and back 58-62°. Moving,
/// the fabric's friction opposes the motion along the slide, and little of it the turn.
pub const TURN_SLIDE_M_PER_RAD: f64 = 0.01 / (20.0 * std::f64::consts::PI / 180.0);

/// Turns smaller than this are left to the straight slide (and the fine move's overshoot).
const TURN_ON_THE_WAY_MIN_RAD: f64 = 20.0 * std::f64::consts::PI / 180.0;

/// The shortest leg a turn on the way takes ([`turn_on_the_way_via`]).
pub const TURN_LEG_MIN_M: f64 = 0.03;

/// The size of `mover`'s turn to `goal`'s angle (the shorter way, under a half turn), and the
/// slide that turn wants: [`TURN_SLIDE_M_PER_RAD`] of it, `min_leg_m` at least.
fn turn_and_leg(mover: &Estimate, goal: &BedPose, min_leg_m: f64) -> (f64, f64) {
    let turn =
        pillow_protocol::geometry::half_turn_difference_rad(mover.pose.theta_rad, goal.theta_rad).abs();
    (turn, (turn * TURN_SLIDE_M_PER_RAD).max(min_leg_m))
}

/// The shortest leg the next turn of a pillow whose last Move left it no nearer its goal
/// takes ([`Tried::no_progress`], [`turn_room_via`], [`turn_on_the_way_via`]): with a blanket
/// fold dropped beside the pillow, a turn on the way to a via 4 cm off made 47-60° of 61°,
/// 8 cm off 58-63° (`sim/examples/turn_fold.rs`); seen on the twin (seeds 125 and 157 of the
/// four-pillow bench), five Moves through vias 2 cm off turned their pillow 0-10° each.
pub const TURN_LEG_AFTER_NO_PROGRESS_M: f64 = 0.06;

/// A via that makes a turn on the way for a Move whose straight slide moves the pillow too
/// little for its turn ([`TURN_SLIDE_M_PER_RAD`]): the pillow turns to the goal's angle on a
/// first leg that long (at least `min_leg_m`: [`TURN_LEG_MIN_M`], or
/// [`TURN_LEG_AFTER_NO_PROGRESS_M`] once a Move left the pillow no nearer its goal), then
/// slides to the goal at that angle. Neither leg
/// sweeps through another pillow ([`path_crosses`]: touching is allowed, as a pillow already
/// touching a neighbour would otherwise never turn), the via 3 cm inside R_P; the shortest
/// such way, of those equally short the one farthest from the other pillows. `None` for a
/// turn under 20°, a slide long enough, or where no via clears.
pub fn turn_on_the_way_via(
    mover: &Estimate,
    goal: &BedPose,
    estimates: &[Estimate],
    regions: &Regions,
    clutter: &[Clutter],
    min_leg_m: f64,
) -> Option<BedPose> {
    let (turn, leg_m) = turn_and_leg(mover, goal, min_leg_m);
    if turn < TURN_ON_THE_WAY_MIN_RAD || mover.pose.distance_m(goal) >= leg_m {
        return None;
    }
    let others: Vec<&Estimate> = estimates.iter().filter(|e| e.id != mover.id).collect();
    let clearance = |x: f64, y: f64| {
        others
            .iter()
            .map(|e| (e.pose.x_m - x).hypot(e.pose.y_m - y))
            .fold(f64::INFINITY, f64::min)
    };
    // (total length in 5 mm bins, minus the clearance, the via)
    let mut best: Option<(i64, f64, BedPose)> = None;
    for ring in 0..3 {
        let r = leg_m + 0.02 * ring as f64;
        for k in 0..24 {
            let a = k as f64 * std::f64::consts::TAU / 24.0;
            let via = BedPose::new(
                mover.pose.x_m + r * a.cos(),
                mover.pose.y_m + r * a.sin(),
                goal.theta_rad,
            );
            let bin = ((r + via.distance_m(goal)) / 0.005).round() as i64;
            let clear = clearance(via.x_m, via.y_m);
            if best.as_ref().is_some_and(|(b, c, _)| (bin, -clear) >= (*b, -*c))
                || !placeable_within(regions, via.x_m, via.y_m, 0.03)
            {
                continue;
            }
            let at_via = Estimate { pose: via, ..*mover };
            if !path_crosses(mover, &via, estimates, clutter)
                && !path_crosses(&at_via, goal, estimates, clutter)
            {
                best = Some((bin, clear, via));
            }
        }
    }
    best.map(|(_, _, v)| v)
}

/// Whether a Move of a pillow from `before` left it at `after` no nearer its goal where it
/// had to be: the angle (outside ε) reduced by less than a quarter and 5°, or the distance
/// (outside ε) by less than a quarter and 1 cm.
fn no_progress(before: &BedPose, after: &BedPose, goal: &BedPose, tolerance: &Tolerance) -> bool {
    let angle =
        |p: &BedPose| pillow_protocol::geometry::half_turn_difference_rad(p.theta_rad, goal.theta_rad).abs();
    let (a0, a1) = (angle(before), angle(after));
    let (d0, d1) = (before.distance_m(goal), after.distance_m(goal));
    (a0 > tolerance.angle_rad && a0 - a1 < (a0 / 4.0).max(5f64.to_radians()))
        || (d0 > tolerance.position_m && d0 - d1 < (d0 / 4.0).max(0.01))
}

/// What the task has learnt about particular pillows (by id) from the edge's answers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tried {
    /// Not acted on again (unreachable, out of actions).
    pub given_up: Vec<u32>,
    /// The default's own action was tried once (an off-centre grasp, or a drag that ends off
    /// the paper's line or grasps off its edge's middle and was refused): the paper's action
    /// next time.
    pub no_offset: Vec<u32>,
    /// A centre Move was refused for the arm's kinematics: drag it in first (towards the
    /// base), then move it.
    pub drag_first: Vec<u32>,
    /// A Move through a via (a detour or the fine move's overshoot) was refused: straight.
    pub straight: Vec<u32>,
    /// Acted on while already within ε of its goal (to get within [`Policy::aim`] of it):
    /// within ε is enough from now on.
    pub refined: Vec<u32>,
    /// Its last Move left it no nearer its goal (a turn whose corners meet a neighbour: seen
    /// on the twin, the same Move seven times, 2° a time): the next one turns it where there
    /// is room ([`turn_room_via`]).
    pub no_progress: Vec<u32>,
    /// Moved aside once to make way for the others ([`Decision::MakeWay`]): not again.
    pub made_way: Vec<u32>,
    /// The grasp shifts ([`PillowDrag::grasp_shift_m`]) of its drags, since it last moved,
    /// that left it where it was (seen on the twin: the fingers closed on nothing at the same
    /// grasp eight drags in a row): the next drag grasps elsewhere along the edge
    /// ([`crate::clutter::drag_landing`]).
    pub stuck_drags: BTreeMap<u32, Vec<f64>>,
    /// Pairs of goals whose pillows, once placed, were pushed off by the other's action
    /// ([`Spacing`]): aimed further apart ([`spread_goals`]).
    pub spaced: Vec<Spacing>,
}

/// Default strategy: two goals a pillow placed on one was pushed off by the action of the
/// other's pillow, `push_m` (its largest such displacement). Seen on the twin: two pillows on
/// goals 2-4 cm apart, with a blanket fold lying flat between them (too low for the clutter
/// the host sees), pushed each other 3-5 cm off their goals, Move after Move, until one had
/// used its actions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spacing {
    pub goals: (usize, usize),
    pub push_m: f64,
}

/// A pillow placed at a decision: its id, its goal (an index into the task's goals) and its
/// pose on the estimates.
pub type PlacedPillow = (u32, usize, BedPose);

/// How far a placed pillow must be displaced by another's action to space their goals.
pub const SPACING_PUSH_MIN_M: f64 = 0.01;
/// Goals spaced only where their footprints (the nominal pillow) come within this of each
/// other: a push from further off is a slide through, which the look-ahead weighs.
pub const SPACING_GAP_M: f64 = 0.08;
/// The most a goal's aimed point moves from the goal ([`spread_goals`]), as a share of ε.
pub const SPREAD_MAX_OF_EPSILON: f64 = 0.6;

/// Records in `spaced` that the action of the pillow on goal `mover_goal` pushed a pillow off
/// its goal: each `before` (a pillow other than the mover, placed at that decision: its id,
/// goal and pose) that is now displaced by [`SPACING_PUSH_MIN_M`] or more and no longer within
/// the aim ([`Policy::aim`] of ε) of its goal, where the two goals' footprints come within
/// [`SPACING_GAP_M`]. A pair seen again keeps its largest push.
pub fn note_pushed_off(
    spaced: &mut Vec<Spacing>,
    mover_goal: usize,
    before: &[PlacedPillow],
    estimates: &[Estimate],
    goals: &[BedPose],
    policy: &Policy,
) {
    let aim = policy.aim_tolerance();
    let near = (NOMINAL_LENGTH_M + SPACING_GAP_M, NOMINAL_WIDTH_M + SPACING_GAP_M);
    for (id, g, was) in before {
        let Some(now) = estimates.iter().find(|e| e.id == *id) else {
            continue;
        };
        let push_m = was.distance_m(&now.pose);
        if *g == mover_goal
            || push_m < SPACING_PUSH_MIN_M
            || aim.accepts(&now.pose, &goals[*g])
            || !crate::serve::footprints_overlap(&goals[*g], &goals[mover_goal], near)
        {
            continue;
        }
        let pair = ((*g).min(mover_goal), (*g).max(mover_goal));
        match spaced.iter_mut().find(|s| s.goals == pair) {
            Some(s) => s.push_m = s.push_m.max(push_m),
            None => spaced.push(Spacing { goals: pair, push_m }),
        }
    }
}

/// Decides the next action. `tried.given_up` pillows are not acted on again.
///
/// The `paper` strategy takes the first candidate by id. The `default` strategy looks ahead:
/// for each candidate it plays the rest of the task out on the estimates (every later step the
/// first candidate, each action ending exactly where it aims) and takes the candidate whose
/// plan slides pillows through others least (seen on the twin: a pillow placed first on the
/// other's way was pushed off the bed by that pillow's later slide or drag).
pub fn decide(
    estimates: &[Estimate],
    goals: &[BedPose],
    regions: &Regions,
    policy: &Policy,
    tried: &Tried,
    clutter: &[Clutter],
) -> (Decision, Vec<Option<usize>>) {
    // where each goal's pillow is aimed: the same for every candidate and look-ahead step
    let aimed = spread_goals(goals, regions, policy, &tried.spaced);
    let (ordered, goal_of) = match candidates(estimates, goals, &aimed, regions, policy, tried, clutter) {
        Candidates::Finished(goal_of) => return (Decision::Finished, goal_of),
        Candidates::Ordered(c, goal_of) => (c, goal_of),
    };
    let cost = |c: &Candidate| plan_cost(estimates, goals, &aimed, regions, policy, tried, c, clutter);
    // the pick, and (default) its plan's cost
    let (pick, best) = if policy.strategy == Strategy::Default && ordered.len() > 1 {
        // the unblocked ones first (a blocked goal waits for the pillow on it)
        let unblocked = ordered.iter().filter(|c| !c.blocked).count();
        let mut pool = if unblocked > 0 { unblocked } else { ordered.len() };
        // `None`: not a choice
        let mut costs: Vec<Option<PlanCost>> = ordered[..pool].iter().map(|c| Some(cost(c))).collect();
        let total = |c: &Option<PlanCost>| c.map_or(f64::INFINITY, |c| c.total_m());
        let least = |costs: &[Option<PlanCost>]| {
            (0..costs.len()).fold(0, |best, k| {
                if total(&costs[k]) + 1e-9 < total(&costs[best]) {
                    k
                } else {
                    best
                }
            })
        };
        if total(&costs[least(&costs)]) >= LOST_COST_M && pool < ordered.len() {
            // every unblocked plan pushes a pillow off the bed or out of reach: a drag that
            // waits (its target cannot end clear) goes first if its plan loses none (seen on
            // the twin: the one unblocked Move slid a pillow through another, which the pillow
            // dragged in after it then carried over the near edge). Not a Move onto a pillow
            // lying on its goal: that pushes the pillow further than the look-ahead's push
            // model (seen: 12 cm, towards the bed's side, where it was lost).
            costs.extend(ordered[pool..].iter().map(|c| {
                drag_in_target(&estimates[c.index], &c.action, &aimed[c.goal], regions)
                    .map(|_| cost(c))
                    .filter(|m| m.total_m() < LOST_COST_M)
            }));
            pool = ordered.len();
            tracing::debug!(
                costs = ?costs.iter().map(total).collect::<Vec<_>>(),
                "every unblocked plan loses a pillow: the waiting drags weighed too"
            );
        }
        // the least pushing plan; the greedy order among equals
        debug_assert_eq!(costs.len(), pool);
        let k = least(&costs);
        (k, costs[k])
    } else if policy.strategy == Strategy::Default {
        (0, ordered.first().map(cost))
    } else {
        (0, None)
    };
    // default: when even that plan loses a pillow, brings a drag's gripper down on one or
    // leaves a dragged pillow over another, a pillow moved aside first where the plan after it
    // does fewer of those and costs less
    let best = best.filter(|b| b.harms() > 0);
    if let Some(best) = best
        && let Some((c, staged)) = make_way(
            estimates, goals, &aimed, regions, policy, tried, clutter, &goal_of,
        )
        && staged.harms() < best.harms()
        && staged.total_m() < best.total_m()
    {
        tracing::debug!(
            ?best,
            ?staged,
            pillow = estimates[c.index].id,
            "the plan chosen harms a pillow: one is moved aside first"
        );
        return (
            Decision::MakeWay {
                pillow: estimates[c.index].id,
                goal: c.goal,
                action: c.action,
            },
            goal_of,
        );
    }
    match ordered.into_iter().nth(pick) {
        Some(c) => (
            Decision::Act {
                pillow: estimates[c.index].id,
                goal: c.goal,
                action: c.action,
            },
            goal_of,
        ),
        None => (Decision::Stuck, goal_of),
    }
}

/// Default strategy: a Move of one pillow in R_P aside, to where it lies 2 cm clear of every
/// other pillow and slides there through none, pushing none off, with the plan after it
/// ([`plan_cost`], the pillow later slid from there to its goal) that harms least
/// ([`PlanCost::harms`]), then costs least; and that plan's cost. The places tried lie within
/// 24 cm of the pillow, in 2 cm steps, nearest first, ten at most per pillow; a pillow already
/// moved aside once in the task is not tried. Seen on the twin: with every pillow's goal or
/// drag target blocked by another, the least pushing of those actions dragged a pillow through
/// one lying between it and the robot, or brought the gripper down on it, and the pillow in
/// front was carried over the near edge or the drag closed on nothing, again and again.
#[allow(clippy::too_many_arguments)]
fn make_way(
    estimates: &[Estimate],
    goals: &[BedPose],
    aimed: &[BedPose],
    regions: &Regions,
    policy: &Policy,
    tried: &Tried,
    clutter: &[Clutter],
    goal_of: &[Option<usize>],
) -> Option<(Candidate, PlanCost)> {
    let mut best: Option<(Candidate, PlanCost)> = None;
    for (i, e) in estimates.iter().enumerate() {
        let Some(g) = goal_of[i] else { continue };
        if !regions.in_placeable(e.pose.x_m, e.pose.y_m)
            || tried.given_up.contains(&e.id)
            || tried.made_way.contains(&e.id)
        {
            continue;
        }
        let mut places: Vec<(f64, BedPose)> = Vec::new();
        for a in -12i32..=12 {
            for b in -12i32..=12 {
                let p = BedPose::new(
                    e.pose.x_m + 0.02 * a as f64,
                    e.pose.y_m + 0.02 * b as f64,
                    e.pose.theta_rad,
                );
                let d = p.distance_m(&e.pose);
                if !(0.03..=0.24 + 1e-9).contains(&d) {
                    continue;
                }
                if placeable_within(regions, p.x_m, p.y_m, 0.03)
                    && policy
                        .bed
                        .as_ref()
                        .is_none_or(|bed| footprint_on_bed(bed, &p, &e.size, 0.02))
                    && ends_clear(e, &p, estimates)
                {
                    places.push((d, p));
                }
            }
        }
        places.sort_by(|x, y| x.0.total_cmp(&y.0));
        let pillow = PillowRef {
            id: e.id,
            pose: e.pose,
            size: e.size,
        };
        let mut after = tried.clone();
        after.made_way.push(e.id);
        for (_, p) in places
            .into_iter()
            .filter(|(_, p)| {
                sweep_overlap_m(e, p, estimates, clutter) == 0.0
                    && slides_lose(e, &[*p], estimates, regions, policy.bed.as_ref(), &[]) == 0
            })
            .take(10)
        {
            let c = Candidate {
                index: i,
                goal: g,
                action: offset_move(pillow, p, [0.0, 0.0], policy),
                blocked: false,
            };
            let cost = plan_cost(estimates, goals, aimed, regions, policy, &after, &c, clutter);
            if best
                .as_ref()
                .is_none_or(|(_, b)| (cost.harms(), cost.total_m() + 1e-9) < (b.harms(), b.total_m()))
            {
                best = Some((c, cost));
            }
        }
    }
    best
}

/// Where `action` leaves pillow `e` when it brings it into R_P rather than to its goal (aimed
/// at `goal`): a Drag's target, or the default's Move of a pillow beyond R_P to such a target.
fn drag_in_target(e: &Estimate, action: &Action, goal: &BedPose, regions: &Regions) -> Option<BedPose> {
    match action {
        Action::PillowDrag(d) => Some(d.target),
        Action::PillowMove(m)
            if !regions.in_placeable(e.pose.x_m, e.pose.y_m) && m.target.distance_m(goal) > 1e-9 =>
        {
            Some(m.target)
        }
        _ => None,
    }
}

/// One pillow that could be acted on now, with the action it would get.
#[derive(Debug, Clone)]
struct Candidate {
    /// Into the estimates.
    index: usize,
    goal: usize,
    action: Action,
    /// Another pillow lies on its goal.
    blocked: bool,
}

enum Candidates {
    Finished(Vec<Option<usize>>),
    /// Best first (the greedy order), and the assignment.
    Ordered(Vec<Candidate>, Vec<Option<usize>>),
}

/// Whether pillow `i` counts as placed: within ε of its goal on the estimates. The default
/// strategy aims at [`Policy::aim`] of ε (an estimate is off by a few millimetres and a
/// degree or two: seen on the twin, pillows estimated just inside ε were just outside it) and
/// accepts ε itself once it has acted on the pillow from inside ε ([`Tried::refined`]).
fn is_placed(e: &Estimate, goal: &BedPose, policy: &Policy, tried: &Tried) -> bool {
    let t = policy.tolerance;
    let aim = policy.aim_tolerance();
    aim.accepts(&e.pose, goal) || (tried.refined.contains(&e.id) && t.accepts(&e.pose, goal))
}

/// Default strategy: a pillow in `refined` (accepted at ε since it was acted on from inside
/// ε) that has since come within [`Policy::aim`] of its assigned goal leaves `refined`, so a
/// later push beyond the aim makes it unplaced again. Seen on the twin: pillows placed within
/// 1.5 cm were pushed to 3.4-3.7 cm by a neighbour's slide and accepted at ε (3.7 cm), where
/// the truth lay about 4 mm further out (six of the 400 four-pillow runs ended so).
fn hold_to_aim(
    refined: &mut Vec<u32>,
    estimates: &[Estimate],
    goal_of: &[Option<usize>],
    goals: &[BedPose],
    policy: &Policy,
) {
    let aim = policy.aim_tolerance();
    refined.retain(|id| {
        !estimates
            .iter()
            .zip(goal_of)
            .any(|(e, g)| e.id == *id && g.is_some_and(|g| aim.accepts(&e.pose, &goals[g])))
    });
}

/// The candidates in the greedy order: unblocked goals first, then (default strategy) those
/// whose action slides the pillow through no other, then (default) those outside R_P, then by
/// id. Each pillow's action aims at `aimed` (its goal's [`spread_goals`] point).
fn candidates(
    estimates: &[Estimate],
    goals: &[BedPose],
    aimed: &[BedPose],
    regions: &Regions,
    policy: &Policy,
    tried: &Tried,
    clutter: &[Clutter],
) -> Candidates {
    let goal_of = assign_goals(estimates, goals, regions, policy.strategy);
    let placed = |i: usize| goal_of[i].is_some_and(|g| is_placed(&estimates[i], &goals[g], policy, tried));
    let covered = goals
        .iter()
        .enumerate()
        .filter(|(g, _)| (0..estimates.len()).any(|i| goal_of[i] == Some(*g) && placed(i)))
        .count();
    if covered == goals.len().min(estimates.len().max(1)) && !estimates.is_empty() {
        return Candidates::Finished(goal_of);
    }
    let mut c: Vec<(Candidate, bool)> = (0..estimates.len())
        .filter(|&i| goal_of[i].is_some() && !placed(i) && !tried.given_up.contains(&estimates[i].id))
        .filter_map(|i| {
            let g = goal_of[i]?;
            let e = &estimates[i];
            let mut action = action_for(e, &aimed[g], estimates, regions, policy, tried, clutter)?;
            let mut blocked = blocked(&goals[g], e, estimates, policy.strategy);
            if policy.strategy == Strategy::Default
                && blocked
                && !regions.in_placeable(e.pose.x_m, e.pose.y_m)
                && let Some(drag) = action_for(
                    e,
                    &aimed[g],
                    estimates,
                    regions,
                    policy,
                    &drag_now(tried, e.id),
                    clutter,
                )
            {
                // default: a pillow outside R_P whose goal is blocked is dragged into R_P now
                // (a drag's target is not the goal) instead of waiting in R_A's outer band (seen
                // on the twin: while it waited, the slides of the pillows around it, and the
                // blanket folds they carried along, pushed it out of R_A)
                action = drag;
            }
            if policy.strategy == Strategy::Default
                && let Some(target) = drag_in_target(e, &action, &aimed[g], regions)
            {
                // default: a drag waits, like a Move to a blocked goal, while its target cannot
                // end clear of the other pillows, and only then (seen on the twin: a pillow
                // dragged onto one lying beside its goal pushed that one off the bed's near
                // edge; moved first, the neighbour would have made room)
                blocked = !ends_clear(e, &target, estimates);
            }
            if policy.strategy == Strategy::Default
                && matches!(action, Action::PillowDrag(_))
                && drag_lands_on_pillow(e, estimates)
            {
                // default: a drag whose gripper would come down on another pillow waits too
                blocked = true;
            }
            let crosses =
                policy.strategy == Strategy::Default && action_push_m(e, &action, estimates, clutter) > 0.0;
            Some((
                Candidate {
                    index: i,
                    goal: g,
                    action,
                    blocked,
                },
                crosses,
            ))
        })
        .collect();
    // default: among those, the pillows outside R_P first (seen on the twin: pillows placed
    // first beside one left in R_A's outer band nudged it out of R_A, or it was later dragged
    // in through them)
    let inside_rp = |c: &Candidate| {
        policy.strategy == Strategy::Default && {
            let p = &estimates[c.index].pose;
            regions.in_placeable(p.x_m, p.y_m)
        }
    };
    c.sort_by_key(|(c, crosses)| (c.blocked, *crosses, inside_rp(c), estimates[c.index].id));
    Candidates::Ordered(c.into_iter().map(|(c, _)| c).collect(), goal_of)
}

/// How close two goals' footprints (the nominal pillow) may come before they count as crowded.
const CROWDED_GAP_M: f64 = 0.04;

/// Where the default strategy aims each goal's pillow: a goal whose footprint comes within
/// [`CROWDED_GAP_M`] of another goal's is aimed at a point moved away from that goal by 0.4 ε
/// (at most 1.5 cm), inside ε, so the two pillows end further apart (the goal itself where that
/// point would leave R_P). Seen on the twin: two pillows on goals 1.7 cm and 4 cm apart pushed each other
/// 5-7 cm off them, Move after Move, until both had used their actions (a slide's leading edge
/// drags the pillowcase beyond the estimated footprint). The goals of a [`Spacing`] pair are
/// each moved a further half of its push away from the other, the whole shift at most
/// [`SPREAD_MAX_OF_EPSILON`] of ε (where that leaves R_P, the shift without it). The paper's:
/// the goals themselves.
fn spread_goals(goals: &[BedPose], regions: &Regions, policy: &Policy, spaced: &[Spacing]) -> Vec<BedPose> {
    if policy.strategy != Strategy::Default {
        return goals.to_vec();
    }
    let shift = (0.4 * policy.tolerance.position_m).min(0.015);
    let most = SPREAD_MAX_OF_EPSILON * policy.tolerance.position_m;
    let size = (NOMINAL_LENGTH_M + CROWDED_GAP_M, NOMINAL_WIDTH_M + CROWDED_GAP_M);
    let away = |goal: &BedPose, other: &BedPose| {
        let d = goal.distance_m(other).max(1e-9);
        ((goal.x_m - other.x_m) / d, (goal.y_m - other.y_m) / d)
    };
    // a cell inside the announced outline: the hello's R_P is the edge's grid simplified by
    // half a cell, and the edge checks the grid (seen on the twin: a point 1.5 cm from a goal
    // by R_P's side was inside the outline and refused by the edge, three times)
    let shifted = |goal: &BedPose, (vx, vy): (f64, f64)| {
        let to = BedPose::new(goal.x_m + vx, goal.y_m + vy, goal.theta_rad);
        placeable_within(regions, to.x_m, to.y_m, regions.resolution_m).then_some(to)
    };
    goals
        .iter()
        .enumerate()
        .map(|(g, goal)| {
            let (mut ax, mut ay) = (0.0, 0.0);
            for (h, other) in goals.iter().enumerate() {
                if h != g
                    && goal.distance_m(other) > 1e-6
                    && crate::serve::footprints_overlap(goal, other, size)
                {
                    let (ux, uy) = away(goal, other);
                    ax += ux;
                    ay += uy;
                }
            }
            let n = ax.hypot(ay);
            let crowded = if n < 1e-6 {
                (0.0, 0.0)
            } else {
                (shift * ax / n, shift * ay / n)
            };
            let (mut vx, mut vy) = crowded;
            for s in spaced {
                let h = match s.goals {
                    (a, b) if a == g => b,
                    (a, b) if b == g => a,
                    _ => continue,
                };
                let (ux, uy) = away(goal, &goals[h]);
                vx += ux * s.push_m / 2.0;
                vy += uy * s.push_m / 2.0;
            }
            let v = vx.hypot(vy);
            if v > most {
                (vx, vy) = (vx * most / v, vy * most / v);
            }
            if (vx, vy) != crowded
                && let Some(to) = shifted(goal, (vx, vy))
            {
                return to;
            }
            if n < 1e-6 {
                return *goal;
            }
            shifted(goal, crowded).unwrap_or(*goal)
        })
        .collect()
}

/// What a metre of touching ([`sweep_contact_m`]) costs in a plan, against a metre of pushing
/// through ([`sweep_overlap_m`]): it only parts plans that push through equally.
const CONTACT_WEIGHT: f64 = 0.2;

/// A plan's cost in the look-ahead ([`plan_cost`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct PlanCost {
    /// The slides through and touches of other pillows, weighted ([`plan_cost`]).
    push_m: f64,
    /// The pillows it would push off the bed or out of reach ([`pushes_lost`]).
    lost: usize,
    /// Its drags whose gripper would come down on another pillow ([`drag_lands_on_pillow`]).
    landings: usize,
    /// Its drags that would leave their pillow lying over another's footprint (past
    /// touching): not in [`PlanCost::total_m`], which weighs the pushes already.
    onto: usize,
}

impl PlanCost {
    fn total_m(&self) -> f64 {
        self.push_m + LOST_COST_M * self.lost as f64 + LANDING_COST_M * self.landings as f64
    }

    /// Lost pillows and landings on pillows: what moving a pillow aside is for.
    fn harms(&self) -> usize {
        self.lost + self.landings + self.onto
    }
}

/// What a plan starting with `first` costs: how far it slides pillows through others, summed over its steps
/// ([`weighted_overlap_m`], a push on a pillow outside R_P three times, plus [`CONTACT_WEIGHT`]
/// of [`sweep_contact_m`]): `first`, then each later step the greedy first candidate on the
/// estimates with every action ending where it aims, until the task would finish (at most two
/// steps per pillow).
/// What it loses, lands on or leaves a dragged pillow on is counted apart ([`PlanCost`]).
#[allow(clippy::too_many_arguments)]
fn plan_cost(
    estimates: &[Estimate],
    goals: &[BedPose],
    aimed: &[BedPose],
    regions: &Regions,
    policy: &Policy,
    tried: &Tried,
    first: &Candidate,
    clutter: &[Clutter],
) -> PlanCost {
    let mut sim = estimates.to_vec();
    let mut cost = PlanCost {
        push_m: 0.0,
        lost: 0,
        landings: 0,
        onto: 0,
    };
    let mut step = Some((first.index, first.action.clone()));
    for _ in 0..2 * estimates.len() + 1 {
        let Some((i, action)) = step.take() else { break };
        // a push on a pillow outside R_P counts three times, as its touch does: a nudge
        // there can take it out of R_A (seen on the twin: two pillows each on the other's goal,
        // both waiting; the one in R_P was slid to its goal first, through the other, which
        // went out of R_A)
        let weight = |e: &Estimate| nudge_weight(regions, e);
        let drag = carries_flat_folds(&action);
        cost.push_m += action_sweep(&sim[i], &action, |m, to| {
            weighted_overlap_m(m, to, &sim, clutter, &weight, drag)
        }) + CONTACT_WEIGHT
            * action_sweep(&sim[i], &action, |m, to| sweep_contact_m(m, to, &sim, regions));
        cost.lost += pushes_lost(&sim[i], &action, &sim, regions, policy.bed.as_ref(), clutter);
        if let Action::PillowDrag(d) = &action {
            if drag_lands_on_pillow(&sim[i], &sim) {
                cost.landings += 1;
            }
            if sim
                .iter()
                .any(|o| o.id != sim[i].id && meets(&d.target, &sim[i], o, 0.9, 0.0))
            {
                cost.onto += 1;
            }
        }
        sim[i].pose = target_of(&action);
        step = match candidates(&sim, goals, aimed, regions, policy, tried, clutter) {
            Candidates::Ordered(c, _) => c.into_iter().next().map(|c| (c.index, c.action)),
            Candidates::Finished(_) => None,
        };
    }
    cost
}

/// How far `action` slides `mover` through the other pillows ([`sweep_overlap_m`]), through a
/// Move's via if it has one; a drag's with the flat folds it carries ([`drag_overlap_m`]).
fn action_push_m(mover: &Estimate, action: &Action, estimates: &[Estimate], clutter: &[Clutter]) -> f64 {
    let drag = carries_flat_folds(action);
    action_sweep(mover, action, |m, to| {
        weighted_overlap_m(m, to, estimates, clutter, &|_| 1.0, drag)
    })
}

/// Whether `action`'s slide carries the flat blanket folds it meets ([`Clutter::is_flat`]):
/// a drag's pull does, no other slide ([`carried_push_m`], [`carried_pushed`]).
fn carries_flat_folds(action: &Action) -> bool {
    matches!(action, Action::PillowDrag(_))
}

/// The straight legs `action` slides its pillow through: a Move's via and target, or a Drag's
/// target (none for other actions).
fn action_legs(action: &Action) -> Vec<BedPose> {
    match action {
        Action::PillowMove(PillowMove {
            via: Some(via),
            target,
            ..
        }) => vec![*via, *target],
        Action::PillowMove(m) => vec![m.target],
        Action::PillowDrag(d) => vec![d.target],
        _ => Vec::new(),
    }
}

/// `sweep` (of a pillow sliding straight to a pose) summed over [`action_legs`], each leg
/// starting where the one before ends.
fn action_sweep(mover: &Estimate, action: &Action, sweep: impl Fn(&Estimate, &BedPose) -> f64) -> f64 {
    let mut from = *mover;
    action_legs(action)
        .iter()
        .map(|to| {
            let s = sweep(&from, to);
            from = Estimate { pose: *to, ..from };
            s
        })
        .sum()
}

/// Whether the arm can act on pillow `e` with a drag grasped on the line to the base: its
/// centre in R_A; for the default strategy also a pillow beyond R_A whose drag along the line
/// to the base grasps within R_A's rule (its short side or a corner towards the robot:
/// [`niryo_one::regions::base_line_drag_test_point`], with the edge's default inset and R_A's
/// grasp offset; the edge checks the same). Seen on the twin: pillows nudged 1-2 cm out of R_A
/// by their neighbours' slides were reported unreachable although the drag's grasp along that
/// line lay 3.5 cm inside reach. The look-ahead counts a pillow this refuses as lost
/// ([`slides_lose`]), although [`drag_shift_m`] may still reach it.
fn reachable(regions: &Regions, e: &Estimate, strategy: Strategy) -> bool {
    regions.in_accessible(e.pose.x_m, e.pose.y_m)
        || (strategy == Strategy::Default && {
            let [x, y] = drag_test_point(e, 0.0);
            regions.in_accessible(x, y)
        })
}

/// The point R_A's rule tests for a drag of `e` along the line to the base, that line moved
/// `shift_m` across itself ([`niryo_one::regions::base_line_drag_test_point`], with the edge's
/// default inset and R_A's grasp offset).
fn drag_test_point(e: &Estimate, shift_m: f64) -> [f64; 2] {
    niryo_one::regions::base_line_drag_test_point(
        [e.pose.x_m, e.pose.y_m],
        e.pose.theta_rad,
        e.size.length_m,
        e.size.width_m,
        niryo_one::regions::DRAG_EDGE_INSET_M,
        niryo_one::regions::DRAG_GRASP_OFFSET_M,
        shift_m,
    )
}

/// The grasp shift ([`PillowDrag::grasp_shift_m`]) a drag of `e` needs to reach it: 0 where
/// [`reachable`]; for the default strategy otherwise, the shift that moves the line to the
/// base across itself towards a corner nearer the base until the rule's test point lies in
/// R_A, nearest the base ([`niryo_one::regions::reaching_drag_shift_m`]; the edge checks the
/// same); `None` where none does (unreachable). Seen on the twin: in the four-pillow held-out
/// seeds, 6 of the 14 failures ended with a pillow by a far corner, 1-6 cm beyond the reach of
/// the drag along the line from the base, reported unreachable; a grasp moved 4-7 cm towards
/// its nearer corner lay within reach for four of them.
fn drag_shift_m(regions: &Regions, e: &Estimate, strategy: Strategy) -> Option<f64> {
    if reachable(regions, e, strategy) {
        return Some(0.0);
    }
    (strategy == Strategy::Default)
        .then(|| {
            niryo_one::regions::reaching_drag_shift_m(
                |shift_m| drag_test_point(e, shift_m),
                |[x, y]| regions.in_accessible(x, y),
                niryo_one::regions::max_drag_grasp_shift_m(e.size.length_m, e.size.width_m),
            )
        })
        .flatten()
}

/// The action for pillow `e` towards `goal`: a Pillow Move from R_P; from R_A only, the
/// default's off-centre Move where one fits, else a Drag into R_P (the default: a Move by the
/// near part to the drag's target where [`move_in_grasp`] fits); `None` when unreachable
/// (reported by the caller) or there is nowhere to drag it.
fn action_for(
    e: &Estimate,
    goal: &BedPose,
    estimates: &[Estimate],
    regions: &Regions,
    policy: &Policy,
    tried: &Tried,
    clutter: &[Clutter],
) -> Option<Action> {
    let pillow = PillowRef {
        id: e.id,
        pose: e.pose,
        size: e.size,
    };
    let drag_first = tried.drag_first.contains(&e.id);
    if regions.in_placeable(e.pose.x_m, e.pose.y_m) && !drag_first {
        let mut m = pillow_move(pillow, *goal, policy);
        if policy.strategy == Strategy::Default
            && let Some(via) = m.via
        {
            m.via = overshoot_clear_of_others(e, goal, &via, estimates);
        }
        let room = (policy.strategy == Strategy::Default
            && tried.no_progress.contains(&e.id)
            && !tried.straight.contains(&e.id))
        .then(|| turn_room_via(e, goal, estimates, regions, clutter))
        .flatten();
        let on_the_way = (policy.strategy == Strategy::Default
            && room.is_none()
            && m.via.is_none()
            && !tried.straight.contains(&e.id))
        .then(|| {
            let min_leg_m = if tried.no_progress.contains(&e.id) {
                TURN_LEG_AFTER_NO_PROGRESS_M
            } else {
                TURN_LEG_MIN_M
            };
            turn_on_the_way_via(e, goal, estimates, regions, clutter, min_leg_m)
        })
        .flatten();
        if tried.straight.contains(&e.id) {
            m.via = None;
        } else if room.is_some() {
            m.via = room;
        } else if on_the_way.is_some() {
            // default: a turn the straight slide would not make (too little slide for it)
            // is made on the way to a via and back
            m.via = on_the_way;
        } else if policy.strategy == Strategy::Default
            && m.via.is_none()
            && path_crosses(e, goal, estimates, clutter)
        {
            // default: a slide that would push another pillow goes round it where it can
            m.via = detour(e, goal, estimates, regions, clutter);
        }
        return Some(Action::PillowMove(m));
    }
    let grasp_shift_m = drag_shift_m(regions, e, policy.strategy)?;
    let ours = policy.strategy == Strategy::Default && !tried.no_offset.contains(&e.id);
    if let Some(offset) = (ours && !drag_first)
        .then(|| off_centre_grasp(&e.pose, &e.size, goal, regions))
        .flatten()
    {
        return Some(offset_move(pillow, *goal, offset, policy));
    }
    // default: clear of the other pillows where there is such a place, else where it pushes
    // least; once refused by the edge (`tried.no_offset`, set in `run_task`), only along the
    // paper's line towards the base; the paper: that line's target
    let target = (policy.strategy == Strategy::Default)
        .then(|| {
            let line_only = tried.no_offset.contains(&e.id);
            free_drag_target(
                e,
                regions,
                policy.drag_margin_m,
                estimates,
                Some(goal),
                line_only,
                policy.bed.as_ref(),
                clutter,
            )
        })
        .flatten()
        .or_else(|| drag_target(&e.pose, regions, policy.drag_margin_m))?;
    if let Some(offset) = (ours && !drag_first)
        .then(|| move_in_grasp(&e.pose, &e.size, &target, regions))
        .flatten()
    {
        // default: where a top-down grasp of its near part reaches it, the pillow is moved
        // to the drag's target instead of dragged (seen on the twin: a drag's gripper, coming
        // in at the side, pushed a blanket fold lying against the pillow into it and closed on
        // nothing, six times, each pushing the pillow 2.5 cm further out)
        return Some(offset_move(pillow, target, offset, policy));
    }
    Some(Action::PillowDrag(PillowDrag {
        pillow,
        target,
        grasp_shift_m,
        speed_percent: policy.speed_percent,
    }))
}

/// How close the default's fine-move overshoot ([`pillow_move`]) may bring its pillow to
/// another: no closer than this, or than the target itself comes.
pub const OVERSHOOT_CLEAR_M: f64 = 0.03;

/// The gap between `mover`'s footprint at `at` and `other`'s (both the larger of the two
/// sizes, as [`meets`]), to a millimetre; 0 where they overlap, `cap_m` at most.
fn clearance_m(at: &BedPose, mover: &Estimate, other: &Estimate, cap_m: f64) -> f64 {
    if meets(at, mover, other, 1.0, 0.0) {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0, cap_m);
    if !meets(at, mover, other, 1.0, hi) {
        return cap_m;
    }
    while hi - lo > 0.001 {
        let mid = 0.5 * (lo + hi);
        if meets(at, mover, other, 1.0, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Default strategy: the fine move's overshoot `via` past `goal`, shortened (by thirds, down
/// to the turn alone, or none) until it brings `mover` no nearer to any other pillow than
/// [`OVERSHOOT_CLEAR_M`] or than `goal` does. Seen on the twin: a pillow pushed a few
/// centimetres off its goal by its neighbour's Move came back with an overshoot 3 cm towards
/// that neighbour, which pushed it off its own goal in turn, Move after Move, until one had
/// used its actions.
fn overshoot_clear_of_others(
    mover: &Estimate,
    goal: &BedPose,
    via: &BedPose,
    estimates: &[Estimate],
) -> Option<BedPose> {
    let clear = OVERSHOOT_CLEAR_M;
    let others: Vec<(&Estimate, f64)> = estimates
        .iter()
        .filter(|o| o.id != mover.id)
        .map(|o| (o, clearance_m(goal, mover, o, clear).min(clear)))
        .collect();
    let turned = pillow_protocol::geometry::half_turn_difference_rad(goal.theta_rad, via.theta_rad);
    for k in [3.0, 2.0, 1.0, 0.0] {
        let at = BedPose::new(
            goal.x_m + (via.x_m - goal.x_m) * k / 3.0,
            goal.y_m + (via.y_m - goal.y_m) * k / 3.0,
            via.theta_rad,
        );
        if others
            .iter()
            .all(|(o, need)| clearance_m(&at, mover, o, clear) + 1e-9 >= *need)
        {
            return (k > 0.0 || turned.abs() > 1e-6).then_some(at);
        }
    }
    None
}

/// A straight Pillow Move of `pillow` to `target`, grasped `offset` (pillow frame) from its centre.
fn offset_move(pillow: PillowRef, target: BedPose, offset: [f64; 2], policy: &Policy) -> Action {
    Action::PillowMove(PillowMove {
        pillow,
        target,
        grasp_offset_m: offset,
        via: None,
        speed_percent: policy.speed_percent,
    })
}

/// A Pillow Move to `goal`. The default strategy's fine move: when the residual is inside the
/// deformation dead zone (the pillowcase's slack absorbs a small slide, paper Sec. 5.2), the
/// grasp first passes a point beyond the goal (and an angle beyond it), then returns, so the
/// slack is taken up in the direction of the final leg.
pub fn pillow_move(pillow: PillowRef, goal: BedPose, policy: &Policy) -> PillowMove {
    let d = pillow.pose.distance_m(&goal);
    let dtheta = pillow_protocol::geometry::half_turn_difference_rad(pillow.pose.theta_rad, goal.theta_rad);
    let fine = policy.strategy == Strategy::Default
        && d < policy.fine_position_m
        && dtheta.abs() < policy.fine_angle_rad;
    let via = fine.then(|| {
        let (ux, uy) = if d > 1e-4 {
            ((goal.x_m - pillow.pose.x_m) / d, (goal.y_m - pillow.pose.y_m) / d)
        } else {
            (0.0, 0.0)
        };
        let turn = if dtheta.abs() > 1f64.to_radians() {
            policy.overshoot_rad * dtheta.signum()
        } else {
            0.0
        };
        BedPose::new(
            goal.x_m + ux * policy.overshoot_m,
            goal.y_m + uy * policy.overshoot_m,
            goal.theta_rad + turn,
        )
    });
    PillowMove {
        pillow,
        target: goal,
        grasp_offset_m: [0.0, 0.0],
        via,
        speed_percent: policy.speed_percent,
    }
}

/// The per-pillow report: the pillows in the latest view (an id the tracker lost is the same
/// pillow under its new id).
fn report(per: &BTreeMap<u32, PillowProgress>, seen: &[u32]) -> BTreeMap<u32, PillowProgress> {
    per.iter()
        .filter(|(id, _)| seen.contains(id))
        .map(|(id, p)| (*id, p.clone()))
        .collect()
}

/// Where a command leaves its pillow's centre.
fn target_of(a: &Action) -> BedPose {
    match a {
        Action::PillowMove(m) => m.target,
        Action::PillowDrag(d) => d.target,
        _ => BedPose::new(0.0, 0.0, 0.0),
    }
}

/// The paper's pillows (Sec. 4.1: 13 cm × 20 cm; the height comes from the edge's regions):
/// the size used where an estimate has none, and the size the `paper` strategy works with.
pub const NOMINAL_LENGTH_M: f64 = 0.20;
pub const NOMINAL_WIDTH_M: f64 = 0.13;

/// Whether to take another frame before acting on this one, which shows `in_view` pillows:
/// fewer than at the last decision (`last_seen`), or, when this one would end the task
/// (`ends`), fewer than ever (`most_seen`): one may have been missed in this frame (seen on the
/// twin: a pillow missed in one frame left its goal free, and another pillow was slid onto
/// it). At most twice in a row (`relooks` so far).
fn look_again(in_view: usize, last_seen: usize, most_seen: usize, ends: bool, relooks: u32) -> bool {
    (in_view < last_seen || (ends && in_view < most_seen)) && relooks < 2
}

/// The least fit (length, width) taken for a second pillow in another pillow's box
/// ([`estimates_of`]): 80% of a 20 × 13 cm pillow. Seen on the twin: fits of a pillow's end or
/// side in a neighbour's box, 11-19 × 8.5-9 cm and 15 × 12 cm, beside whole ones of 20 × 13 cm;
/// one such phantom, when no longer seen, ended a task as a pillow lost (four-pillow seed 8).
pub const SECOND_PILLOW_MIN_M: (f64, f64) = (0.16, 0.104);

/// The fit (length, width) above which the default strategy takes a fit as larger than a
/// pillow and fits it again at the nominal size ([`crate::orientation::fit_at_size`]): 3 and
/// 2.5 cm over a 20 × 13 cm pillow. Seen on the twin: of the drags whose landing was raised,
/// those from fits larger than this held 1 of 35, those from fits of a pillow's size 84%.
pub const OVERSIZED_FIT_M: (f64, f64) = (0.23, 0.155);

/// Estimates from a perceived frame (failed orientation estimates are left out). With
/// `second_pillows` (the default strategy), a second pillow beside the one a box's fit took,
/// inside that box ([`crate::orientation::second_pillow_box`]), is fitted too, at the box's
/// confidence, when the fit is of a whole pillow ([`SECOND_PILLOW_MIN_M`]); [`distinct`] then
/// merges it with the fit of any box of its own.
pub fn estimates_of(
    p: &Perceived,
    default_height_m: f64,
    second_pillows: bool,
) -> Vec<(BedPose, PillowSize, f32)> {
    // with the default strategy, a fit larger than a pillow is fitted again at the nominal size
    let refit = |s: &crate::pipeline::Seen| -> Option<PillowFit> {
        let f = s.fit.as_ref().ok()?;
        if !(second_pillows && (f.length_m > OVERSIZED_FIT_M.0 || f.width_m > OVERSIZED_FIT_M.1)) {
            return Some(*f);
        }
        let g = crate::orientation::fit_at_size(&p.overhead, &s.box_px(), NOMINAL_LENGTH_M, NOMINAL_WIDTH_M);
        tracing::trace!(
            length_m = f.length_m,
            width_m = f.width_m,
            x_m = g.as_ref().map_or(f64::NAN, |g| g.x_m),
            y_m = g.as_ref().map_or(f64::NAN, |g| g.y_m),
            theta_deg = g.as_ref().map_or(f64::NAN, |g| g.theta_rad.to_degrees()),
            support_px = g.as_ref().map_or(0, |g| g.support_px),
            "a fit larger than a pillow fitted again at the nominal size"
        );
        Some(g.unwrap_or(*f))
    };
    let fitted: Vec<Option<PillowFit>> = p.seen.iter().map(refit).collect();
    let second =
        |(s, f): (&crate::pipeline::Seen, &Option<PillowFit>)| -> Option<(BedPose, PillowSize, f32)> {
            let f = f.as_ref()?;
            let b = crate::orientation::second_pillow_box(&p.overhead, &s.box_px(), f)?;
            let g = crate::orientation::default_estimate(&p.overhead, &b).ok()?;
            // a whole pillow only: a part of one (a pillow's end in another's box, seen on the
            // twin fitted 11 × 9 cm) would be a phantom where that pillow's own box is missed
            if g.length_m < SECOND_PILLOW_MIN_M.0 || g.width_m < SECOND_PILLOW_MIN_M.1 {
                return None;
            }
            let pose = BedPose::new(g.x_m, g.y_m, g.theta_rad);
            let size = fit_size(&g, default_height_m)?;
            tracing::trace!(
                x_m = g.x_m,
                y_m = g.y_m,
                theta_deg = g.theta_rad.to_degrees(),
                length_m = g.length_m,
                width_m = g.width_m,
                "a second pillow beside the fit in its box"
            );
            pose.is_finite().then_some((pose, size, s.detection.confidence))
        };
    let mut fits: Vec<(BedPose, PillowSize, f32)> = p
        .seen
        .iter()
        .zip(&fitted)
        .filter_map(|(s, fitted)| {
            let d = &s.detection;
            match &s.fit {
                Ok(f) => tracing::trace!(
                    class = d.class_id,
                    confidence = d.confidence,
                    cx_px = d.cx_px,
                    cy_px = d.cy_px,
                    w_px = d.w_px,
                    h_px = d.h_px,
                    x_m = f.x_m,
                    y_m = f.y_m,
                    theta_deg = f.theta_rad.to_degrees(),
                    length_m = f.length_m,
                    width_m = f.width_m,
                    "detection fitted"
                ),
                Err(e) => tracing::trace!(
                    class = d.class_id, confidence = d.confidence, cx_px = d.cx_px, cy_px = d.cy_px,
                    w_px = d.w_px, h_px = d.h_px, error = %e, "detection not fitted"
                ),
            }
            let f: &PillowFit = fitted.as_ref()?;
            let pose = BedPose::new(f.x_m, f.y_m, f.theta_rad);
            let size = fit_size(f, default_height_m)?;
            pose.is_finite().then_some((pose, size, s.detection.confidence))
        })
        .collect();
    if second_pillows {
        let beside: Vec<_> = p.seen.iter().zip(&fitted).filter_map(second).collect();
        fits.extend(beside);
    }
    distinct(fits)
}

/// The size of a pillow fit, each measure out of its range taken as the nominal one; `None`
/// for a fit of a toy's size ([`MAX_TOY_M`]), also where its length is too short to measure
/// (below 5 cm) and would be taken as the nominal length (seen on the twin: a 3.3 cm wide fit
/// given the nominal 20 cm length, beyond R_A, was reported unreachable and failed the task).
fn fit_size(f: &PillowFit, default_height_m: f64) -> Option<PillowSize> {
    if f.length_m.is_finite() && f.width_m.is_finite() && f.length_m < MAX_TOY_M.0 && f.width_m < MAX_TOY_M.1
    {
        return None;
    }
    let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
    Some(PillowSize {
        length_m: if ok(f.length_m, 0.05, 1.0) {
            f.length_m
        } else {
            NOMINAL_LENGTH_M
        },
        width_m: if ok(f.width_m, 0.03, 1.0) {
            f.width_m
        } else {
            NOMINAL_WIDTH_M
        },
        height_m: if ok(f.height_m, 0.02, 0.3) {
            f.height_m
        } else {
            default_height_m
        },
    })
}

/// The largest fit (length × width) of something that is not a pillow: the twin's toys are at
/// most 6 × 4 cm (a pillow is 20 × 13 cm; one mostly hidden under a fold still shows more).
/// Seen on the twin: a toy in the pillows' colour beyond R_A, estimated as a pillow and given
/// the nominal size, was reported unreachable and failed the task.
pub const MAX_TOY_M: (f64, f64) = (0.09, 0.07);

/// Whether `q`'s centre lies inside `p`'s footprint.
fn centre_inside(p: &(BedPose, PillowSize, f32), q: &(BedPose, PillowSize, f32)) -> bool {
    let (dx, dy) = (q.0.x_m - p.0.x_m, q.0.y_m - p.0.y_m);
    let (s, c) = p.0.theta_rad.sin_cos();
    let (along, across) = (c * dx + s * dy, -s * dx + c * dy);
    along.abs() < 0.5 * p.1.length_m && across.abs() < 0.5 * p.1.width_m
}

/// Fits of one pillow are one estimate; fits too small to be a pillow ([`MAX_TOY_M`]) are
/// none. Two fits are one pillow when their centres are closer than a third of the narrower
/// width, or when one's centre lies inside the other's footprint (two pillows side by side
/// cannot; one lying on another is not told apart). The larger of the two is kept unless it
/// is much less confident (0.05), else the more confident. Seen on the twin: one pillow boxed
/// as both classes (NMS is per class) gave two estimates of it; a second box on a corner of a
/// pillow, fitted small and 6-7 cm from its centre, gave a phantom pillow that the host then
/// dragged, pushing real pillows off the bed.
fn distinct(mut fits: Vec<(BedPose, PillowSize, f32)>) -> Vec<(BedPose, PillowSize, f32)> {
    fits.retain(|f| !(f.1.length_m < MAX_TOY_M.0 && f.1.width_m < MAX_TOY_M.1));
    let mut keep: Vec<(BedPose, PillowSize, f32)> = Vec::with_capacity(fits.len());
    fits.sort_by(|a, b| b.2.total_cmp(&a.2));
    let area = |f: &(BedPose, PillowSize, f32)| f.1.length_m * f.1.width_m;
    for f in fits {
        let same = keep.iter().position(|k| {
            k.0.distance_m(&f.0) < k.1.width_m.min(f.1.width_m) / 3.0
                || centre_inside(k, &f)
                || centre_inside(&f, k)
        });
        match same {
            // kept in the more confident one's place, so the order stays by confidence
            Some(i) if area(&f) > area(&keep[i]) && f.2 >= keep[i].2 - 0.05 => keep[i] = f,
            Some(_) => {}
            None => keep.push(f),
        }
    }
    keep
}

#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error(transparent)]
    Frame(#[from] crate::frames::FrameError),
    #[error("perception failed: {0}")]
    Perception(String),
}

/// Observers of a running task (progress publishing, the Rerun log).
pub trait TaskObserver: Send {
    fn iteration(
        &mut self,
        _iteration: u32,
        _frame: &crate::frames::Frame,
        _perceived: &Perceived,
        _estimates: &[Estimate],
        _goals: &[BedPose],
    ) {
    }
    /// The arm's joints while a command runs (from the edge's joint stream).
    fn joints(&mut self, _joints: &[f64; 6]) {}
    fn command(&mut self, _action: &Action, _state: &CommandState) {}
    fn progress(&mut self, progress: &TaskProgress);
}

/// At a task's end, every pillow still pending was given up.
fn give_up_pending(per: &mut BTreeMap<u32, PillowProgress>) {
    for p in per.values_mut() {
        if p.outcome == PillowOutcome::Pending {
            p.outcome = PillowOutcome::GaveUp;
        }
    }
}

/// Runs one task to its end on `link`'s robot.
pub async fn run_task(
    link: &mut EdgeLink,
    perception: Arc<Mutex<Perception>>,
    task: &TaskRequest,
    observer: &mut dyn TaskObserver,
) -> Result<TaskProgress, TaskError> {
    let regions = link.hello.regions.clone();
    let default_height = regions.pillow_height_m;
    let policy = Policy {
        bed: Some(link.hello.site.bed),
        ..Policy::new(task.strategy, task.tolerance)
    };
    let mut tracker = Tracker::new(0.10);
    let mut per: BTreeMap<u32, PillowProgress> = BTreeMap::new();
    let mut tried = Tried::default();
    let (mut actions, mut iteration) = (0u32, 0u32);
    // the most pillows seen at once: fewer later means one was missed, so look again first
    let (mut most_seen, mut relooks) = (0usize, 0u32);
    // the pillows seen at the last decision
    let mut last_seen = 0usize;
    let mut seen_ids: Vec<u32> = Vec::new();
    // the last command the edge rejected or failed, for the task's end message
    let mut last_problem: Option<String> = None;
    // the last Move done: its pillow, goal and pose before it (default: was it any nearer?)
    let mut last_move: Option<(u32, usize, BedPose)> = None;
    // the last drag done: its pillow, pose before it and grasp shift (default: did it move?)
    let mut last_drag: Option<(u32, BedPose, f64)> = None;
    // default: the last Move's goal and the other pillows placed before it (id, goal, pose)
    let mut placed_before: Option<(usize, Vec<PlacedPillow>)> = None;
    let robot = link.robot.clone();
    let make =
        |state: TaskState, message: String, per: &BTreeMap<u32, PillowProgress>, it: u32, actions: u32| {
            TaskProgress {
                robot: robot.clone(),
                task_id: task.task_id,
                state,
                iteration: it,
                actions,
                pillows: per.values().cloned().collect(),
                message,
            }
        };
    // the arm out of the camera's view
    let parked = link.run(Action::Park, Duration::from_secs(60), |_| {}).await?;
    if parked != CommandState::Done {
        let p = make(
            TaskState::Failed(format!("park: {parked:?}")),
            "the arm could not park".into(),
            &report(&per, &seen_ids),
            0,
            0,
        );
        observer.progress(&p);
        return Ok(p);
    }
    loop {
        iteration += 1;
        let frame = capture(link.node(), &link.robot, Duration::from_secs(3), 3).await?;
        let perception = Arc::clone(&perception);
        let method = match task.strategy {
            Strategy::Paper => crate::orientation::Method::Paper,
            Strategy::Default => crate::orientation::Method::Default,
        };
        let (frame, perceived) = tokio::task::spawn_blocking(move || {
            let mut p = perception
                .lock()
                .map_err(|_| "the perception lock is poisoned".to_string())?;
            // the paper's strategy uses its OE-CV orientation, ours the default estimator
            p.method = method;
            let perceived = p.perceive(&frame).map_err(|e| e.to_string())?;
            Ok::<_, String>((frame, perceived))
        })
        .await
        .map_err(|e| TaskError::Perception(e.to_string()))?
        .map_err(TaskError::Perception)?;
        let mut raw = estimates_of(&perceived, default_height, task.strategy == Strategy::Default);
        if task.strategy == Strategy::Paper {
            // The paper's pillows are known objects; its OE-CV mask (colour + PCA) gives the
            // orientation only, and the mask's extent (the sides and the shadow in view) is
            // 3-8 cm larger than the pillow, which put the drag's fingers outside it.
            for (_, size, _) in &mut raw {
                size.length_m = NOMINAL_LENGTH_M;
                size.width_m = NOMINAL_WIDTH_M;
            }
        }
        let ids = tracker.update(&raw.iter().map(|r| r.0).collect::<Vec<_>>());
        let estimates: Vec<Estimate> = raw
            .iter()
            .zip(&ids)
            .map(|((pose, size, confidence), id)| Estimate {
                id: *id,
                pose: *pose,
                size: *size,
                confidence: *confidence,
            })
            .collect();
        observer.iteration(iteration, &frame, &perceived, &estimates, &task.goals);
        for s in &perceived.seen {
            if let Err(e) = &s.fit {
                tracing::debug!(
                    iteration,
                    confidence = s.detection.confidence,
                    cx_px = s.detection.cx_px,
                    cy_px = s.detection.cy_px,
                    "a detection without a pose: {e}"
                );
            }
        }
        tracing::debug!(iteration, detections = perceived.seen.len(), "detected");
        for e in &estimates {
            tracing::debug!(
                iteration,
                pillow = e.id,
                x_m = e.pose.x_m,
                y_m = e.pose.y_m,
                theta_deg = e.pose.theta_rad.to_degrees(),
                length_m = e.size.length_m,
                width_m = e.size.width_m,
                confidence = e.confidence,
                "estimate"
            );
        }
        seen_ids = estimates.iter().map(|e| e.id).collect();
        // pillows seen this time: refresh their estimates; unreachable ones are marked
        for e in &estimates {
            let entry = per.entry(e.id).or_insert(PillowProgress {
                pillow_id: e.id,
                goal_index: None,
                estimate: None,
                outcome: PillowOutcome::Pending,
                actions: 0,
            });
            entry.estimate = Some(e.pose);
            if drag_shift_m(&regions, e, task.strategy).is_none() {
                entry.outcome = PillowOutcome::Unreachable;
                if !tried.given_up.contains(&e.id) {
                    tried.given_up.push(e.id);
                }
            }
        }
        for (id, p) in per.iter_mut() {
            if p.actions >= task.max_actions_per_pillow && !tried.given_up.contains(id) {
                tried.given_up.push(*id);
                p.outcome = PillowOutcome::GaveUp;
            }
        }
        if let Some((id, g, before)) = last_move.take()
            && task.strategy == Strategy::Default
            && let Some(e) = estimates.iter().find(|e| e.id == id)
        {
            tried.no_progress.retain(|x| *x != id);
            if no_progress(&before, &e.pose, &task.goals[g], &policy.tolerance) {
                tracing::debug!(iteration, pillow = id, "no nearer its goal after its Move");
                tried.no_progress.push(id);
            }
        }
        if let Some((mover_goal, before)) = placed_before.take() {
            let known = tried.spaced.len();
            note_pushed_off(
                &mut tried.spaced,
                mover_goal,
                &before,
                &estimates,
                &task.goals,
                &policy,
            );
            for s in &tried.spaced[known..] {
                tracing::debug!(iteration, goals = ?s.goals, push_m = s.push_m, "a placed pillow pushed off by its neighbour's Move: their goals aimed apart");
            }
        }
        if let Some((id, before, shift)) = last_drag.take()
            && let Some(e) = estimates.iter().find(|e| e.id == id)
        {
            let turned =
                pillow_protocol::geometry::half_turn_difference_rad(before.theta_rad, e.pose.theta_rad);
            if before.distance_m(&e.pose) < 0.01 && turned.abs() < 5f64.to_radians() {
                tracing::debug!(
                    iteration,
                    pillow = id,
                    shift_m = shift,
                    "left where it was by its drag"
                );
                tried.stuck_drags.entry(id).or_default().push(shift);
            } else {
                tried.stuck_drags.remove(&id);
            }
        }
        // default: what else lies raised on the bed, for the pushes a slide carries along, and
        // the flat blanket folds, which only a drag's pull counts (`carried_push_m`)
        let clutter = if task.strategy == Strategy::Default {
            let mut c = clutter_of(&perceived.overhead, &estimates, &ClutterParams::default());
            c.extend(crate::clutter::flat_folds(&perceived.overhead, &estimates));
            c
        } else {
            Vec::new()
        };
        for c in &clutter {
            tracing::debug!(
                iteration,
                x_m = c.x_m,
                y_m = c.y_m,
                radius_m = c.radius_m,
                height_m = c.height_m,
                "clutter"
            );
        }
        let (mut decision, goal_of) = decide(&estimates, &task.goals, &regions, &policy, &tried, &clutter);
        if task.strategy == Strategy::Default {
            hold_to_aim(&mut tried.refined, &estimates, &goal_of, &task.goals, &policy);
        }
        let ends = matches!(decision, Decision::Finished | Decision::Stuck);
        if look_again(estimates.len(), last_seen, most_seen, ends, relooks) {
            relooks += 1;
            tracing::info!(
                "{} pillows in view, {} before: looking again ({relooks}/2)",
                estimates.len(),
                last_seen.max(most_seen)
            );
            continue;
        }
        relooks = 0;
        last_seen = estimates.len();
        most_seen = most_seen.max(estimates.len());
        if task.strategy == Strategy::Default
            && let Decision::Act {
                action: Action::PillowDrag(d),
                pillow,
                ..
            } = &mut decision
            && !tried.no_offset.contains(pillow)
            && d.grasp_shift_m == 0.0
        {
            // default (once the frame is kept; not for a drag whose shift brings it within
            // reach, [`drag_shift_m`]): the gripper comes down where nothing stands raised in front of the edge
            // (once refused, the paper's grasp at the middle: seen on the twin, a grasp moved
            // along the edge lay beyond the arm's reach)
            let landing = crate::clutter::drag_landing(
                &perceived.overhead,
                &d.pillow,
                niryo_one::regions::DRAG_EDGE_INSET_M,
                &crate::clutter::LandingParams::default(),
                tried.stuck_drags.get(pillow).map_or(&[], |v| v.as_slice()),
            );
            d.grasp_shift_m = landing.shift_m;
            let heights = landing.heights_m;
            tracing::debug!(iteration, shift_m = d.grasp_shift_m, ?heights, "drag landing");
        }
        for (e, g) in estimates.iter().zip(&goal_of) {
            if let Some(p) = per.get_mut(&e.id) {
                p.goal_index = g.map(|g| g as u16);
                let placed = g.is_some_and(|g| policy.tolerance.accepts(&e.pose, &task.goals[g]));
                if placed {
                    p.outcome = PillowOutcome::Placed;
                } else if p.outcome == PillowOutcome::Placed {
                    p.outcome = PillowOutcome::Pending;
                }
            }
        }
        // fewer pillows than before, after looking twice more: the missing ones are lost (off
        // the bed, or hidden); the task cannot claim every pillow placed
        let lost = most_seen.saturating_sub(estimates.len());
        if lost > 0 && matches!(decision, Decision::Finished | Decision::Stuck) {
            let mut unseen: Vec<u32> = per.keys().copied().filter(|id| !seen_ids.contains(id)).collect();
            unseen.truncate(lost);
            for id in &unseen {
                if let Some(p) = per.get_mut(id) {
                    p.outcome = PillowOutcome::Lost;
                }
            }
            give_up_pending(&mut per);
            let mut shown = seen_ids.clone();
            shown.extend(&unseen);
            let p = make(
                TaskState::Finished,
                format!(
                    "{lost} of the {most_seen} pillows seen earlier no longer in view (looked again twice): not every pillow is placed"
                ),
                &report(&per, &shown),
                iteration,
                actions,
            );
            observer.progress(&p);
            return Ok(p);
        }
        let mut aside = false;
        let (pillow, goal, action) = match decision {
            Decision::Finished => {
                let p = make(
                    TaskState::Finished,
                    "every goal has a pillow within ε".into(),
                    &report(&per, &seen_ids),
                    iteration,
                    actions,
                );
                observer.progress(&p);
                return Ok(p);
            }
            Decision::Stuck => {
                give_up_pending(&mut per);
                let p = make(
                    TaskState::Finished,
                    if estimates.is_empty() {
                        "no pillow in view".into()
                    } else {
                        format!(
                            "nothing more can be done: the rest are unreachable or out of actions{}",
                            last_problem
                                .as_ref()
                                .map_or(String::new(), |p| format!("; last problem: {p}"))
                        )
                    },
                    &report(&per, &seen_ids),
                    iteration,
                    actions,
                );
                observer.progress(&p);
                return Ok(p);
            }
            Decision::Act { pillow, goal, action } => (pillow, goal, action),
            Decision::MakeWay { pillow, goal, action } => {
                tried.made_way.push(pillow);
                aside = true;
                (pillow, goal, action)
            }
        };
        if actions >= task.max_actions as u32 {
            give_up_pending(&mut per);
            let p = make(
                TaskState::Finished,
                format!("the task's {} actions are used up", task.max_actions),
                &report(&per, &seen_ids),
                iteration,
                actions,
            );
            observer.progress(&p);
            return Ok(p);
        }
        if !aside
            && estimates
                .iter()
                .any(|e| e.id == pillow && policy.tolerance.accepts(&e.pose, &task.goals[goal]))
            && !tried.refined.contains(&pillow)
        {
            // within ε but not yet within the aim: this one try, then ε is enough
            tried.refined.push(pillow);
        }
        tracing::debug!(iteration, pillow, goal, "action: {action:?}");
        // (default) the others placed now, to tell after a Move which it pushed off
        let placed_now: Vec<PlacedPillow> = if task.strategy == Strategy::Default {
            estimates
                .iter()
                .zip(&goal_of)
                .filter_map(|(e, g)| {
                    let g = (*g)?;
                    (e.id != pillow && is_placed(e, &task.goals[g], &policy, &tried))
                        .then_some((e.id, g, e.pose))
                })
                .collect()
        } else {
            Vec::new()
        };
        let what = crate::edge_link::action_name(&action);
        let p = make(
            TaskState::Running,
            if aside {
                format!("{what} of pillow {pillow} aside, to make way (its goal is {goal})")
            } else {
                format!("{what} of pillow {pillow} to goal {goal}")
            },
            &report(&per, &seen_ids),
            iteration,
            actions,
        );
        observer.progress(&p);
        let shown = action.clone();
        let joints = link.joints_handle();
        let state = link
            .run(action, Duration::from_secs(120), |s| {
                if let Some(j) = joints.lock().ok().and_then(|j| j.clone()) {
                    observer.joints(&j.joints_rad);
                }
                observer.command(&shown, s)
            })
            .await?;
        if state == CommandState::Done {
            if !aside
                && let (Action::PillowMove(_), Some(e)) = (&shown, estimates.iter().find(|e| e.id == pillow))
            {
                last_move = Some((pillow, goal, e.pose));
                if task.strategy == Strategy::Default {
                    placed_before = Some((goal, placed_now));
                }
            }
            if task.strategy == Strategy::Default
                && let (Action::PillowDrag(d), Some(e)) = (&shown, estimates.iter().find(|e| e.id == pillow))
            {
                last_drag = Some((pillow, e.pose, d.grasp_shift_m));
            }
            tracker.moved(pillow, target_of(&shown));
            if matches!(&shown, Action::PillowDrag(_)) {
                // dragged in: a Move may reach it now
                tried.drag_first.retain(|id| *id != pillow);
            }
        }
        if matches!(&shown, Action::PillowMove(m) if m.grasp_offset_m != [0.0, 0.0]) {
            tried.no_offset.push(pillow);
        }
        match &state {
            CommandState::Done | CommandState::Failed(_) => {
                actions += 1;
                if let Some(p) = per.get_mut(&pillow) {
                    p.actions += 1;
                }
            }
            CommandState::Aborted(reason) => {
                let p = make(
                    TaskState::Stopped(reason.clone()),
                    format!("{what} aborted: {reason}"),
                    &report(&per, &seen_ids),
                    iteration,
                    actions,
                );
                observer.progress(&p);
                return Ok(p);
            }
            CommandState::Rejected(reason) => {
                tracing::warn!("{what} of pillow {pillow} rejected: {reason}");
                use pillow_protocol::edge_to_host::RejectReason as R;
                let off_centre = matches!(&shown, Action::PillowMove(m) if m.grasp_offset_m != [0.0, 0.0]);
                // the default's first drag of a pillow may end off the paper's line or grasp
                // off its edge's middle: rejected, the next one is the paper's
                let first_drag = task.strategy == Strategy::Default
                    && matches!(&shown, Action::PillowDrag(_))
                    && !tried.no_offset.contains(&pillow);
                // the arm cannot do it, or a point of it is outside the edge's R_P (its grid
                // and the hello's simplified polygon differ at the border: seen on the twin, a
                // via and a centre just inside the polygon were refused)
                let kinematics = matches!(
                    reason,
                    R::Kinematics(_) | R::BedClearance { .. } | R::OutsideRegion { .. }
                );
                // a centre Move the edge refused: straight if it went through a via, else
                // (default) dragged in first when it is in R_A; each once
                let via_move = kinematics
                    && matches!(&shown, Action::PillowMove(m) if m.via.is_some())
                    && !tried.straight.contains(&pillow);
                let centre_move = kinematics
                    && task.strategy == Strategy::Default
                    && matches!(&shown, Action::PillowMove(m) if m.grasp_offset_m == [0.0, 0.0])
                    && !tried.drag_first.contains(&pillow)
                    && per
                        .get(&pillow)
                        .and_then(|p| p.estimate)
                        .is_some_and(|e| regions.in_accessible(e.x_m, e.y_m));
                if off_centre || first_drag {
                    tried.no_offset.push(pillow);
                } else if via_move {
                    tried.straight.push(pillow);
                } else if centre_move {
                    tried.drag_first.push(pillow);
                } else if let Some(p) = per.get_mut(&pillow) {
                    match reason {
                        // the arm cannot do it from here: the same command would fail again
                        R::Kinematics(_) | R::OutsideRegion { .. } | R::BedClearance { .. } => {
                            p.outcome = PillowOutcome::Unreachable;
                            tried.given_up.push(pillow);
                        }
                        // transient (busy, expired, not ready): retried within the pillow's bound
                        _ => p.actions += 1,
                    }
                }
            }
            _ => {}
        }
        let problem = match &state {
            CommandState::Failed(reason) => Some(format!("{what} of pillow {pillow} failed: {reason}")),
            CommandState::Rejected(reason) => Some(format!("{what} of pillow {pillow} rejected: {reason}")),
            _ => None,
        };
        if let Some(problem) = problem {
            // reported to whoever watches, and counted against the pillow's bound: retried,
            // but never forever
            let used = per.get(&pillow).map_or(0, |p| p.actions);
            let message = format!(
                "{problem} (the pillow has used {used} of its {} actions)",
                task.max_actions_per_pillow
            );
            observer.progress(&make(
                TaskState::Running,
                message.clone(),
                &report(&per, &seen_ids),
                iteration,
                actions,
            ));
            last_problem = Some(message);
        }
        if let CommandState::Failed(reason) = &state {
            tracing::warn!("{what} of pillow {pillow} failed: {reason}");
            // a failed macro ends parked or stopped; park before the next look
            let _ = link.run(Action::Park, Duration::from_secs(60), |_| {}).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pillow_protocol::geometry::PolygonInRobot;

    fn rect(x0: f64, x1: f64, y0: f64, y1: f64) -> PolygonInRobot {
        PolygonInRobot {
            vertices_m: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
        }
    }

    /// R_P: x 0.15..0.42; R_A: x 0.15..0.55 (|y| ≤ 0.3).
    fn regions() -> Regions {
        Regions {
            pillow_height_m: 0.065,
            resolution_m: 0.01,
            accessible: vec![rect(0.15, 0.55, -0.3, 0.3)],
            placeable: vec![rect(0.15, 0.42, -0.3, 0.3)],
        }
    }

    fn est(id: u32, x: f64, y: f64, theta: f64) -> Estimate {
        Estimate {
            id,
            pose: BedPose::new(x, y, theta),
            size: PillowSize {
                length_m: 0.20,
                width_m: 0.13,
                height_m: 0.065,
            },
            confidence: 0.9,
        }
    }

    fn policy(s: Strategy) -> Policy {
        Policy::new(s, Tolerance::default())
    }

    /// The pillow and goal of an `Act`.
    /// The via of the Pillow Move decided (the test fails on any other decision).
    fn via_of(d: &Decision) -> Option<BedPose> {
        match d {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => m.via,
            other => panic!("{other:?}"),
        }
    }

    fn acts_on(d: &Decision) -> Option<(u32, usize)> {
        match d {
            Decision::Act { pillow, goal, .. } => Some((*pillow, *goal)),
            _ => None,
        }
    }

    /// [`decide`] in [`regions`] with nothing tried yet.
    fn decide_in_test_regions(
        e: &[Estimate],
        goals: &[BedPose],
        s: Strategy,
    ) -> (Decision, Vec<Option<usize>>) {
        decide_fresh(e, goals, &regions(), s)
    }

    /// The first decision of a task with strategy `s`: nothing tried yet, no clutter.
    fn decide_fresh(
        e: &[Estimate],
        goals: &[BedPose],
        r: &Regions,
        s: Strategy,
    ) -> (Decision, Vec<Option<usize>>) {
        decide(e, goals, r, &policy(s), &Tried::default(), &[])
    }

    #[test]
    fn the_default_strategy_first_moves_a_pillow_whose_slide_pushes_no_other() {
        // pillow 0's straight slide to its goal passes through pillow 1; pillow 1's is clear,
        // and once it is on its goal, pillow 0's slide passes clear of it
        let half_turn = std::f64::consts::FRAC_PI_2;
        let estimates = [est(0, 0.36, 0.25, 0.0), est(1, 0.30, 0.0, half_turn)];
        let goals = [BedPose::new(0.36, -0.25, 0.0), BedPose::new(0.20, 0.0, half_turn)];
        assert!(path_crosses(&estimates[0], &goals[0], &estimates, &[]));
        assert!(!path_crosses(&estimates[1], &goals[1], &estimates, &[]));
        let r = regions();
        let (_, goal_of) = decide_fresh(&estimates, &goals, &r, Strategy::Default);
        assert_eq!(
            goal_of,
            vec![Some(0), Some(1)],
            "the assignment this case is about"
        );
        let first = |s: Strategy| match decide_fresh(&estimates, &goals, &r, s).0 {
            Decision::Act { pillow, goal, .. } => (pillow, goal),
            other => panic!("{other:?}"),
        };
        assert_eq!(first(Strategy::Default), (1, 1));
        // the paper's process goes by id
        assert_eq!(first(Strategy::Paper).0, 0);
    }

    #[test]
    fn a_drag_stops_short_of_another_pillow() {
        let r = regions();
        let mover = est(0, 0.50, 0.0, 0.0);
        let alone = free_drag_target(
            &mover,
            &r,
            0.04,
            std::slice::from_ref(&mover),
            None,
            false,
            None,
            &[],
        )
        .unwrap();
        assert_eq!(Some(alone), drag_target(&mover.pose, &r, 0.04));
        // a pillow lying where the drag would end: the target moves clear of it, still in R_P
        let placed = est(1, alone.x_m, 0.0, 0.0);
        let both = [mover, placed];
        let t = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[]).unwrap();
        assert!(
            t.distance_m(&alone) > 0.15 && r.in_placeable(t.x_m, t.y_m),
            "{t:?}"
        );
        assert!(!crate::serve::footprints_overlap(&t, &placed.pose, (0.20, 0.13)));
        // no clear place along the line in R_P: the nearest clear one beside it
        let wall: Vec<Estimate> = (0..6)
            .map(|k| est(2 + k, 0.16 + 0.05 * k as f64, 0.0, 0.0))
            .chain([mover])
            .collect();
        let beside = free_drag_target(&mover, &r, 0.04, &wall, None, false, None, &[]).unwrap();
        assert!(
            beside.y_m.abs() >= 0.15 && beside.distance_m(&alone) <= 0.20 + 1e-9,
            "{beside:?}"
        );
        assert!(
            wall[..6]
                .iter()
                .all(|w| !crate::serve::footprints_overlap(&beside, &w.pose, (0.20, 0.13)))
        );
        // walled in on every side within 20 cm: none ends clear; the one that pushes least
        let boxed: Vec<Estimate> = (0..6)
            .flat_map(|k| [-0.15, 0.0, 0.15].map(|y| (k, y)))
            .enumerate()
            .map(|(n, (k, y))| est(10 + n as u32, 0.16 + 0.05 * k as f64, y, 0.0))
            .chain([mover])
            .collect();
        let least = free_drag_target(&mover, &r, 0.04, &boxed, None, false, None, &[]).unwrap();
        let radial = drag_target(&mover.pose, &r, 0.04).unwrap();
        let push = |t: &BedPose| sweep_overlap_m(&mover, t, &boxed, &[]);
        assert!(push(&least) <= push(&radial), "{least:?} {radial:?}");
    }

    #[test]
    fn a_slide_that_would_push_another_pillow_goes_round_it() {
        let r = regions();
        let q = std::f64::consts::FRAC_PI_2;
        let mover = est(0, 0.20, 0.22, q);
        let other = est(1, 0.22, -0.02, q);
        let both = [mover, other];
        let goal = BedPose::new(0.36, -0.22, q);
        assert!(
            path_crosses(&mover, &goal, &both, &[]),
            "the straight slide pushes it"
        );
        let via = detour(&mover, &goal, &both, &r, &[]).expect("a way round");
        let at_via = Estimate { pose: via, ..mover };
        assert!(
            !path_crosses(&mover, &via, &both, &[]) && !path_crosses(&at_via, &goal, &both, &[]),
            "{via:?}"
        );
        assert!(r.in_placeable(via.x_m, via.y_m), "{via:?}");
        // decide sends it that way (pillow 1 is already at its goal; the goals crowd each
        // other, so the pillow is aimed 1.5 cm away from the other's: round it to there)
        let goals = [goal, other.pose];
        let aimed = spread_goals(&goals, &r, &policy(Strategy::Default), &[])[0];
        assert!(aimed.distance_m(&goal) > 0.01);
        let via = detour(&mover, &aimed, &both, &r, &[]).expect("a way round");
        match decide_fresh(&both, &goals, &r, Strategy::Default).0 {
            Decision::Act {
                pillow: 0,
                action: Action::PillowMove(m),
                ..
            } => assert_eq!((m.via, m.target), (Some(via), aimed)),
            other => panic!("{other:?}"),
        }
        // the paper's Move goes straight
        let paper = decide_fresh(&both, &goals, &r, Strategy::Paper).0;
        assert_eq!(via_of(&paper), None);
    }

    #[test]
    fn a_move_the_arm_refused_is_dragged_in_first_then_straight_after_a_refused_via() {
        let r = regions();
        let e = [est(0, 0.40, 0.10, 0.3)];
        let goals = [BedPose::new(0.25, -0.10, 0.0)];
        let tried = Tried {
            drag_first: vec![0],
            ..Tried::default()
        };
        match decide(&e, &goals, &r, &policy(Strategy::Default), &tried, &[]).0 {
            Decision::Act {
                action: Action::PillowDrag(d),
                ..
            } => {
                let (r0, r1) = (
                    e[0].pose.x_m.hypot(e[0].pose.y_m),
                    d.target.x_m.hypot(d.target.y_m),
                );
                assert!(
                    r1 < r0 - 0.03 && r.in_placeable(d.target.x_m, d.target.y_m),
                    "{d:?}"
                );
            }
            other => panic!("{other:?}"),
        }
        // a fine move (through its overshoot via) the arm refused: straight to the goal next
        let near = [est(0, 0.25, -0.09, 17f64.to_radians())];
        let via = |tried: &Tried| match decide(&near, &goals, &r, &policy(Strategy::Default), tried, &[]).0 {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => m.via,
            other => panic!("{other:?}"),
        };
        assert!(via(&Tried::default()).is_some());
        let straight = Tried {
            straight: vec![0],
            ..Tried::default()
        };
        assert_eq!(via(&straight), None);
    }

    #[test]
    fn a_drag_is_not_pulled_through_another_pillow() {
        let r = regions();
        // a pillow in R_A beyond R_P, and another on its line to the base, 28 cm nearer
        let mover = est(0, 0.52, 0.02, 0.0);
        let between = est(1, 0.24, 0.0, 0.0);
        let both = [mover, between];
        let straight = drag_target(&mover.pose, &r, 0.04).unwrap();
        assert!(
            path_crosses(&mover, &straight, &both, &[]),
            "the paper's pull pushes it along"
        );
        let t = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[]).unwrap();
        assert!(!path_crosses(&mover, &t, &both, &[]), "{t:?}");
        assert!(r.in_placeable(t.x_m, t.y_m), "{t:?}");
        assert!(
            !crate::serve::footprints_overlap(&t, &between.pose, (0.20, 0.13)),
            "{t:?}"
        );
        // no pull that passes it (22 cm nearer): the target ending clear that pushes it least,
        // far less than the long pulls that also end clear
        let close = est(1, 0.30, 0.0, 0.0);
        let crowded = [mover, close];
        let least = free_drag_target(&mover, &r, 0.04, &crowded, None, false, None, &[]).unwrap();
        let pushed = sweep_overlap_m(&mover, &least, &crowded, &[]);
        assert!(pushed > 0.0 && pushed <= 0.06, "{least:?} pushes {pushed} m");
        let long = BedPose::new(0.22, 0.17, 0.0);
        assert!(sweep_overlap_m(&mover, &long, &crowded, &[]) > pushed + 0.02);
        // and the decision drags it there
        let goals = [BedPose::new(0.25, 0.20, 0.0), BedPose::new(0.24, 0.0, 0.0)];
        let (d, _) = decide_fresh(&both, &goals, &r, Strategy::Default);
        match d {
            Decision::Act {
                pillow: 0,
                action: Action::PillowDrag(drag),
                ..
            } => assert!(!path_crosses(&mover, &drag.target, &both, &[]), "{drag:?}"),
            other => panic!("{other:?}"),
        }
    }

    /// A pillow beyond R_P with its long side to the robot, a pillow on the line to the base,
    /// the drag's target, where it ends 2.5 cm short of that pillow, and a 6 cm toy against the
    /// dragged pillow's near side: `(mover, both, to, toy)`.
    fn pull_towards_a_pillow() -> (Estimate, [Estimate; 2], BedPose, Clutter) {
        let q = std::f64::consts::FRAC_PI_2;
        let mover = est(0, 0.52, 0.0, q);
        let toy = Clutter {
            x_m: 0.425,
            y_m: 0.0,
            radius_m: 0.03,
            height_m: 0.03,
        };
        (
            mover,
            [mover, est(1, 0.225, 0.0, q)],
            BedPose::new(0.38, 0.0, q),
            toy,
        )
    }

    #[test]
    fn a_drag_that_would_carry_a_toy_into_a_pillow_is_aimed_where_it_carries_none() {
        let r = regions();
        let (mover, both, to, toy) = pull_towards_a_pillow();
        assert!(ends_clear(&mover, &to, &both));
        assert_eq!(sweep_overlap_m(&mover, &to, &both, &[]), 0.0);
        // carried 14 cm at the mover's near side, its centre ends inside the other's footprint
        let carried = sweep_overlap_m(&mover, &to, &both, &[toy]);
        assert!(carried > 0.0 && carried < 0.02, "{carried}");
        // a toy beside the pull is not met; nor is one behind the pillow
        let beside = Clutter { y_m: 0.15, ..toy };
        let behind = Clutter { x_m: 0.63, ..toy };
        assert_eq!(sweep_overlap_m(&mover, &to, &both, &[beside, behind]), 0.0);
        // the drag's target: the line's without the toy; with it, one where the toy ends
        // clear of the other pillow and the pillow ends clear too
        let plain = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[]).unwrap();
        assert!(sweep_overlap_m(&mover, &plain, &both, &[toy]) > 0.0, "{plain:?}");
        let aimed = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[toy]).unwrap();
        assert_eq!(sweep_overlap_m(&mover, &aimed, &both, &[toy]), 0.0, "{aimed:?}");
        assert!(
            ends_clear(&mover, &aimed, &both) && r.in_placeable(aimed.x_m, aimed.y_m),
            "{aimed:?}"
        );
    }

    #[test]
    fn a_drag_counts_the_flat_fold_it_carries_into_a_pillow_and_a_move_does_not() {
        // seen on the twin (four-pillow seed 194): a drag pulled its pillow through a flat fold
        // (1.1 cm, below the clutter's 1.2 cm) lying between it and a pillow placed by the near
        // edge, and the fold pushed that pillow over it
        let (mover, both, to, toy) = pull_towards_a_pillow();
        let fold = Clutter {
            radius_m: 0.045,
            height_m: 0.011,
            ..toy
        };
        assert!(fold.is_flat());
        assert_eq!(drag_overlap_m(&mover, &to, &both, &[]), 0.0);
        assert!(drag_overlap_m(&mover, &to, &both, &[fold]) > 0.0);
        // a slide that is not a drag does not count a flat fold; it does a raised one
        assert_eq!(sweep_overlap_m(&mover, &to, &both, &[fold]), 0.0);
        let heaped = Clutter {
            height_m: 0.03,
            ..fold
        };
        assert!(sweep_overlap_m(&mover, &to, &both, &[heaped]) > 0.0);
        // nor does an action: a drag there pushes, a Move along the same line does not
        let pillow = PillowRef {
            id: 0,
            pose: mover.pose,
            size: mover.size,
        };
        let drag = Action::PillowDrag(PillowDrag {
            pillow,
            target: to,
            grasp_shift_m: 0.0,
            speed_percent: 40,
        });
        assert!(action_push_m(&mover, &drag, &both, &[fold]) > 0.0);
        let slide = Action::PillowMove(PillowMove {
            pillow,
            target: to,
            grasp_offset_m: [0.0, 0.0],
            via: None,
            speed_percent: 40,
        });
        assert_eq!(action_push_m(&mover, &slide, &both, &[fold]), 0.0);
        // and the drag's target is chosen where the fold it carries meets no pillow
        let r = regions();
        let plain = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[]).unwrap();
        assert!(drag_overlap_m(&mover, &plain, &both, &[fold]) > 0.0, "{plain:?}");
        let aimed = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[fold]).unwrap();
        assert_eq!(drag_overlap_m(&mover, &aimed, &both, &[fold]), 0.0, "{aimed:?}");
    }

    #[test]
    fn of_two_pillows_each_on_the_others_goal_the_one_outside_rp_is_not_pushed_out() {
        // seen on the twin (four-pillow seed 183): a pillow in R_P whose goal overlaps one in
        // R_A's outer band, whose own goal the first one covers; both wait (R_P narrowed to
        // 24 cm across, so the outer one has nowhere clear to be dragged to)
        let r = Regions {
            placeable: vec![rect(0.15, 0.42, -0.12, 0.12)],
            ..regions()
        };
        let inner = est(0, 0.32, 0.03, 12f64.to_radians());
        let outer = est(1, 0.52, 0.09, 83f64.to_radians());
        let both = [inner, outer];
        let goals = [
            BedPose::new(0.40, 0.03, -5f64.to_radians()),
            BedPose::new(0.20, 0.0, 83f64.to_radians()),
        ];
        let p = policy(Strategy::Default);
        let aimed = spread_goals(&goals, &r, &p, &[]);
        let Candidates::Ordered(c, goal_of) =
            candidates(&both, &goals, &aimed, &r, &p, &Tried::default(), &[])
        else {
            panic!("not finished")
        };
        assert_eq!(goal_of, vec![Some(0), Some(1)]);
        assert!(c.iter().all(|c| c.blocked), "{c:?}");
        // the inner pillow's slide to its goal pushes the outer one
        let slide = c.iter().find(|c| c.index == 0).unwrap();
        assert!(action_push_m(&inner, &slide.action, &both, &[]) > 0.0);
        // the decision: not that slide (moving the inner one aside, through nothing, will do)
        match decide(&both, &goals, &r, &p, &Tried::default(), &[]).0 {
            Decision::Act { pillow, action, .. } | Decision::MakeWay { pillow, action, .. } => {
                assert!(
                    pillow == 1 || action_push_m(&inner, &action, &both, &[]) == 0.0,
                    "{pillow}: {action:?}"
                )
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn two_fits_of_one_pillow_are_one_estimate() {
        let size = PillowSize {
            length_m: 0.20,
            width_m: 0.13,
            height_m: 0.065,
        };
        let fits = vec![
            (BedPose::new(0.440, 0.008, -0.69), size, 0.8),
            (BedPose::new(0.438, 0.008, -0.69), size, 0.9),
            // side by side, touching: two pillows
            (BedPose::new(0.30, -0.11, -0.69), size, 0.7),
            (BedPose::new(0.30, 0.025, -0.69), size, 0.7),
        ];
        let kept = distinct(fits);
        assert_eq!(kept.len(), 3, "{kept:?}");
        assert_eq!(kept[0].2, 0.9, "the more confident is kept");
    }

    #[test]
    fn a_small_fit_on_a_pillow_or_the_size_of_a_toy_is_no_pillow() {
        let size = PillowSize {
            length_m: 0.20,
            width_m: 0.13,
            height_m: 0.065,
        };
        let small = |l: f64, w: f64| PillowSize {
            length_m: l,
            width_m: w,
            height_m: 0.065,
        };
        // seen on the twin (seed 14 of the four-pillow bench): a second box on a pillow's
        // corner, fitted 11 × 5 cm, 6 cm from the pillow's centre and as confident
        let fits = vec![
            (BedPose::new(0.299, -0.139, 0.0), small(0.114, 0.048), 0.9995),
            (BedPose::new(0.319, -0.199, 22f64.to_radians()), size, 1.0),
            // a toy in the pillows' colour, far from any pillow
            (BedPose::new(0.552, 0.177, 0.3), small(0.052, 0.034), 0.92),
            // a pillow partly under a fold: narrow but long, and clear of the others
            (BedPose::new(0.30, 0.20, 0.0), small(0.20, 0.06), 0.9),
        ];
        let kept = distinct(fits);
        assert_eq!(kept.len(), 2, "{kept:?}");
        assert_eq!(kept[0].1, size, "the whole pillow, not its corner");
        assert_eq!(kept[1].0, BedPose::new(0.30, 0.20, 0.0));
        // the fragment first and more confident: the whole pillow still replaces it
        let kept = distinct(vec![
            (BedPose::new(0.299, -0.139, 0.0), small(0.114, 0.048), 1.0),
            (BedPose::new(0.319, -0.199, 22f64.to_radians()), size, 0.99),
        ]);
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].1, size);
    }

    #[test]
    fn a_pillow_missing_from_one_frame_is_looked_for_again_before_acting() {
        // four at the last decision, three now: look again, twice at most
        assert!(look_again(3, 4, 4, false, 0));
        assert!(look_again(3, 4, 4, false, 1));
        assert!(!look_again(3, 4, 4, false, 2));
        // three at the last decision (one lost earlier): act on the three
        assert!(!look_again(3, 3, 4, false, 0));
        // but not end the task without looking again
        assert!(look_again(3, 3, 4, true, 0));
        assert!(!look_again(4, 4, 4, true, 0));
        // more than before: act
        assert!(!look_again(5, 4, 4, false, 0));
    }

    #[test]
    fn a_fit_too_short_to_measure_and_narrow_is_no_pillow() {
        let fit = |l: f64, w: f64| PillowFit {
            x_m: 0.5,
            y_m: -0.3,
            theta_rad: 1.0,
            length_m: l,
            width_m: w,
            height_m: 0.03,
            support_px: 300,
        };
        // seen on the twin (four-pillow seed 44): 3.3 cm wide, its length below the 5 cm a
        // length is measured from
        assert_eq!(fit_size(&fit(0.04, 0.033), 0.065), None);
        assert_eq!(fit_size(&fit(0.06, 0.033), 0.065), None);
        // a pillow with its length unmeasured (not finite) keeps the nominal one
        let unmeasured = fit_size(&fit(f64::NAN, 0.12), 0.065).unwrap();
        assert_eq!(unmeasured.length_m, NOMINAL_LENGTH_M);
        assert_eq!(unmeasured.width_m, 0.12);
        // a narrow but long fit (a pillow partly under a fold) is a pillow
        assert_eq!(fit_size(&fit(0.20, 0.06), 0.065).unwrap().length_m, 0.20);
        // a pillow's measures are kept; a height out of range takes the default
        assert_eq!(fit_size(&fit(0.20, 0.13), 0.065).unwrap().height_m, 0.03);
        let flat = PillowFit {
            height_m: 0.005,
            ..fit(0.20, 0.13)
        };
        assert_eq!(fit_size(&flat, 0.065).unwrap().height_m, 0.065);
    }

    #[test]
    fn a_pillow_that_did_not_turn_turns_next_where_there_is_room() {
        let r = regions();
        // seen on the twin (seed 26 of the four-pillow bench): a turn in place whose corners
        // meet the neighbour: seven Moves, 2° each
        let mover = est(0, 0.30, 0.0, 0.0);
        let neighbour = est(1, 0.30, 0.165, 0.0);
        let both = [mover, neighbour];
        let goal = BedPose::new(0.30, 0.0, 80f64.to_radians());
        assert!(sweep_touches(&mover, &goal, &both), "turning in place meets it");
        let tol = Tolerance {
            position_m: 0.037,
            angle_rad: 15f64.to_radians(),
        };
        let after = BedPose::new(0.301, 0.0, 2f64.to_radians());
        assert!(no_progress(&mover.pose, &after, &goal, &tol));
        assert!(!no_progress(
            &mover.pose,
            &BedPose::new(0.30, 0.0, 50f64.to_radians()),
            &goal,
            &tol
        ));
        assert!(!no_progress(&mover.pose, &goal, &goal, &tol));
        let via = turn_room_via(&mover, &goal, &both, &r, &[]).expect("room below it");
        assert!(via.y_m < -0.02, "away from the neighbour: {via:?}");
        assert!(!sweep_touches(&mover, &via, &both), "{via:?}");
        assert_eq!(via.theta_rad, goal.theta_rad);
        // and the decision takes that way once the pillow is marked
        let goals = [goal, neighbour.pose];
        let p = policy(Strategy::Default);
        let mut tried = Tried::default();
        let plain = decide(&both, &goals, &r, &p, &tried, &[]).0;
        tried.no_progress.push(0);
        match decide(&both, &goals, &r, &p, &tried, &[]).0 {
            Decision::Act {
                pillow: 0,
                action: Action::PillowMove(m),
                ..
            } => assert_eq!(m.via, Some(via), "was {plain:?}"),
            other => panic!("{other:?}"),
        }
        // the paper's strategy does not
        assert_eq!(
            via_of(&decide(&both, &goals, &r, &policy(Strategy::Paper), &tried, &[]).0),
            None
        );
    }

    #[test]
    fn a_turn_with_too_little_slide_for_it_is_made_on_the_way_to_a_via() {
        let r = regions();
        let goal = BedPose::new(0.30, 0.0, 60f64.to_radians());
        let lone = est(0, 0.30, 0.0, 0.0);
        let via = turn_on_the_way_via(&lone, &goal, &[lone], &r, &[], 0.03).expect("room all round");
        assert_eq!(via.theta_rad, goal.theta_rad, "it turns on the first leg");
        let leg = lone.pose.distance_m(&via);
        assert!(
            (0.03 - 1e-9..0.035).contains(&leg),
            "60° wants 3 cm of slide: {leg}"
        );
        // a long enough slide or a small turn keeps the straight Move
        let far = BedPose::new(0.30, 0.06, 60f64.to_radians());
        assert_eq!(turn_on_the_way_via(&lone, &far, &[lone], &r, &[], 0.03), None);
        let small = BedPose::new(0.30, 0.0, 15f64.to_radians());
        assert_eq!(turn_on_the_way_via(&lone, &small, &[lone], &r, &[], 0.03), None);
        // 90° wants 4.5 cm
        let square = BedPose::new(0.30, 0.0, 90f64.to_radians());
        let via = turn_on_the_way_via(&lone, &square, &[lone], &r, &[], 0.03).unwrap();
        assert!(lone.pose.distance_m(&via) >= 0.045 - 1e-9, "{via:?}");
        // a neighbour beside its long side: the via lies away from it, and neither leg sweeps
        // through it
        let mover = est(0, 0.30, 0.0, 0.0);
        let neighbour = est(1, 0.30, 0.175, 0.0);
        let both = [mover, neighbour];
        let via = turn_on_the_way_via(&mover, &goal, &both, &r, &[], 0.03).expect("room below it");
        assert!(via.y_m < -0.01, "away from the neighbour: {via:?}");
        assert!(!path_crosses(&mover, &via, &both, &[]));
        assert!(!path_crosses(&Estimate { pose: via, ..mover }, &goal, &both, &[]));
        // at R_P's far edge the via lies inside it, nearer the robot
        let edge = est(0, 0.39, 0.0, 0.0);
        let at_edge = BedPose::new(0.39, 0.0, 60f64.to_radians());
        let via = turn_on_the_way_via(&edge, &at_edge, &[edge], &r, &[], 0.03).unwrap();
        assert!(placeable_within(&r, via.x_m, via.y_m, 0.03), "{via:?}");
        assert!(via.x_m < 0.39, "{via:?}");
        // no room for it inside R_P: no via
        let tight = Regions {
            placeable: vec![rect(0.27, 0.33, -0.03, 0.03)],
            ..regions()
        };
        assert_eq!(
            turn_on_the_way_via(&lone, &goal, &[lone], &tight, &[], 0.03),
            None
        );
        // nor where every via's legs would sweep through a neighbour on one of its four sides
        // (turning in place sweeps through none)
        let flanked = [
            mover,
            neighbour,
            est(2, 0.30, -0.175, 0.0),
            est(3, 0.095, 0.0, 0.0),
            est(4, 0.505, 0.0, 0.0),
        ];
        assert_eq!(turn_on_the_way_via(&mover, &goal, &flanked, &r, &[], 0.03), None);
        let via = turn_on_the_way_via(&mover, &goal, &flanked[..4], &r, &[], 0.03).expect("the way out");
        assert!(via.x_m > 0.31, "where the fifth lay: {via:?}");
        // the default's decision takes the via, the paper's does not
        let goals = [goal, neighbour.pose];
        let p = policy(Strategy::Default);
        assert_eq!(
            via_of(&decide(&both, &goals, &r, &p, &Tried::default(), &[]).0),
            turn_on_the_way_via(&mover, &goal, &both, &r, &[], TURN_LEG_MIN_M)
        );
        // once a Move left it no nearer, its next turn takes a leg of 6 cm at least
        let mut tried = Tried::default();
        tried.no_progress.push(0);
        let via = via_of(&decide(&both, &goals, &r, &p, &tried, &[]).0).expect("a via");
        assert!(
            mover.pose.distance_m(&via) >= TURN_LEG_AFTER_NO_PROGRESS_M - 1e-9,
            "{via:?}"
        );
        assert_eq!(
            via_of(
                &decide(
                    &both,
                    &goals,
                    &r,
                    &policy(Strategy::Paper),
                    &Tried::default(),
                    &[]
                )
                .0
            ),
            None
        );
    }

    #[test]
    fn a_drag_target_keeps_the_whole_pillow_on_the_bed() {
        let r = regions();
        let bed = pillow_protocol::site::Site::paper_default().bed;
        // a pillow beyond R_P, another on its line in: the least-pushing target is off the
        // line, towards the bed's side, where a third of the dragged pillow would hang over
        let mover = est(0, 0.50, -0.20, 70f64.to_radians());
        let all = [
            mover,
            est(1, 0.31, 0.0, 90f64.to_radians()),
            est(2, 0.29, 0.0, 90f64.to_radians()),
        ];
        let free = free_drag_target(&mover, &r, 0.04, &all, None, false, None, &[]).unwrap();
        assert!(!footprint_on_bed(&bed, &free, &mover.size, 0.01), "{free:?}");
        let kept = free_drag_target(&mover, &r, 0.04, &all, None, false, Some(&bed), &[]).unwrap();
        assert!(footprint_on_bed(&bed, &kept, &mover.size, 0.01), "{kept:?}");
        assert!(r.in_placeable(kept.x_m, kept.y_m));
        // and the decision passes the bed on
        let goals = [
            BedPose::new(0.30, -0.20, 0.0),
            BedPose::new(0.30, 0.10, 0.0),
            BedPose::new(0.25, 0.25, 0.0),
        ];
        let p = Policy {
            bed: Some(bed),
            ..policy(Strategy::Default)
        };
        for goal in &goals {
            match action_for(&mover, goal, &all, &r, &p, &Tried::default(), &[]) {
                Some(Action::PillowDrag(d)) => {
                    assert!(footprint_on_bed(&bed, &d.target, &mover.size, 0.01), "{d:?}")
                }
                other => panic!("beyond R_P and no off-centre grasp fits: a drag, not {other:?}"),
            }
        }
    }

    #[test]
    fn pillows_on_crowded_goals_are_aimed_apart_inside_epsilon() {
        let r = regions();
        // two goals whose footprints come within 2 cm of each other (a four-pillow run that
        // ping-ponged), and one well clear of both
        let goals = [
            BedPose::new(0.257, 0.113, -23f64.to_radians()),
            BedPose::new(0.292, -0.065, -13f64.to_radians()),
            BedPose::new(0.30, -0.26, 0.0),
        ];
        let p = policy(Strategy::Default);
        let aimed = spread_goals(&goals, &r, &p, &[]);
        let apart = |a: &[BedPose]| a[0].distance_m(&a[1]);
        assert!(apart(&aimed) > apart(&goals) + 0.025, "{aimed:?}");
        for (a, g) in aimed.iter().zip(&goals).take(2) {
            let d = a.distance_m(g);
            assert!(d > 0.01 && d <= 0.4 * p.tolerance.position_m + 1e-9, "{d}");
            assert_eq!(a.theta_rad, g.theta_rad);
        }
        assert_eq!(aimed[2], goals[2]);
        // a goal by R_P's side whose aimed point would come within a cell of it: the goal
        // itself (the edge checks a grid the outline simplifies by half a cell)
        let by_side = [BedPose::new(0.30, -0.28, 0.0), BedPose::new(0.30, -0.16, 0.0)];
        let aimed_by_side = spread_goals(&by_side, &r, &p, &[]);
        assert_eq!(aimed_by_side[0], by_side[0], "{aimed_by_side:?}");
        assert!(aimed_by_side[1].y_m > by_side[1].y_m + 0.01, "{aimed_by_side:?}");
        // the Move of a pillow in R_P goes to the aimed point, not the goal
        let mover = est(0, 0.26, 0.20, 0.0);
        let far = est(1, 0.30, -0.26, 0.0);
        match decide(&[mover, far], &goals[..1], &r, &p, &Tried::default(), &[]).0 {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => assert_eq!(m.target, goals[0], "a lone goal is aimed at itself"),
            other => panic!("{other:?}"),
        }
        match decide(&[mover, far], &goals[..2], &r, &p, &Tried::default(), &[]).0 {
            Decision::Act {
                action: Action::PillowMove(m),
                goal,
                ..
            } => assert_eq!(m.target, aimed[goal]),
            other => panic!("{other:?}"),
        }
        // the paper's strategy aims at the goals themselves
        assert_eq!(
            spread_goals(&goals, &r, &policy(Strategy::Paper), &[]),
            goals.to_vec()
        );
    }

    #[test]
    fn a_placed_pillow_pushed_off_by_its_neighbours_move_spaces_their_goals() {
        let r = regions();
        let p = policy(Strategy::Default);
        // two goals side by side, 3 cm apart (crowded), and one well clear of both
        let goals = [
            BedPose::new(0.25, 0.0, 0.0),
            BedPose::new(0.25, 0.16, 0.0),
            BedPose::new(0.25, -0.25, 0.0),
        ];
        let at = |id: u32, x: f64, y: f64| est(id, x, y, 0.0);
        let before = [(1, 1, goals[1]), (2, 2, goals[2])];
        let mut spaced = Vec::new();
        // pushed 0.5 cm, or 1.2 cm and still within the aim (0.85 ε): not spaced
        for y in [0.165, 0.172] {
            note_pushed_off(
                &mut spaced,
                0,
                &before,
                &[at(1, 0.25, y), at(2, 0.25, -0.25)],
                &goals,
                &p,
            );
            assert!(spaced.is_empty(), "{spaced:?}");
        }
        // pushed 3.5 cm off, out of the aim: spaced; the far goal's pillow pushed 4 cm is not
        // (their footprints 12 cm apart), nor a pillow on the mover's own goal
        note_pushed_off(
            &mut spaced,
            0,
            &before,
            &[at(1, 0.25, 0.195), at(2, 0.25, -0.29)],
            &goals,
            &p,
        );
        assert_eq!(spaced.len(), 1, "{spaced:?}");
        assert_eq!(spaced[0].goals, (0, 1));
        assert!((spaced[0].push_m - 0.035).abs() < 1e-9);
        note_pushed_off(
            &mut spaced,
            1,
            &[(1, 1, goals[1])],
            &[at(1, 0.25, 0.21)],
            &goals,
            &p,
        );
        assert_eq!(spaced.len(), 1, "{spaced:?}");
        // pushed again, further: the pair keeps its largest push, once
        note_pushed_off(&mut spaced, 0, &before[..1], &[at(1, 0.25, 0.20)], &goals, &p);
        assert_eq!(spaced.len(), 1);
        assert!((spaced[0].push_m - 0.04).abs() < 1e-9, "{spaced:?}");
        // spaced goals are aimed further apart than crowded ones, each at most 0.6 ε off
        let plain = spread_goals(&goals, &r, &p, &[]);
        let apart = spread_goals(&goals, &r, &p, &spaced);
        let gap = |a: &[BedPose]| a[0].distance_m(&a[1]);
        assert!(gap(&apart) > gap(&plain) + 0.01, "{plain:?} {apart:?}");
        for (a, g) in apart.iter().zip(&goals) {
            assert!(a.distance_m(g) <= SPREAD_MAX_OF_EPSILON * p.tolerance.position_m + 1e-9);
        }
        assert_eq!(apart[2], goals[2]);
        // a goal by R_P's side whose spaced point would leave it keeps the crowded shift
        let by_side = [BedPose::new(0.25, 0.11, 0.0), BedPose::new(0.25, 0.27, 0.0)];
        let pair = [Spacing {
            goals: (0, 1),
            push_m: 0.04,
        }];
        let plain = spread_goals(&by_side, &r, &p, &[]);
        let apart = spread_goals(&by_side, &r, &p, &pair);
        assert_eq!(apart[1], plain[1], "{apart:?}");
        assert!(apart[0].y_m < plain[0].y_m - 0.005, "{plain:?} {apart:?}");
        // the paper's strategy: the goals themselves
        assert_eq!(
            spread_goals(&goals, &r, &policy(Strategy::Paper), &spaced),
            goals.to_vec()
        );
    }

    #[test]
    fn a_fine_moves_overshoot_comes_no_nearer_to_a_neighbour() {
        let r = regions();
        let p = policy(Strategy::Default);
        // 2 cm short of its goal, straight towards it: the fine move overshoots 3 cm past it
        let mover = est(0, 0.25, -0.02, 0.0);
        let goal = BedPose::new(0.25, 0.0, 0.0);
        let via = |others: &[Estimate]| {
            let mut all = vec![mover];
            all.extend_from_slice(others);
            match action_for(&mover, &goal, &all, &r, &p, &Tried::default(), &[]) {
                Some(Action::PillowMove(m)) => m.via,
                other => panic!("{other:?}"),
            }
        };
        let free = via(&[]).expect("an overshoot with nothing near");
        assert!((free.y_m - 0.03).abs() < 1e-9, "{free:?}");
        // a pillow behind it, or 7 cm beyond the goal's footprint: the same overshoot
        assert_eq!(via(&[est(1, 0.25, -0.17, 0.0)]), Some(free));
        assert_eq!(via(&[est(1, 0.25, 0.20, 0.0)]), Some(free));
        // 4.5 cm beyond it: shortened to keep 3 cm clear (a third left)
        let short = via(&[est(1, 0.25, 0.175, 0.0)]).expect("a shorter overshoot");
        assert!((short.y_m - 0.01).abs() < 1e-9, "{short:?}");
        // 3 cm beyond it: no overshoot towards it at all
        assert_eq!(via(&[est(1, 0.25, 0.16, 0.0)]), None);
        // the paper's naive move has none anyway
        let naive = action_for(
            &mover,
            &goal,
            &[mover],
            &r,
            &policy(Strategy::Paper),
            &Tried::default(),
            &[],
        );
        assert!(
            matches!(naive, Some(Action::PillowMove(PillowMove { via: None, .. }))),
            "{naive:?}"
        );
    }

    #[test]
    fn tracker_keeps_ids_and_gives_new_ones() {
        let mut t = Tracker::new(0.10);
        let a = t.update(&[BedPose::new(0.3, 0.0, 0.0), BedPose::new(0.3, 0.2, 0.0)]);
        assert_eq!(a, vec![0, 1]);
        // listed the other way round, one moved 5 cm: same ids
        let b = t.update(&[BedPose::new(0.3, 0.25, 0.0), BedPose::new(0.32, 0.0, 0.0)]);
        assert_eq!(b, vec![1, 0]);
        // a pillow 30 cm from every previous one is new
        let c = t.update(&[BedPose::new(0.3, -0.3, 0.0)]);
        assert_eq!(c, vec![2]);
        // moved by a command: found at the target, or (a slipped grasp) where it was
        t.moved(2, BedPose::new(0.3, 0.1, 0.0));
        assert_eq!(t.update(&[BedPose::new(0.31, 0.1, 0.0)]), vec![2]);
        t.moved(2, BedPose::new(0.2, -0.2, 0.0));
        assert_eq!(t.update(&[BedPose::new(0.31, 0.1, 0.0)]), vec![2]);
    }

    #[test]
    fn move_in_rp_drag_in_ra_unreachable_beyond() {
        let goals = [BedPose::new(0.30, 0.15, 0.0)];
        let r = regions();
        let (d, _) = decide_fresh(&[est(0, 0.25, -0.1, 0.5)], &goals, &r, Strategy::Paper);
        match d {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => {
                assert_eq!(m.target, goals[0]);
                assert!(m.via.is_none());
            }
            other => panic!("{other:?}"),
        }
        let (d, _) = decide_fresh(&[est(0, 0.50, 0.0, 0.0)], &goals, &r, Strategy::Default);
        match d {
            Decision::Act {
                action: Action::PillowDrag(dr),
                ..
            } => {
                assert!(r.in_placeable(dr.target.x_m, dr.target.y_m));
                assert!(dr.target.x_m <= 0.42 - 0.04 + 1e-9 && dr.target.y_m.abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
        let (d, _) = decide_fresh(&[est(0, 0.60, 0.0, 0.0)], &goals, &r, Strategy::Default);
        assert_eq!(d, Decision::Stuck);
    }

    /// A pillow by the bed's far corner (held-out seed 342), beyond the reach of the drag along
    /// the line from the base, R_A bounded by the arm's reach (a radius): the default drags it
    /// with its grasp moved towards the nearer corner, within reach; the paper reports it
    /// unreachable.
    #[test]
    fn a_pillow_by_a_far_corner_is_dragged_with_the_grasp_shift_that_reaches_it() {
        let arc = |deg: f64| [0.546 * deg.to_radians().cos(), 0.546 * deg.to_radians().sin()];
        let mut outline = vec![[0.15, -0.36], arc(-40.0)];
        outline.extend((-8..=8).map(|k| arc(k as f64 * 5.0)));
        outline.extend([arc(40.0), [0.15, 0.36]]);
        let r = Regions {
            accessible: vec![PolygonInRobot { vertices_m: outline }],
            placeable: vec![rect(0.15, 0.42, -0.3, 0.3)],
            ..regions()
        };
        let e = est(0, 0.521, -0.222, -78f64.to_radians());
        assert!(!reachable(&r, &e, Strategy::Default));
        let shift = drag_shift_m(&r, &e, Strategy::Default).expect("a shift within reach");
        assert!(shift < 0.0, "{shift}");
        assert_eq!(drag_shift_m(&r, &e, Strategy::Paper), None);
        let goals = [BedPose::new(0.30, -0.15, 0.0)];
        let (d, goal_of) = decide_fresh(std::slice::from_ref(&e), &goals, &r, Strategy::Default);
        assert_eq!(goal_of, vec![Some(0)]);
        match d {
            Decision::Act {
                action: Action::PillowDrag(dr),
                ..
            } => {
                assert_eq!(dr.grasp_shift_m, shift);
                assert!(r.in_placeable(dr.target.x_m, dr.target.y_m));
            }
            other => panic!("{other:?}"),
        }
        let (d, _) = decide_fresh(&[e], &goals, &r, Strategy::Paper);
        assert_eq!(d, Decision::Stuck);
    }

    #[test]
    fn finished_when_every_goal_is_within_epsilon() {
        let goals = [BedPose::new(0.30, 0.15, 0.0), BedPose::new(0.30, -0.15, 0.0)];
        let e = [est(0, 0.31, -0.14, 0.1), est(1, 0.30, 0.17, -0.1)];
        let (d, goal_of) = decide_in_test_regions(&e, &goals, Strategy::Default);
        assert_eq!(d, Decision::Finished);
        assert_eq!(goal_of, vec![Some(1), Some(0)]);
        // 20° off is not placed
        let e = [est(0, 0.31, -0.14, 0.35), est(1, 0.30, 0.17, -0.1)];
        let (d, _) = decide_in_test_regions(&e, &goals, Strategy::Default);
        assert!(
            matches!(
                d,
                Decision::Act {
                    pillow: 0,
                    goal: 1,
                    ..
                }
            ),
            "{d:?}"
        );
    }

    #[test]
    fn a_blocked_goal_waits_for_the_pillow_on_it() {
        // pillow 0 belongs at B's spot; pillow 1 lies on pillow 0's goal and must go first
        let goals = [BedPose::new(0.30, 0.0, 0.0), BedPose::new(0.30, 0.25, 0.0)];
        let e = [est(0, 0.20, -0.2, 0.0), est(1, 0.30, 0.02, 1.2)];
        let (d, goal_of) = decide_in_test_regions(&e, &goals, Strategy::Default);
        assert_eq!(goal_of, vec![Some(0), Some(1)]);
        assert_eq!(acts_on(&d), Some((1, 1)), "{d:?}");
        // given up pillows are skipped
        let (d, _) = decide(
            &e,
            &goals,
            &regions(),
            &policy(Strategy::Default),
            &Tried {
                given_up: vec![1],
                ..Tried::default()
            },
            &[],
        );
        assert!(matches!(d, Decision::Act { pillow: 0, .. }), "{d:?}");
    }

    #[test]
    fn a_pillow_in_every_plans_way_is_moved_aside_first() {
        // pillow 0 lies beyond R_P; pillow 1 lies in front of it, 4 cm from its goal, where a
        // drag of pillow 0 brings the gripper down, there and at its goal alike
        let q = std::f64::consts::FRAC_PI_2;
        let goals = [BedPose::new(0.25, 0.20, q), BedPose::new(0.36, 0.0, q)];
        let e = [est(0, 0.49, 0.0, q), est(1, 0.34, 0.0, q)];
        let at_goal = Estimate {
            pose: goals[1],
            ..e[1]
        };
        assert!(drag_lands_on_pillow(&e[0], &e) && drag_lands_on_pillow(&e[0], &[e[0], at_goal]));
        let r = regions();
        let (d, goal_of) = decide_fresh(&e, &goals, &r, Strategy::Default);
        assert_eq!(goal_of, vec![Some(0), Some(1)]);
        let Decision::MakeWay {
            pillow: 1,
            goal: 1,
            action: Action::PillowMove(m),
        } = &d
        else {
            panic!("{d:?}");
        };
        // aside: out of the drag's landing, clear of pillow 0, slid there through nothing,
        // in R_P
        let aside = Estimate {
            pose: m.target,
            ..e[1]
        };
        assert!(!drag_lands_on_pillow(&e[0], &[e[0], aside]), "{m:?}");
        assert!(ends_clear(&e[1], &m.target, &e), "{m:?}");
        assert_eq!(sweep_overlap_m(&e[1], &m.target, &e, &[]), 0.0);
        assert!(r.in_placeable(m.target.x_m, m.target.y_m));
        // once moved aside, not again
        let tried = Tried {
            made_way: vec![1],
            ..Tried::default()
        };
        let (d, _) = decide(&e, &goals, &r, &policy(Strategy::Default), &tried, &[]);
        assert!(matches!(d, Decision::Act { .. }), "{d:?}");
        // the paper's strategy never does
        let (d, _) = decide_fresh(&e, &goals, &r, Strategy::Paper);
        assert!(matches!(d, Decision::Act { .. }), "{d:?}");
    }

    #[test]
    fn a_drag_that_would_come_down_on_a_pillow_in_front_waits() {
        // pillow 0 lies beyond R_P, its near long side facing the robot; pillow 1 lies 2 cm in
        // front of that side, where the gripper comes down to reach in
        let q = std::f64::consts::FRAC_PI_2;
        let mover = est(0, 0.49, 0.0, q);
        let front = est(1, 0.49 - 0.065 - 0.02 - 0.065, 0.0, q);
        assert!(drag_lands_on_pillow(&mover, &[mover, front]));
        // 12 cm further off, the gripper comes down on the blanket
        let aside = est(1, front.pose.x_m - 0.12, 0.0, q);
        assert!(!drag_lands_on_pillow(&mover, &[mover, aside]));
        // beside the grasped side, out of the patch at every shift: no landing on it either
        let beside = est(1, 0.49, 0.25, q);
        assert!(!drag_lands_on_pillow(&mover, &[mover, beside]));
        // the drag waits, though it could end clear of the other pillow (beside it)
        let front = est(1, 0.31, 0.0, 0.0);
        let e = [mover, front];
        assert!(drag_lands_on_pillow(&mover, &e));
        let goals = [BedPose::new(0.25, 0.20, q), BedPose::new(0.25, -0.20, 0.0)];
        let (r, p) = (regions(), policy(Strategy::Default));
        let aimed = spread_goals(&goals, &r, &p, &[]);
        let Candidates::Ordered(c, goal_of) = candidates(&e, &goals, &aimed, &r, &p, &Tried::default(), &[])
        else {
            panic!("finished");
        };
        assert_eq!(goal_of, vec![Some(0), Some(1)]);
        let drag = c.iter().find(|c| c.index == 0).unwrap();
        let Action::PillowDrag(d) = &drag.action else {
            panic!("{drag:?}");
        };
        assert!(ends_clear(&mover, &d.target, &e), "{d:?}");
        assert!(drag.blocked, "{drag:?}");
    }

    #[test]
    fn default_fine_moves_overshoot_and_paper_moves_do_not() {
        let goal = BedPose::new(0.30, 0.10, 0.2);
        let pillow = PillowRef {
            id: 0,
            pose: BedPose::new(0.30, 0.09, 0.1),
            size: est(0, 0.0, 0.0, 0.0).size,
        };
        let m = pillow_move(pillow, goal, &policy(Strategy::Default));
        let via = m.via.unwrap();
        assert!((via.y_m - 0.13).abs() < 1e-9 && via.theta_rad > goal.theta_rad);
        assert!(pillow_move(pillow, goal, &policy(Strategy::Paper)).via.is_none());
        // a large change needs no overshoot
        let far = PillowRef {
            pose: BedPose::new(0.25, -0.1, -0.5),
            ..pillow
        };
        assert!(pillow_move(far, goal, &policy(Strategy::Default)).via.is_none());
    }

    #[test]
    fn more_pillows_than_goals_leaves_the_farthest_without_one() {
        let goals = [BedPose::new(0.30, 0.0, 0.0)];
        let e = [est(0, 0.25, -0.25, 0.0), est(1, 0.29, 0.03, 0.0)];
        assert_eq!(
            assign_goals(&e, &goals, &regions(), Strategy::Default),
            vec![None, Some(0)]
        );
        assert_eq!(
            assign_goals(&e, &goals, &regions(), Strategy::Paper),
            vec![None, Some(0)]
        );
    }

    #[test]
    fn default_grasps_the_near_part_of_a_pillow_just_beyond_rp() {
        let goals = [BedPose::new(0.30, 0.15, 0.0)];
        let r = regions();
        let e = [est(0, 0.45, 0.0, 0.0)];
        let (d, _) = decide_fresh(&e, &goals, &r, Strategy::Default);
        match d {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => assert_eq!(m.grasp_offset_m, [-0.045, 0.0]),
            other => panic!("{other:?}"),
        }
        // once tried (or for the paper), a drag
        let (d, _) = decide(
            &e,
            &goals,
            &r,
            &policy(Strategy::Default),
            &Tried {
                no_offset: vec![0],
                ..Tried::default()
            },
            &[],
        );
        assert!(
            matches!(
                d,
                Decision::Act {
                    action: Action::PillowDrag(_),
                    ..
                }
            ),
            "{d:?}"
        );
        let (d, _) = decide_fresh(&e, &goals, &r, Strategy::Paper);
        assert!(
            matches!(
                d,
                Decision::Act {
                    action: Action::PillowDrag(_),
                    ..
                }
            ),
            "{d:?}"
        );
    }

    /// The default's first decision, which must be a Pillow Move.
    fn first_move(e: &[Estimate], goals: &[BedPose], r: &Regions) -> PillowMove {
        match decide_fresh(e, goals, r, Strategy::Default).0 {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => m,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_pillow_beyond_rp_is_moved_in_by_its_near_part_or_corner_where_no_grasp_takes_it_to_its_goal() {
        // the near part's grasp point would end outside R_P at the goal (|y| ≤ 0.3), so no
        // off-centre Move to the goal; it holds at the drag's target, so a Move there (top-down,
        // where a drag's side approach could push a fold into the pillow) instead of the drag
        let goals = [BedPose::new(0.30, -0.27, std::f64::consts::FRAC_PI_2)];
        let r = regions();
        let e = [est(0, 0.45, 0.0, 0.0)];
        assert_eq!(off_centre_grasp(&e[0].pose, &e[0].size, &goals[0], &r), None);
        let m = first_move(&e, &goals, &r);
        assert_eq!(m.grasp_offset_m, [-0.045, 0.0]);
        assert!(m.target.distance_m(&goals[0]) > 0.1, "{m:?}");
        assert!(r.in_placeable(m.target.x_m, m.target.y_m), "{m:?}");
        assert!(
            m.target.x_m < 0.45 && m.target.y_m.abs() < 1e-9,
            "towards the base: {m:?}"
        );
        // once tried, the drag to the same place
        let tried = Tried {
            no_offset: vec![0],
            ..Tried::default()
        };
        let (d, _) = decide(&e, &goals, &r, &policy(Strategy::Default), &tried, &[]);
        let Decision::Act {
            action: Action::PillowDrag(drag),
            ..
        } = d
        else {
            panic!("{d:?}")
        };
        assert!(drag.target.distance_m(&m.target) < 1e-9, "{drag:?} {m:?}");
        // turned 60° to the line to the base, only a grasp towards its near corner is in R_P:
        // a drag to the goal (no grasp along an axis reaches), a corner grasp to the drag's target
        let e = [est(0, 0.455, 0.0, 60f64.to_radians())];
        assert_eq!(off_centre_grasp(&e[0].pose, &e[0].size, &goals[0], &r), None);
        let m = first_move(&e, &goals, &r);
        assert_eq!(m.grasp_offset_m, [-0.03, 0.04]);
        assert!(
            r.in_placeable(m.target.x_m, m.target.y_m) && m.target.x_m < 0.455,
            "{m:?}"
        );
    }

    #[test]
    fn the_default_looks_ahead_and_first_moves_the_pillow_whose_way_the_other_goal_bars() {
        // B (id 0) slides onto a goal right across A's way along the bed; A (id 1)
        // slides past B's present spot. B first, then A's slide must push B off its goal
        // (no way round it fits in R_P); A first, neither pushes the other.
        let half_turn = std::f64::consts::FRAC_PI_2;
        let e = [est(0, 0.20, 0.0, 0.0), est(1, 0.35, 0.22, half_turn)];
        let goals = [BedPose::new(0.30, 0.0, 0.0), BedPose::new(0.35, -0.22, half_turn)];
        let r = regions();
        let (d, goal_of) = decide_fresh(&e, &goals, &r, Strategy::Default);
        assert_eq!(
            goal_of,
            vec![Some(0), Some(1)],
            "the assignment this case is about"
        );
        let aimed = spread_goals(&goals, &r, &policy(Strategy::Default), &[]);
        let Candidates::Ordered(greedy, _) = candidates(
            &e,
            &goals,
            &aimed,
            &r,
            &policy(Strategy::Default),
            &Tried::default(),
            &[],
        ) else {
            panic!("not finished")
        };
        assert_eq!(greedy[0].index, 0, "without looking ahead B would go first");
        let at_goal = [est(0, 0.30, 0.0, 0.0), e[1]];
        assert!(path_crosses(&at_goal[1], &goals[1], &at_goal, &[]));
        assert_eq!(detour(&at_goal[1], &goals[1], &at_goal, &r, &[]), None);
        assert_eq!(acts_on(&d), Some((1, 1)), "{d:?}");
        // the paper's process does not look ahead
        let (d, _) = decide_fresh(&e, &goals, &r, Strategy::Paper);
        assert!(matches!(d, Decision::Act { pillow: 0, .. }), "{d:?}");
    }

    #[test]
    fn the_default_aims_inside_epsilon_accepts_epsilon_once_it_has_tried_and_aims_again_once_pushed() {
        let goals = [BedPose::new(0.30, 0.0, 0.0)];
        // 14° off: within ε (15°), outside 0.85 ε
        let e = [est(0, 0.30, 0.0, 14f64.to_radians())];
        let r = regions();
        let (d, _) = decide_fresh(&e, &goals, &r, Strategy::Default);
        match d {
            Decision::Act {
                action: Action::PillowMove(m),
                ..
            } => assert!(m.via.is_some(), "a fine move: {m:?}"),
            other => panic!("{other:?}"),
        }
        let refined = Tried {
            refined: vec![0],
            ..Tried::default()
        };
        let (d, _) = decide(&e, &goals, &r, &policy(Strategy::Default), &refined, &[]);
        assert_eq!(d, Decision::Finished);
        let (d, _) = decide_fresh(&e, &goals, &r, Strategy::Paper);
        assert_eq!(d, Decision::Finished);
        // outside ε it is never accepted
        let off = [est(0, 0.30, 0.0, 16f64.to_radians())];
        let (d, _) = decide(&off, &goals, &r, &policy(Strategy::Default), &refined, &[]);
        assert!(matches!(d, Decision::Act { .. }), "{d:?}");
        // once it has come within the aim, a push back to 14° off makes it unplaced again
        let mut again = refined.clone();
        let p = policy(Strategy::Default);
        hold_to_aim(&mut again.refined, &e, &[Some(0)], &goals, &p);
        assert_eq!(again.refined, vec![0], "still 14° off: ε is enough");
        let within = [est(0, 0.30, 0.0, 5f64.to_radians())];
        hold_to_aim(&mut again.refined, &within, &[Some(0)], &goals, &p);
        assert!(again.refined.is_empty());
        let (d, _) = decide(&e, &goals, &r, &p, &again, &[]);
        assert!(matches!(d, Decision::Act { pillow: 0, .. }), "{d:?}");
    }

    #[test]
    fn a_drag_target_is_chosen_for_the_slide_that_follows_it_too() {
        // the radial target leaves a slide to the goal through the pillow placed beside it
        let r = regions();
        let half_turn = std::f64::consts::FRAC_PI_2;
        let mover = est(0, 0.48, 0.10, half_turn);
        let placed = est(1, 0.37, -0.12, 0.0);
        let both = [mover, placed];
        let goal = BedPose::new(0.20, -0.22, half_turn);
        let after = |t: BedPose| sweep_overlap_m(&Estimate { pose: t, ..mover }, &goal, &both, &[]);
        let plain = free_drag_target(&mover, &r, 0.04, &both, None, false, None, &[]).unwrap();
        let chosen = free_drag_target(&mover, &r, 0.04, &both, Some(&goal), false, None, &[]).unwrap();
        assert!(after(plain) > 0.0, "the case: {plain:?}");
        assert_eq!(after(chosen), 0.0, "{chosen:?}");
        assert_eq!(
            sweep_overlap_m(&mover, &chosen, &both, &[]),
            0.0,
            "the pull itself is clear"
        );
    }

    #[test]
    fn a_pillow_outside_rp_whose_goal_is_blocked_is_dragged_in_now() {
        // B lies 8.5 cm from M's goal (blocked); M, beyond R_P, has a clear drag target
        let r = regions();
        let goals = [BedPose::new(0.33, 0.10, 0.0), BedPose::new(0.30, -0.05, 0.0)];
        let e = [est(0, 0.50, 0.10, 0.0), est(1, 0.30, 0.02, 0.0)];
        for (s, want_blocked) in [(Strategy::Default, false), (Strategy::Paper, true)] {
            let aimed = spread_goals(&goals, &r, &policy(s), &[]);
            let Candidates::Ordered(c, goal_of) =
                candidates(&e, &goals, &aimed, &r, &policy(s), &Tried::default(), &[])
            else {
                panic!("finished")
            };
            assert_eq!(goal_of, vec![Some(0), Some(1)]);
            let m = c.iter().find(|c| c.index == 0).expect("M is a candidate");
            assert!(matches!(m.action, Action::PillowDrag(_)), "{s:?}: {:?}", m.action);
            assert_eq!(m.blocked, want_blocked, "{s:?}");
        }
    }

    #[test]
    fn a_drag_waits_while_its_target_cannot_end_clear() {
        // R_P a narrow strip with B in it: every drag target of M would land on B
        let r = Regions {
            pillow_height_m: 0.065,
            resolution_m: 0.01,
            accessible: vec![rect(0.15, 0.55, -0.3, 0.3)],
            placeable: vec![rect(0.15, 0.42, -0.09, 0.09)],
        };
        let goals = [BedPose::new(0.17, 0.0, 0.0), BedPose::new(0.36, 0.0, 0.3)];
        let e = [est(0, 0.50, 0.0, 0.0), est(1, 0.36, 0.0, 0.0)];
        for (s, want_blocked) in [(Strategy::Default, true), (Strategy::Paper, false)] {
            let p = policy(s);
            let aimed = spread_goals(&goals, &r, &p, &[]);
            let Candidates::Ordered(c, _) = candidates(&e, &goals, &aimed, &r, &p, &Tried::default(), &[])
            else {
                panic!("finished")
            };
            let m = c.iter().find(|c| c.index == 0).expect("M is a candidate");
            let Action::PillowDrag(d) = &m.action else {
                panic!("{:?}", m.action)
            };
            assert!(!ends_clear(&e[0], &d.target, &e), "{s:?}: {d:?}");
            assert_eq!(m.blocked, want_blocked, "{s:?}");
        }
    }

    #[test]
    fn a_pillow_beyond_r_a_with_a_short_side_to_the_robot_is_dragged_by_the_default() {
        // R_A ends at x = 0.55; at 0.57 the drag along the line grasps 8.75 cm in, at 0.4825
        let goals = [BedPose::new(0.30, 0.15, 0.0)];
        let r = regions();
        let act = |s: Strategy, theta: f64| decide_fresh(&[est(0, 0.57, 0.0, theta)], &goals, &r, s).0;
        assert!(
            matches!(
                act(Strategy::Default, 0.0),
                Decision::Act {
                    action: Action::PillowDrag(_),
                    ..
                }
            ),
            "{:?}",
            act(Strategy::Default, 0.0)
        );
        assert_eq!(
            act(Strategy::Paper, 0.0),
            Decision::Stuck,
            "the paper: outside R_A"
        );
        assert_eq!(
            act(Strategy::Default, std::f64::consts::FRAC_PI_2),
            Decision::Stuck,
            "a long side towards the robot: R_A's own case"
        );
    }

    /// The paper's site as the edge computes it: its bed and regions (R_P, R_A) at 1 cm.
    fn paper_site() -> (Bed, Regions) {
        use niryo_one::regions::{BedGeometry, RegionGrid, RegionParams, compute_regions};
        let bed = pillow_protocol::site::Site::paper_default().bed;
        let grids = compute_regions(&BedGeometry::from(&bed), &RegionParams::paper_default()).unwrap();
        let outline = |g: &RegionGrid| {
            vec![PolygonInRobot {
                vertices_m: g.polygon_in_robot(0.005),
            }]
        };
        let regions = Regions {
            pillow_height_m: 0.065,
            resolution_m: 0.01,
            accessible: outline(&grids.accessible),
            placeable: outline(&grids.placeable),
        };
        (bed, regions)
    }

    #[test]
    fn a_pillow_met_by_the_leading_face_rides_ahead_even_by_a_corner_and_one_alongside_is_pushed_aside() {
        // the mover's long axis across its slide from x 0.45 to 0.20
        let half_turn = std::f64::consts::FRAC_PI_2;
        let mover = est(0, 0.45, 0.0, half_turn);
        let to = BedPose::new(0.20, 0.0, half_turn);
        let poses = sweep_poses(&mover, &to).0;
        let moved = |other: Estimate| {
            let after = pushed(&mover, &poses, &[mover, other], &|_| 0.0);
            (
                after[1].pose.x_m - other.pose.x_m,
                after[1].pose.y_m - other.pose.y_m,
            )
        };
        // head-on: carried ahead for the rest of the slide, about 17 cm, without turning aside
        let (dx, dy) = moved(est(1, 0.30, 0.0, 0.0));
        assert!(dx < -0.14 && dy.abs() < 0.005, "{dx} {dy}");
        // met by a corner of the mover's leading face: carried ahead too (on the twin, in
        // sim/examples/clip_push.rs, 36 cm), where the line between the centres would have
        // pushed it aside and let it go
        let (dx, dy) = moved(est(1, 0.30, 0.14, 0.0));
        assert!(dx < -0.14 && dy.abs() < 0.005, "{dx} {dy}");
        // lying beside the mover's side at the start (the mover's long axis along its slide):
        // pushed aside a little and let go
        let along = est(0, 0.45, 0.0, 0.0);
        let to = BedPose::new(0.30, 0.0, 0.0);
        let after = pushed(
            &along,
            &sweep_poses(&along, &to).0,
            &[along, est(1, 0.40, 0.11, 0.0)],
            &|_| 0.0,
        );
        let (dx, dy) = (after[1].pose.x_m - 0.40, after[1].pose.y_m - 0.11);
        assert!(dx.abs() < 0.005 && dy > 0.0 && dy < 0.02, "{dx} {dy}");
        // clear of the slide: not moved
        assert_eq!(moved(est(1, 0.30, 0.25, 0.0)), (0.0, 0.0));
    }

    #[test]
    fn a_pillow_pushed_out_of_rp_part_way_through_a_slide_keeps_the_reach_it_had_where_the_slide_started() {
        // the mover's leading face meets a pillow in R_P (x 0.15..0.42) and carries it into R_A's
        // outer band; it is pushed only past touching, as where the slide started, not on to
        // the outer band's 3 cm clear once it is there
        let r = regions();
        let mover = est(0, 0.16, 0.0, 0.0);
        let to = BedPose::new(0.30, 0.0, 0.0);
        let other = est(1, 0.40, 0.0, 0.0);
        assert!(r.in_placeable(other.pose.x_m, other.pose.y_m));
        let reach = |e: &Estimate| outer_band_reach_m(&r, e);
        let after = pushed(&mover, &sweep_poses(&mover, &to).0, &[mover, other], &reach)[1];
        assert!(!r.in_placeable(after.pose.x_m, after.pose.y_m), "{after:?}");
        // the gap between the mover's leading face (x 0.40) and the pushed pillow's back
        let gap = after.pose.x_m - after.size.length_m / 2.0 - (to.x_m + mover.size.length_m / 2.0);
        assert!(gap < 0.01, "{gap}");
    }

    #[test]
    fn a_slide_ending_beside_a_pillow_in_the_outer_band_counts_it_pushed_out_of_reach() {
        // four-pillow seed 266's fourth decision: pillow 1 slid to its goal (through a via),
        // whose footprint comes within 1 mm of pillow 3's in R_A's outer band; on the twin
        // pillow 3 was pushed 2.2 cm further out, beyond reach, and the run failed
        let (bed, r) = paper_site();
        let e = |id, x, y, deg: f64| est(id, x, y, deg.to_radians());
        let all = [
            e(2, 0.259, 0.247, 47.6),
            e(0, 0.220, -0.295, -4.3),
            e(3, 0.504, 0.157, -79.7),
            e(1, 0.311, -0.014, 4.8),
        ];
        assert!(!r.in_placeable(0.504, 0.157) && reachable(&r, &all[2], Strategy::Default));
        let mover = all[3];
        let slide = Action::PillowMove(PillowMove {
            pillow: PillowRef {
                id: mover.id,
                pose: mover.pose,
                size: mover.size,
            },
            target: BedPose::new(0.349, 0.065, 6.2f64.to_radians()),
            via: Some(BedPose::new(0.330, 0.046, 64.0f64.to_radians())),
            grasp_offset_m: [0.0, 0.0],
            speed_percent: 40,
        });
        assert_eq!(pushes_lost(&mover, &slide, &all, &r, Some(&bed), &[]), 1);
        // met past touching only (the model before), it is not pushed at all
        let legs = action_legs(&slide);
        let mut now = all.to_vec();
        let mut from = mover;
        for to in &legs {
            now = pushed(&from, &sweep_poses(&from, to).0, &now, &|_| 0.0);
            from = Estimate { pose: *to, ..from };
        }
        assert_eq!(now[2].pose, all[2].pose);
        // a pillow within the reach where the slide starts, slid away from: not pushed
        let beside = est(5, 0.45, 0.16, 0.0);
        let away = est(6, 0.45, 0.0, 0.0);
        let after = pushed(
            &away,
            &sweep_poses(&away, &BedPose::new(0.30, 0.0, 0.0)).0,
            &[away, beside],
            &|_| OUTER_BAND_REACH_M,
        );
        assert_eq!(after[1].pose, beside.pose);
    }

    #[test]
    fn a_drag_that_carries_a_flat_fold_into_a_pillow_by_the_near_edge_loses_it() {
        // four-pillow held-out seed 381's fifth decision: pillow 1 placed by the near edge, a
        // flat blanket fold between it and pillow 3, which is dragged in past the fold; on the
        // twin the fold was carried 12 cm and pushed pillow 1 off the bed
        let (bed, r) = paper_site();
        let placed = est(1, 0.194, -0.097, (-74.4f64).to_radians());
        let mover = est(3, 0.494, -0.161, 65.9f64.to_radians());
        let others = [(0, 0.407, 0.021, 41.3f64), (2, 0.3182, 0.209, 26.0)];
        let [a, b] = others.map(|(id, x, y, deg)| est(id, x, y, deg.to_radians()));
        let all = [a, b, mover, placed];
        let fold = Clutter {
            x_m: 0.337,
            y_m: -0.127,
            radius_m: 0.087,
            height_m: 0.011,
        };
        assert!(fold.is_flat());
        let drag = Action::PillowDrag(PillowDrag {
            pillow: PillowRef {
                id: mover.id,
                pose: mover.pose,
                size: mover.size,
            },
            target: BedPose::new(0.321, -0.197, mover.pose.theta_rad),
            grasp_shift_m: 0.0,
            speed_percent: 40,
        });
        // the footprint alone pushes none; the fold it carries pushes pillow 1 off
        assert_eq!(pushes_lost(&mover, &drag, &all, &r, Some(&bed), &[]), 0);
        assert_eq!(pushes_lost(&mover, &drag, &all, &r, Some(&bed), &[fold]), 1);
        let after = carried_pushed(&mover, &sweep_poses(&mover, &target_of(&drag)).0, &all, &[fold]);
        assert!(after[3].pose.x_m < all[3].pose.x_m - 0.05, "{:?}", after[3].pose);
        assert_eq!(after[0].pose, all[0].pose);
        // a Move carrying the same fold is a slide: its pushes are counted, not its losses
        let slide = Action::PillowMove(pillow_move(
            PillowRef {
                id: mover.id,
                pose: mover.pose,
                size: mover.size,
            },
            target_of(&drag),
            &policy(Strategy::Default),
        ));
        assert_eq!(pushes_lost(&mover, &slide, &all, &r, Some(&bed), &[fold]), 0);
    }

    #[test]
    fn a_drag_that_would_carry_a_pillow_over_the_near_edge_is_aimed_where_it_carries_none() {
        // four-pillow seed 4's fourth decision: pillow 0 just placed on its goal, 2 cm from the
        // bed's near edge; pillow 2 in R_A's outer band to be dragged in towards its goal
        let (bed, r) = paper_site();
        let e = |id, x, y, deg: f64| est(id, x, y, deg.to_radians());
        let all = [
            e(1, 0.4017, -0.0376, 52.70),
            e(3, 0.2875, -0.2347, -20.56),
            e(0, 0.2648, 0.2595, -35.11),
            e(2, 0.4771, 0.2186, -63.80),
        ];
        let g = |x, y, deg: f64| BedPose::new(x, y, deg.to_radians());
        let goals = [
            g(0.2595, 0.2479, -31.13),
            g(0.2896, -0.2356, -21.78),
            g(0.3885, -0.0339, 57.02),
            g(0.2140, 0.0395, 87.00),
        ];
        let p = Policy {
            bed: Some(bed),
            ..policy(Strategy::Default)
        };
        // pillow 2's goal, as the default aims it
        let goal = spread_goals(&goals, &r, &p, &[])[3];
        let mover = all[3];
        let drag = |target: BedPose| {
            Action::PillowDrag(PillowDrag {
                pillow: PillowRef {
                    id: mover.id,
                    pose: mover.pose,
                    size: mover.size,
                },
                target,
                grasp_shift_m: 0.0,
                speed_percent: 40,
            })
        };
        // the target chosen before (pushing least): on the twin the pull carried pillow 0 7 cm
        // towards the near edge and it fell off; the push model sees it go
        let before = BedPose::new(0.2408, 0.0561, mover.pose.theta_rad);
        assert_eq!(pushes_lost(&mover, &drag(before), &all, &r, Some(&bed), &[]), 1);
        let t = free_drag_target(
            &mover,
            &r,
            p.drag_margin_m,
            &all,
            Some(&goal),
            false,
            Some(&bed),
            &[],
        )
        .unwrap();
        assert!(r.in_placeable(t.x_m, t.y_m));
        assert_eq!(
            pushes_lost(&mover, &drag(t), &all, &r, Some(&bed), &[]),
            0,
            "{t:?}"
        );
        // nor does the slide from there to the goal lose one
        let slide = Action::PillowMove(pillow_move(
            PillowRef {
                id: mover.id,
                pose: t,
                size: mover.size,
            },
            goal,
            &p,
        ));
        let at_t = Estimate { pose: t, ..mover };
        assert_eq!(pushes_lost(&at_t, &slide, &all, &r, Some(&bed), &[]), 0, "{t:?}");
    }

    #[test]
    fn when_every_unblocked_plan_loses_a_pillow_a_waiting_drag_that_loses_none_goes_first() {
        // four-pillow seed 43's first decision (its estimates and the clutter the host saw):
        // pillow 1's Move, the one unblocked candidate, leaves it where the drag of pillow 2
        // that must follow carries it over the near edge (on the twin: 15.6 cm); the drag of
        // pillow 2 waits (its target cannot end clear), but played out first its plan loses
        // none
        let (bed, r) = paper_site();
        let e = |id, x, y, deg: f64, length_m, width_m| Estimate {
            size: PillowSize {
                length_m,
                width_m,
                height_m: 0.065,
            },
            ..est(id, x, y, deg.to_radians())
        };
        let all = [
            e(0, 0.2256, 0.2492, 1.22, 0.2001, 0.1285),
            e(1, 0.2679, -0.0090, -35.31, 0.2003, 0.1339),
            e(2, 0.4881, -0.2205, -67.71, 0.2020, 0.1306),
            e(3, 0.4240, 0.1804, -85.91, 0.2022, 0.1292),
        ];
        let g = |x, y, deg: f64| BedPose::new(x, y, deg.to_radians());
        let goals = [
            g(0.2729, -0.1378, -9.74),
            g(0.2600, 0.0853, -53.83),
            g(0.2656, 0.2882, 5.26),
            g(0.2462, -0.2803, -11.87),
        ];
        let c = |x_m, y_m, radius_m, height_m| Clutter {
            x_m,
            y_m,
            radius_m,
            height_m,
        };
        let clutter = [
            c(0.5416, 0.3006, 0.0263, 0.0183),
            c(0.5346, -0.0447, 0.0234, 0.0185),
            c(0.4596, 0.3222, 0.0263, 0.0396),
            c(0.4139, 0.0549, 0.0125, 0.0750),
            c(0.3280, 0.0742, 0.0491, 0.0689),
            c(0.2827, 0.1523, 0.0687, 0.0684),
            c(0.2684, 0.1051, 0.0130, 0.0203),
            c(0.2279, -0.2536, 0.0333, 0.0355),
            c(0.1783, -0.2732, 0.0341, 0.0370),
        ];
        let p = Policy {
            bed: Some(bed),
            ..policy(Strategy::Default)
        };
        let tried = Tried::default();
        let aimed = spread_goals(&goals, &r, &p, &[]);
        let Candidates::Ordered(ordered, _) = candidates(&all, &goals, &aimed, &r, &p, &tried, &clutter)
        else {
            panic!("the task is not finished")
        };
        let unblocked: Vec<&Candidate> = ordered.iter().filter(|c| !c.blocked).collect();
        assert!(!unblocked.is_empty());
        for u in &unblocked {
            let cost = plan_cost(&all, &goals, &aimed, &r, &p, &tried, u, &clutter).total_m();
            assert!(cost >= LOST_COST_M, "pillow {}: {cost}", all[u.index].id);
        }
        let (d, _) = decide(&all, &goals, &r, &p, &tried, &clutter);
        match d {
            Decision::Act {
                pillow: 2,
                action: Action::PillowDrag(_),
                ..
            } => {}
            other => panic!("{other:?}"),
        }
    }
}
