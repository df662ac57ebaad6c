//! R2O (paper Sec. 3.2): the robot's view reprojected, pixel by pixel, into a virtual overhead
//! view of the bed.
//!
//! Every valid depth pixel is back-projected with the intrinsics, moved into the robot frame
//! with the calibrated `robot_from_camera`, and dropped into a bed-aligned overhead grid; the
//! highest point wins each cell, and small holes are filled from their neighbours. The result
//! is the overhead colour image, a height map above the bed top, and the exact mapping between
//! overhead pixels and the robot frame. Pure computation: no I/O.
//!
//! Overhead image axes (the paper's F_OI, parallel to the robot frame): the robot is at the
//! bottom of the image; `u` (columns, rightwards) runs along −y of the robot frame, `v` (rows,
//! downwards) along −x. A direction at angle θ in the robot frame (from +x towards +y) is the
//! image direction `(du, dv) = (−sin θ, −cos θ)`.

use nalgebra::{Isometry3, Point3, Vector3};

/// Where the overhead image lies and how fine it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverheadGrid {
    /// Robot-frame x of the top edge of row 0 (the far side of the bed).
    pub x_max_m: f64,
    /// Robot-frame y of the left edge of column 0.
    pub y_max_m: f64,
    pub resolution_m: f64,
    pub width_px: usize,
    pub height_px: usize,
    /// The bed top in the robot frame: heights are measured from it.
    pub bed_top_z_m: f64,
}

impl OverheadGrid {
    /// For unit tests: a bed 0.4 × 0.6 m (x 0.2-0.6, y ±0.3) in 2 mm cells, its top at z 0.
    #[cfg(test)]
    pub(crate) fn test_bed() -> OverheadGrid {
        OverheadGrid {
            x_max_m: 0.6,
            y_max_m: 0.3,
            resolution_m: 0.002,
            width_px: 300,
            height_px: 200,
            bed_top_z_m: 0.0,
        }
    }

    /// A grid covering the axis-aligned bounds of `corners` (the bed's, in the robot frame)
    /// plus `margin_m`, at `resolution_m` per pixel.
    pub fn covering(
        corners: &[[f64; 2]],
        margin_m: f64,
        resolution_m: f64,
        bed_top_z_m: f64,
    ) -> OverheadGrid {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for [x, y] in corners {
            x0 = x0.min(*x);
            x1 = x1.max(*x);
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
        let r = resolution_m.max(1e-4);
        let (x0, x1, y0, y1) = (x0 - margin_m, x1 + margin_m, y0 - margin_m, y1 + margin_m);
        OverheadGrid {
            x_max_m: x1,
            y_max_m: y1,
            resolution_m: r,
            width_px: ((y1 - y0) / r).ceil().max(1.0) as usize,
            height_px: ((x1 - x0) / r).ceil().max(1.0) as usize,
            bed_top_z_m,
        }
    }

    /// The robot-frame point at the centre of overhead pixel `(u, v)` (fractional allowed).
    pub fn robot_from_pixel(&self, u_px: f64, v_px: f64) -> [f64; 2] {
        [
            self.x_max_m - (v_px + 0.5) * self.resolution_m,
            self.y_max_m - (u_px + 0.5) * self.resolution_m,
        ]
    }

    /// The overhead pixel (fractional) of a robot-frame point.
    pub fn pixel_from_robot(&self, x_m: f64, y_m: f64) -> [f64; 2] {
        [
            (self.y_max_m - y_m) / self.resolution_m - 0.5,
            (self.x_max_m - x_m) / self.resolution_m - 0.5,
        ]
    }

    /// The robot-frame angle of an overhead-image direction `(du, dv)`.
    pub fn robot_angle_from_image(&self, du: f64, dv: f64) -> f64 {
        (-du).atan2(-dv)
    }

    fn cell(&self, x_m: f64, y_m: f64) -> Option<usize> {
        let inv = 1.0 / self.resolution_m;
        let u = (self.y_max_m - y_m) * inv;
        let v = (self.x_max_m - x_m) * inv;
        if u < 0.0 || v < 0.0 {
            return None;
        }
        let (u, v) = (u as usize, v as usize);
        (u < self.width_px && v < self.height_px).then_some(v * self.width_px + u)
    }
}

/// The camera as R2O needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub width_px: usize,
    pub height_px: usize,
    pub robot_from_camera: Isometry3<f64>,
}

