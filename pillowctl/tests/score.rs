//! The paper's scoring on constructed data: matching pillows to goals, Table 3, run success,
//! s_mean (Eq. 2) and its minimum from the starts' regions.

use pillow_protocol::edge_to_host::Regions;
use pillow_protocol::geometry::{BedPose, PolygonInRobot, Tolerance};
use pillowctl::score::{
    GoalScore, RunTally, StartRegion, Table3Counts, match_goals, run_succeeded, s_mean, s_mean_min,
    score_goals, summarize,
};

fn rect(x0: f64, x1: f64, y0: f64, y1: f64) -> PolygonInRobot {
    PolygonInRobot {
        vertices_m: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
    }
}

/// R_A: x 0.10..0.50, y ±0.30; R_P: x 0.15..0.35, y ±0.20.
fn regions() -> Regions {
    Regions {
        pillow_height_m: 0.065,
        resolution_m: 0.01,
        accessible: vec![rect(0.10, 0.50, -0.30, 0.30)],
        placeable: vec![rect(0.15, 0.35, -0.20, 0.20)],
    }
}

fn deg(d: f64) -> f64 {
    d.to_radians()
}

fn score(position_correct: bool, orientation_correct: bool) -> GoalScore {
    GoalScore {
        goal_index: 0,
        pillow: Some(0),
        position_error_m: Some(if position_correct { 0.01 } else { 0.1 }),
        angle_error_rad: Some(if orientation_correct { 0.1 } else { 1.0 }),
        position_correct,
        orientation_correct,
    }
}

#[test]
fn pillows_are_matched_to_the_goals_they_ended_on() {
    let t = Tolerance::default();
    let goals = [
        BedPose::new(0.30, -0.10, 0.0),
        BedPose::new(0.30, 0.10, deg(45.0)),
    ];
    // listed in the other order
    let pillows = [
        BedPose::new(0.31, 0.10, deg(40.0)),
        BedPose::new(0.29, -0.09, deg(-5.0)),
    ];
    assert_eq!(match_goals(&pillows, &goals, &t), vec![Some(1), Some(0)]);
    let s = score_goals(&pillows, &goals, &t);
    assert!(s.iter().all(GoalScore::placed), "{s:?}");
    assert!(run_succeeded(&s));
    assert!((s[0].position_error_m.unwrap() - 0.01f64.hypot(0.01)).abs() < 1e-12);
    assert!((s[1].angle_error_rad.unwrap() - deg(5.0)).abs() < 1e-12);
}

#[test]
fn a_placed_pillow_wins_its_goal_over_a_nearer_misturned_one() {
    let t = Tolerance::default();
    let goals = [BedPose::new(0.30, 0.0, 0.0), BedPose::new(0.50, 0.0, 0.0)];
    let near_but_turned = BedPose::new(0.31, 0.0, deg(40.0));
    let within = BedPose::new(0.33, 0.0, 0.0);
    let m = match_goals(&[near_but_turned, within], &goals, &t);
    assert_eq!(m, vec![Some(1), Some(0)]);
    let s = score_goals(&[near_but_turned, within], &goals, &t);
    assert!(s[0].placed());
    assert!(!s[1].placed());
    assert!(!run_succeeded(&s));
}

#[test]
fn epsilon_bounds_are_inclusive_and_angles_modulo_pi() {
    let t = Tolerance {
        position_m: 0.037,
        angle_rad: deg(15.0),
    };
    let goal = [BedPose::new(0.3, 0.0, deg(85.0))];
    // 3.7 cm away exactly (within float error), and -85° is 10° from 85° modulo π
    let s = score_goals(&[BedPose::new(0.3 + 0.037 - 1e-12, 0.0, deg(-85.0))], &goal, &t);
    assert!(s[0].position_correct && s[0].orientation_correct, "{s:?}");
    let s = score_goals(&[BedPose::new(0.338, 0.0, deg(60.0))], &goal, &t);
    assert!(!s[0].position_correct && !s[0].orientation_correct, "{s:?}");
}

