//! Scoring a run against the twin's ground truth the way the paper does (Sec. 4.3, Table 3,
//! Eq. 2): each goal is matched to the true pillow that ends on it, judged correct or not in
//! position and in orientation against ε; a run succeeds when every goal has its pillow within
//! ε; s_mean = all actions / pillows placed; the minimum possible s_mean counts one Pillow Move
//! for a pillow starting in R_P and a Drag + Move for one in R_A outside R_P.
//!
//! Pure functions of their inputs: no I/O.

use pillow_protocol::edge_to_host::Regions;
use pillow_protocol::geometry::{BedPose, Tolerance};
use serde::Serialize;

/// Most goals (and pillows) one run is scored over: the matching is exact (a DP over subsets).
pub const MAX_SCORED: usize = 16;

/// How one goal ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GoalScore {
    pub goal_index: usize,
    /// The true pillow matched to this goal (its index in the truth list), if any.
    pub pillow: Option<usize>,
    /// Distance from the goal, m (`None` when no pillow was matched).
    pub position_error_m: Option<f64>,
    /// Orientation error modulo π, rad.
    pub angle_error_rad: Option<f64>,
    pub position_correct: bool,
    pub orientation_correct: bool,
}

impl GoalScore {
    /// Within ε in both position and orientation: the pillow is placed.
    pub fn placed(&self) -> bool {
        self.position_correct && self.orientation_correct
    }
}

/// Matching cost: a pillow within ε of a goal always beats one outside it, then nearer wins.
fn cost(pillow: &BedPose, goal: &BedPose, tolerance: &Tolerance) -> f64 {
    let miss = if tolerance.accepts(pillow, goal) {
        0.0
    } else {
        10.0
    };
    miss + pillow.distance_m(goal) + 0.1 * pillow.angle_error_rad(goal)
}

/// A goal left without a pillow (fewer pillows than goals) costs more than any real match.
const MISSING_COST: f64 = 100.0;

/// The assignment of pillows to goals minimising the total [`cost`]: `result[g]` is the pillow
/// matched to goal `g`. Exact for up to [`MAX_SCORED`] goals and pillows.
pub fn match_goals(pillows: &[BedPose], goals: &[BedPose], tolerance: &Tolerance) -> Vec<Option<usize>> {
    let n = goals.len().max(pillows.len());
    if n == 0 {
        return Vec::new();
    }
    if n > MAX_SCORED {
        return greedy_match(pillows, goals, tolerance);
    }
    // Square n × n: rows are goals (padding rows are free), columns are pillows (padding
    // columns are "no pillow").
    let c = |g: usize, p: usize| -> f64 {
        match (goals.get(g), pillows.get(p)) {
            (Some(goal), Some(pillow)) => cost(pillow, goal, tolerance),
            (Some(_), None) => MISSING_COST,
            (None, _) => 0.0,
        }
    };
    let full = 1usize << n;
    let mut best = vec![f64::INFINITY; full];
    let mut from = vec![usize::MAX; full];
    best[0] = 0.0;
    for mask in 0..full {
        let here = best[mask];
        if !here.is_finite() {
            continue;
        }
        let g = mask.count_ones() as usize; // the next row to assign
        if g >= n {
            continue;
        }
        for p in 0..n {
            if mask & (1 << p) != 0 {
                continue;
            }
            let next = mask | (1 << p);
            let total = here + c(g, p);
            if total < best[next] {
                best[next] = total;
                from[next] = p;
            }
        }
    }
    let mut column_of_row = vec![usize::MAX; n];
    let mut mask = full - 1;
    while mask != 0 {
        let p = from[mask];
        let g = mask.count_ones() as usize - 1;
        column_of_row[g] = p;
        mask &= !(1 << p);
    }
    (0..goals.len())
        .map(|g| column_of_row.get(g).copied().filter(|&p| p < pillows.len()))
        .collect()
}

