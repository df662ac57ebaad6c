//! Orientation and position of a pillow inside a detection box of the overhead (R2O) view.
//!
//! - [`paper_oecv`]: the paper's OE-CV exactly — sample the colour at the centre of the box,
//!   mask dissimilar colours, take the first principal component of the remaining pixels
//!   (OpenCV PCA); the position is the box centre. Its known failure: a pillow seen as a right
//!   triangle makes the component follow the hypotenuse.
//! - [`default_estimate`]: segments the pillow by *height* above the bed (colour-blind), keeps
//!   the connected region under the box centre, and fits a minimum-area rectangle to it
//!   (rotating calipers on the convex hull): the long edge gives the angle, the rectangle's
//!   centre the refined position, its sides the size, and the upper heights the pillow height.
//!
//! Angles are returned in the robot frame, wrapped to [-π/2, π/2]. Pure except for OpenCV's
//! PCA; no I/O.

use crate::r2o::Overhead;
use pillow_protocol::geometry::wrap_half_turn_rad;

/// A detection box in overhead pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPx {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
}

/// What an estimator says about one pillow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PillowFit {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
    /// Overhead pixels the estimate rests on.
    pub support_px: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OrientationError {
    #[error("the box ({cx:.0}, {cy:.0}, {w:.0}×{h:.0}) lies outside the overhead image")]
    OutsideImage { cx: f64, cy: f64, w: f64, h: f64 },
    #[error("too few pillow pixels in the box ({0}) to estimate an orientation")]
    TooFewPixels(usize),
    #[error("OpenCV PCA failed: {0}")]
    Pca(String),
}

/// Which estimator to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    Paper,
    #[default]
    Default,
}

fn clip(o: &Overhead, b: &BoxPx, grow: f64) -> Result<(usize, usize, usize, usize), OrientationError> {
    let (w, h) = (o.grid.width_px as f64, o.grid.height_px as f64);
    let (hw, hh) = (b.w * grow / 2.0, b.h * grow / 2.0);
    let (u0, u1) = ((b.cx - hw).floor().max(0.0), (b.cx + hw).ceil().min(w));
    let (v0, v1) = ((b.cy - hh).floor().max(0.0), (b.cy + hh).ceil().min(h));
    if !(u1 > u0 && v1 > v0 && [b.cx, b.cy, b.w, b.h].iter().all(|v| v.is_finite())) {
        return Err(OrientationError::OutsideImage {
            cx: b.cx,
            cy: b.cy,
            w: b.w,
            h: b.h,
        });
    }
    Ok((u0 as usize, u1 as usize, v0 as usize, v1 as usize))
}