#[test]
fn a_missing_pillow_leaves_its_goal_incorrect() {
    let t = Tolerance::default();
    let goals = [BedPose::new(0.30, -0.10, 0.0), BedPose::new(0.30, 0.10, 0.0)];
    let s = score_goals(&[BedPose::new(0.30, 0.10, 0.0)], &goals, &t);
    assert_eq!(s[0].pillow, None);
    assert!(!s[0].position_correct && !s[0].orientation_correct);
    assert_eq!(s[1].pillow, Some(0));
    assert!(s[1].placed());
    // an extra pillow is simply not matched
    let extra = [
        BedPose::new(0.0, 0.0, 0.0),
        BedPose::new(0.30, -0.10, 0.0),
        BedPose::new(0.30, 0.10, 0.0),
    ];
    assert_eq!(match_goals(&extra, &goals, &t), vec![Some(1), Some(2)]);
    assert!(score_goals(&[], &[], &t).is_empty());
    assert!(!run_succeeded(&[]));
}

/// The exact matching against brute force over permutations, pseudo-random cases.
#[test]
fn matching_is_optimal_against_brute_force() {
    let t = Tolerance::default();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let cost = |p: &BedPose, g: &BedPose| {
        (if t.accepts(p, g) { 0.0 } else { 10.0 }) + p.distance_m(g) + 0.1 * p.angle_error_rad(g)
    };
    for case in 0..200 {
        let (n_goals, n_pillows) = (1 + case % 5, 1 + (case / 5) % 5);
        let mut pose = || BedPose::new(0.1 + 0.3 * next(), -0.2 + 0.4 * next(), 3.0 * next());
        let goals: Vec<BedPose> = (0..n_goals).map(|_| pose()).collect();
        let pillows: Vec<BedPose> = (0..n_pillows).map(|_| pose()).collect();
        let total = |m: &[Option<usize>]| -> f64 {
            m.iter()
                .enumerate()
                .map(|(g, p)| p.map_or(100.0, |p| cost(&pillows[p], &goals[g])))
                .sum()
        };
        let got = match_goals(&pillows, &goals, &t);
        let mut used: Vec<usize> = got.iter().flatten().copied().collect();
        used.sort();
        used.dedup();
        assert_eq!(used.len(), got.iter().flatten().count(), "a pillow matched twice");
        assert_eq!(got.iter().flatten().count(), n_goals.min(n_pillows));
        // brute force: every injective map from goals to pillows-or-none
        let mut best = f64::INFINITY;
        let mut choice = vec![None; n_goals];
        fn search(
            g: usize,
            choice: &mut Vec<Option<usize>>,
            n_pillows: usize,
            best: &mut f64,
            total: &dyn Fn(&[Option<usize>]) -> f64,
        ) {
            if g == choice.len() {
                let placed = choice.iter().flatten().count();
                if placed == choice.len().min(n_pillows) {
                    *best = best.min(total(choice));
                }
                return;
            }
            for p in (0..n_pillows).map(Some).chain([None]) {
                if p.is_some() && choice[..g].contains(&p) {
                    continue;
                }
                choice[g] = p;
                search(g + 1, choice, n_pillows, best, total);
            }
            choice[g] = None;
        }
        search(0, &mut choice, n_pillows, &mut best, &total);
        assert!(
            (total(&got) - best).abs() < 1e-9,
            "case {case}: {} vs {best}",
            total(&got)
        );
    }
}

