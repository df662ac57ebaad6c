//! The bed-plane regions of the paper: R_P, the pillow centres where a *Pillow Move* can start
//! (top-down grasp of the pillow's top at its centre), and R_A ⊇ R_P, the centres the arm can
//! at least *drag* from (side grasp at the pillow's far edge).
//!
//! The edge controller validates every command against these regions and announces them in its
//! hello; the host uses them to choose Move or Drag. Both sides compute them from the same site
//! numbers with this module, on a grid over the bed, by asking the inverse kinematics of
//! [`crate::kinematics`]. Pure computation: no I/O.
//!
//! # The rules
//!
//! A pillow centre (x, y) on the bed is in **R_P** when, for every sampled finger yaw (the
//! `yaw_samples` yaws k·π/n − π/2, k = 0..n, which cover all closing directions of a symmetric
//! two-finger gripper), both
//! - the grasp point (x, y, top_z + pillow_height − grasp_depth) and
//! - the hover point `approach_clearance_m` above it
//!
//! are reachable top-down ([`crate::kinematics::ik_top_down`]) within the joint limits.
//!
//! It is in **R_A** when it is in R_P, or when the drag grasp point — `drag_grasp_offset_m`
//! from the centre along the horizontal direction pointing away from the robot base (negative:
//! the pillow's near side, towards the robot), at `side_grasp_height_m` above the bed top — is
//! reachable by a side grasp ([`crate::kinematics::ik_side`]) approaching along that same
//! direction with at least one of `side_pitches_rad`. So R_P ⊆ R_A by construction.
//!
//! Where to grasp for a drag is a choice: the paper reaches the pillow "from the side" with the
//! gripper pointing away from the robot. Grasping the near side (the default, −5.25 cm: where
//! the edge controller's drag closes, 1.25 cm inside the near edge of a pillow whose long side
//! faces the robot; until 2026-12-15 this was −6.5 cm, the edge itself, so R_A held starts the
//! drag could not reach) gives
//! R_A ⊋ R_P; grasping the far edge (+half the length) gives R_A = R_P on the paper's bed,
//! because the side grasp reaches only about as far beyond the wrist as the far edge is beyond
//! the centre.
//!
//! The grid ([`RegionGrid::contains`]) is the authority; polygons are simplified outlines for
//! display and announcements.

use crate::kinematics::{Joints, RESTING, ik_side, ik_top_down};
use crate::tool::Tool;
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::PI;

/// A grid may not have more cells than this.
pub const MAX_CELLS: usize = 1_000_000;

/// The bed: a rectangle given by its centre and yaw in the robot frame (the same description as
/// the site file's `[bed]`). `width_m` runs along the bed's own x axis (away from the robot
/// when `yaw_rad` = 0), `length_m` along its y axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BedGeometry {
    pub width_m: f64,
    pub length_m: f64,
    pub centre_x_m: f64,
    pub centre_y_m: f64,
    pub yaw_rad: f64,
    /// Height of the bed's top surface in the robot frame.
    pub top_z_m: f64,
}

impl From<&pillow_protocol::site::Bed> for BedGeometry {
    /// The bed of a site file (`deploy/site.toml`), as the regions need it.
    fn from(bed: &pillow_protocol::site::Bed) -> BedGeometry {
        BedGeometry {
            width_m: bed.width_m,
            length_m: bed.length_m,
            centre_x_m: bed.centre_x_m,
            centre_y_m: bed.centre_y_m,
            yaw_rad: bed.yaw_rad,
            top_z_m: bed.top_z_m,
        }
    }
}

impl BedGeometry {
    /// A point of the robot frame in bed coordinates (origin at the bed's centre).
    pub fn bed_from_robot(&self, point_in_robot_m: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (
            point_in_robot_m[0] - self.centre_x_m,
            point_in_robot_m[1] - self.centre_y_m,
        );
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// A point in bed coordinates in the robot frame.
    pub fn robot_from_bed(&self, point_in_bed_m: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [bx, by] = point_in_bed_m;
        [
            self.centre_x_m + c * bx - s * by,
            self.centre_y_m + s * bx + c * by,
        ]
    }

    /// The corners in the robot frame, counter-clockwise.
    pub fn corners_in_robot(&self) -> [[f64; 2]; 4] {
        let (hw, hl) = (self.width_m / 2.0, self.length_m / 2.0);
        [[-hw, -hl], [hw, -hl], [hw, hl], [-hw, hl]].map(|p| self.robot_from_bed(p))
    }

    /// The bed's area, m².
    pub fn area_m2(&self) -> f64 {
        self.width_m * self.length_m
    }
}

/// What the regions depend on besides the bed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegionParams {
    /// The gripper whose grasp point is placed.
    pub tool: Tool,
    /// Height of a pillow lying on the bed.
    pub pillow_height_m: f64,
    /// Where the drag grasp point is: its signed distance from the pillow centre along the
    /// horizontal direction pointing away from the robot base. Positive = beyond the centre
    /// (the pillow's far edge, e.g. +half its length), negative = the pillow's near edge.
    pub drag_grasp_offset_m: f64,
    /// How far below the pillow's top the fingers close (they pinch the top fabric).
    pub grasp_depth_m: f64,
    /// Δ: the hover (approach) point is this far above the grasp point.
    pub approach_clearance_m: f64,
    /// Height of the drag grasp point above the bed top.
    pub side_grasp_height_m: f64,
    /// Tilts (down from horizontal) tried for the drag grasp; any one suffices.
    pub side_pitches_rad: Vec<f64>,
    /// Number of finger yaws checked for R_P, spread evenly over [-π/2, π/2).
    pub yaw_samples: usize,
    /// Target grid cell size; the cell count is rounded so that cells tile the bed exactly.
    pub resolution_m: f64,
}

impl RegionParams {
    /// Values for the paper's 2:5-scale set-up (pillows 13 × 20 × 6.5 cm): grasped 1.5 cm below
    /// the top, hovered 5 cm above the grasp point, dragged by the pillow's near side (5.25 cm
    /// from the centre towards the robot: 1.25 cm inside the half-width, where the drag's
    /// fingers close) 3 cm above the bed, on a 1 cm grid.
    pub fn paper_default() -> RegionParams {
        RegionParams {
            tool: Tool::Gripper1,
            pillow_height_m: 0.065,
            drag_grasp_offset_m: DRAG_GRASP_OFFSET_M,
            grasp_depth_m: 0.015,
            approach_clearance_m: 0.05,
            side_grasp_height_m: 0.03,
            side_pitches_rad: vec![0.0, PI / 8.0, PI / 4.0, 3.0 * PI / 8.0],
            yaw_samples: 4,
            resolution_m: 0.01,
        }
    }

