//! What lies raised on the bed that is not a pillow — toys, heaped blanket, a pillow the
//! detector missed — found in the R2O height map, so the placement decisions can count what a
//! slide carries along ([`crate::placement`]). Seen on the twin: a dragged pillow pushed toys
//! ahead of it into a pillow lying on the pull's line, which went over the bed's near edge,
//! although no two pillow footprints ever met.
//!
//! Pure: a function of one overhead view and the pillow estimates.

use crate::placement::Estimate;
use crate::r2o::Overhead;

/// One raised blob, as a disc on the bed in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clutter {
    pub x_m: f64,
    pub y_m: f64,
    /// Half the blob's largest extent.
    pub radius_m: f64,
    /// Its highest cell above the bed top.
    pub height_m: f64,
}

impl Clutter {
    /// Whether it is a flat blanket fold: raised less than [`ClutterParams::default`]'s
    /// height ([`flat_folds`]). Only a drag's pull counts what it carries of these.
    pub fn is_flat(&self) -> bool {
        self.height_m < ClutterParams::default().min_height_m
    }
}

/// The flat blanket folds on `overhead`: blobs raised at least [`FLAT_FOLD_MIN_HEIGHT_M`] and
/// nowhere as high as [`ClutterParams::default`]'s height (those are in [`clutter_of`]'s).
pub fn flat_folds(overhead: &Overhead, pillows: &[Estimate]) -> Vec<Clutter> {
    let params = ClutterParams {
        min_height_m: FLAT_FOLD_MIN_HEIGHT_M,
        ..ClutterParams::default()
    };
    let mut folds = clutter_of(overhead, pillows, &params);
    folds.retain(Clutter::is_flat);
    folds
}

/// The height (m) above the bed top from which a cell may be a flat fold (the twin's stand
/// 0.8 cm).
pub const FLAT_FOLD_MIN_HEIGHT_M: f64 = 0.006;

/// How a blob is told from the bed and the pillows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClutterParams {
    /// Cells at least this high above the bed top are raised (the twin's toys stand 1.6-4 cm,
    /// a fold of blanket 0.8 cm: a flat fold is not counted, a heaped one is).
    pub min_height_m: f64,
    /// Cells within this of a pillow's footprint belong to it (its rounded sides, the
    /// estimate's error).
    pub pillow_margin_m: f64,
    /// Blobs of fewer cells are noise (the smallest toy covers about 80 cells of 2 mm).
    pub min_cells: usize,
}

impl Default for ClutterParams {
    fn default() -> ClutterParams {
        ClutterParams {
            min_height_m: 0.012,
            pillow_margin_m: 0.02,
            min_cells: 30,
        }
    }
}

/// Whether `(x, y)` lies within `pillow`'s footprint grown by `margin_m`.
pub(crate) fn near_pillow(pillow: &Estimate, x: f64, y: f64, margin_m: f64) -> bool {
    let (dx, dy) = (x - pillow.pose.x_m, y - pillow.pose.y_m);
    let (s, c) = pillow.pose.theta_rad.sin_cos();
    let (along, across) = (c * dx + s * dy, -s * dx + c * dy);
    along.abs() <= 0.5 * pillow.size.length_m + margin_m
        && across.abs() <= 0.5 * pillow.size.width_m + margin_m
}