/// The paper's OE-CV: colour at the box centre, mask of similar colours, first principal
/// component (OpenCV PCA) of the masked pixels; the position is the box centre.
pub fn paper_oecv(o: &Overhead, b: &BoxPx) -> Result<PillowFit, OrientationError> {
    use opencv::core::{Mat, PCA, PCA_DATA_AS_ROW, no_array};
    use opencv::prelude::*;
    let (u0, u1, v0, v1) = clip(o, b, 1.0)?;
    let w = o.grid.width_px;
    let px = |u: usize, v: usize| {
        let i = 3 * (v * w + u);
        o.rgb
            .get(i..i + 3)
            .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
    };
    // sample: the mean colour of the central 10 % of the box
    let (cu, cv) = (b.cx.round() as i64, b.cy.round() as i64);
    let r = ((b.w.min(b.h) * 0.05).round() as i64).max(1);
    let mut sample = [0.0; 3];
    let mut n = 0.0;
    for v in (cv - r).max(v0 as i64)..=(cv + r).min(v1 as i64 - 1) {
        for u in (cu - r).max(u0 as i64)..=(cu + r).min(u1 as i64 - 1) {
            if let Some(c) = px(u as usize, v as usize) {
                for k in 0..3 {
                    sample[k] += c[k];
                }
                n += 1.0;
            }
        }
    }
    if n == 0.0 {
        return Err(OrientationError::TooFewPixels(0));
    }
    let sample = sample.map(|s| s / n);
    // mask colours dissimilar to the sample (RGB distance), keep the rest
    const COLOUR_DISTANCE: f64 = 60.0;
    let mut pts: Vec<f32> = Vec::new();
    for v in v0..v1 {
        for u in u0..u1 {
            let Some(c) = px(u, v) else { continue };
            let d =
                ((c[0] - sample[0]).powi(2) + (c[1] - sample[1]).powi(2) + (c[2] - sample[2]).powi(2)).sqrt();
            if d < COLOUR_DISTANCE {
                pts.push(u as f32);
                pts.push(v as f32);
            }
        }
    }
    let count = pts.len() / 2;
    if count < 10 {
        return Err(OrientationError::TooFewPixels(count));
    }
    let data = Mat::new_rows_cols_with_data(count as i32, 2, &pts)
        .map_err(|e| OrientationError::Pca(e.to_string()))?;
    let pca =
        PCA::new(&data, &no_array(), PCA_DATA_AS_ROW, 2).map_err(|e| OrientationError::Pca(e.to_string()))?;
    let ev = pca.eigenvectors();
    let (du, dv) = (
        *ev.at_2d::<f32>(0, 0)
            .map_err(|e| OrientationError::Pca(e.to_string()))? as f64,
        *ev.at_2d::<f32>(0, 1)
            .map_err(|e| OrientationError::Pca(e.to_string()))? as f64,
    );
    let theta = wrap_half_turn_rad(o.grid.robot_angle_from_image(du, dv));
    let [x_m, y_m] = o.grid.robot_from_pixel(b.cx - 0.5, b.cy - 0.5);
    let res = o.grid.resolution_m;
    Ok(PillowFit {
        x_m,
        y_m,
        theta_rad: theta,
        length_m: b.w.max(b.h) * res,
        width_m: b.w.min(b.h) * res,
        height_m: f64::NAN,
        support_px: count,
    })
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Convex hull (Andrew's monotone chain), counter-clockwise.
fn convex_hull(mut p: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut lower: Vec<[f64; 2]> = Vec::new();
    for &q in &p {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], q) <= 0.0 {
            lower.pop();
        }
        lower.push(q);
    }
    let mut upper: Vec<[f64; 2]> = Vec::new();
    for &q in p.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], q) <= 0.0 {
            upper.pop();
        }
        upper.push(q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// The minimum-area rectangle around points: (centre, long side, short side, long-side
/// direction (unit)), by rotating calipers over the hull's edges.
/// A fitted rectangle: centre, long side, short side, unit direction of the long side.
pub type Rect = ([f64; 2], f64, f64, [f64; 2]);

pub fn min_area_rect(points: Vec<[f64; 2]>) -> Option<Rect> {
    let hull = convex_hull(points);
    if hull.len() < 3 {
        return None;
    }
    let mut best: Option<(f64, Rect)> = None;
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
        let len = ex.hypot(ey);
        if len < 1e-12 {
            continue;
        }
        let (ux, uy) = (ex / len, ey / len);
        let (mut s0, mut s1, mut t0, mut t1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &hull {
            let s = p[0] * ux + p[1] * uy;
            let t = -p[0] * uy + p[1] * ux;
            s0 = s0.min(s);
            s1 = s1.max(s);
            t0 = t0.min(t);
            t1 = t1.max(t);
        }
        let area = (s1 - s0) * (t1 - t0);
        if best.is_none_or(|b| area < b.0) {
            let (sc, tc) = ((s0 + s1) / 2.0, (t0 + t1) / 2.0);
            let centre = [sc * ux - tc * uy, sc * uy + tc * ux];
            let (ls, lt) = (s1 - s0, t1 - t0);
            let (long, short, dir) = if ls >= lt {
                (ls, lt, [ux, uy])
            } else {
                (lt, ls, [-uy, ux])
            };
            best = Some((area, (centre, long, short, dir)));
        }
    }
    best.map(|(_, r)| r)
}

/// `rgb` scaled to the channel sum of a mid grey (3 × 128), so that shading does not change
/// it; colours darker than a channel sum of 24 are kept as they are (their hue is noise).
fn at_one_brightness(rgb: [f32; 3]) -> [f32; 3] {
    let sum = rgb[0] + rgb[1] + rgb[2];
    if sum < 24.0 {
        return rgb;
    }
    let k = 384.0 / sum;
    rgb.map(|c| c * k)
}

/// The 4-connected cells from `start` within the window `(u0, u1, v0, v1)` (half-open) for
/// which `inside` holds, marking each in `label` (the window's cells, row-major); `start` is
/// taken as inside. Depth-first, neighbours left, right, up, down.
fn flood4(
    start: (usize, usize),
    (u0, u1, v0, v1): (usize, usize, usize, usize),
    label: &mut [bool],
    inside: &impl Fn(usize, usize) -> bool,
) -> Vec<(usize, usize)> {
    let cw = u1 - u0;
    let mut stack = vec![start];
    let mut part = Vec::new();
    label[(start.1 - v0) * cw + (start.0 - u0)] = true;
    while let Some((u, v)) = stack.pop() {
        part.push((u, v));
        for (du, dv) in [(-1isize, 0isize), (1, 0), (0, -1), (0, 1)] {
            let (nu, nv) = (u as isize + du, v as isize + dv);
            if nu < u0 as isize || nu >= u1 as isize || nv < v0 as isize || nv >= v1 as isize {
                continue;
            }
            let (nu, nv) = (nu as usize, nv as usize);
            let k = (nv - v0) * cw + (nu - u0);
            if !label[k] && inside(nu, nv) {
                label[k] = true;
                stack.push((nu, nv));
            }
        }
    }
    part
}

/// The default estimator's segment of the pillow in box `b`: its cells (overhead pixels) and
/// the high percentile of the box's heights (the pillow's top).
fn segment(o: &Overhead, b: &BoxPx) -> Result<(Vec<(usize, usize)>, f32), OrientationError> {
    const MIN_HEIGHT_M: f32 = 0.02;
    let (u0, u1, v0, v1) = clip(o, b, 1.3)?;
    let (w, cw, ch) = (o.grid.width_px, u1 - u0, v1 - v0);
    // the pillow's top is the high part of the box: above half the box's high percentile
    let mut hs: Vec<f32> = Vec::new();
    for v in v0..v1 {
        for u in u0..u1 {
            if let Some(h) = o.height_at(u, v).filter(|h| *h > MIN_HEIGHT_M) {
                hs.push(h);
            }
        }
    }
    if hs.len() < 20 {
        return Err(OrientationError::TooFewPixels(hs.len()));
    }
    hs.sort_by(f32::total_cmp);
    let top = hs[(hs.len() * 9) / 10];
    let cut = (top * 0.5).max(MIN_HEIGHT_M);
    let high = |u: usize, v: usize| o.height_at(u, v).is_some_and(|h| h >= cut);
    // Neighbours as high as the pillow (a touching pillow, a toy) are told apart by colour: the
    // pillow's colour is the median of the high cells of the box's dominant colour, and a cell
    // belongs to it when it is high *and* near that colour (tolerance from the spread of those
    // cells, so seams stay in). Colours are compared at one brightness: a wrinkled pillowcase
    // is a mottle of lighter and darker patches of the same hue.
    let colour = |u: usize, v: usize| {
        let k = 3 * (v * w + u);
        at_one_brightness([o.rgb[k] as f32, o.rgb[k + 1] as f32, o.rgb[k + 2] as f32])
    };
    // the dominant colour of the high cells in the box (a coarse 8-level-per-channel histogram):
    // a fold or toy lying across the middle of the pillow must not set the reference. Cells in
    // the central half of the box count four times: the box of an oblique pillow is mostly
    // not pillow, and a touching neighbour filling its corners must not outvote it (seen on
    // the twin: two side-by-side pillows both fitted to the same one).
    let mut bins = vec![0u32; 512];
    let level = |x: f32| (x.clamp(0.0, 255.0) as usize) >> 5;
    let bin = |c: [f32; 3]| (level(c[0]) << 6) | (level(c[1]) << 3) | level(c[2]);
    let central = |u: usize, v: usize| {
        (u as f64 + 0.5 - b.cx).abs() < b.w / 4.0 && (v as f64 + 0.5 - b.cy).abs() < b.h / 4.0
    };
    for v in v0..v1 {
        for u in u0..u1 {
            if high(u, v) {
                bins[bin(colour(u, v))] += if central(u, v) { 4 } else { 1 };
            }
        }
    }
    let top_bin = (0..bins.len()).max_by_key(|&i| bins[i]).unwrap_or(0);
    let mut middle: Vec<[f32; 3]> = Vec::new();
    for v in v0..v1 {
        for u in u0..u1 {
            if high(u, v) && bin(colour(u, v)) == top_bin {
                middle.push(colour(u, v));
            }
        }
    }
    let reference = (middle.len() >= 10).then(|| {
        let med = |c: usize| {
            let mut x: Vec<f32> = middle.iter().map(|p| p[c]).collect();
            x.sort_by(f32::total_cmp);
            x[x.len() / 2]
        };
        let r = [med(0), med(1), med(2)];
        let dist =
            |p: &[f32; 3]| ((p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2)).sqrt();
        let mut d: Vec<f32> = middle.iter().map(dist).collect();
        d.sort_by(f32::total_cmp);
        let spread = d[(d.len() * 3) / 4];
        (r, (3.0 * spread).clamp(40.0, 90.0))
    });
    let similar = |u: usize, v: usize| match reference {
        Some((r, tol)) => {
            let p = colour(u, v);
            ((p[0] - r[0]).powi(2) + (p[1] - r[1]).powi(2) + (p[2] - r[2]).powi(2)).sqrt() <= tol
        }
        None => true,
    };
    let inside = |u: usize, v: usize| high(u, v) && similar(u, v);
    // the connected region under (or nearest to) the box centre
    let mut label = vec![false; cw * ch];
    let (cu, cv) = (b.cx.round() as isize, b.cy.round() as isize);
    let mut seed = None;
    'search: for r in 0..(cw.max(ch) as isize) {
        for dv in -r..=r {
            for du in -r..=r {
                if dv.abs() != r && du.abs() != r {
                    continue;
                }
                let (u, v) = (cu + du, cv + dv);
                if u >= u0 as isize
                    && u < u1 as isize
                    && v >= v0 as isize
                    && v < v1 as isize
                    && inside(u as usize, v as usize)
                {
                    seed = Some((u as usize, v as usize));
                    break 'search;
                }
            }
        }
    }
    let Some(seed) = seed else {
        return Err(OrientationError::TooFewPixels(0));
    };
    // connected parts of the mask in the window: the one at the centre, plus parts a strip of
    // clutter (a fold lying across the pillow) has cut off, when they lie (90%) inside the
    // detection box and are not tiny — a touching neighbour of the same colour sticks out
    let flood =
        |start: (usize, usize), label: &mut Vec<bool>| flood4(start, (u0, u1, v0, v1), label, &inside);
    let mut cells = flood(seed, &mut label);
    let main = cells.len();
    for v in v0..v1 {
        for u in u0..u1 {
            if label[(v - v0) * cw + (u - u0)] || !inside(u, v) {
                continue;
            }
            let part = flood((u, v), &mut label);
            let within = part
                .iter()
                .filter(|(u, v)| {
                    (*u as f64 + 0.5 - b.cx).abs() <= b.w / 2.0 && (*v as f64 + 0.5 - b.cy).abs() <= b.h / 2.0
                })
                .count();
            if part.len() * 10 >= main && within * 10 >= part.len() * 9 {
                cells.extend(part);
            }
        }
    }
    Ok((cells, top))
}