    fn validate(&self) -> Result<(), RegionError> {
        let positive = [
            ("resolution_m", self.resolution_m),
            ("pillow_height_m", self.pillow_height_m),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(RegionError::InvalidParameter {
                    name,
                    value,
                    why: "must be a positive number",
                });
            }
        }
        let non_negative = [
            ("grasp_depth_m", self.grasp_depth_m),
            ("approach_clearance_m", self.approach_clearance_m),
            ("side_grasp_height_m", self.side_grasp_height_m),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(RegionError::InvalidParameter {
                    name,
                    value,
                    why: "must be a non-negative number",
                });
            }
        }
        if let Some(&p) = self.side_pitches_rad.iter().find(|p| !p.is_finite()) {
            return Err(RegionError::InvalidParameter {
                name: "side_pitches_rad",
                value: p,
                why: "must be finite",
            });
        }
        if self.yaw_samples == 0 {
            return Err(RegionError::InvalidParameter {
                name: "yaw_samples",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        if self.tool.grasp_offset_in_tool_m().is_none() {
            return Err(RegionError::UnknownGraspPoint(self.tool));
        }
        Ok(())
    }

    /// The finger yaws checked for R_P.
    pub fn yaws_rad(&self) -> Vec<f64> {
        let n = self.yaw_samples.max(1);
        (0..n).map(|k| -PI / 2.0 + PI * k as f64 / n as f64).collect()
    }
}

/// Why regions could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegionError {
    #[error("region parameter `{name}` = {value} is invalid: {why}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("bed field `{name}` = {value} is invalid: {why}")]
    InvalidBed {
        name: &'static str,
        value: f64,
        why: &'static str,
    },
    #[error("the grid would have {0} cells, more than {MAX_CELLS}: use a coarser resolution")]
    TooManyCells(usize),
    #[error("tool {0} has no known grasp point")]
    UnknownGraspPoint(Tool),
}

/// A region as boolean cells over the bed.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionGrid {
    bed: BedGeometry,
    /// Cells along the bed's x axis (width) and y axis (length).
    cells_x: usize,
    cells_y: usize,
    /// Row-major: index = iy · cells_x + ix.
    cells: Vec<bool>,
}

impl RegionGrid {
    fn empty(bed: BedGeometry, cells_x: usize, cells_y: usize) -> RegionGrid {
        RegionGrid {
            bed,
            cells_x,
            cells_y,
            cells: vec![false; cells_x * cells_y],
        }
    }

    /// The bed the grid covers.
    pub fn bed(&self) -> &BedGeometry {
        &self.bed
    }

    /// Number of cells along the bed's x axis and y axis.
    pub fn dimensions(&self) -> (usize, usize) {
        (self.cells_x, self.cells_y)
    }

    /// Cell size along the bed's x and y axes, m.
    pub fn cell_size_m(&self) -> [f64; 2] {
        [
            self.bed.width_m / self.cells_x as f64,
            self.bed.length_m / self.cells_y as f64,
        ]
    }

    /// Whether cell (ix, iy) is in the region (false outside the grid).
    pub fn cell(&self, ix: usize, iy: usize) -> bool {
        ix < self.cells_x
            && iy < self.cells_y
            && self.cells.get(iy * self.cells_x + ix).copied().unwrap_or(false)
    }

    fn set(&mut self, ix: usize, iy: usize, value: bool) {
        if ix < self.cells_x
            && let Some(c) = self.cells.get_mut(iy * self.cells_x + ix)
        {
            *c = value;
        }
    }

    /// The centre of cell (ix, iy) in the robot frame.
    pub fn cell_centre_in_robot(&self, ix: usize, iy: usize) -> [f64; 2] {
        let [sx, sy] = self.cell_size_m();
        let bx = -self.bed.width_m / 2.0 + (ix as f64 + 0.5) * sx;
        let by = -self.bed.length_m / 2.0 + (iy as f64 + 0.5) * sy;
        self.bed.robot_from_bed([bx, by])
    }

    /// The cell holding a robot-frame point, if the point is on the bed.
    pub fn cell_at(&self, x_m: f64, y_m: f64) -> Option<(usize, usize)> {
        let [bx, by] = self.bed.bed_from_robot([x_m, y_m]);
        let [sx, sy] = self.cell_size_m();
        let fx = (bx + self.bed.width_m / 2.0) / sx;
        let fy = (by + self.bed.length_m / 2.0) / sy;
        // Points on the bed's edge (within rounding) belong to the edge cells.
        const EDGE_SLACK: f64 = 1e-9;
        let (nx, ny) = (self.cells_x as f64, self.cells_y as f64);
        let on_bed = |f: f64, n: f64| f.is_finite() && f >= -EDGE_SLACK && f <= n + EDGE_SLACK;
        if !(on_bed(fx, nx) && on_bed(fy, ny)) {
            return None;
        }
        let ix = (fx.max(0.0).floor() as usize).min(self.cells_x.saturating_sub(1));
        let iy = (fy.max(0.0).floor() as usize).min(self.cells_y.saturating_sub(1));
        Some((ix, iy))
    }