/// The raised blobs of `overhead` away from every pillow in `pillows` (8-connected cells
/// [`ClutterParams::min_height_m`] or more above the bed top, outside each footprint grown by
/// [`ClutterParams::pillow_margin_m`], of [`ClutterParams::min_cells`] or more).
pub fn clutter_of(overhead: &Overhead, pillows: &[Estimate], params: &ClutterParams) -> Vec<Clutter> {
    let grid = &overhead.grid;
    let (w, h) = (grid.width_px, grid.height_px);
    if overhead.height_m.len() < w * h {
        return Vec::new();
    }
    let raised: Vec<bool> = (0..w * h)
        .map(|i| {
            let z = overhead.height_m[i];
            z.is_finite() && f64::from(z) >= params.min_height_m && {
                let [x, y] = grid.robot_from_pixel((i % w) as f64, (i / w) as f64);
                !pillows
                    .iter()
                    .any(|p| near_pillow(p, x, y, params.pillow_margin_m))
            }
        })
        .collect();
    let mut seen = vec![false; w * h];
    let mut blobs = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !raised[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut cells: Vec<usize> = Vec::new();
        while let Some(i) = stack.pop() {
            cells.push(i);
            let (u, v) = ((i % w) as i64, (i / w) as i64);
            for (du, dv) in [
                (-1, -1),
                (0, -1),
                (1, -1),
                (-1, 0),
                (1, 0),
                (-1, 1),
                (0, 1),
                (1, 1),
            ] {
                let (nu, nv) = (u + du, v + dv);
                if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                    continue;
                }
                let j = nv as usize * w + nu as usize;
                if raised[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if cells.len() < params.min_cells {
            continue;
        }
        let points: Vec<[f64; 2]> = cells
            .iter()
            .map(|&i| grid.robot_from_pixel((i % w) as f64, (i / w) as f64))
            .collect();
        let n = points.len() as f64;
        let (cx, cy) = (
            points.iter().map(|p| p[0]).sum::<f64>() / n,
            points.iter().map(|p| p[1]).sum::<f64>() / n,
        );
        // half the largest extent: the farthest cell from the centre, plus half a cell
        let radius_m = points
            .iter()
            .map(|p| (p[0] - cx).hypot(p[1] - cy))
            .fold(0.0, f64::max)
            + 0.5 * grid.resolution_m;
        let height_m = cells
            .iter()
            .map(|&i| f64::from(overhead.height_m[i]))
            .fold(0.0, f64::max);
        blobs.push(Clutter {
            x_m: cx,
            y_m: cy,
            radius_m,
            height_m,
        });
    }
    blobs
}

/// Where a drag's gripper comes down: the shifts along the grasped edge tried, nearest the
/// middle first, and the patch in front of the edge that must be clear.
#[derive(Debug, Clone, PartialEq)]
pub struct LandingParams {
    pub shifts_m: Vec<f64>,
    /// The patch starts this far outside the edge and ends this far (the gripper comes down
    /// 1.75 cm outside it and reaches in)...
    pub from_edge_m: f64,
    pub to_edge_m: f64,
    /// ...and is this wide either side of the grasp point along the edge (the fingers 1.2 cm,
    /// and the estimate's error).
    pub half_width_m: f64,
    /// A patch whose raised cells (this share of them, highest first) stand this high is
    /// obstructed (a flat fold of blanket is 0.8 cm: not; a fold draped over the pillow's edge
    /// down to the bed: 3-7 cm)...
    pub top_share: f64,
    pub obstructed_m: f64,
    /// ...and another shift is taken when its patch is not obstructed and this much lower.
    pub better_by_m: f64,
    /// Where every patch is obstructed: the grasp moves this far along the edge, the way whose
    /// patch is lower (the edge keeps it [`niryo_one::regions::DRAG_CORNER_CLEARANCE_M`] from
    /// the corners).
    pub last_resort_m: f64,
}

impl Default for LandingParams {
    fn default() -> LandingParams {
        LandingParams {
            shifts_m: vec![0.0, 0.04, -0.04, 0.06, -0.06],
            last_resort_m: 0.07,
            from_edge_m: 0.005,
            to_edge_m: 0.035,
            half_width_m: 0.02,
            top_share: 0.1,
            obstructed_m: 0.015,
            better_by_m: 0.01,
        }
    }
}

/// The ways a drag's side grasp can reach `pillow`, the grasp moved `shift_m` along its edge
/// ([`niryo_one::regions::drag_approaches`], which the edge plans with).
fn approaches(
    pillow: &pillow_protocol::host_to_edge::PillowRef,
    inset_m: f64,
    shift_m: f64,
) -> Vec<niryo_one::regions::DragApproach> {
    let p = &pillow.pose;
    niryo_one::regions::drag_approaches(
        [p.x_m, p.y_m],
        p.theta_rad,
        pillow.size.length_m,
        pillow.size.width_m,
        inset_m,
        shift_m,
    )
}

/// How high what lies in front of `pillow`'s edge stands where a drag's gripper comes down
/// with the grasp moved `shift_m` along the edge: the height (above the bed top) that
/// [`LandingParams::top_share`] of the patch's cells reach, the highest over every approach
/// the edge may take ([`niryo_one::regions::drag_approaches`]: it takes the first its arm can
/// reach). `None` where no patch has readings.
pub fn landing_height_m(
    overhead: &Overhead,
    pillow: &pillow_protocol::host_to_edge::PillowRef,
    inset_m: f64,
    shift_m: f64,
    params: &LandingParams,
) -> Option<f64> {
    let grid = &overhead.grid;
    let step = grid.resolution_m;
    approaches(pillow, inset_m, shift_m)
        .iter()
        .filter_map(|a| {
            // the approach direction; the patch lies behind the grasp point, across it
            let (ux, uy) = (a.yaw_rad.cos(), a.yaw_rad.sin());
            let [gx, gy] = a.grasp_m;
            let mut heights: Vec<f32> = Vec::new();
            let mut back = inset_m + params.from_edge_m;
            while back <= inset_m + params.to_edge_m + 1e-9 {
                let mut side = -params.half_width_m;
                while side <= params.half_width_m + 1e-9 {
                    let (x, y) = (gx - ux * back + uy * side, gy - uy * back - ux * side);
                    let [u, v] = grid.pixel_from_robot(x, y);
                    let (u, v) = (u.round(), v.round());
                    if u >= 0.0 && v >= 0.0 && (u as usize) < grid.width_px && (v as usize) < grid.height_px {
                        heights.extend(overhead.height_at(u as usize, v as usize));
                    }
                    side += step;
                }
                back += step;
            }
            if heights.is_empty() {
                return None;
            }
            heights.sort_by(|a, b| b.total_cmp(a));
            let k = ((heights.len() as f64 * params.top_share) as usize).min(heights.len() - 1);
            Some(f64::from(heights[k]))
        })
        .reduce(f64::max)
}

/// Where a drag's side grasp comes down ([`drag_landing`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Landing {
    /// The grasp's shift along the edge ([`pillow_protocol::host_to_edge::PillowDrag::grasp_shift_m`]).
    pub shift_m: f64,
    /// Each shift tried with its patch's height ([`landing_height_m`]); only the middle's
    /// when that is clear.
    pub heights_m: Vec<(f64, Option<f64>)>,
}

/// Where along its grasped edge a drag of `pillow` should grasp: the edge's middle (0), unless
/// something stands raised in front of it there ([`LandingParams::obstructed_m`]) and the
/// patch in front of another of [`LandingParams::shifts_m`] is clear and clearly lower; then
/// the lowest (the nearest the middle of equals). Seen on the twin: a blanket fold draped over
/// the pillow's edge, where the gripper came down and reached in, was shoved into the pillow,
/// the fingers closed on nothing and the pillow was pushed 2 cm further out, drag after drag.
/// Where no shift's patch is clear, the grasp moves [`LandingParams::last_resort_m`] along the
/// edge (at most half the pillow's longer side, which the edge allows), the way whose patch is
/// lower, where that is no higher than the middle's; else the middle. Seen on the twin: in the
/// four-pillow seeds 98, 149, 197, 257 and 289, drags whose every patch to ±6 cm stood 4-8 cm
/// high left their pillow 2-5 cm further out, beyond R_A; replayed in-process on 2026-12-20,
/// grasps 7 cm along held in 98, 107 and 149 (docs/benchmarks.md).
/// `avoid_m`: shifts whose drags left the pillow where it was ([`crate::placement::Tried`]);
/// where the choice comes to the grasp point of one of them (the edge clamps a shift to
/// [`niryo_one::regions::DRAG_CORNER_CLEARANCE_M`] from the corners), the lowest patch of a
/// shift not among them is taken instead, the nearest the middle of equals.
pub fn drag_landing(
    overhead: &Overhead,
    pillow: &pillow_protocol::host_to_edge::PillowRef,
    inset_m: f64,
    params: &LandingParams,
    avoid_m: &[f64],
) -> Landing {
    let at = |s: f64| landing_height_m(overhead, pillow, inset_m, s, params);
    // a shift the edge clamps onto the grasp point of one avoided is avoided too
    let grasp = |s: f64| approaches(pillow, inset_m, s).first().map(|a| a.grasp_m);
    let avoided = |s: f64| {
        avoid_m.iter().any(|&a| match (grasp(a), grasp(s)) {
            (Some(g), Some(h)) => (g[0] - h[0]).hypot(g[1] - h[1]) < 0.005,
            _ => (a - s).abs() < 1e-9,
        })
    };
    let middle = at(0.0);
    let mut heights_m = vec![(0.0, middle)];
    let Some(middle) = middle.filter(|h| *h >= params.obstructed_m || avoided(0.0)) else {
        return Landing {
            shift_m: 0.0,
            heights_m,
        };
    };
    let (mut best, mut lowest) = (0.0, middle);
    for &s in params.shifts_m.iter().filter(|s| **s != 0.0) {
        let h = at(s);
        heights_m.push((s, h));
        if let Some(h) = h
            && h + 1e-9 < lowest
        {
            (best, lowest) = (s, h);
        }
    }
    let mut chosen = if lowest < params.obstructed_m && lowest <= middle - params.better_by_m {
        Some(best)
    } else {
        None
    };
    // raised everywhere along the edge: the last resort either way whose patch is no higher
    // than the middle's, the lower of the two (within what the edge accepts)
    let farthest = params
        .last_resort_m
        .min(niryo_one::regions::max_drag_grasp_shift_m(pillow.size.length_m, pillow.size.width_m) - 1e-3);
    let resorts = [farthest, -farthest].map(|s| (s, at(s)));
    heights_m.extend(resorts);
    if chosen.is_none() && middle >= params.obstructed_m {
        chosen = lowest_of(resorts.iter().filter(|(_, h)| h.is_some_and(|h| h <= middle)));
    }
    let mut shift_m = chosen.unwrap_or(0.0);
    if avoided(shift_m) {
        // a drag grasped there left the pillow where it was: the lowest patch not tried yet,
        // else where it was
        shift_m = lowest_of(heights_m.iter().filter(|(s, _)| !avoided(*s))).unwrap_or(shift_m);
    }
    Landing { shift_m, heights_m }
}

/// The shift of the lowest patch among `heights` (shift, height), the first of equals; `None`
/// where none has readings.
fn lowest_of<'a>(heights: impl Iterator<Item = &'a (f64, Option<f64>)>) -> Option<f64> {
    heights
        .filter_map(|&(s, h)| h.map(|h| (s, h)))
        .fold(None::<(f64, f64)>, |b, (s, h)| match b {
            Some((_, low)) if low <= h + 1e-9 => b,
            _ => Some((s, h)),
        })
        .map(|(s, _)| s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::r2o::OverheadGrid;
    use pillow_protocol::geometry::{BedPose, PillowSize};

    /// A flat bed 0.4 × 0.6 m in 2 mm cells with `boxes` (x, y, half side, height) raised on it.
    fn overhead(boxes: &[(f64, f64, f64, f32)]) -> Overhead {
        let grid = OverheadGrid::test_bed();
        let mut height_m = vec![0.002f32; 300 * 200];
        for (i, z) in height_m.iter_mut().enumerate() {
            let [x, y] = grid.robot_from_pixel((i % 300) as f64, (i / 300) as f64);
            for (bx, by, half, bz) in boxes {
                if (x - bx).abs() <= *half && (y - by).abs() <= *half {
                    *z = *bz;
                }
            }
        }
        Overhead {
            grid,
            rgb: vec![0; 300 * 200 * 3],
            height_m,
        }
    }

    fn pillow(x: f64, y: f64) -> Estimate {
        Estimate {
            id: 0,
            pose: BedPose::new(x, y, 0.0),
            size: PillowSize {
                length_m: 0.2,
                width_m: 0.13,
                height_m: 0.07,
            },
            confidence: 1.0,
        }
    }

    #[test]
    fn a_toy_beside_a_pillow_is_clutter_and_the_pillow_and_a_flat_fold_are_not() {
        let o = overhead(&[
            (0.3, -0.1, 0.1, 0.07), // the pillow (its footprint 0.2 × 0.2 here, estimate 0.2 × 0.13)
            (0.45, 0.15, 0.02, 0.03), // a toy 4 cm square
            (0.25, 0.15, 0.04, 0.008), // a flat fold
            (0.5, -0.2, 0.003, 0.05), // a speck: noise
        ]);
        let mut p = pillow(0.3, -0.1);
        p.size.width_m = 0.2;
        let c = clutter_of(&o, &[p], &ClutterParams::default());
        assert_eq!(c.len(), 1, "{c:?}");
        assert!(
            (c[0].x_m - 0.45).abs() < 0.003 && (c[0].y_m - 0.15).abs() < 0.003,
            "{c:?}"
        );
        // half the diagonal of the 4 cm square
        assert!((c[0].radius_m - 0.028).abs() < 0.004, "{c:?}");
        assert!((c[0].height_m - 0.03).abs() < 1e-6);
        // with no pillow estimate, the pillow's raised cells are clutter too
        assert_eq!(clutter_of(&o, &[], &ClutterParams::default()).len(), 2);
        // the flat fold is one of the flat folds, alone: the toy is clutter already
        let folds = flat_folds(&o, &[p]);
        assert_eq!(folds.len(), 1, "{folds:?}");
        assert!(
            (folds[0].x_m - 0.25).abs() < 0.003 && (folds[0].y_m - 0.15).abs() < 0.003,
            "{folds:?}"
        );
        assert!(folds[0].is_flat() && !c[0].is_flat());
    }

    #[test]
    fn a_drag_grasps_beside_a_fold_draped_in_front_of_its_edge_and_at_the_middle_otherwise() {
        // a pillow at (0.45, 0) turned 90°: its long side faces the base, its near edge at x 0.385
        let mut p = pillow(0.45, 0.0);
        p.pose.theta_rad = std::f64::consts::FRAC_PI_2;
        let pillow = pillow_protocol::host_to_edge::PillowRef {
            id: p.id,
            pose: p.pose,
            size: p.size,
        };
        let body = (0.45, 0.0, 0.06, 0.07);
        let inset = niryo_one::regions::DRAG_EDGE_INSET_M;
        let params = LandingParams::default();
        // a fold draped over the edge's middle down to the bed, 7 cm wide, 6 cm high
        let draped = overhead(&[body, (0.37, 0.0, 0.035, 0.06)]);
        let l = drag_landing(&draped, &pillow, inset, &params, &[]);
        assert_eq!(l.shift_m, 0.06, "{l:?}");
        assert!(l.heights_m[0].1.is_some_and(|h| (h - 0.06).abs() < 1e-6), "{l:?}");
        // 4 cm either way the patch still meets the fold's side
        for s in [0.04, -0.04] {
            let h = landing_height_m(&draped, &pillow, inset, s, &params).unwrap();
            assert!((h - 0.06).abs() < 1e-6, "{s}: {h}");
        }
        // draped to one side of the middle: the grasp moves the other way
        let aside = overhead(&[body, (0.37, -0.03, 0.035, 0.06)]);
        assert_eq!(drag_landing(&aside, &pillow, inset, &params, &[]).shift_m, -0.04);
        // a drag grasped there left the pillow where it was: the lowest patch not tried yet
        let l = drag_landing(&draped, &pillow, inset, &params, &[0.06]);
        assert_eq!(l.shift_m, -0.06, "{l:?}");
        // a flat fold (0.8 cm) or nothing in front: the paper's middle, and only it is looked at
        for o in [overhead(&[body, (0.37, 0.0, 0.035, 0.008)]), overhead(&[body])] {
            let l = drag_landing(&o, &pillow, inset, &params, &[]);
            assert_eq!(l.shift_m, 0.0, "{l:?}");
            assert_eq!(l.heights_m.len(), 1, "{l:?}");
        }
        // nothing in front, but the middle's drag left the pillow where it was: 4 cm along
        let l = drag_landing(&overhead(&[body]), &pillow, inset, &params, &[0.0]);
        assert_eq!(l.shift_m, 0.04, "{l:?}");
        // the short side facing the base: ±4 cm and beyond come to the same grasp, 3 cm from
        // the corner; once that left the pillow where it was, the other way
        let mut end_on = pillow;
        end_on.pose.theta_rad = 0.0;
        let l = drag_landing(&overhead(&[body]), &end_on, inset, &params, &[0.0, 0.04]);
        assert_eq!(l.shift_m, -0.04, "{l:?}");
        // lower beside the middle but still raised: the middle
        let lower = overhead(&[
            body,
            (0.37, 0.0, 0.035, 0.06),
            (0.37, -0.06, 0.025, 0.03),
            (0.37, 0.06, 0.025, 0.03),
        ]);
        // (the last resort, 7 cm along, lower than the middle there: taken)
        assert_eq!(drag_landing(&lower, &pillow, inset, &params, &[]).shift_m, 0.07);
        // lower on one side only: the last resort that way
        let one_side = overhead(&[body, (0.37, -0.02, 0.06, 0.06), (0.37, 0.06, 0.025, 0.03)]);
        let l = drag_landing(&one_side, &pillow, inset, &params, &[]);
        assert_eq!(l.shift_m, -0.07, "{l:?}");
        // raised as high everywhere along the edge: no shift is clearly lower, the last resort
        let wall = overhead(&[
            body,
            (0.37, -0.1, 0.025, 0.06),
            (0.37, -0.05, 0.025, 0.06),
            (0.37, 0.0, 0.025, 0.06),
            (0.37, 0.05, 0.025, 0.06),
            (0.37, 0.1, 0.025, 0.06),
        ]);
        assert_eq!(drag_landing(&wall, &pillow, inset, &params, &[]).shift_m, 0.07);
        // higher at both last resorts than at the middle: the middle
        let rising = overhead(&[
            body,
            (0.37, 0.0, 0.025, 0.04),
            (0.37, -0.07, 0.04, 0.07),
            (0.37, 0.07, 0.04, 0.07),
        ]);
        let l = drag_landing(&rising, &pillow, inset, &params, &[]);
        assert_eq!(l.shift_m, 0.0, "{l:?}");
    }
}
