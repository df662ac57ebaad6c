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
fn near_pillow(pillow: &Estimate, x: f64, y: f64, margin_m: f64) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::r2o::OverheadGrid;
    use pillow_protocol::geometry::{BedPose, PillowSize};

    /// A flat bed 0.4 × 0.6 m in 2 mm cells with `boxes` (x, y, half side, height) raised on it.
    fn overhead(boxes: &[(f64, f64, f64, f32)]) -> Overhead {
        let grid = OverheadGrid {
            x_max_m: 0.6,
            y_max_m: 0.3,
            resolution_m: 0.002,
            width_px: 300,
            height_px: 200,
            bed_top_z_m: 0.0,
        };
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
    }
}
