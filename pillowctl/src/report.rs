//! What pillowctl prints: progress lines, the per-pillow report at a task's end, the twin's
//! truth judged against the goals, and the benchmark's tables. Pure formatting: no I/O.

use crate::score::{GoalScore, StartRegion, Summary};
use pillow_protocol::geometry::{BedPose, Tolerance};
use pillow_protocol::operator::{PillowOutcome, PillowProgress, TaskProgress, TaskState};

pub fn state_name(s: &TaskState) -> String {
    match s {
        TaskState::Running => "running".into(),
        TaskState::Finished => "finished".into(),
        TaskState::Stopped(why) => format!("stopped ({why})"),
        TaskState::Failed(why) => format!("failed ({why})"),
    }
}

pub fn outcome_name(o: PillowOutcome) -> &'static str {
    match o {
        PillowOutcome::Pending => "pending",
        PillowOutcome::Placed => "placed",
        PillowOutcome::Unreachable => "unreachable",
        PillowOutcome::GaveUp => "gave up",
        PillowOutcome::Lost => "lost from view",
    }
}

pub fn pose(p: &BedPose) -> String {
    format!(
        "({:+.3}, {:+.3}) m {:+.1}°",
        p.x_m,
        p.y_m,
        p.theta_rad.to_degrees()
    )
}

/// Counts of pillows by outcome, e.g. `1 placed, 1 pending`.
pub fn outcome_summary(pillows: &[PillowProgress]) -> String {
    let mut parts = Vec::new();
    for o in [
        PillowOutcome::Placed,
        PillowOutcome::Pending,
        PillowOutcome::Unreachable,
        PillowOutcome::GaveUp,
        PillowOutcome::Lost,
    ] {
        let n = pillows.iter().filter(|p| p.outcome == o).count();
        if n > 0 {
            parts.push(format!("{n} {}", outcome_name(o)));
        }
    }
    if parts.is_empty() {
        "no pillow seen yet".into()
    } else {
        parts.join(", ")
    }
}

/// One line per progress message (`pillowctl watch`).
pub fn progress_line(p: &TaskProgress) -> String {
    let pillows: Vec<String> = p
        .pillows
        .iter()
        .map(|x| format!("#{} {} ({})", x.pillow_id, outcome_name(x.outcome), x.actions))
        .collect();
    format!(
        "task {} iteration {} actions {} {}: {} | {}{}",
        p.task_id,
        p.iteration,
        p.actions,
        state_name(&p.state),
        p.message,
        outcome_summary(&p.pillows),
        if pillows.is_empty() {
            String::new()
        } else {
            format!(" [{}]", pillows.join(", "))
        }
    )
}

/// The report at a task's end: its state and, per pillow, goal, estimate, outcome, actions.
pub fn final_report(p: &TaskProgress, goals: &[BedPose]) -> String {
    let mut out = format!(
        "task {} {} after {} iterations and {} actions: {}\n",
        p.task_id,
        state_name(&p.state),
        p.iteration,
        p.actions,
        p.message
    );
    if p.pillows.is_empty() {
        out.push_str("  no pillow was seen\n");
    }
    for x in &p.pillows {
        let goal = match x.goal_index {
            Some(g) => match goals.get(g as usize) {
                Some(pose_) => format!("goal {g} {}", pose(pose_)),
                None => format!("goal {g}"),
            },
            None => "no goal".into(),
        };
        let est = x.estimate.as_ref().map_or("not seen".to_owned(), pose);
        out.push_str(&format!(
            "  pillow {:>2}: {:<11} {:>2} actions; estimate {est}; {goal}\n",
            x.pillow_id,
            outcome_name(x.outcome),
            x.actions
        ));
    }
    out
}

