//! Pillow-goal assignment (paper Sec. 3.3): which of the m_g goal poses each of the m_c ≤ m_g
//! pillows on the bed is moved to.
//!
//! The paper minimises the total Euclidean distance, Eq. (1), by trying every injection of
//! pillows into goals — O(m_g! / (m_g − m_c)!), fine for its two pillows and nothing more. This
//! module keeps that method as [`brute_force`] (the `paper` strategy and the test oracle) and
//! solves the same problem with [`hungarian`], the O(m_c² · m_g) shortest-augmenting-path
//! Kuhn-Munkres with potentials (Jonker-Volgenant style), which returns the same optimum.
//! [`cost_matrix`] builds the costs from poses: distance, orientation change modulo π (a pillow
//! is the same after a half turn), and a penalty for pillows the robot cannot move at all.
//!
//! Pure math: a function of its inputs, no I/O, no logging.

use pillow_protocol::geometry::BedPose;

/// The largest cost magnitude accepted. Far beyond any physical cost (the bed is under a metre
/// across); bounding the costs keeps the potentials and totals finite for any matrix size.
pub const MAX_ABS_COST: f64 = 1e100;

/// The most injections [`brute_force`] will enumerate: 9! = 362,880, i.e. every matrix with at
/// most 9 goals, and larger ones only while m_g! / (m_g − m_c)! stays within this.
pub const MAX_BRUTE_FORCE_INJECTIONS: u64 = 362_880;

/// An assignment of rows (pillows) to distinct columns (goals).
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// `goal_of[i]` is the column assigned to row `i`; all distinct.
    pub goal_of: Vec<usize>,
    /// The sum of the assigned costs, added in row order.
    pub total: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssignError {
    #[error(
        "cannot assign {rows} pillows to {cols} goals: each pillow needs a goal of its own; \
         add goals or leave pillows out of this assignment"
    )]
    MoreRowsThanCols { rows: usize, cols: usize },
    #[error(
        "cost row {row} has {len} entries but row 0 has {expected}: every pillow needs a cost for \
         every goal; build the matrix with `cost_matrix`"
    )]
    RaggedRow { row: usize, len: usize, expected: usize },
    #[error(
        "cost[{row}][{col}] is {value}: costs must be finite; check pillow {row} and goal {col} for \
         a NaN or infinite pose, and use a large finite penalty instead of infinity"
    )]
    NonFinite { row: usize, col: usize, value: f64 },
    #[error(
        "cost[{row}][{col}] is {value:e}, beyond ±{limit:e}: scale the costs down (metres and \
         radians, not micrometres)"
    )]
    CostTooLarge {
        row: usize,
        col: usize,
        value: f64,
        limit: f64,
    },
    #[error(
        "brute force over {rows} pillows and {cols} goals would try more than {limit} \
         assignments; use `hungarian`, which finds the same optimum in O(n³)"
    )]
    TooLargeForBruteForce { rows: usize, cols: usize, limit: u64 },
}

/// Checks the shape and values of a cost matrix; returns (rows, cols).
fn validate(cost: &[Vec<f64>]) -> Result<(usize, usize), AssignError> {
    let Some(first) = cost.first() else {
        return Ok((0, 0));
    };
    let cols = first.len();
    if let Some((row, r)) = cost.iter().enumerate().find(|(_, r)| r.len() != cols) {
        return Err(AssignError::RaggedRow {
            row,
            len: r.len(),
            expected: cols,
        });
    }
    if cost.len() > cols {
        return Err(AssignError::MoreRowsThanCols {
            rows: cost.len(),
            cols,
        });
    }
    for (row, r) in cost.iter().enumerate() {
        for (col, &value) in r.iter().enumerate() {
            if !value.is_finite() {
                return Err(AssignError::NonFinite { row, col, value });
            }
            if value.abs() > MAX_ABS_COST {
                return Err(AssignError::CostTooLarge {
                    row,
                    col,
                    value,
                    limit: MAX_ABS_COST,
                });
            }
        }
    }
    Ok((cost.len(), cols))
}