    /// Whether the robot-frame point (x, y) lies in a cell of the region.
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        self.cell_at(x_m, y_m).is_some_and(|(ix, iy)| self.cell(ix, iy))
    }

    /// Number of cells in the region.
    pub fn cell_count(&self) -> usize {
        self.cells.iter().filter(|c| **c).count()
    }

    /// The region's area, m².
    pub fn area_m2(&self) -> f64 {
        let [sx, sy] = self.cell_size_m();
        self.cell_count() as f64 * sx * sy
    }

    /// True when every cell of `self` is also in `other` (same grid).
    pub fn is_subset_of(&self, other: &RegionGrid) -> bool {
        self.cells_x == other.cells_x
            && self.cells_y == other.cells_y
            && self.cells.iter().zip(other.cells.iter()).all(|(a, b)| !*a || *b)
    }

    /// The outline of the region's largest 4-connected component, in the robot frame,
    /// counter-clockwise, simplified to within half a cell. Empty when the region is.
    pub fn outline_in_robot(&self) -> Vec<[f64; 2]> {
        let [sx, sy] = self.cell_size_m();
        self.polygon_in_robot(0.5 * sx.min(sy))
    }

    /// The outline of the region's largest 4-connected component (its outer boundary; holes are
    /// ignored), in the robot frame, counter-clockwise, simplified by Douglas-Peucker with
    /// `tolerance_m` (0 keeps every corner of the cell staircase).
    pub fn polygon_in_robot(&self, tolerance_m: f64) -> Vec<[f64; 2]> {
        let component = self.largest_component();
        let ring = outer_boundary(&component, self.cells_x, self.cells_y);
        let [sx, sy] = self.cell_size_m();
        let in_bed: Vec<[f64; 2]> = ring
            .iter()
            .map(|&(vx, vy)| {
                [
                    -self.bed.width_m / 2.0 + vx as f64 * sx,
                    -self.bed.length_m / 2.0 + vy as f64 * sy,
                ]
            })
            .collect();
        let simplified = simplify_ring(&in_bed, tolerance_m.max(0.0));
        simplified
            .into_iter()
            .map(|p| self.bed.robot_from_bed(p))
            .collect()
    }

    /// The cells of the largest 4-connected component (ties: the one found first, scanning
    /// rows from iy = 0).
    fn largest_component(&self) -> Vec<bool> {
        let (nx, ny) = (self.cells_x, self.cells_y);
        let mut label = vec![usize::MAX; nx * ny];
        let mut best: Option<(usize, usize)> = None; // (size, label)
        let mut next_label = 0;
        for start in 0..nx * ny {
            if !self.cells.get(start).copied().unwrap_or(false) || label.get(start) != Some(&usize::MAX) {
                continue;
            }
            let mut size = 0;
            let mut queue = VecDeque::from([start]);
            if let Some(l) = label.get_mut(start) {
                *l = next_label;
            }
            while let Some(i) = queue.pop_front() {
                size += 1;
                let (ix, iy) = (i % nx, i / nx);
                let mut neighbours = Vec::with_capacity(4);
                if ix > 0 {
                    neighbours.push(i - 1);
                }
                if ix + 1 < nx {
                    neighbours.push(i + 1);
                }
                if iy > 0 {
                    neighbours.push(i - nx);
                }
                if iy + 1 < ny {
                    neighbours.push(i + nx);
                }
                for n in neighbours {
                    if self.cells.get(n).copied().unwrap_or(false)
                        && let Some(l) = label.get_mut(n)
                        && *l == usize::MAX
                    {
                        *l = next_label;
                        queue.push_back(n);
                    }
                }
            }
            if best.is_none_or(|(best_size, _)| size > best_size) {
                best = Some((size, next_label));
            }
            next_label += 1;
        }
        match best {
            Some((_, best_label)) => label.into_iter().map(|l| l == best_label).collect(),
            None => vec![false; nx * ny],
        }
    }
}

/// The outer boundary of a set of cells as a closed ring of grid vertices (vx, vy), CCW, the
/// first vertex not repeated. Empty for an empty set.
fn outer_boundary(cells: &[bool], nx: usize, ny: usize) -> Vec<(usize, usize)> {
    let filled = |ix: isize, iy: isize| -> bool {
        ix >= 0
            && iy >= 0
            && (ix as usize) < nx
            && (iy as usize) < ny
            && cells
                .get(iy as usize * nx + ix as usize)
                .copied()
                .unwrap_or(false)
    };
    // Directed edges with the region on their left: (from, to) in vertex coordinates.
    let mut edges: Vec<((usize, usize), (usize, usize))> = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            let (x, y) = (ix as isize, iy as isize);
            if !filled(x, y) {
                continue;
            }
            if !filled(x, y - 1) {
                edges.push(((ix, iy), (ix + 1, iy)));
            }
            if !filled(x + 1, y) {
                edges.push(((ix + 1, iy), (ix + 1, iy + 1)));
            }
            if !filled(x, y + 1) {
                edges.push(((ix + 1, iy + 1), (ix, iy + 1)));
            }
            if !filled(x - 1, y) {
                edges.push(((ix, iy + 1), (ix, iy)));
            }
        }
    }
    // Outgoing edges per vertex (at most two, at a corner where two cells touch diagonally).
    let vertex_index = |(vx, vy): (usize, usize)| vy * (nx + 1) + vx;
    let mut outgoing: Vec<Vec<usize>> = vec![Vec::new(); (nx + 1) * (ny + 1)];
    for (k, (from, _)) in edges.iter().enumerate() {
        if let Some(list) = outgoing.get_mut(vertex_index(*from)) {
            list.push(k);
        }
    }
    let mut used = vec![false; edges.len()];
    let mut best_ring: Vec<(usize, usize)> = Vec::new();
    let mut best_area = f64::NEG_INFINITY;
    for first in 0..edges.len() {
        if used.get(first).copied().unwrap_or(true) {
            continue;
        }
        let mut ring = Vec::new();
        let mut current = first;
        while let Some(&(from, to)) = edges.get(current) {
            if let Some(u) = used.get_mut(current) {
                *u = true;
            }
            ring.push(from);
            let incoming = direction(from, to);
            // Prefer the left turn, then straight on, then right: keeps diagonal cells apart.
            let next = outgoing
                .get(vertex_index(to))
                .into_iter()
                .flatten()
                .copied()
                .filter(|&k| !used.get(k).copied().unwrap_or(true))
                .max_by_key(|&k| {
                    edges
                        .get(k)
                        .map_or(i32::MIN, |&(f, t)| turn_rank(incoming, direction(f, t)))
                });
            match next {
                Some(k) => current = k,
                None => break,
            }
        }
        let area = signed_area(&ring);
        if area > best_area {
            best_area = area;
            best_ring = ring;
        }
    }
    best_ring
}

fn direction(from: (usize, usize), to: (usize, usize)) -> (i32, i32) {
    (
        (to.0 as i64 - from.0 as i64).signum() as i32,
        (to.1 as i64 - from.1 as i64).signum() as i32,
    )
}

/// 2 for a left turn, 1 straight on, 0 a right turn, -1 back.
fn turn_rank(incoming: (i32, i32), outgoing: (i32, i32)) -> i32 {
    let cross = incoming.0 * outgoing.1 - incoming.1 * outgoing.0;
    let dot = incoming.0 * outgoing.0 + incoming.1 * outgoing.1;
    match (cross, dot) {
        (c, _) if c > 0 => 2,
        (0, d) if d > 0 => 1,
        (c, _) if c < 0 => 0,
        _ => -1,
    }
}

