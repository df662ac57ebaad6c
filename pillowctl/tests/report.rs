//! What pillowctl prints: progress lines, the end-of-task report, the truth report, the bench
//! summary.

use pillow_protocol::geometry::{BedPose, Tolerance};
use pillow_protocol::keys::RobotId;
use pillow_protocol::operator::{PillowOutcome, PillowProgress, TaskProgress, TaskState};
use pillowctl::report::{final_report, progress_line, summary_text, truth_report};
use pillowctl::score::{RunTally, StartRegion, score_goals, summarize};

fn progress(state: TaskState) -> TaskProgress {
    TaskProgress {
        robot: RobotId::new("niryo-1").unwrap(),
        task_id: 42,
        state,
        iteration: 3,
        actions: 4,
        pillows: vec![
            PillowProgress {
                pillow_id: 0,
                goal_index: Some(1),
                estimate: Some(BedPose::new(0.3, 0.1, 0.2)),
                outcome: PillowOutcome::Placed,
                actions: 1,
            },
            PillowProgress {
                pillow_id: 1,
                goal_index: None,
                estimate: None,
                outcome: PillowOutcome::Unreachable,
                actions: 3,
            },
        ],
        message: "Pillow Move of pillow 1 to goal 0".into(),
    }
}

#[test]
fn a_progress_line_has_iteration_actions_state_message_and_pillows() {
    let line = progress_line(&progress(TaskState::Running));
    for want in [
        "task 42",
        "iteration 3",
        "actions 4",
        "running",
        "Pillow Move of pillow 1 to goal 0",
        "1 placed, 1 unreachable",
        "#0 placed (1)",
        "#1 unreachable (3)",
    ] {
        assert!(line.contains(want), "{want:?} missing from {line}");
    }
    assert!(!line.contains('\n'));
    let stopped = progress_line(&progress(TaskState::Stopped("stopped by pillowctl".into())));
    assert!(stopped.contains("stopped (stopped by pillowctl)"), "{stopped}");
}

#[test]
fn the_final_report_lists_every_pillow() {
    let goals = [BedPose::new(0.25, -0.1, 0.0), BedPose::new(0.3, 0.1, 0.0)];
    let text = final_report(&progress(TaskState::Finished), &goals);
    assert!(
        text.starts_with("task 42 finished after 3 iterations and 4 actions"),
        "{text}"
    );
    assert!(
        text.contains("pillow  0: placed") && text.contains("goal 1 (+0.300, +0.100) m"),
        "{text}"
    );
    assert!(
        text.contains("pillow  1: unreachable") && text.contains("not seen; no goal"),
        "{text}"
    );
}

#[test]
fn the_truth_report_judges_each_goal() {
    let t = Tolerance::default();
    let goals = [BedPose::new(0.25, -0.1, 0.0), BedPose::new(0.3, 0.1, 0.0)];
    let truth = [BedPose::new(0.26, -0.1, 0.05), BedPose::new(0.38, 0.1, 0.0)];
    let scores = score_goals(&truth, &goals, &t);
    let text = truth_report(&scores, &truth, &goals, &t);
    assert!(text.contains("ε = 3.7 cm, 15.0°"), "{text}");
    assert!(text.contains("1.0 cm ok") && text.contains("→ placed"), "{text}");
    assert!(
        text.contains("8.0 cm off") && text.contains("→ not placed"),
        "{text}"
    );
    assert!(
        text.contains("1 of 2 goals") && text.contains("did not succeed"),
        "{text}"
    );
}

#[test]
fn the_summary_prints_table3_success_and_s_mean() {
    let t = Tolerance::default();
    let goals = [BedPose::new(0.25, -0.1, 0.0)];
    let run = |pose: BedPose, actions: u32, start: StartRegion| RunTally {
        ended: true,
        actions,
        goals: score_goals(&[pose], &goals, &t),
        starts: vec![start],
    };
    let s = summarize(&[
        run(BedPose::new(0.25, -0.1, 0.0), 1, StartRegion::Placeable),
        run(BedPose::new(0.25, -0.1, 0.0), 3, StartRegion::AccessibleOnly),
        run(BedPose::new(0.25, -0.1, 1.0), 4, StartRegion::AccessibleOnly),
        run(BedPose::new(0.45, -0.1, 0.0), 2, StartRegion::Placeable),
    ]);
    let text = summary_text(&s, &t);
    for want in [
        "Table 3 (4 pillows",
        "correct orientation               50.0%              25.0%",
        "incorrect orientation             25.0%               0.0%",
        "runs succeeded: 2 of 4 (50.0%)",
        "s_mean = 10 actions / 2 pillows placed = 5.00 (minimum possible 1.50)",
        "50% of starts outside R_P",
    ] {
        assert!(text.contains(want), "{want:?} missing from\n{text}");
    }
}