/// The total of an injection, added in row order (so equal assignments give equal totals).
fn total_of(cost: &[Vec<f64>], goal_of: &[usize]) -> f64 {
    cost.iter().zip(goal_of).map(|(r, &j)| r[j]).sum()
}

/// Minimum-total-cost assignment of every row (pillow) to a distinct column (goal), for a
/// rectangular matrix with rows ≤ cols, in O(rows² · cols).
///
/// Shortest augmenting paths with row and column potentials: each row in turn is added by a
/// Dijkstra-like search over reduced costs, so the partial assignment stays optimal. Among
/// assignments of equal total the result is deterministic but not otherwise specified. Zero
/// rows give an empty assignment.
pub fn hungarian(cost: &[Vec<f64>]) -> Result<Assignment, AssignError> {
    let (n, m) = validate(cost)?;
    if n == 0 {
        return Ok(Assignment {
            goal_of: Vec::new(),
            total: 0.0,
        });
    }
    // 1-based internally: column 0 is a virtual column holding the row being inserted.
    let mut u = vec![0.0_f64; n + 1];
    let mut v = vec![0.0_f64; m + 1];
    let mut row_of = vec![0_usize; m + 1]; // row_of[j] = 1-based row in column j, 0 = free
    let mut way = vec![0_usize; m + 1]; // previous column on the shortest path
    let mut min_v = vec![f64::INFINITY; m + 1];
    let mut used = vec![false; m + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0;
        min_v.fill(f64::INFINITY);
        used.fill(false);
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let row = &cost[i0 - 1];
            let mut delta = f64::INFINITY;
            let mut j1 = 0;
            for j in 1..=m {
                if used[j] {
                    continue;
                }
                let reduced = row[j - 1] - u[i0] - v[j];
                if reduced < min_v[j] {
                    min_v[j] = reduced;
                    way[j] = j0;
                }
                // `j1 == 0`: take the first free candidate whatever its value, so the search
                // always advances (bounded costs keep every value finite anyway).
                if min_v[j] < delta || j1 == 0 {
                    delta = min_v[j];
                    j1 = j;
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_v[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        // Augment along the path back to the virtual column.
        while j0 != 0 {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
        }
    }
    let mut goal_of = vec![0_usize; n];
    for (j, &i) in row_of.iter().enumerate().skip(1) {
        if i != 0 {
            goal_of[i - 1] = j - 1;
        }
    }
    let total = total_of(cost, &goal_of);
    Ok(Assignment { goal_of, total })
}

/// The number of injections of `rows` into `cols`, cols! / (cols − rows)!, or `None` beyond u64.
fn injections(rows: usize, cols: usize) -> Option<u64> {
    ((cols - rows + 1)..=cols).try_fold(1_u64, |acc, k| acc.checked_mul(k as u64))
}

/// The paper's method, Eq. (1): tries every injection of rows into columns and keeps the first
/// (lexicographically smallest) one of least total. Refuses matrices with more than
/// [`MAX_BRUTE_FORCE_INJECTIONS`] injections (every matrix with at most 9 columns is accepted).
/// Zero rows give an empty assignment.
pub fn brute_force(cost: &[Vec<f64>]) -> Result<Assignment, AssignError> {
    let (n, m) = validate(cost)?;
    if n == 0 {
        return Ok(Assignment {
            goal_of: Vec::new(),
            total: 0.0,
        });
    }
    if injections(n, m).is_none_or(|k| k > MAX_BRUTE_FORCE_INJECTIONS) {
        return Err(AssignError::TooLargeForBruteForce {
            rows: n,
            cols: m,
            limit: MAX_BRUTE_FORCE_INJECTIONS,
        });
    }
    let mut search = Search {
        cost,
        used: vec![false; m],
        current: Vec::with_capacity(n),
        best: Vec::new(),
        best_total: f64::INFINITY,
    };
    search.extend(0.0);
    Ok(Assignment {
        goal_of: search.best,
        total: search.best_total,
    })
}

struct Search<'a> {
    cost: &'a [Vec<f64>],
    used: Vec<bool>,
    current: Vec<usize>,
    best: Vec<usize>,
    best_total: f64,
}

impl Search<'_> {
    /// Assigns row `current.len()` to every free column in turn, `partial` being the total so far.
    fn extend(&mut self, partial: f64) {
        let i = self.current.len();
        let Some(row) = self.cost.get(i) else {
            if partial < self.best_total || self.best.is_empty() {
                self.best_total = partial;
                self.best.clone_from(&self.current);
            }
            return;
        };
        for (j, &c) in row.iter().enumerate() {
            if self.used[j] {
                continue;
            }
            self.used[j] = true;
            self.current.push(j);
            self.extend(partial + c);
            self.current.pop();
            self.used[j] = false;
        }
    }
}

/// What a pillow-goal pair costs, in metre-equivalents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostWeights {
    /// Cost per metre between the pillow's and the goal's centres.
    pub per_m: f64,
    /// Cost per radian of orientation change, taken modulo π.
    pub per_rad: f64,
    /// Added to every goal of a pillow that cannot be moved at all. Every pillow gets a goal
    /// (m_c ≤ m_g), so this shifts that pillow's whole row: it raises the total — a plan with
    /// stuck pillows scores worse than one without — but never changes which assignment is
    /// optimal; the stuck pillow still claims the goal it is cheapest to "reach".
    pub unreachable: f64,
}