/// The twin's truth against the goals, one line per goal.
pub fn truth_report(
    scores: &[GoalScore],
    truth: &[BedPose],
    goals: &[BedPose],
    tolerance: &Tolerance,
) -> String {
    let mut out = format!(
        "ground truth against ε = {:.1} cm, {:.1}°:\n",
        tolerance.position_m * 100.0,
        tolerance.angle_rad.to_degrees()
    );
    for s in scores {
        let goal = goals.get(s.goal_index).map_or("?".to_owned(), pose);
        let line = match (
            s.pillow.and_then(|p| truth.get(p)),
            s.position_error_m,
            s.angle_error_rad,
        ) {
            (Some(t), Some(d), Some(a)) => format!(
                "  goal {} {goal}: pillow at {} — {:.1} cm {}, {:.1}° {} → {}",
                s.goal_index,
                pose(t),
                d * 100.0,
                if s.position_correct { "ok" } else { "off" },
                a.to_degrees(),
                if s.orientation_correct { "ok" } else { "off" },
                if s.placed() { "placed" } else { "not placed" }
            ),
            _ => format!("  goal {} {goal}: no pillow", s.goal_index),
        };
        out.push_str(&line);
        out.push('\n');
    }
    let placed = scores.iter().filter(|s| s.placed()).count();
    out.push_str(&format!(
        "{placed} of {} goals have their pillow within ε: the run {}\n",
        scores.len(),
        if crate::score::run_succeeded(scores) {
            "succeeded"
        } else {
            "did not succeed"
        }
    ));
    out
}

/// One row of the bench's per-run table.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub index: usize,
    pub seed: u64,
    pub state: String,
    pub actions: u32,
    pub min_actions: u32,
    pub placed: usize,
    pub pillows: usize,
    pub starts: Vec<StartRegion>,
    pub worst_position_cm: Option<f64>,
    pub worst_angle_deg: Option<f64>,
    pub succeeded: bool,
    pub wall_s: f64,
}

pub fn run_table(rows: &[RunRow]) -> String {
    let mut out = format!(
        "{:>4} {:>6} {:>7} {:>4} {:>7} {:<14} {:>8} {:>8} {:>7}  {}\n",
        "run", "seed", "result", "acts", "placed", "starts", "worst cm", "worst °", "wall s", "end"
    );
    for r in rows {
        let starts: Vec<&str> = r.starts.iter().map(|s| s.name()).collect();
        out.push_str(&format!(
            "{:>4} {:>6} {:>7} {:>4} {:>7} {:<14} {:>8} {:>8} {:>7.1}  {}\n",
            r.index,
            r.seed,
            if r.succeeded { "ok" } else { "FAIL" },
            format!("{}/{}", r.actions, r.min_actions),
            format!("{}/{}", r.placed, r.pillows),
            starts.join(","),
            r.worst_position_cm.map_or("-".into(), |v| format!("{v:.1}")),
            r.worst_angle_deg.map_or("-".into(), |v| format!("{v:.1}")),
            r.wall_s,
            r.state
        ));
    }
    out
}

/// The experiment's summary: Table 3, success rate, s_mean and its minimum.
pub fn summary_text(s: &Summary, tolerance: &Tolerance) -> String {
    let t = &s.table3_percent;
    let mut out = String::new();
    out.push_str(&format!(
        "Table 3 ({} pillows, ε = {:.1} cm, {:.1}°):\n",
        s.pillows,
        tolerance.position_m * 100.0,
        tolerance.angle_rad.to_degrees()
    ));
    out.push_str(&format!(
        "  {:<22} {:>16} {:>18}\n",
        "", "correct position", "incorrect position"
    ));
    out.push_str(&format!(
        "  {:<22} {:>15.1}% {:>17.1}%\n",
        "correct orientation",
        t.orientation_correct_position_correct,
        t.orientation_correct_position_incorrect
    ));
    out.push_str(&format!(
        "  {:<22} {:>15.1}% {:>17.1}%\n",
        "incorrect orientation",
        t.orientation_incorrect_position_correct,
        t.orientation_incorrect_position_incorrect
    ));
    out.push_str(&format!(
        "runs succeeded: {} of {} ({:.1}%); {} ended, {} timed out\n",
        s.runs_succeeded,
        s.runs,
        100.0 * s.success_rate,
        s.runs_ended,
        s.runs - s.runs_ended
    ));
    let fmt = |v: Option<f64>| v.map_or("-".to_owned(), |v| format!("{v:.2}"));
    out.push_str(&format!(
        "s_mean = {} actions / {} pillows placed = {} (minimum possible {}); {:.0}% of starts outside R_P\n",
        s.total_actions,
        s.pillows_placed,
        fmt(s.s_mean),
        fmt(s.s_mean_min),
        100.0 * s.starts_outside_rp_fraction
    ));
    out
}