fn signed_area(ring: &[(usize, usize)]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            a.0 as f64 * b.1 as f64 - b.0 as f64 * a.1 as f64
        })
        .sum::<f64>()
        / 2.0
}

/// Drops collinear vertices, then Douglas-Peucker on the closed ring.
fn simplify_ring(ring: &[[f64; 2]], tolerance_m: f64) -> Vec<[f64; 2]> {
    let n = ring.len();
    if n < 4 {
        return ring.to_vec();
    }
    let corners: Vec<[f64; 2]> = (0..n)
        .filter(|&i| {
            let (p, c, q) = (ring[(i + n - 1) % n], ring[i], ring[(i + 1) % n]);
            ((c[0] - p[0]) * (q[1] - c[1]) - (c[1] - p[1]) * (q[0] - c[0])).abs() > 1e-12
        })
        .map(|i| ring[i])
        .collect();
    if tolerance_m <= 0.0 || corners.len() < 4 {
        return corners;
    }
    // Split the ring at vertex 0 and the vertex farthest from it; simplify both chains.
    let m = corners.len();
    let far = (1..m)
        .max_by(|&a, &b| dist2(corners[0], corners[a]).total_cmp(&dist2(corners[0], corners[b])))
        .unwrap_or(m / 2);
    let first: Vec<[f64; 2]> = corners[..=far].to_vec();
    let mut second: Vec<[f64; 2]> = corners[far..].to_vec();
    second.push(corners[0]);
    let mut out = douglas_peucker(&first, tolerance_m);
    out.pop();
    let mut rest = douglas_peucker(&second, tolerance_m);
    rest.pop();
    out.extend(rest);
    out
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

/// Douglas-Peucker on an open chain; keeps both ends.
fn douglas_peucker(chain: &[[f64; 2]], tolerance_m: f64) -> Vec<[f64; 2]> {
    let n = chain.len();
    if n < 3 {
        return chain.to_vec();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        let (pa, pb) = (chain[a], chain[b]);
        let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let mut worst = (0.0, a);
        for (i, p) in chain.iter().enumerate().take(b).skip(a + 1) {
            let d = if len > 0.0 {
                ((p[0] - pa[0]) * dy - (p[1] - pa[1]) * dx).abs() / len
            } else {
                dist2(*p, pa).sqrt()
            };
            if d > worst.0 {
                worst = (d, i);
            }
        }
        if worst.0 > tolerance_m {
            keep[worst.1] = true;
            stack.push((a, worst.1));
            stack.push((worst.1, b));
        }
    }
    chain
        .iter()
        .zip(keep)
        .filter(|(_, k)| *k)
        .map(|(p, _)| *p)
        .collect()
}

/// R_P and R_A on the same grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Regions {
    /// R_P: where a Pillow Move can start.
    pub placeable: RegionGrid,
    /// R_A ⊇ R_P: where the pillow can at least be dragged from.
    pub accessible: RegionGrid,
}

/// Remembers the last solution per check so that neighbouring cells start from a close seed.
struct Seeds {
    top_down: Vec<Joints>,
    side: Vec<Joints>,
}

impl Seeds {
    fn new(params: &RegionParams) -> Seeds {
        Seeds {
            top_down: vec![RESTING; 2 * params.yaw_samples.max(1)],
            side: vec![RESTING; params.side_pitches_rad.len()],
        }
    }
}

fn placeable_with(
    centre_in_robot_m: [f64; 2],
    bed_top_z_m: f64,
    params: &RegionParams,
    seeds: &mut Seeds,
) -> bool {
    let grasp_z = bed_top_z_m + params.pillow_height_m - params.grasp_depth_m;
    let heights = [grasp_z, grasp_z + params.approach_clearance_m];
    for (k, yaw) in params.yaws_rad().into_iter().enumerate() {
        for (h, z) in heights.iter().enumerate() {
            let point = Point3::new(centre_in_robot_m[0], centre_in_robot_m[1], *z);
            let slot = 2 * k + h;
            let seed = seeds.top_down.get(slot).copied().unwrap_or(RESTING);
            match ik_top_down(&point, yaw, params.tool, &seed) {
                Ok(q) => {
                    if let Some(s) = seeds.top_down.get_mut(slot) {
                        *s = q;
                    }
                }
                Err(_) => return false,
            }
        }
    }
    true
}

fn drag_reachable_with(
    centre_in_robot_m: [f64; 2],
    bed_top_z_m: f64,
    params: &RegionParams,
    seeds: &mut Seeds,
) -> bool {
    let [x, y] = centre_in_robot_m;
    let (ux, uy) = away_from_base(x, y);
    let point = Point3::new(
        x + params.drag_grasp_offset_m * ux,
        y + params.drag_grasp_offset_m * uy,
        bed_top_z_m + params.side_grasp_height_m,
    );
    let approach_yaw = uy.atan2(ux);
    for (k, pitch) in params.side_pitches_rad.iter().enumerate() {
        let seed = seeds.side.get(k).copied().unwrap_or(RESTING);
        if let Ok(q) = ik_side(&point, approach_yaw, *pitch, params.tool, &seed) {
            if let Some(s) = seeds.side.get_mut(k) {
                *s = q;
            }
            return true;
        }
    }
    false
}

/// Whether a pillow centred at the robot-frame point is in R_P (the rule in the module docs),
/// checked exactly at that point rather than on a grid.
pub fn is_placeable(
    centre_in_robot_m: [f64; 2],
    bed_top_z_m: f64,
    params: &RegionParams,
) -> Result<bool, RegionError> {
    params.validate()?;
    Ok(placeable_with(
        centre_in_robot_m,
        bed_top_z_m,
        params,
        &mut Seeds::new(params),
    ))
}

/// The unit vector from the robot base through the robot-frame point (x, y) on the bed plane:
/// the direction a drag pulls against; +x at the base itself.
pub fn away_from_base(x_m: f64, y_m: f64) -> (f64, f64) {
    let radius = x_m.hypot(y_m);
    if radius > 1e-9 {
        (x_m / radius, y_m / radius)
    } else {
        (1.0, 0.0)
    }
}

/// The paper's `drag_grasp_offset_m` ([`RegionParams::paper_default`]): 5.25 cm from the
/// centre towards the robot.
pub const DRAG_GRASP_OFFSET_M: f64 = -0.0525;

/// How far the edge controller's drag grasps inside a pillow's outline (its default
/// `drag_edge_inset_m`; R_A's `drag_grasp_offset_m` of −5.25 cm is this inside the near side of
/// a pillow 13 cm wide whose long side faces the robot).
pub const DRAG_EDGE_INSET_M: f64 = 0.0125;