/// Height-based segmentation and a minimum-area rectangle (this project's estimator).
pub fn default_estimate(o: &Overhead, b: &BoxPx) -> Result<PillowFit, OrientationError> {
    let (cells, top) = segment(o, b)?;
    let mut pts = Vec::with_capacity(cells.len());
    let mut heights = Vec::with_capacity(cells.len());
    for (u, v) in cells {
        pts.push([u as f64, v as f64]);
        if let Some(h) = o.height_at(u, v) {
            heights.push(h);
        }
    }
    if pts.len() < 20 {
        return Err(OrientationError::TooFewPixels(pts.len()));
    }
    let support = pts.len();
    // pixel corners, so a rectangle of cells fits exactly
    let corners: Vec<[f64; 2]> = pts
        .iter()
        .flat_map(|[u, v]| [[*u, *v], [u + 1.0, *v], [*u, v + 1.0], [u + 1.0, v + 1.0]])
        .collect();
    let Some((centre, long, short, dir)) = min_area_rect(corners) else {
        return Err(OrientationError::TooFewPixels(support));
    };
    heights.sort_by(f32::total_cmp);
    let height = heights.get((heights.len() * 9) / 10).copied().unwrap_or(top) as f64;
    let res = o.grid.resolution_m;
    let [x_m, y_m] = o.grid.robot_from_pixel(centre[0] - 0.5, centre[1] - 0.5);
    Ok(PillowFit {
        x_m,
        y_m,
        theta_rad: wrap_half_turn_rad(o.grid.robot_angle_from_image(dir[0], dir[1])),
        length_m: long * res,
        width_m: short * res,
        height_m: height,
        support_px: support,
    })
}