/// One overhead view: colour, height above the bed top (NaN where nothing was seen), and the
/// grid that maps it to the robot frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Overhead {
    pub grid: OverheadGrid,
    /// RGB8, row-major.
    pub rgb: Vec<u8>,
    /// Metres above the bed top; NaN = no reading.
    pub height_m: Vec<f32>,
}

impl Overhead {
    pub fn height_at(&self, u: usize, v: usize) -> Option<f32> {
        self.height_m
            .get(v * self.grid.width_px + u)
            .copied()
            .filter(|h| h.is_finite())
    }

    /// Share of cells with a reading.
    pub fn coverage(&self) -> f64 {
        let n = self.height_m.len().max(1);
        self.height_m.iter().filter(|h| h.is_finite()).count() as f64 / n as f64
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum R2oError {
    #[error("colour has {colour} bytes and depth {depth} pixels, a {width}×{height} frame needs {} and {}", 3 * width * height, width * height)]
    Size {
        colour: usize,
        depth: usize,
        width: usize,
        height: usize,
    },
    #[error("the depth image has no valid pixel: check the camera (all readings are 0)")]
    NoDepth,
    #[error("no depth pixel lands on the overhead grid: check the calibration (robot_from_camera)")]
    NothingOnGrid,
}

/// Per-row constants of the back-projection, precomputed once per frame.
struct Projector {
    /// Robot-frame direction of the ray through (u, v) for unit depth, = R · ((u−cx)/fx, (v−cy)/fy, 1).
    r0: Vector3<f64>,
    r_u: Vector3<f64>,
    r_v: Vector3<f64>,
    origin: Point3<f64>,
}

impl Projector {
    fn new(cam: &CameraPose) -> Projector {
        let r = cam.robot_from_camera.rotation.to_rotation_matrix();
        let m = r.matrix();
        let col = |i: usize| Vector3::new(m[(0, i)], m[(1, i)], m[(2, i)]);
        let (cx_dir, cy_dir, cz_dir) = (col(0), col(1), col(2));
        Projector {
            r0: cz_dir - cx_dir * (cam.cx_px / cam.fx_px) - cy_dir * (cam.cy_px / cam.fy_px),
            r_u: cx_dir / cam.fx_px,
            r_v: cy_dir / cam.fy_px,
            origin: Point3::from(cam.robot_from_camera.translation.vector),
        }
    }
}

fn check(cam: &CameraPose, rgb: &[u8], depth: &[u16]) -> Result<(), R2oError> {
    let n = cam.width_px * cam.height_px;
    if rgb.len() != 3 * n || depth.len() != n {
        return Err(R2oError::Size {
            colour: rgb.len(),
            depth: depth.len(),
            width: cam.width_px,
            height: cam.height_px,
        });
    }
    Ok(())
}

/// A frame's pixels as R2O reads them.
struct Pixels<'a> {
    rgb: &'a [u8],
    depth: &'a [u16],
    depth_scale_m: f64,
}

/// Max-height-wins buffers over the grid.
struct Splat {
    z: Vec<f32>,
    rgb: Vec<u8>,
    valid: usize,
}

impl Splat {
    fn new(cells: usize) -> Splat {
        Splat {
            z: vec![f32::MIN; cells],
            rgb: vec![0; 3 * cells],
            valid: 0,
        }
    }
}

/// Splats one row range of pixels into `out`. The inner loop works in f32 on grid-relative
/// coordinates (millimetre-level rounding at most, far below a 2 mm cell).
fn splat_rows(
    cam: &CameraPose,
    grid: &OverheadGrid,
    p: &Projector,
    px: &Pixels<'_>,
    rows: std::ops::Range<usize>,
    out: &mut Splat,
) {
    let w = cam.width_px;
    let inv = (1.0 / grid.resolution_m) as f32;
    let scale = px.depth_scale_m as f32;
    // grid coordinates: u' = (y_max − y) / r, v' = (x_max − x) / r
    let (ou, ov) = (
        ((grid.y_max_m - p.origin.y) / grid.resolution_m) as f32,
        ((grid.x_max_m - p.origin.x) / grid.resolution_m) as f32,
    );
    let oz = p.origin.z as f32;
    let (gw, gh) = (grid.width_px as f32, grid.height_px as f32);
    let (ru, rv, rz) = ((-p.r_u.y as f32) * inv, (-p.r_u.x as f32) * inv, p.r_u.z as f32);
    for v in rows {
        let row = p.r0 + p.r_v * v as f64;
        let (bu, bv, bz) = ((-row.y as f32) * inv, (-row.x as f32) * inv, row.z as f32);
        let Some(depth_row) = px.depth.get(v * w..(v + 1) * w) else {
            continue;
        };
        let Some(rgb_row) = px.rgb.get(3 * v * w..3 * (v + 1) * w) else {
            continue;
        };
        for (u, (&d, c)) in depth_row.iter().zip(rgb_row.chunks_exact(3)).enumerate() {
            if d == 0 {
                continue;
            }
            out.valid += 1;
            let dm = d as f32 * scale;
            let uf = u as f32;
            let gu = ou + (bu + ru * uf) * dm;
            let gv = ov + (bv + rv * uf) * dm;
            if !(gu >= 0.0 && gv >= 0.0 && gu < gw && gv < gh) {
                continue;
            }
            let cell = gv as usize * grid.width_px + gu as usize;
            let z = oz + (bz + rz * uf) * dm;
            if let Some(best) = out.z.get_mut(cell)
                && z > *best
            {
                *best = z;
                if let Some(dst) = out.rgb.get_mut(3 * cell..3 * cell + 3) {
                    dst.copy_from_slice(c);
                }
            }
        }
    }
}

/// Fills cells with no reading whose 8 neighbours include at least `min_neighbours` readings
/// (one pass: small holes close, large unseen areas stay unknown).
fn fill_holes(grid: &OverheadGrid, z: &mut [f32], rgb: &mut [u8], min_neighbours: usize) {
    let (w, h) = (grid.width_px, grid.height_px);
    let src_z = z.to_vec();
    let src_rgb = rgb.to_vec();
    for v in 1..h.saturating_sub(1) {
        for u in 1..w.saturating_sub(1) {
            let i = v * w + u;
            if src_z[i].is_finite() && src_z[i] > f32::MIN {
                continue;
            }
            let (mut n, mut zs, mut best) = (0, 0.0f32, None::<usize>);
            for dv in [-1isize, 0, 1] {
                for du in [-1isize, 0, 1] {
                    let j = ((v as isize + dv) as usize) * w + (u as isize + du) as usize;
                    if (dv != 0 || du != 0) && src_z[j] > f32::MIN {
                        n += 1;
                        zs += src_z[j];
                        best = Some(best.map_or(j, |b| if src_z[j] > src_z[b] { j } else { b }));
                    }
                }
            }
            if n >= min_neighbours
                && let Some(b) = best
            {
                z[i] = zs / n as f32;
                rgb[3 * i..3 * i + 3].copy_from_slice(&src_rgb[3 * b..3 * b + 3]);
            }
        }
    }
}

fn finish(grid: OverheadGrid, mut z: Vec<f32>, mut rgb: Vec<u8>, valid: usize) -> Result<Overhead, R2oError> {
    if valid == 0 {
        return Err(R2oError::NoDepth);
    }
    if z.iter().all(|v| *v == f32::MIN) {
        return Err(R2oError::NothingOnGrid);
    }
    fill_holes(&grid, &mut z, &mut rgb, 4);
    let top = grid.bed_top_z_m as f32;
    let height_m = z
        .into_iter()
        .map(|v| if v == f32::MIN { f32::NAN } else { v - top })
        .collect();
    Ok(Overhead { grid, rgb, height_m })
}

/// R2O of one frame, split over `threads` row bands (each with its own buffers, merged by
/// max height), then hole-filled.
pub fn reproject(
    cam: &CameraPose,
    grid: &OverheadGrid,
    rgb: &[u8],
    depth: &[u16],
    depth_scale_m: f64,
    threads: usize,
) -> Result<Overhead, R2oError> {
    check(cam, rgb, depth)?;
    let p = Projector::new(cam);
    let cells = grid.width_px * grid.height_px;
    let threads = threads.clamp(1, 16);
    let band = cam.height_px.div_ceil(threads);
    let px = Pixels {
        rgb,
        depth,
        depth_scale_m,
    };
    let mut parts: Vec<Splat> = Vec::with_capacity(threads);
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                let rows = (t * band).min(cam.height_px)..((t + 1) * band).min(cam.height_px);
                let (p, px) = (&p, &px);
                scope.spawn(move || {
                    let mut out = Splat::new(cells);
                    splat_rows(cam, grid, p, px, rows, &mut out);
                    out
                })
            })
            .collect();
        for h in handles {
            if let Ok(part) = h.join() {
                parts.push(part);
            }
        }
    });
    let mut iter = parts.into_iter();
    let mut acc = iter.next().unwrap_or_else(|| Splat::new(cells));
    for part in iter {
        acc.valid += part.valid;
        for i in 0..cells {
            if part.z[i] > acc.z[i] {
                acc.z[i] = part.z[i];
                acc.rgb[3 * i..3 * i + 3].copy_from_slice(&part.rgb[3 * i..3 * i + 3]);
            }
        }
    }
    finish(*grid, acc.z, acc.rgb, acc.valid)
}