/// The largest grasp shift along the edge (`PillowDrag::grasp_shift_m`, either way) the edge
/// controller accepts for a `length_m` × `width_m` pillow: half its longer side.
pub fn max_drag_grasp_shift_m(length_m: f64, width_m: f64) -> f64 {
    length_m.max(width_m) / 2.0
}

/// A drag's side grasp keeps this far from the corners of the edge it grasps, however far
/// along that edge it is asked to move ([`drag_approaches`]).
pub const DRAG_CORNER_CLEARANCE_M: f64 = 0.03;

/// One way a drag's side grasp can reach a pillow ([`drag_approaches`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragApproach {
    /// The direction the gripper reaches in (robot frame, rad).
    pub yaw_rad: f64,
    /// The grasp point on the bed plane (robot frame, m).
    pub grasp_m: [f64; 2],
    /// Square to an edge facing the robot (the grasp can move along that edge); `false`: the
    /// last resort along the line from the base.
    pub square: bool,
}

/// Where a side grasp for a drag can reach a pillow centred at `(x, y)` (yaw `theta_rad`,
/// `length_m` × `width_m`), best first: the grasp point `inset_m` inside the edge it crosses.
/// First each edge that faces the robot, approached square to it, at its middle moved `shift_m`
/// along it (positive: anticlockwise round the pillow seen from above; at most to
/// [`DRAG_CORNER_CLEARANCE_M`] from a corner) — the fingers, closing along the edge, gather
/// fabric over their whole width; the edges nearest to the robot's line first. Last the line
/// from the robot base through the centre, moved `shift_m` across itself (anticlockwise round
/// the pillow, as far as keeps the corner clearance inside the outline), reaching in from where
/// it crosses the outline.
pub fn drag_approaches(
    centre_in_robot_m: [f64; 2],
    theta_rad: f64,
    length_m: f64,
    width_m: f64,
    inset_m: f64,
    shift_m: f64,
) -> Vec<DragApproach> {
    let [x, y] = centre_in_robot_m;
    let (ux, uy) = away_from_base(x, y);
    let (s, co) = theta_rad.sin_cos();
    // each edge's outward normal, its distance from the centre and its half-length
    let edges = [
        ((co, s), length_m / 2.0, width_m / 2.0),
        ((-co, -s), length_m / 2.0, width_m / 2.0),
        ((-s, co), width_m / 2.0, length_m / 2.0),
        ((s, -co), width_m / 2.0, length_m / 2.0),
    ];
    let mut facing: Vec<(f64, (f64, f64), f64, f64)> = edges
        .iter()
        .map(|&(n, half, along)| (-(n.0 * ux + n.1 * uy), n, half, along))
        .filter(|(towards_robot, _, _, _)| *towards_robot > 0.25)
        .collect();
    facing.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<DragApproach> = facing
        .into_iter()
        .map(|(_, n, half, along)| {
            let reach = (half - inset_m).max(0.0);
            let limit = (along - DRAG_CORNER_CLEARANCE_M).max(0.0);
            let t = shift_m.clamp(-limit, limit);
            DragApproach {
                yaw_rad: (-n.1).atan2(-n.0),
                grasp_m: [x + n.0 * reach - n.1 * t, y + n.1 * reach + n.0 * t],
                square: true,
            }
        })
        .collect();
    // along the robot's line, moved across it ((uy, −ux): anticlockwise seen from the base);
    // the ray's start stays the corner clearance inside the outline along both axes
    let (tx, ty) = (uy, -ux);
    let (a, b) = (co * tx + s * ty, -s * tx + co * ty);
    let room = |half: f64, d: f64| {
        if d.abs() > 1e-9 {
            (half - DRAG_CORNER_CLEARANCE_M).max(0.0) / d.abs()
        } else {
            f64::INFINITY
        }
    };
    let limit = room(length_m / 2.0, a).min(room(width_m / 2.0, b));
    let t = shift_m.clamp(-limit, limit);
    // where the ray from the moved point towards the base leaves the outline
    let (qx, qy) = (a * t, b * t);
    let (dx, dy) = (-(co * ux + s * uy), -(-s * ux + co * uy));
    let exit = [(length_m / 2.0, qx, dx), (width_m / 2.0, qy, dy)]
        .iter()
        .filter(|(_, _, d)| d.abs() > 1e-9)
        .map(|(half, q, d)| (half * d.signum() - q) / d)
        .fold(f64::INFINITY, f64::min);
    let reach = (exit - inset_m).max(0.0);
    out.push(DragApproach {
        yaw_rad: uy.atan2(ux),
        grasp_m: [x + tx * t - ux * reach, y + ty * t - uy * reach],
        square: false,
    });
    out
}

/// How far from a pillow's centre the line from the centre towards the robot base leaves the
/// pillow's outline, a `length_m` × `width_m` rectangle at yaw `theta_rad`; `(ux, uy)` is the
/// unit vector from the base through the centre.
pub fn base_line_exit_m(theta_rad: f64, length_m: f64, width_m: f64, ux: f64, uy: f64) -> f64 {
    let (s, c) = theta_rad.sin_cos();
    let along = (ux * c + uy * s).abs();
    let across = (-ux * s + uy * c).abs();
    [(length_m / 2.0, along), (width_m / 2.0, across)]
        .iter()
        .filter(|(_, d)| *d > 1e-9)
        .map(|(half, d)| half / d)
        .fold(f64::INFINITY, f64::min)
}

/// The point whose R_A rule checks the grasp that a drag along the line to the base makes on a
/// pillow centred at `centre_in_robot_m` (yaw `theta_rad`, `length_m` × `width_m`): that grasp
/// lies `inset_m` inside where the line leaves the outline ([`base_line_exit_m`]), on the same
/// line and approached along it, as the rule's grasp `drag_grasp_offset_m` from the point it
/// tests. The centre itself for the rule's own case (a 13 cm side facing the robot, the
/// default inset); further in along the line when the outline reaches further towards the
/// base (a short side or a corner facing the robot): such a pillow can be dragged from beyond
/// R_A. With `shift_m`, the line moved across itself as [`drag_approaches`] moves it (the
/// grasp where that line leaves the outline, still approached along the centre's line from
/// the base): moved towards a corner nearer the base, the grasp lies nearer it.
pub fn base_line_drag_test_point(
    centre_in_robot_m: [f64; 2],
    theta_rad: f64,
    length_m: f64,
    width_m: f64,
    inset_m: f64,
    drag_grasp_offset_m: f64,
    shift_m: f64,
) -> [f64; 2] {
    let [x, y] = centre_in_robot_m;
    let (ux, uy) = away_from_base(x, y);
    if shift_m == 0.0 {
        let reach = (base_line_exit_m(theta_rad, length_m, width_m, ux, uy) - inset_m).max(0.0);
        // the grasp at centre − reach·u is the rule's grasp (offset·u from it) of this point
        let shift = reach + drag_grasp_offset_m;
        return [x - ux * shift, y - uy * shift];
    }
    let along_line = drag_approaches(centre_in_robot_m, theta_rad, length_m, width_m, inset_m, shift_m)
        .into_iter()
        .rfind(|a| !a.square)
        .map_or([x, y], |a| a.grasp_m);
    [
        along_line[0] - ux * drag_grasp_offset_m,
        along_line[1] - uy * drag_grasp_offset_m,
    ]
}