/// Nearest-first matching, for more goals than the exact matching takes.
fn greedy_match(pillows: &[BedPose], goals: &[BedPose], tolerance: &Tolerance) -> Vec<Option<usize>> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (g, goal) in goals.iter().enumerate() {
        for (p, pillow) in pillows.iter().enumerate() {
            pairs.push((cost(pillow, goal, tolerance), g, p));
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out = vec![None; goals.len()];
    let mut taken = vec![false; pillows.len()];
    for (_, g, p) in pairs {
        if out[g].is_none() && !taken[p] {
            out[g] = Some(p);
            taken[p] = true;
        }
    }
    out
}

/// Scores the true final poses against the goals.
pub fn score_goals(pillows: &[BedPose], goals: &[BedPose], tolerance: &Tolerance) -> Vec<GoalScore> {
    match_goals(pillows, goals, tolerance)
        .into_iter()
        .enumerate()
        .map(|(goal_index, matched)| {
            let pair = matched.and_then(|p| Some((p, pillows.get(p)?, goals.get(goal_index)?)));
            match pair {
                Some((p, pillow, goal)) => {
                    let d = pillow.distance_m(goal);
                    let a = pillow.angle_error_rad(goal);
                    GoalScore {
                        goal_index,
                        pillow: Some(p),
                        position_error_m: Some(d),
                        angle_error_rad: Some(a),
                        position_correct: d <= tolerance.position_m,
                        orientation_correct: a <= tolerance.angle_rad,
                    }
                }
                None => GoalScore {
                    goal_index,
                    pillow: None,
                    position_error_m: None,
                    angle_error_rad: None,
                    position_correct: false,
                    orientation_correct: false,
                },
            }
        })
        .collect()
}

/// A run succeeds when it has goals and every one of them has its pillow within ε.
pub fn run_succeeded(scores: &[GoalScore]) -> bool {
    !scores.is_empty() && scores.iter().all(GoalScore::placed)
}

/// The paper's Table 3: pillows by orientation × position correctness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Table3Counts {
    pub orientation_correct_position_correct: u32,
    pub orientation_correct_position_incorrect: u32,
    pub orientation_incorrect_position_correct: u32,
    pub orientation_incorrect_position_incorrect: u32,
}

/// Table 3 in % of pillows.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Table3Percent {
    pub orientation_correct_position_correct: f64,
    pub orientation_correct_position_incorrect: f64,
    pub orientation_incorrect_position_correct: f64,
    pub orientation_incorrect_position_incorrect: f64,
}

impl Table3Counts {
    pub fn add(&mut self, s: &GoalScore) {
        match (s.orientation_correct, s.position_correct) {
            (true, true) => self.orientation_correct_position_correct += 1,
            (true, false) => self.orientation_correct_position_incorrect += 1,
            (false, true) => self.orientation_incorrect_position_correct += 1,
            (false, false) => self.orientation_incorrect_position_incorrect += 1,
        }
    }

    pub fn total(&self) -> u32 {
        self.orientation_correct_position_correct
            + self.orientation_correct_position_incorrect
            + self.orientation_incorrect_position_correct
            + self.orientation_incorrect_position_incorrect
    }

    /// Percentages of the total (all zero when there is nothing counted).
    pub fn percent(&self) -> Table3Percent {
        let total = self.total();
        let pc = |n: u32| {
            if total == 0 {
                0.0
            } else {
                100.0 * n as f64 / total as f64
            }
        };
        Table3Percent {
            orientation_correct_position_correct: pc(self.orientation_correct_position_correct),
            orientation_correct_position_incorrect: pc(self.orientation_correct_position_incorrect),
            orientation_incorrect_position_correct: pc(self.orientation_incorrect_position_correct),
            orientation_incorrect_position_incorrect: pc(self.orientation_incorrect_position_incorrect),
        }
    }
}

/// Where a pillow starts, which fixes the fewest actions that can place it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum StartRegion {
    /// In R_P: one Pillow Move.
    Placeable,
    /// In R_A but not R_P: a Pillow Drag, then a Move.
    AccessibleOnly,
    /// Outside R_A: cannot be placed at all.
    Outside,
}

