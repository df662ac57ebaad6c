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

/// Height-based segmentation and a minimum-area rectangle (this project's estimator).
pub fn default_estimate(o: &Overhead, b: &BoxPx) -> Result<PillowFit, OrientationError> {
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
    let flood = |start: (usize, usize), label: &mut Vec<bool>| {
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
    };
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
    let _ = w;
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