/// The grasp shifts [`reaching_drag_shift_m`] tries: 1 cm steps either way, to half a 20 cm
/// pillow's length (the shift keeps the grasp 3 cm from a corner, so the largest come to the
/// same point).
pub const REACH_SHIFT_STEP_M: f64 = 0.01;
pub const REACH_SHIFT_STEPS: usize = 10;

/// Of the shifts that move the line to the base across itself, the one whose test point
/// (`test_point(shift)`, [`base_line_drag_test_point`] for a pillow) `in_reach` accepts and that
/// lies nearest the base (the smaller shift of equals), no shift beyond `max_shift_m` (what the
/// edge accepts, [`max_drag_grasp_shift_m`]); `None` where `in_reach` accepts none. For a pillow
/// beyond the reach of the drag along the line from the base: moved towards a corner nearer
/// the base, the grasp lies nearer it.
pub fn reaching_drag_shift_m(
    test_point: impl Fn(f64) -> [f64; 2],
    in_reach: impl Fn([f64; 2]) -> bool,
    max_shift_m: f64,
) -> Option<f64> {
    let radius = |[x, y]: [f64; 2]| x.hypot(y);
    (1..=REACH_SHIFT_STEPS)
        .flat_map(|k| [k as f64 * REACH_SHIFT_STEP_M, -(k as f64) * REACH_SHIFT_STEP_M])
        .filter(|t| t.abs() <= max_shift_m + 1e-12)
        .map(|t| (t, test_point(t)))
        .filter(|(_, p)| in_reach(*p))
        .fold(None, |best: Option<(f64, [f64; 2])>, (t, p)| match best {
            Some((_, q)) if radius(q) <= radius(p) + 1e-9 => best,
            _ => Some((t, p)),
        })
        .map(|(t, _)| t)
}

/// Whether a pillow centred at the robot-frame point is in R_A, checked exactly at that point.
pub fn is_accessible(
    centre_in_robot_m: [f64; 2],
    bed_top_z_m: f64,
    params: &RegionParams,
) -> Result<bool, RegionError> {
    params.validate()?;
    let mut seeds = Seeds::new(params);
    Ok(placeable_with(centre_in_robot_m, bed_top_z_m, params, &mut seeds)
        || drag_reachable_with(centre_in_robot_m, bed_top_z_m, params, &mut seeds))
}

fn validate_bed(bed: &BedGeometry) -> Result<(), RegionError> {
    for (name, value) in [("width_m", bed.width_m), ("length_m", bed.length_m)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(RegionError::InvalidBed {
                name,
                value,
                why: "must be a positive number",
            });
        }
    }
    for (name, value) in [
        ("centre_x_m", bed.centre_x_m),
        ("centre_y_m", bed.centre_y_m),
        ("yaw_rad", bed.yaw_rad),
        ("top_z_m", bed.top_z_m),
    ] {
        if !value.is_finite() {
            return Err(RegionError::InvalidBed {
                name,
                value,
                why: "must be finite",
            });
        }
    }
    Ok(())
}