/// The least share of a `length_m` × `width_m` rectangle that [`fit_at_size`] must find covered
/// by the segment: half (a pillow partly under a fold still shows more).
pub const FIT_AT_SIZE_MIN_COVER: f64 = 0.5;

/// The pose of a `length_m` × `width_m` rectangle that covers the most of the default
/// estimator's segment in box `b`: the pillow, where the segment is larger than one because
/// it took in something of a similar colour and height beside it (a blanket fold, a touching
/// pillow of the same colour), whose minimum-area rectangle is then larger than the pillow and
/// centred off it (seen on the twin, four-pillow seed 269: 7 cm off, and drags from such
/// estimates held 1 of 35). Angles in 2° steps, then 0.5° round the best; positions in pixels;
/// the centre of the best positions at the best angle. The fit's length and width are the
/// rectangle's, its height the high percentile of the covered cells; `TooFewPixels` where the
/// best rectangle covers less than [`FIT_AT_SIZE_MIN_COVER`] of itself.
pub fn fit_at_size(
    o: &Overhead,
    b: &BoxPx,
    length_m: f64,
    width_m: f64,
) -> Result<PillowFit, OrientationError> {
    const NEAR_PX: usize = 5;
    let (cells, _) = segment(o, b)?;
    let res = o.grid.resolution_m;
    let (lp, wp) = (
        (length_m / res).round().max(1.0) as usize,
        (width_m / res).round().max(1.0) as usize,
    );
    let pts: Vec<[f64; 2]> = cells
        .iter()
        .map(|&(u, v)| [u as f64 + 0.5, v as f64 + 0.5])
        .collect();
    // (count, centre) of the best window at one angle
    let at = |phi: f64| -> (usize, [f64; 2]) {
        let (s, c) = phi.sin_cos();
        let (mut a0, mut c0, mut a1, mut c1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        let proj: Vec<(f64, f64)> = pts
            .iter()
            .map(|p| {
                let (a, n) = (p[0] * c + p[1] * s, -p[0] * s + p[1] * c);
                (a0, a1, c0, c1) = (a0.min(a), a1.max(a), c0.min(n), c1.max(n));
                (a, n)
            })
            .collect();
        let (na, nc) = ((a1 - a0).floor() as usize + 1, (c1 - c0).floor() as usize + 1);
        // summed-area table of the cells binned at one pixel along and across
        let mut sat = vec![0u32; (na + 1) * (nc + 1)];
        for (a, n) in proj {
            let (i, j) = (((a - a0) as usize).min(na - 1), ((n - c0) as usize).min(nc - 1));
            sat[(i + 1) * (nc + 1) + j + 1] += 1;
        }
        for i in 1..=na {
            for j in 1..=nc {
                sat[i * (nc + 1) + j] +=
                    sat[(i - 1) * (nc + 1) + j] + sat[i * (nc + 1) + j - 1] - sat[(i - 1) * (nc + 1) + j - 1];
            }
        }
        let (la, lc) = (lp.min(na), wp.min(nc));
        let count = |i: usize, j: usize| {
            sat[(i + la) * (nc + 1) + j + lc] + sat[i * (nc + 1) + j]
                - sat[i * (nc + 1) + j + lc]
                - sat[(i + la) * (nc + 1) + j]
        };
        let (mut best, mut first) = (0u32, (0usize, 0usize));
        for i in 0..=(na - la) {
            for j in 0..=(nc - lc) {
                let k = count(i, j);
                if k > best {
                    (best, first) = (k, (i, j));
                }
            }
        }
        // the best positions next to the first (two pillows in the segment give two apart)
        let (mut sum, mut n) = ([0.0f64; 2], 0.0f64);
        for i in first.0.saturating_sub(NEAR_PX)..=(first.0 + NEAR_PX).min(na - la) {
            for j in first.1.saturating_sub(NEAR_PX)..=(first.1 + NEAR_PX).min(nc - lc) {
                if count(i, j) == best {
                    sum[0] += i as f64;
                    sum[1] += j as f64;
                    n += 1.0;
                }
            }
        }
        // the window's centre along and across, back in pixels
        let (ca, cc) = (
            a0 + sum[0] / n + lp as f64 / 2.0,
            c0 + sum[1] / n + wp as f64 / 2.0,
        );
        (best as usize, [ca * c - cc * s, ca * s + cc * c])
    };
    let step = 2f64.to_radians();
    let coarse = (0..90).map(|k| k as f64 * step);
    let (mut count, mut phi, mut centre) = (0usize, 0.0f64, [0.0f64; 2]);
    for p in coarse {
        let (k, c) = at(p);
        if k > count {
            (count, phi, centre) = (k, p, c);
        }
    }
    let around = phi;
    for k in -4i32..=4 {
        let p = around + k as f64 * 0.5f64.to_radians();
        let (n, c) = at(p);
        if n > count {
            (count, phi, centre) = (n, p, c);
        }
    }
    if (count as f64) < FIT_AT_SIZE_MIN_COVER * (lp * wp) as f64 {
        return Err(OrientationError::TooFewPixels(count));
    }
    // the covered cells' heights
    let (s, c) = phi.sin_cos();
    let mut heights: Vec<f32> = cells
        .iter()
        .filter(|&&(u, v)| {
            let (du, dv) = (u as f64 + 0.5 - centre[0], v as f64 + 0.5 - centre[1]);
            (du * c + dv * s).abs() <= lp as f64 / 2.0 && (-du * s + dv * c).abs() <= wp as f64 / 2.0
        })
        .filter_map(|&(u, v)| o.height_at(u, v))
        .collect();
    heights.sort_by(f32::total_cmp);
    let [x_m, y_m] = o.grid.robot_from_pixel(centre[0] - 0.5, centre[1] - 0.5);
    Ok(PillowFit {
        x_m,
        y_m,
        theta_rad: wrap_half_turn_rad(o.grid.robot_angle_from_image(c, s)),
        length_m,
        width_m,
        height_m: heights.get((heights.len() * 9) / 10).copied().unwrap_or(f32::NAN) as f64,
        support_px: count,
    })
}

/// The box round a second pillow inside detection box `b` beside the pillow `fit` took: the
/// largest 4-connected part of the cells at least 0.6 × the fit's height (3 cm at least) that
/// lie in the box and more than 1.5 cm outside the fit's footprint, followed up to 1.3 × the
/// box, when it covers at least [`SECOND_PILLOW_MIN_AREA_M2`] and its mean colour lies
/// [`SECOND_PILLOW_MIN_COLOUR_APART`] from the fit's; its bounding box. `None` otherwise. Seen on the twin (four-pillow seeds 73 and 163): every box the detector proposed
/// for two touching pillows of two colours spanned both, and the fit took the one of the box's
/// dominant colour; the other was lost from view.
pub fn second_pillow_box(o: &Overhead, b: &BoxPx, fit: &PillowFit) -> Option<BoxPx> {
    let (u0, u1, v0, v1) = clip(o, b, 1.0).ok()?;
    let (w0, w1, x0, x1) = clip(o, b, 1.3).ok()?;
    let cut = (0.6 * fit.height_m).max(0.03) as f32;
    let (s, c) = fit.theta_rad.sin_cos();
    let outside = |u: usize, v: usize| {
        let [x, y] = o.grid.robot_from_pixel(u as f64, v as f64);
        let (dx, dy) = (x - fit.x_m, y - fit.y_m);
        let (along, across) = (c * dx + s * dy, -s * dx + c * dy);
        along.abs() > 0.5 * fit.length_m + 0.015 || across.abs() > 0.5 * fit.width_m + 0.015
    };
    let (cw, ch) = (w1 - w0, x1 - x0);
    let high = |u: usize, v: usize| o.height_at(u, v).is_some_and(|h| h >= cut);
    let candidate = |u: usize, v: usize| high(u, v) && outside(u, v);
    let colour = |u: usize, v: usize| {
        let k = 3 * (v * o.grid.width_px + u);
        at_one_brightness([o.rgb[k] as f32, o.rgb[k + 1] as f32, o.rgb[k + 2] as f32])
    };
    let add = |sum: &mut [f64; 4], c: [f32; 3]| {
        for (k, x) in c.iter().enumerate() {
            sum[k] += *x as f64;
        }
        sum[3] += 1.0;
    };
    // the fit's own colour: the mean of the high cells in the box inside its footprint
    let mut own = [0.0f64; 4];
    for v in v0..v1 {
        for u in u0..u1 {
            if high(u, v) && !outside(u, v) {
                add(&mut own, colour(u, v));
            }
        }
    }
    let mut seen = vec![false; cw * ch];
    let mut best: Option<(usize, [usize; 4], [f64; 4])> = None;
    for v in v0..v1 {
        for u in u0..u1 {
            if seen[(v - x0) * cw + (u - w0)] || !candidate(u, v) {
                continue;
            }
            let part = flood4((u, v), (w0, w1, x0, x1), &mut seen, &candidate);
            let (mut bounds, mut sum) = ([u, u, v, v], [0.0f64; 4]);
            for &(pu, pv) in &part {
                add(&mut sum, colour(pu, pv));
                bounds = [
                    bounds[0].min(pu),
                    bounds[1].max(pu),
                    bounds[2].min(pv),
                    bounds[3].max(pv),
                ];
            }
            let count = part.len();
            if best.is_none_or(|(n, _, _)| count > n) {
                best = Some((count, bounds, sum));
            }
        }
    }
    let res = o.grid.resolution_m;
    let (count, [ua, ub, va, vb], sum) = best?;
    // another colour than the fit's (the same colour would have joined its segment, or is
    // the same pillow's part the segment left out)
    let mean = |s: &[f64; 4]| [s[0] / s[3].max(1.0), s[1] / s[3].max(1.0), s[2] / s[3].max(1.0)];
    let (a, b) = (mean(&own), mean(&sum));
    let apart = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    (own[3] > 0.0
        && apart >= SECOND_PILLOW_MIN_COLOUR_APART
        && count as f64 * res * res >= SECOND_PILLOW_MIN_AREA_M2)
        .then(|| BoxPx {
            cx: (ua + ub + 1) as f64 / 2.0,
            cy: (va + vb + 1) as f64 / 2.0,
            w: (ub + 1 - ua) as f64,
            h: (vb + 1 - va) as f64,
        })
}

/// The least area (m²) of the part beside a fit that [`second_pillow_box`] takes for a second
/// pillow: 35% of a 20 × 13 cm pillow (the twin's toys cover at most 6 × 4 cm).
pub const SECOND_PILLOW_MIN_AREA_M2: f64 = 0.35 * 0.20 * 0.13;

/// How far apart (RGB at one brightness) the mean colours of the part beside a fit and of the
/// fit must be for [`second_pillow_box`]: the least tolerance of the default estimator's own
/// colour test.
pub const SECOND_PILLOW_MIN_COLOUR_APART: f64 = 40.0;

/// Runs the chosen estimator.
pub fn estimate(method: Method, o: &Overhead, b: &BoxPx) -> Result<PillowFit, OrientationError> {
    match method {
        Method::Paper => paper_oecv(o, b),
        Method::Default => default_estimate(o, b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::r2o::OverheadGrid;

    /// A flat grey bed 0.4 × 0.6 m in 2 mm cells with pillows (x, y, half length along x,
    /// half width along y, colour) 7 cm high on it.
    fn overhead(pillows: &[(f64, f64, f64, f64, [u8; 3])]) -> Overhead {
        let shapes: Vec<Shape> = pillows
            .iter()
            .map(|&(x, y, hl, hw, c)| (x, y, hl, hw, 0.0, 0.07, c))
            .collect();
        overhead_of(&shapes)
    }

    /// (x, y, half length, half width, angle of the length from x (rad), height, colour).
    type Shape = (f64, f64, f64, f64, f64, f32, [u8; 3]);

    /// The same bed with rotated boxes on it, later ones over earlier ones.
    fn overhead_of(shapes: &[Shape]) -> Overhead {
        let grid = OverheadGrid::test_bed();
        let mut height_m = vec![0.002f32; 300 * 200];
        let mut rgb = vec![128u8; 300 * 200 * 3];
        for i in 0..300 * 200 {
            let [x, y] = grid.robot_from_pixel((i % 300) as f64, (i / 300) as f64);
            for &(px, py, hl, hw, a, h, c) in shapes {
                let (s, co) = a.sin_cos();
                let (dx, dy) = (x - px, y - py);
                if (co * dx + s * dy).abs() <= hl && (-s * dx + co * dy).abs() <= hw {
                    height_m[i] = h;
                    rgb[3 * i..3 * i + 3].copy_from_slice(&c);
                }
            }
        }
        Overhead { grid, rgb, height_m }
    }

    /// The detection box (pixels) round robot-frame x0..x1, y0..y1.
    fn box_round(o: &Overhead, x0: f64, x1: f64, y0: f64, y1: f64) -> BoxPx {
        let r = o.grid.resolution_m;
        let (u0, u1) = ((o.grid.y_max_m - y1) / r, (o.grid.y_max_m - y0) / r);
        let (v0, v1) = ((o.grid.x_max_m - x1) / r, (o.grid.x_max_m - x0) / r);
        BoxPx {
            cx: (u0 + u1) / 2.0,
            cy: (v0 + v1) / 2.0,
            w: u1 - u0,
            h: v1 - v0,
        }
    }

    #[test]
    fn a_second_pillow_of_another_colour_in_the_box_is_found_and_one_of_the_same_colour_is_not() {
        let (green, orange) = ([40u8, 160, 60], [220u8, 120, 30]);
        // two 20 × 13 cm pillows side by side, touching, one box round both (as seeds 73 and
        // 163's detector gave), more of the box's middle green
        let o = overhead(&[(0.3, 0.0, 0.1, 0.065, green), (0.3, 0.13, 0.1, 0.065, orange)]);
        let b = box_round(&o, 0.19, 0.41, -0.075, 0.16);
        let first = default_estimate(&o, &b).unwrap();
        assert!(first.y_m.abs() < 0.01, "{first:?}");
        let second = second_pillow_box(&o, &b, &first).expect("the orange pillow");
        let fit = default_estimate(&o, &second).unwrap();
        assert!(
            (fit.x_m - 0.3).abs() < 0.01 && (fit.y_m - 0.13).abs() < 0.01 && fit.width_m > 0.08,
            "{fit:?}"
        );
        // the orange pillow's own box: nothing beside it
        let own = box_round(&o, 0.19, 0.41, 0.06, 0.2);
        let alone = default_estimate(&o, &own).unwrap();
        assert_eq!(second_pillow_box(&o, &own, &alone), None);
        // two of one colour are one segment, and nothing is left beside it
        let same = overhead(&[(0.3, 0.0, 0.1, 0.065, green), (0.3, 0.13, 0.1, 0.065, green)]);
        let merged = default_estimate(&same, &b).unwrap();
        assert_eq!(second_pillow_box(&same, &b, &merged), None);
    }

    #[test]
    fn a_segment_larger_than_a_pillow_is_fitted_at_the_pillow_s_size_on_the_pillow() {
        let (green, fold) = ([40u8, 160, 60], [60u8, 150, 70]);
        let a = 30f64.to_radians();
        let near = |f: &PillowFit, x: f64, y: f64| (f.x_m - x).hypot(f.y_m - y);
        // a 20 × 13 cm pillow at 30° with a 5 cm high fold of a like colour, 4 cm wide, along
        // one long side (as seed 269's blanket fold): the minimum-area rectangle takes both
        let (ox, oy) = (0.3 - 0.085 * a.sin(), 0.0 + 0.085 * a.cos());
        let o = overhead_of(&[
            (ox, oy, 0.13, 0.02, a, 0.05, fold),
            (0.3, 0.0, 0.1, 0.065, a, 0.07, green),
        ]);
        let b = box_round(&o, 0.14, 0.46, -0.15, 0.2);
        let loose = default_estimate(&o, &b).unwrap();
        assert!(
            loose.width_m > 0.155 && near(&loose, 0.3, 0.0) > 0.015,
            "{loose:?}"
        );
        let fit = fit_at_size(&o, &b, 0.2, 0.13).unwrap();
        assert!(near(&fit, 0.3, 0.0) < 0.004, "{fit:?}");
        assert!(
            wrap_half_turn_rad(fit.theta_rad - a).abs() < 2f64.to_radians(),
            "{fit:?}"
        );
        assert!((fit.length_m, fit.width_m) == (0.2, 0.13) && (fit.height_m - 0.07).abs() < 1e-6);
        // two pillows of one colour 4 mm apart, one segment (the box's two parts): one of
        // them, not the middle (touching, they would be one 20 × 26 cm block, which a
        // rectangle across both covers as well)
        let same = overhead(&[(0.3, 0.0, 0.1, 0.065, green), (0.3, 0.134, 0.1, 0.065, green)]);
        let both = box_round(&same, 0.19, 0.41, -0.075, 0.209);
        let merged = default_estimate(&same, &both).unwrap();
        assert!(merged.length_m > 0.23, "{merged:?}");
        let one = fit_at_size(&same, &both, 0.2, 0.13).unwrap();
        assert!(
            near(&one, 0.3, 0.0).min(near(&one, 0.3, 0.134)) < 0.004,
            "{one:?}"
        );
        assert!(
            wrap_half_turn_rad(one.theta_rad).abs() < 1f64.to_radians(),
            "{one:?}"
        );
        // a segment covering less than half the rectangle: no fit
        let small = overhead(&[(0.3, 0.0, 0.06, 0.04, green)]);
        let b = box_round(&small, 0.22, 0.38, -0.06, 0.06);
        assert!(matches!(
            fit_at_size(&small, &b, 0.2, 0.13),
            Err(OrientationError::TooFewPixels(_))
        ));
    }

    #[test]
    fn min_area_rect_of_a_rotated_rectangle() {
        let (c, s) = (0.4f64.cos(), 0.4f64.sin());
        let mut pts = Vec::new();
        for i in 0..=20 {
            for j in 0..=10 {
                let (a, b) = (i as f64 - 10.0, j as f64 - 5.0);
                pts.push([50.0 + c * a - s * b, 40.0 + s * a + c * b]);
            }
        }
        let (centre, long, short, dir) = min_area_rect(pts).unwrap();
        assert!((centre[0] - 50.0).abs() < 1e-9 && (centre[1] - 40.0).abs() < 1e-9);
        assert!((long - 20.0).abs() < 1e-9 && (short - 10.0).abs() < 1e-9);
        let angle = dir[1].atan2(dir[0]);
        assert!(wrap_half_turn_rad(angle - 0.4).abs() < 1e-9);
    }
}