#[test]
fn table3_in_percent_of_pillows() {
    let mut t = Table3Counts::default();
    for _ in 0..89 {
        t.add(&score(true, true));
    }
    t.add(&score(false, true));
    for _ in 0..3 {
        t.add(&score(true, false));
    }
    for _ in 0..7 {
        t.add(&score(false, false));
    }
    assert_eq!(t.total(), 100);
    let p = t.percent();
    assert_eq!(p.orientation_correct_position_correct, 89.0);
    assert_eq!(p.orientation_correct_position_incorrect, 1.0);
    assert_eq!(p.orientation_incorrect_position_correct, 3.0);
    assert_eq!(p.orientation_incorrect_position_incorrect, 7.0);
    assert_eq!(
        Table3Counts::default()
            .percent()
            .orientation_correct_position_correct,
        0.0
    );
}

#[test]
fn start_regions_fix_the_fewest_actions() {
    let r = regions();
    assert_eq!(
        StartRegion::of(&BedPose::new(0.25, 0.0, 0.0), &r),
        StartRegion::Placeable
    );
    assert_eq!(
        StartRegion::of(&BedPose::new(0.45, 0.0, 0.0), &r),
        StartRegion::AccessibleOnly
    );
    assert_eq!(
        StartRegion::of(&BedPose::new(0.60, 0.0, 0.0), &r),
        StartRegion::Outside
    );
    assert_eq!(StartRegion::Placeable.min_actions(), Some(1));
    assert_eq!(StartRegion::AccessibleOnly.min_actions(), Some(2));
    assert_eq!(StartRegion::Outside.min_actions(), None);
    // the paper's 1.3: seven starts in R_P, three outside it
    let mut starts = vec![StartRegion::Placeable; 7];
    starts.extend([StartRegion::AccessibleOnly; 3]);
    assert!((s_mean_min(&starts).unwrap() - 1.3).abs() < 1e-12);
    // a start outside R_A cannot be placed: left out
    starts.push(StartRegion::Outside);
    assert!((s_mean_min(&starts).unwrap() - 1.3).abs() < 1e-12);
    assert_eq!(s_mean_min(&[StartRegion::Outside]), None);
}

#[test]
fn s_mean_is_all_actions_over_pillows_placed() {
    assert_eq!(s_mean(140, 50), Some(2.8));
    assert_eq!(s_mean(5, 0), None);
}

#[test]
fn summary_over_runs() {
    let ok = RunTally {
        ended: true,
        actions: 2,
        goals: vec![score(true, true), score(true, true)],
        starts: vec![StartRegion::Placeable, StartRegion::Placeable],
    };
    let half = RunTally {
        ended: true,
        actions: 7,
        goals: vec![score(true, true), score(false, true)],
        starts: vec![StartRegion::Placeable, StartRegion::AccessibleOnly],
    };
    let timed_out = RunTally {
        ended: false,
        actions: 3,
        goals: vec![score(false, false), score(true, false)],
        starts: vec![StartRegion::AccessibleOnly, StartRegion::AccessibleOnly],
    };
    let s = summarize(&[ok, half, timed_out]);
    assert_eq!((s.runs, s.runs_ended, s.runs_succeeded), (3, 2, 1));
    assert!((s.success_rate - 1.0 / 3.0).abs() < 1e-12);
    assert_eq!((s.pillows, s.pillows_placed, s.total_actions), (6, 3, 12));
    assert_eq!(s.s_mean, Some(4.0));
    // 1 + 1 + 1 + 2 + 2 + 2 over 6
    assert!((s.s_mean_min.unwrap() - 1.5).abs() < 1e-12);
    assert!((s.starts_outside_rp_fraction - 0.5).abs() < 1e-12);
    assert_eq!(s.table3_counts.orientation_correct_position_correct, 3);
    assert_eq!(s.table3_counts.orientation_correct_position_incorrect, 1);
    assert_eq!(s.table3_counts.orientation_incorrect_position_correct, 1);
    assert_eq!(s.table3_counts.orientation_incorrect_position_incorrect, 1);
    let empty = summarize(&[]);
    assert_eq!((empty.runs, empty.success_rate, empty.s_mean), (0, 0.0, None));
}