impl StartRegion {
    pub fn of(start: &BedPose, regions: &Regions) -> StartRegion {
        if regions.in_placeable(start.x_m, start.y_m) {
            StartRegion::Placeable
        } else if regions.in_accessible(start.x_m, start.y_m) {
            StartRegion::AccessibleOnly
        } else {
            StartRegion::Outside
        }
    }

    /// The fewest actions that place a pillow starting here (`None`: it cannot be placed).
    pub fn min_actions(self) -> Option<u32> {
        match self {
            StartRegion::Placeable => Some(1),
            StartRegion::AccessibleOnly => Some(2),
            StartRegion::Outside => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            StartRegion::Placeable => "R_P",
            StartRegion::AccessibleOnly => "R_A",
            StartRegion::Outside => "outside R_A",
        }
    }
}

/// What the summary needs from one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunTally {
    /// The task reached an end state (finished, stopped or failed) rather than timing out.
    pub ended: bool,
    /// Actions the task used (the host's count).
    pub actions: u32,
    pub goals: Vec<GoalScore>,
    pub starts: Vec<StartRegion>,
}

/// The experiment's figures over all runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub runs: usize,
    pub runs_ended: usize,
    pub runs_succeeded: usize,
    /// runs_succeeded / runs.
    pub success_rate: f64,
    /// Goals scored (one pillow each).
    pub pillows: u32,
    /// Pillows within ε at the end (n_P of Eq. 2).
    pub pillows_placed: u32,
    pub table3_counts: Table3Counts,
    pub table3_percent: Table3Percent,
    pub total_actions: u64,
    /// Eq. 2: all actions / pillows placed; `None` when nothing was placed.
    pub s_mean: Option<f64>,
    /// The s_mean if every pillow were placed with the fewest actions its start allows
    /// (1 in R_P, 2 in R_A outside R_P); pillows starting outside R_A are left out.
    pub s_mean_min: Option<f64>,
    /// Starts outside R_P over all starts.
    pub starts_outside_rp_fraction: f64,
}

/// s_mean (Eq. 2): all actions over pillows placed.
pub fn s_mean(total_actions: u64, pillows_placed: u32) -> Option<f64> {
    (pillows_placed > 0).then(|| total_actions as f64 / pillows_placed as f64)
}

/// The minimum possible s_mean for these starts.
pub fn s_mean_min(starts: &[StartRegion]) -> Option<f64> {
    let mins: Vec<u32> = starts.iter().filter_map(|s| s.min_actions()).collect();
    (!mins.is_empty()).then(|| mins.iter().sum::<u32>() as f64 / mins.len() as f64)
}

pub fn summarize(runs: &[RunTally]) -> Summary {
    let mut table = Table3Counts::default();
    let mut placed = 0u32;
    let mut total_actions = 0u64;
    let mut starts: Vec<StartRegion> = Vec::new();
    let mut succeeded = 0usize;
    for run in runs {
        for g in &run.goals {
            table.add(g);
            placed += u32::from(g.placed());
        }
        total_actions += u64::from(run.actions);
        starts.extend(&run.starts);
        succeeded += usize::from(run_succeeded(&run.goals));
    }
    let outside_rp = starts.iter().filter(|s| **s != StartRegion::Placeable).count();
    Summary {
        runs: runs.len(),
        runs_ended: runs.iter().filter(|r| r.ended).count(),
        runs_succeeded: succeeded,
        success_rate: if runs.is_empty() {
            0.0
        } else {
            succeeded as f64 / runs.len() as f64
        },
        pillows: table.total(),
        pillows_placed: placed,
        table3_counts: table,
        table3_percent: table.percent(),
        total_actions,
        s_mean: s_mean(total_actions, placed),
        s_mean_min: s_mean_min(&starts),
        starts_outside_rp_fraction: if starts.is_empty() {
            0.0
        } else {
            outside_rp as f64 / starts.len() as f64
        },
    }
}