impl Default for CostWeights {
    /// 1 per metre, 0.1 per radian (a quarter turn ≈ 16 cm of travel), 100 for a stuck pillow
    /// (more than any movable pillow can cost on a bed under a metre across).
    fn default() -> Self {
        Self {
            per_m: 1.0,
            per_rad: 0.1,
            unreachable: 100.0,
        }
    }
}

impl CostWeights {
    /// The paper's Eq. (1): Euclidean distance only.
    pub const fn paper() -> Self {
        Self {
            per_m: 1.0,
            per_rad: 0.0,
            unreachable: 0.0,
        }
    }
}

/// The cost matrix, one row per pillow and one column per goal:
/// `per_m · distance + per_rad · |Δθ mod π| (+ unreachable if the pillow cannot be moved)`.
///
/// `movable[i]` says whether pillow `i` can be moved; a pillow with no entry (a short slice)
/// counts as not movable. A non-finite pose gives a non-finite cost, which [`hungarian`] and
/// [`brute_force`] refuse naming the pillow and the goal.
pub fn cost_matrix(
    pillows: &[BedPose],
    goals: &[BedPose],
    movable: &[bool],
    w: &CostWeights,
) -> Vec<Vec<f64>> {
    pillows
        .iter()
        .enumerate()
        .map(|(i, pillow)| {
            let penalty = if movable.get(i).copied().unwrap_or(false) {
                0.0
            } else {
                w.unreachable
            };
            goals
                .iter()
                .map(|goal| {
                    w.per_m * pillow.distance_m(goal) + w.per_rad * pillow.angle_error_rad(goal) + penalty
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::RngSeed;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn m(rows: &[&[f64]]) -> Vec<Vec<f64>> {
        rows.iter().map(|r| r.to_vec()).collect()
    }

    fn assert_injective(a: &Assignment, rows: usize, cols: usize) {
        assert_eq!(a.goal_of.len(), rows);
        let mut seen = vec![false; cols];
        for &j in &a.goal_of {
            assert!(j < cols, "{:?}", a.goal_of);
            assert!(!seen[j], "column {j} assigned twice: {:?}", a.goal_of);
            seen[j] = true;
        }
    }

    /// Both methods, checked against a hand-computed optimum.
    fn check(cost: &[Vec<f64>], goal_of: &[usize], total: f64) {
        for a in [hungarian(cost).unwrap(), brute_force(cost).unwrap()] {
            assert_eq!(a.goal_of, goal_of);
            assert_eq!(a.total, total);
        }
    }

    #[test]
    fn a_square_three_by_three() {
        // The six permutations total 6, 11, 5, 7, 9, 6: only (1, 0, 2) gives 5.
        let cost = m(&[&[4.0, 1.0, 3.0], &[2.0, 0.0, 5.0], &[3.0, 2.0, 2.0]]);
        check(&cost, &[1, 0, 2], 5.0);
    }

    #[test]
    fn not_the_greedy_choice() {
        // Greedy takes the 1 and is left with the 100 (total 101); the optimum is 2 + 2.
        check(&m(&[&[1.0, 2.0], &[2.0, 100.0]]), &[1, 0], 4.0);
    }

    #[test]
    fn rectangular_with_a_contested_goal() {
        // Both pillows want goal 1; giving it to pillow 0 and goal 2 to pillow 1 costs 3.
        let cost = m(&[&[5.0, 1.0, 9.0, 9.0], &[9.0, 1.0, 2.0, 9.0]]);
        check(&cost, &[1, 2], 3.0);
        check(&m(&[&[3.0, 1.0, 2.0]]), &[1], 1.0);
    }

    #[test]
    fn negative_and_zero_costs() {
        check(&m(&[&[-1.0, 0.0], &[0.0, -3.0]]), &[0, 1], -4.0);
    }

    #[test]
    fn ties_give_an_injective_optimum() {
        let cost = vec![vec![1.0; 4]; 3];
        for a in [hungarian(&cost).unwrap(), brute_force(&cost).unwrap()] {
            assert_injective(&a, 3, 4);
            assert_eq!(a.total, 3.0);
        }
        // Two optima of total 2: brute force keeps the lexicographically first.
        let cost = m(&[&[1.0, 1.0], &[1.0, 1.0]]);
        assert_eq!(brute_force(&cost).unwrap().goal_of, [0, 1]);
        let h = hungarian(&cost).unwrap();
        assert_injective(&h, 2, 2);
        assert_eq!(h.total, 2.0);
        assert_eq!(hungarian(&cost).unwrap(), h, "deterministic");
    }

    #[test]
    fn zero_rows_is_an_empty_assignment() {
        let empty = Assignment {
            goal_of: vec![],
            total: 0.0,
        };
        assert_eq!(hungarian(&[]).unwrap(), empty);
        assert_eq!(brute_force(&[]).unwrap(), empty);
    }

    #[test]
    fn malformed_matrices_are_refused() {
        for f in [hungarian, brute_force] {
            assert_eq!(
                f(&m(&[&[1.0, 2.0], &[3.0, 4.0], &[5.0, 6.0]])),
                Err(AssignError::MoreRowsThanCols { rows: 3, cols: 2 })
            );
            assert_eq!(
                f(&[vec![]]),
                Err(AssignError::MoreRowsThanCols { rows: 1, cols: 0 })
            );
            assert_eq!(
                f(&m(&[&[1.0, 2.0], &[3.0]])),
                Err(AssignError::RaggedRow {
                    row: 1,
                    len: 1,
                    expected: 2
                })
            );
            assert!(matches!(
                f(&m(&[&[1.0, 2.0], &[f64::NAN, 4.0]])),
                Err(AssignError::NonFinite { row: 1, col: 0, value }) if value.is_nan()
            ));
            assert_eq!(
                f(&m(&[&[1.0, f64::INFINITY]])),
                Err(AssignError::NonFinite {
                    row: 0,
                    col: 1,
                    value: f64::INFINITY
                })
            );
            assert!(matches!(
                f(&m(&[&[1.0, -1e300]])),
                Err(AssignError::CostTooLarge { row: 0, col: 1, .. })
            ));
        }
    }

    #[test]
    fn error_messages_say_what_to_do() {
        let e = hungarian(&m(&[&[1.0], &[2.0]])).unwrap_err().to_string();
        assert!(
            e.contains("2 pillows to 1 goals") && e.contains("add goals"),
            "{e}"
        );
        let e = hungarian(&m(&[&[f64::NAN]])).unwrap_err().to_string();
        assert!(
            e.contains("cost[0][0] is NaN") && e.contains("pillow 0 and goal 0"),
            "{e}"
        );
        let e = brute_force(&vec![vec![0.0; 10]; 10]).unwrap_err().to_string();
        assert!(e.contains("use `hungarian`"), "{e}");
    }

    #[test]
    fn brute_force_refuses_only_what_it_cannot_afford() {
        assert!(brute_force(&vec![vec![0.0; 9]; 9]).is_ok());
        assert_eq!(
            brute_force(&vec![vec![0.0; 10]; 2]).unwrap().goal_of,
            [0, 1],
            "90 injections"
        );
        assert_eq!(
            brute_force(&vec![vec![0.0; 10]; 10]),
            Err(AssignError::TooLargeForBruteForce {
                rows: 10,
                cols: 10,
                limit: MAX_BRUTE_FORCE_INJECTIONS
            })
        );
        assert!(matches!(
            brute_force(&vec![vec![0.0; 100]; 30]),
            Err(AssignError::TooLargeForBruteForce { .. })
        ));
        // Hungarian has no such limit.
        let cost: Vec<Vec<f64>> = (0..30)
            .map(|i| (0..100).map(|j| ((i * 7 + j * 13) % 17) as f64).collect())
            .collect();
        assert_injective(&hungarian(&cost).unwrap(), 30, 100);
    }

    #[test]
    fn large_costs_within_the_limit() {
        let cost = m(&[&[1e99, -1e99, 3e98], &[-5e98, 2e99, 1e99], &[7e98, 7e98, -1e99]]);
        let (h, b) = (hungarian(&cost).unwrap(), brute_force(&cost).unwrap());
        assert_eq!(h.goal_of, b.goal_of);
        assert_eq!(h.goal_of, [1, 0, 2]);
    }

    #[test]
    fn costs_from_poses() {
        let w = CostWeights::default();
        let pillows = [BedPose::new(0.0, 0.0, 0.0), BedPose::new(0.3, 0.4, 1.5)];
        let goals = [BedPose::new(0.3, 0.4, FRAC_PI_2), BedPose::new(0.0, 0.0, -1.5)];
        let c = cost_matrix(&pillows, &goals, &[true, true], &w);
        assert_eq!((c.len(), c[0].len()), (2, 2));
        assert!((c[0][0] - (0.5 + 0.1 * FRAC_PI_2)).abs() < 1e-12);
        // 1.5 and -1.5 rad are π − 3 apart once a half turn is the same pillow.
        assert!((c[1][1] - (0.5 + 0.1 * (PI - 3.0))).abs() < 1e-12, "{}", c[1][1]);
        assert!((c[1][0] - 0.1 * (FRAC_PI_2 - 1.5)).abs() < 1e-12);
        assert!((c[0][1] - 0.1 * 1.5).abs() < 1e-12);
        assert_eq!(hungarian(&c).unwrap().goal_of, [1, 0]);
        // The paper's weights are the distance alone.
        let d = cost_matrix(&pillows, &goals, &[true, true], &CostWeights::paper());
        let expected = [[0.5, 0.0], [0.0, 0.5]];
        for (r, e) in d.iter().zip(&expected) {
            for (v, e) in r.iter().zip(e) {
                assert!((v - e).abs() < 1e-12, "{d:?}");
            }
        }
    }

    #[test]
    fn a_stuck_pillow_raises_the_total_but_not_the_choice() {
        let w = CostWeights::default();
        let pillows = [BedPose::new(0.1, 0.0, 0.2), BedPose::new(0.4, 0.3, -0.7)];
        let goals = [
            BedPose::new(0.35, 0.3, 0.0),
            BedPose::new(0.1, 0.1, 0.0),
            BedPose::new(0.6, -0.2, 1.0),
        ];
        let free = hungarian(&cost_matrix(&pillows, &goals, &[true, true], &w)).unwrap();
        let stuck = hungarian(&cost_matrix(&pillows, &goals, &[true, false], &w)).unwrap();
        assert_eq!(free.goal_of, [1, 0]);
        assert_eq!(stuck.goal_of, free.goal_of);
        assert!((stuck.total - free.total - w.unreachable).abs() < 1e-9);
        // No entry for pillow 1: counted as not movable.
        let short = cost_matrix(&pillows, &goals, &[true], &w);
        assert_eq!(short, cost_matrix(&pillows, &goals, &[true, false], &w));
    }

    #[test]
    fn a_nan_pose_is_refused_naming_the_pair() {
        let c = cost_matrix(
            &[BedPose::new(0.0, 0.0, 0.0), BedPose::new(f64::NAN, 0.0, 0.0)],
            &[BedPose::new(0.1, 0.0, 0.0), BedPose::new(0.2, 0.0, 0.0)],
            &[true, true],
            &CostWeights::default(),
        );
        assert!(matches!(
            hungarian(&c),
            Err(AssignError::NonFinite { row: 1, col: 0, .. })
        ));
    }

    /// Random matrices up to 7 × 8: continuous costs, or small integers to force ties.
    fn matrix() -> impl Strategy<Value = Vec<Vec<f64>>> {
        (0_usize..=7, prop::bool::ANY)
            .prop_flat_map(|(rows, ties)| (Just(rows), rows.max(1)..=8, Just(ties)))
            .prop_flat_map(|(rows, cols, ties)| {
                let cell = if ties {
                    (0_u8..4).prop_map(f64::from).boxed()
                } else {
                    (-10.0_f64..10.0).boxed()
                };
                prop::collection::vec(prop::collection::vec(cell, cols), rows)
            })
    }

    fn pose() -> impl Strategy<Value = BedPose> {
        (0.0_f64..0.75, -0.25_f64..0.25, -4.0_f64..4.0).prop_map(|(x, y, t)| BedPose::new(x, y, t))
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 512,
            rng_seed: RngSeed::Fixed(0x5eed_a551),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn hungarian_matches_brute_force(cost in matrix()) {
            let rows = cost.len();
            let cols = cost.first().map_or(0, Vec::len);
            let h = hungarian(&cost).unwrap();
            let b = brute_force(&cost).unwrap();
            prop_assert!((h.total - b.total).abs() <= 1e-9, "{} vs {} for {:?}", h.total, b.total, cost);
            prop_assert_eq!(h.goal_of.len(), rows);
            let mut seen = vec![false; cols];
            for &j in &h.goal_of {
                prop_assert!(j < cols && !seen[j], "{:?}", h.goal_of);
                seen[j] = true;
            }
            prop_assert_eq!(h.total, total_of(&cost, &h.goal_of));
        }

        #[test]
        fn pose_costs_are_finite_and_blind_to_a_half_turn(
            pillows in prop::collection::vec(pose(), 0..5),
            goals in prop::collection::vec(pose(), 5..7),
        ) {
            let w = CostWeights::default();
            let movable = vec![true; pillows.len()];
            let c = cost_matrix(&pillows, &goals, &movable, &w);
            let turned: Vec<BedPose> = pillows
                .iter()
                .map(|p| BedPose { theta_rad: p.theta_rad + PI, ..*p })
                .collect();
            let ct = cost_matrix(&turned, &goals, &movable, &w);
            for (r, rt) in c.iter().zip(&ct) {
                for (&v, &vt) in r.iter().zip(rt) {
                    prop_assert!(v.is_finite() && v >= 0.0);
                    prop_assert!((v - vt).abs() < 1e-9, "{} vs {}", v, vt);
                }
            }
            let h = hungarian(&c).unwrap();
            prop_assert!((h.total - brute_force(&c).unwrap().total).abs() <= 1e-9);
        }
    }
}