/// The straightforward version (full matrix transform per pixel, one thread): the baseline the
/// benchmark compares against, and a cross-check in tests.
pub fn reproject_reference(
    cam: &CameraPose,
    grid: &OverheadGrid,
    rgb: &[u8],
    depth: &[u16],
    depth_scale_m: f64,
) -> Result<Overhead, R2oError> {
    check(cam, rgb, depth)?;
    let cells = grid.width_px * grid.height_px;
    let mut z = vec![f32::MIN; cells];
    let mut c = vec![0u8; 3 * cells];
    let mut valid = 0;
    for v in 0..cam.height_px {
        for u in 0..cam.width_px {
            let i = v * cam.width_px + u;
            let d = depth[i];
            if d == 0 {
                continue;
            }
            valid += 1;
            let dm = d as f64 * depth_scale_m;
            let pc = Point3::new(
                (u as f64 - cam.cx_px) * dm / cam.fx_px,
                (v as f64 - cam.cy_px) * dm / cam.fy_px,
                dm,
            );
            let pr = cam.robot_from_camera * pc;
            if let Some(cell) = grid.cell(pr.x, pr.y)
                && (pr.z as f32) > z[cell]
            {
                z[cell] = pr.z as f32;
                c[3 * cell..3 * cell + 3].copy_from_slice(&rgb[3 * i..3 * i + 3]);
            }
        }
    }
    finish(*grid, z, c, valid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_and_robot_mappings_invert_and_angles_follow_the_convention() {
        let g = OverheadGrid::covering(&[[0.12, -0.375], [0.62, 0.375]], 0.02, 0.002, -0.02);
        let [u, v] = g.pixel_from_robot(0.3, 0.1);
        let [x, y] = g.robot_from_pixel(u, v);
        assert!((x - 0.3).abs() < 1e-12 && (y - 0.1).abs() < 1e-12);
        // +x (away from the robot) is up the image; +y (robot's left) is to the left
        assert!((g.robot_angle_from_image(0.0, -1.0) - 0.0).abs() < 1e-12);
        assert!((g.robot_angle_from_image(-1.0, 0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!((g.width_px, g.height_px), (395, 270));
    }
}