/// Computes R_P and R_A over the bed at the centre of every grid cell (rules in the module
/// docs). Deterministic: cells are visited in a fixed serpentine order, each IK seeded with
/// the previous cell's solution.
pub fn compute_regions(bed: &BedGeometry, params: &RegionParams) -> Result<Regions, RegionError> {
    validate_bed(bed)?;
    params.validate()?;
    let count = |extent: f64| (extent / params.resolution_m).round().max(1.0);
    let (fx, fy) = (count(bed.width_m), count(bed.length_m));
    if fx * fy > MAX_CELLS as f64 {
        return Err(RegionError::TooManyCells(if fx * fy < usize::MAX as f64 {
            (fx * fy) as usize
        } else {
            usize::MAX
        }));
    }
    let (nx, ny) = (fx as usize, fy as usize);
    let mut placeable = RegionGrid::empty(*bed, nx, ny);
    let mut accessible = RegionGrid::empty(*bed, nx, ny);
    let mut seeds = Seeds::new(params);
    for iy in 0..ny {
        for step in 0..nx {
            let ix = if iy % 2 == 0 { step } else { nx - 1 - step };
            let centre = placeable.cell_centre_in_robot(ix, iy);
            let in_p = placeable_with(centre, bed.top_z_m, params, &mut seeds);
            let in_a = in_p || drag_reachable_with(centre, bed.top_z_m, params, &mut seeds);
            placeable.set(ix, iy, in_p);
            accessible.set(ix, iy, in_a);
        }
    }
    Ok(Regions {
        placeable,
        accessible,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::OnceLock;

    /// The brief's example bed: near edge 0.10 m, far edge 0.60 m, y ±0.375, top at z = 0.
    fn example_bed() -> BedGeometry {
        BedGeometry {
            width_m: 0.50,
            length_m: 0.75,
            centre_x_m: 0.35,
            centre_y_m: 0.0,
            yaw_rad: 0.0,
            top_z_m: 0.0,
        }
    }

    /// A coarse grid keeps debug-build tests fast; `examples/regions_report.rs` shows 1 cm.
    fn coarse_params() -> RegionParams {
        RegionParams {
            resolution_m: 0.05,
            ..RegionParams::paper_default()
        }
    }

    fn far_edge_params() -> RegionParams {
        RegionParams {
            drag_grasp_offset_m: 0.10,
            ..coarse_params()
        }
    }

    fn example_regions() -> &'static Regions {
        static REGIONS: OnceLock<Regions> = OnceLock::new();
        REGIONS.get_or_init(|| compute_regions(&example_bed(), &coarse_params()).unwrap())
    }

    fn cells_beyond(grid: &RegionGrid, radius_m: f64) -> Vec<[f64; 2]> {
        let (nx, ny) = grid.dimensions();
        let mut out = Vec::new();
        for iy in 0..ny {
            for ix in 0..nx {
                let [x, y] = grid.cell_centre_in_robot(ix, iy);
                if grid.cell(ix, iy) && x.hypot(y) > radius_m {
                    out.push([x, y]);
                }
            }
        }
        out
    }

    #[test]
    fn bed_frames_round_trip() {
        let bed = BedGeometry {
            yaw_rad: 0.4,
            ..example_bed()
        };
        let p = [0.2, -0.1];
        let back = bed.robot_from_bed(bed.bed_from_robot(p));
        assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
        assert!((bed.area_m2() - 0.375).abs() < 1e-12);
        let corners = bed.corners_in_robot();
        let grid = RegionGrid::empty(bed, 10, 15);
        for c in corners {
            assert!(grid.cell_at(c[0], c[1]).is_some(), "{c:?}");
        }
    }

    #[test]
    fn placeable_is_inside_accessible_and_near_the_robot() {
        let regions = example_regions();
        let (p, a) = (&regions.placeable, &regions.accessible);
        assert!(p.is_subset_of(a));
        // Right next to the robot's edge of the bed, in front of the base.
        assert!(p.contains(0.115, 0.0));
        assert!(is_placeable([0.115, 0.0], 0.0, &coarse_params()).unwrap());
        // Top-down reach ends well before the far side.
        assert!(cells_beyond(p, 0.45).is_empty(), "{:?}", cells_beyond(p, 0.45));
        assert!(!is_placeable([0.50, 0.0], 0.0, &coarse_params()).unwrap());
    }

    #[test]
    fn near_side_drag_extends_the_accessible_region_but_not_to_the_far_corners() {
        let regions = example_regions();
        let (p, a) = (&regions.placeable, &regions.accessible);
        assert!(a.area_m2() > p.area_m2());
        assert!(a.contains(0.48, 0.0) && !p.contains(0.48, 0.0));
        assert!(is_accessible([0.48, 0.0], 0.0, &coarse_params()).unwrap());
        assert!(cells_beyond(a, 0.60).is_empty(), "{:?}", cells_beyond(a, 0.60));
        assert!(!a.contains(0.58, 0.35) && !a.contains(0.58, -0.35));
        let bed_area = example_bed().area_m2();
        assert!(
            p.area_m2() > 0.3 * bed_area && p.area_m2() < 0.7 * bed_area,
            "R_P {}",
            p.area_m2()
        );
        assert!(a.area_m2() < bed_area, "R_A {}", a.area_m2());
    }

    #[test]
    fn far_edge_drag_adds_nothing_on_the_paper_bed() {
        let regions = compute_regions(&example_bed(), &far_edge_params()).unwrap();
        assert!(regions.placeable.is_subset_of(&regions.accessible));
        assert!(cells_beyond(&regions.accessible, 0.45).is_empty());
        assert!(!is_accessible([0.50, 0.0], 0.0, &far_edge_params()).unwrap());
    }

    #[test]
    fn points_off_the_bed_are_outside() {
        let a = &example_regions().accessible;
        assert!(!a.contains(0.05, 0.0));
        assert!(!a.contains(0.3, 0.5));
        assert!(!a.contains(f64::NAN, 0.0));
        assert!(!a.contains(f64::INFINITY, 0.0));
    }

    #[test]
    fn computation_is_deterministic() {
        let again = compute_regions(&example_bed(), &coarse_params()).unwrap();
        assert_eq!(&again, example_regions());
    }

    #[test]
    fn outlines_enclose_the_region() {
        let regions = example_regions();
        for grid in [&regions.placeable, &regions.accessible] {
            let outline = grid.outline_in_robot();
            assert!(outline.len() >= 3);
            let area = polygon_area(&outline);
            // Simplification to half a cell moves the area by at most a cell per vertex.
            let [sx, sy] = grid.cell_size_m();
            assert!(area > 0.0);
            assert!(
                (area - grid.area_m2()).abs() < outline.len() as f64 * sx * sy,
                "{area} vs {}",
                grid.area_m2()
            );
        }
    }

    fn polygon_area(ring: &[[f64; 2]]) -> f64 {
        let n = ring.len();
        (0..n)
            .map(|i| {
                let (a, b) = (ring[i], ring[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn outline_of_a_rectangle_is_its_four_corners() {
        let bed = example_bed();
        let mut grid = RegionGrid::empty(bed, 10, 10);
        for iy in 2..5 {
            for ix in 3..8 {
                grid.set(ix, iy, true);
            }
        }
        // A second, smaller component is ignored.
        grid.set(0, 9, true);
        let outline = grid.polygon_in_robot(0.0);
        assert_eq!(outline.len(), 4, "{outline:?}");
        let [sx, sy] = grid.cell_size_m();
        assert!((polygon_area(&outline) - 15.0 * sx * sy).abs() < 1e-9);
    }

    #[test]
    fn outline_handles_diagonal_touching_cells_and_empty_grids() {
        let bed = example_bed();
        let mut grid = RegionGrid::empty(bed, 4, 4);
        assert!(grid.outline_in_robot().is_empty());
        // An L of three cells, and a cell touching it only at a corner (another component).
        grid.set(0, 0, true);
        grid.set(1, 0, true);
        grid.set(0, 1, true);
        grid.set(2, 1, true);
        let outline = grid.polygon_in_robot(0.0);
        assert_eq!(outline.len(), 6, "{outline:?}");
        // A ring with a hole: the outline is the outer boundary.
        let mut ring = RegionGrid::empty(bed, 5, 5);
        for iy in 0..5 {
            for ix in 0..5 {
                ring.set(ix, iy, !(ix == 2 && iy == 2));
            }
        }
        assert_eq!(ring.polygon_in_robot(0.0).len(), 4);
    }

    #[test]
    fn bad_parameters_are_named() {
        let bed = example_bed();
        let err = compute_regions(
            &bed,
            &RegionParams {
                resolution_m: 0.0,
                ..coarse_params()
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("resolution_m"), "{err}");
        let err = compute_regions(
            &BedGeometry {
                width_m: f64::NAN,
                ..bed
            },
            &coarse_params(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("width_m"), "{err}");
        let err = compute_regions(
            &bed,
            &RegionParams {
                resolution_m: 1e-4,
                ..coarse_params()
            },
        )
        .unwrap_err();
        assert!(matches!(err, RegionError::TooManyCells(_)));
        let err = compute_regions(
            &bed,
            &RegionParams {
                tool: Tool::VacuumPump1,
                ..coarse_params()
            },
        )
        .unwrap_err();
        assert_eq!(err, RegionError::UnknownGraspPoint(Tool::VacuumPump1));
    }

    #[test]
    fn a_drag_grasp_moves_along_its_edge_and_keeps_clear_of_the_corners() {
        let (l, w, inset) = (0.20, 0.13, DRAG_EDGE_INSET_M);
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9;
        // a pillow on the x axis, its long side facing the base: one edge faces the robot
        let c = [0.45, 0.0];
        let theta = std::f64::consts::FRAC_PI_2;
        let middle = drag_approaches(c, theta, l, w, inset, 0.0);
        assert_eq!(middle.len(), 2, "{middle:?}");
        assert!(middle[0].square && !middle[1].square);
        // square to the near long side, reaching away from the base, 1.25 cm inside it
        assert!(middle[0].yaw_rad.abs() < 1e-9);
        assert!(
            close(middle[0].grasp_m, [0.45 - 0.065 + inset, 0.0]),
            "{middle:?}"
        );
        // the line from the base crosses the same side there
        assert!(close(middle[1].grasp_m, middle[0].grasp_m), "{middle:?}");
        // moved 6 cm anticlockwise (seen from above, on the side facing the base: towards -y)
        let moved = drag_approaches(c, theta, l, w, inset, 0.06);
        assert!(
            close(moved[0].grasp_m, [0.45 - 0.065 + inset, -0.06]),
            "{moved:?}"
        );
        assert!(
            close(moved[1].grasp_m, [0.45 - 0.065 + inset, -0.06]),
            "{moved:?}"
        );
        let back = drag_approaches(c, theta, l, w, inset, -0.06);
        assert!(close(back[0].grasp_m, [0.45 - 0.065 + inset, 0.06]), "{back:?}");
        // never nearer a corner than the clearance: 10 cm half-length, 7 cm at most
        let far = drag_approaches(c, theta, l, w, inset, 0.5);
        assert!(close(far[0].grasp_m, [0.45 - 0.065 + inset, -0.07]), "{far:?}");
        assert!(close(far[1].grasp_m, [0.45 - 0.065 + inset, -0.07]), "{far:?}");
    }

    #[test]
    fn the_drag_along_the_base_line_is_tested_where_its_grasp_lies() {
        let (l, w, inset, offset) = (0.20, 0.13, DRAG_EDGE_INSET_M, -0.0525);
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-9;
        // the line leaves the outline through the side it meets first
        assert!((base_line_exit_m(0.0, l, w, 1.0, 0.0) - 0.10).abs() < 1e-12);
        assert!((base_line_exit_m(PI / 2.0, l, w, 1.0, 0.0) - 0.065).abs() < 1e-12);
        let diagonal = base_line_exit_m(PI / 4.0, l, w, 1.0, 0.0);
        assert!((diagonal - 0.065 * 2f64.sqrt()).abs() < 1e-12, "{diagonal}");
        // a long side towards the robot: R_A's own case, the centre itself
        let p = base_line_drag_test_point([0.5, 0.0], PI / 2.0, l, w, inset, offset, 0.0);
        assert!(close(p, [0.5, 0.0]), "{p:?}");
        // a short side towards the robot: its grasp lies 3.5 cm further in
        let p = base_line_drag_test_point([0.5, 0.0], 0.0, l, w, inset, offset, 0.0);
        assert!(close(p, [0.465, 0.0]), "{p:?}");
        // the same off the axis, along the line from the base (a half turn is the same pillow)
        let (c, r) = ([0.3, 0.4], 0.5);
        let a = 0.4f64.atan2(0.3);
        for theta in [a, a + PI] {
            let p = base_line_drag_test_point(c, theta, l, w, inset, offset, 0.0);
            assert!(close(p, [0.3 * (r - 0.035) / r, 0.4 * (r - 0.035) / r]), "{p:?}");
        }
    }

    #[test]
    fn a_line_moved_towards_the_nearer_corner_tests_a_grasp_nearer_the_base() {
        let (l, w, inset, offset) = (0.20, 0.13, DRAG_EDGE_INSET_M, -0.0525);
        let radius = |p: [f64; 2]| p[0].hypot(p[1]);
        // by a far corner (seen on the twin, held-out seed 342), a corner towards the base
        let (c, theta) = ([0.521, -0.222], -78f64.to_radians());
        let at = |s: f64| base_line_drag_test_point(c, theta, l, w, inset, offset, s);
        let middle = at(0.0);
        // the unmoved line through drag_approaches' last resort is the same point
        let (ux, uy) = away_from_base(c[0], c[1]);
        let line = drag_approaches(c, theta, l, w, inset, 0.0).pop().unwrap();
        assert!(!line.square);
        let via_line = [line.grasp_m[0] - ux * offset, line.grasp_m[1] - uy * offset];
        assert!(
            (via_line[0] - middle[0]).hypot(via_line[1] - middle[1]) < 1e-9,
            "{via_line:?} {middle:?}"
        );
        // one way nearer the base, the other further
        assert!(
            radius(at(-0.04)) < radius(middle) - 0.01,
            "{:?} {middle:?}",
            at(-0.04)
        );
        assert!(radius(at(0.04)) > radius(middle), "{:?} {middle:?}", at(0.04));
        // the shift chosen: within a reach that refuses the middle, the nearest the base
        let within = |p: [f64; 2]| radius(p) <= radius(middle) - 0.01;
        let t = reaching_drag_shift_m(at, within, max_drag_grasp_shift_m(l, w)).unwrap();
        // none beyond what the edge accepts
        assert_eq!(reaching_drag_shift_m(at, within, 0.005), None);
        assert!(t < 0.0, "{t}");
        for k in 1..=REACH_SHIFT_STEPS {
            for s in [k as f64 * REACH_SHIFT_STEP_M, -(k as f64) * REACH_SHIFT_STEP_M] {
                let p = at(s);
                assert!(
                    !within(p) || radius(p) >= radius(at(t)) - 1e-9,
                    "{s}: {p:?} nearer than {t}"
                );
            }
        }
        assert_eq!(
            reaching_drag_shift_m(at, |_| false, max_drag_grasp_shift_m(l, w)),
            None
        );
    }
}
