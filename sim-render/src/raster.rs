//! Visibility: meshes → clipped, projected screen triangles → a z-buffer of `1/z` and the index
//! of the face seen at each pixel.
//!
//! Pure computation on the caller's buffers, no I/O. The design choices that make the output
//! exact enough to test against analytic geometry:
//!
//! - **Perspective-correct depth.** For a planar triangle, `1/z` is exactly affine in pixel
//!   coordinates; its coefficients come straight from the 3D plane (not from the projected
//!   vertices). Each span starts from an `f64` evaluation and each pixel adds one `f32` product
//!   to it, without accumulating increments: about 1e-7 relative error (0.1 µm at 0.8 m).
//! - **Clipping, not dropping.** Triangles are clipped in camera space against the near plane
//!   ([`NEAR_CLIP_M`]) and a guard band around the image (one image size on each side), so a bed
//!   reaching under the camera still draws, and projected coordinates stay small.
//!   Intersections are computed from the inside endpoint, so an edge shared by two triangles is
//!   cut at bit-identical points.
//! - **Watertight coverage.** Vertices are snapped to 1/256 px; edge functions are exact `i64`
//!   arithmetic with a top-left tie rule, so a pixel centre on an edge shared by two triangles
//!   belongs to exactly one of them. Each row's covered span is solved from the three edge
//!   functions directly (no per-pixel inside tests), stepping exact quotients from row to row.
//! - **Bands.** The image is cut into bands of [`BAND_ROWS`] rows; triangles are binned by band so
//!   bands can be rasterised independently (and in parallel) with identical results.

use nalgebra::{Matrix3, Vector3};

use crate::camera::{CameraModel, Intrinsics, MAX_IMAGE_SIDE_PX};
use crate::mesh::Mesh;
use crate::shading::{Lighting, PreparedMaterial, luminance, srgb_index, srgb_table};

/// The near clipping plane, in metres along the optical axis. Geometry nearer than this is cut
/// away; the sensor model's minimum range (about 0.3 m) removes the depth of anything nearer
/// than that anyway, but the colour image still shows it, as a real camera would.
pub const NEAR_CLIP_M: f64 = 0.005;

/// Rows per band: the unit of binning and of parallel work.
pub(crate) const BAND_ROWS: usize = 16;

const SUBPIXEL_BITS: u32 = 8;
const SUBPIXEL_SCALE: f64 = (1u32 << SUBPIXEL_BITS) as f64;
/// Projected coordinates beyond this many pixels are rejected (clipping keeps them within about
/// 3 image sides, so only pathological intrinsics get here); keeps the edge functions far from
/// `i64` overflow.
const MAX_COORD_PX: f64 = 4.0 * MAX_IMAGE_SIDE_PX as f64;

/// What the resolve pass needs to know about the surface seen at a pixel. Shading is flat, so
/// both colours of the material's pattern are lit and sRGB-encoded once per face.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Face {
    /// The pattern's two colours as seen (albedo × Lambert-plus-ambient × tint), sRGB in 0..255
    /// units, unrounded.
    pub colour_srgb: [[f32; 3]; 2],
    /// Albedo luminance of the two colours, for the sensor's dark-surface dropout.
    pub luminance: [f32; 2],
    /// Index into [`Geometry::materials`] (the mesh's index), for the pattern.
    pub material: u32,
    pub object_id: u16,
    /// The material has no pattern: colour 0 everywhere.
    pub uniform: bool,
}

/// One edge function `E(p) = dx · (p.y - ay) - dy · (p.x - ax)` in subpixel units; a pixel
/// centre is covered when `E - bias ≥ 0` for all three edges.
#[derive(Clone, Copy, Debug)]
struct Edge {
    ax: i64,
    ay: i64,
    dx: i64,
    dy: i64,
    /// 0 for edges that own the pixel centres lying exactly on them (the top-left rule), else 1.
    bias: i64,
}

/// A projected triangle ready to rasterise.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScreenTriangle {
    edges: [Edge; 3],
    row_min: u32,
    row_max: u32,
    col_min: u32,
    col_max: u32,
    /// `1/z = w_du · u + w_dv · v + w_0` at pixel `(u, v)`, z in metres.
    w_du: f64,
    w_dv: f64,
    w_0: f64,
    /// The range of `1/z` over the triangle, to clamp the tiny extrapolation that vertex
    /// snapping allows at its edges.
    w_lo: f32,
    w_hi: f32,
    face: u32,
}

/// A camera-space point projected to the image.
#[derive(Clone, Copy, Debug)]
struct ScreenVertex {
    x: i64,
    y: i64,
    inverse_depth: f64,
}

/// A clipping half-space `normal · p + offset ≥ 0` in camera coordinates.
#[derive(Clone, Copy, Debug)]
struct ClipPlane {
    normal: Vector3<f64>,
    offset: f64,
}

impl ClipPlane {
    fn distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) + self.offset
    }
}

/// A convex polygon with room for a triangle clipped by five planes (each adds at most one
/// vertex).
#[derive(Clone, Copy, Debug)]
struct Polygon {
    points: [Vector3<f64>; 8],
    len: usize,
}

impl Polygon {
    fn triangle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> Self {
        let mut polygon = Self {
            points: [Vector3::zeros(); 8],
            len: 0,
        };
        for p in [a, b, c] {
            polygon.push(p);
        }
        polygon
    }

    fn push(&mut self, p: Vector3<f64>) {
        if let Some(slot) = self.points.get_mut(self.len) {
            *slot = p;
            self.len += 1;
        }
    }

    fn points(&self) -> &[Vector3<f64>] {
        self.points.get(..self.len).unwrap_or(&[])
    }

    /// Sutherland-Hodgman against one plane.
    fn clipped(&self, plane: &ClipPlane) -> Self {
        let mut out = Self {
            points: [Vector3::zeros(); 8],
            len: 0,
        };
        let points = self.points();
        for (i, current) in points.iter().enumerate() {
            let next = &points[(i + 1) % points.len()];
            let (d_current, d_next) = (plane.distance(current), plane.distance(next));
            if d_current >= 0.0 {
                out.push(*current);
                if d_next < 0.0 {
                    out.push(intersect(current, d_current, next, d_next));
                }
            } else if d_next >= 0.0 {
                out.push(intersect(next, d_next, current, d_current));
            }
        }
        out
    }
}

/// The point where the segment from `inside` to `outside` crosses the plane. Always computed
/// from the inside endpoint, so both triangles sharing an edge get the same bits.
fn intersect(inside: &Vector3<f64>, d_inside: f64, outside: &Vector3<f64>, d_outside: f64) -> Vector3<f64> {
    let t = d_inside / (d_inside - d_outside);
    inside + (outside - inside) * t
}

/// Clips a camera-space triangle to the near plane and the guard band.
fn clip_triangle(triangle: [Vector3<f64>; 3], planes: &[ClipPlane; 5]) -> Polygon {
    let mut polygon = Polygon::triangle(triangle[0], triangle[1], triangle[2]);
    for plane in planes {
        let points = polygon.points();
        let inside = points.iter().filter(|p| plane.distance(p) >= 0.0).count();
        if inside == points.len() {
            continue;
        }
        if inside == 0 {
            polygon.len = 0;
            break;
        }
        polygon = polygon.clipped(plane);
    }
    polygon
}

/// Near plane, then the guard band `u ∈ [-g, W - 1 + g]`, `v ∈ [-g, H - 1 + g]`, `g = max(W, H)`.
fn clip_planes(k: &Intrinsics) -> [ClipPlane; 5] {
    let guard_px = f64::from(k.width_px.max(k.height_px));
    let right_px = f64::from(k.width_px) - 1.0 + guard_px;
    let bottom_px = f64::from(k.height_px) - 1.0 + guard_px;
    [
        ClipPlane {
            normal: Vector3::new(0.0, 0.0, 1.0),
            offset: -NEAR_CLIP_M,
        },
        ClipPlane {
            normal: Vector3::new(k.fx_px, 0.0, k.cx_px + guard_px),
            offset: 0.0,
        },
        ClipPlane {
            normal: Vector3::new(-k.fx_px, 0.0, right_px - k.cx_px),
            offset: 0.0,
        },
        ClipPlane {
            normal: Vector3::new(0.0, k.fy_px, k.cy_px + guard_px),
            offset: 0.0,
        },
        ClipPlane {
            normal: Vector3::new(0.0, -k.fy_px, bottom_px - k.cy_px),
            offset: 0.0,
        },
    ]
}

fn project(p: &Vector3<f64>, k: &Intrinsics) -> Option<ScreenVertex> {
    let u_px = k.fx_px * p.x / p.z + k.cx_px;
    let v_px = k.fy_px * p.y / p.z + k.cy_px;
    let inverse_depth = 1.0 / p.z;
    let in_range = u_px.abs() <= MAX_COORD_PX && v_px.abs() <= MAX_COORD_PX;
    if !(in_range && inverse_depth.is_finite() && inverse_depth > 0.0) {
        return None;
    }
    Some(ScreenVertex {
        x: (u_px * SUBPIXEL_SCALE).round() as i64,
        y: (v_px * SUBPIXEL_SCALE).round() as i64,
        inverse_depth,
    })
}

/// `ceil(a / 2^SUBPIXEL_BITS)` and `floor(..)` for pixel bounds of subpixel coordinates.
fn ceil_to_px(a: i64) -> i64 {
    -((-a) >> SUBPIXEL_BITS)
}
fn floor_to_px(a: i64) -> i64 {
    a >> SUBPIXEL_BITS
}

/// The plane of a triangle, as the affine function `1/z(u, v)` on the image.
#[derive(Clone, Copy, Debug)]
struct DepthPlane {
    w_du: f64,
    w_dv: f64,
    w_0: f64,
}

impl ScreenTriangle {
    /// Sets up a triangle, or `None` when it has no area or covers no pixel centre's bounding box.
    fn new(
        mut v: [ScreenVertex; 3],
        plane: DepthPlane,
        face: u32,
        width_px: u32,
        height_px: u32,
    ) -> Option<Self> {
        let area2 = (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[1].y - v[0].y) * (v[2].x - v[0].x);
        if area2 == 0 {
            return None;
        }
        if area2 < 0 {
            v.swap(1, 2);
        }
        let (min_x, max_x) = (v[0].x.min(v[1].x).min(v[2].x), v[0].x.max(v[1].x).max(v[2].x));
        let (min_y, max_y) = (v[0].y.min(v[1].y).min(v[2].y), v[0].y.max(v[1].y).max(v[2].y));
        let col_min = ceil_to_px(min_x).max(0);
        let col_max = floor_to_px(max_x).min(i64::from(width_px) - 1);
        let row_min = ceil_to_px(min_y).max(0);
        let row_max = floor_to_px(max_y).min(i64::from(height_px) - 1);
        if col_min > col_max || row_min > row_max {
            return None;
        }
        let edge = |a: ScreenVertex, b: ScreenVertex| {
            let (dx, dy) = (b.x - a.x, b.y - a.y);
            // Opposite directions of a shared edge fall on opposite sides of this rule.
            let owns_boundary = dy < 0 || (dy == 0 && dx > 0);
            Edge {
                ax: a.x,
                ay: a.y,
                dx,
                dy,
                bias: i64::from(!owns_boundary),
            }
        };
        let inverse_depths = v.map(|p| p.inverse_depth);
        let w_lo = inverse_depths[0].min(inverse_depths[1]).min(inverse_depths[2]);
        let w_hi = inverse_depths[0].max(inverse_depths[1]).max(inverse_depths[2]);
        Some(Self {
            edges: [edge(v[0], v[1]), edge(v[1], v[2]), edge(v[2], v[0])],
            // In range: clamped to the image above.
            row_min: row_min as u32,
            row_max: row_max as u32,
            col_min: col_min as u32,
            col_max: col_max as u32,
            w_du: plane.w_du,
            w_dv: plane.w_dv,
            w_0: plane.w_0,
            w_lo: w_lo as f32,
            w_hi: w_hi as f32,
            face,
        })
    }

    /// Depth-tests and writes this triangle's pixels within a band whose buffers start at image
    /// row `row0`.
    fn rasterize(&self, row0: usize, width: usize, inverse_depth: &mut [f32], face_of_pixel: &mut [u32]) {
        let rows = inverse_depth.len() / width.max(1);
        let first = (self.row_min as usize).max(row0);
        let last = (self.row_max as usize).min((row0 + rows).saturating_sub(1));
        if first > last {
            return;
        }
        let first_y = (first as i64) << SUBPIXEL_BITS;
        let mut walkers = self.edges.map(|e| EdgeWalker::new(&e, first_y));
        let (w_du, face_index) = (self.w_du as f32, self.face);
        for row in first..=last {
            let (mut lo, mut hi) = (i64::from(self.col_min), i64::from(self.col_max));
            for walker in &mut walkers {
                walker.clip(&mut lo, &mut hi);
                walker.next_row();
            }
            if lo > hi {
                continue;
            }
            let (lo, hi) = (lo as usize, hi as usize);
            let start = (row - row0) * width;
            let (Some(depths), Some(faces)) = (
                inverse_depth.get_mut(start + lo..=start + hi),
                face_of_pixel.get_mut(start + lo..=start + hi),
            ) else {
                continue;
            };
            // The span's first pixel in f64, then one f32 multiply-add per pixel from there (no
            // accumulated increments): about 1e-7 relative error in 1/z.
            let w_start = (self.w_du * lo as f64 + self.w_dv * row as f64 + self.w_0) as f32;
            for (i, (depth, face)) in depths.iter_mut().zip(faces.iter_mut()).enumerate() {
                let w = (w_start + w_du * i as f32).max(self.w_lo).min(self.w_hi);
                // Branch-free select, so the loop vectorises.
                let closer = w > *depth;
                *depth = if closer { w } else { *depth };
                *face = if closer { face_index } else { *face };
            }
        }
    }
}

/// Follows one edge down the rows of a triangle and yields the column bound it imposes, exactly
/// and without a division per row: the bound is `floor(k / m)` for an edge function value `k`
/// that grows by a constant per row, so quotient and remainder are stepped incrementally.
#[derive(Clone, Copy, Debug)]
enum EdgeWalker {
    /// A horizontal edge: the whole row is inside when `k ≥ 0`.
    Horizontal { k: i64, k_step: i64 },
    /// `column ≤ quotient` (edge going down, `dy > 0`) or `column ≥ -quotient` (`dy < 0`).
    Slanted {
        upper: bool,
        quotient: i64,
        remainder: i64,
        divisor: i64,
        quotient_step: i64,
        remainder_step: i64,
    },
}

impl EdgeWalker {
    fn new(e: &Edge, first_y: i64) -> Self {
        // E(column) - bias = k - dy · 256 · column, must be ≥ 0.
        let k = e.dx * (first_y - e.ay) + e.dy * e.ax - e.bias;
        let k_step = e.dx << SUBPIXEL_BITS;
        if e.dy == 0 {
            return Self::Horizontal { k, k_step };
        }
        let divisor = e.dy.abs() << SUBPIXEL_BITS;
        Self::Slanted {
            upper: e.dy > 0,
            quotient: k.div_euclid(divisor),
            remainder: k.rem_euclid(divisor),
            divisor,
            quotient_step: k_step.div_euclid(divisor),
            remainder_step: k_step.rem_euclid(divisor),
        }
    }

    #[inline]
    fn clip(&self, lo: &mut i64, hi: &mut i64) {
        match *self {
            Self::Horizontal { k, .. } => {
                if k < 0 {
                    *hi = -1;
                }
            }
            Self::Slanted {
                upper: true,
                quotient,
                ..
            } => *hi = (*hi).min(quotient),
            Self::Slanted {
                upper: false,
                quotient,
                ..
            } => *lo = (*lo).max(-quotient),
        }
    }

    #[inline]
    fn next_row(&mut self) {
        match self {
            Self::Horizontal { k, k_step } => *k += *k_step,
            Self::Slanted {
                quotient,
                remainder,
                divisor,
                quotient_step,
                remainder_step,
                ..
            } => {
                *quotient += *quotient_step;
                *remainder += *remainder_step;
                if *remainder >= *divisor {
                    *remainder -= *divisor;
                    *quotient += 1;
                }
            }
        }
    }
}

/// Everything prepared from the scene for one frame. Kept between frames to reuse allocations.
#[derive(Debug, Default)]
pub(crate) struct Geometry {
    pub triangles: Vec<ScreenTriangle>,
    pub faces: Vec<Face>,
    pub materials: Vec<PreparedMaterial>,
    /// Triangles overlapping band `b` are `band_items[band_start[b]..band_start[b + 1]]`.
    band_start: Vec<usize>,
    band_items: Vec<u32>,
    vertices_in_camera: Vec<Vector3<f64>>,
}

impl Geometry {
    /// Transforms, culls, clips, projects and bins every triangle of `meshes`. The camera must
    /// have been validated.
    pub(crate) fn build(&mut self, meshes: &[Mesh], camera: &CameraModel, lighting: &Lighting) {
        self.triangles.clear();
        self.faces.clear();
        self.materials.clear();
        let k = &camera.intrinsics;
        let camera_from_robot = camera.robot_from_camera.inverse();
        let rotation_camera_robot: Matrix3<f64> =
            camera_from_robot.rotation.to_rotation_matrix().into_inner();
        let translation_camera_robot = camera_from_robot.translation.vector;
        let rotation_robot_camera: Matrix3<f64> = camera
            .robot_from_camera
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let light = lighting.unit_direction();
        let planes = clip_planes(k);

        let srgb = srgb_table();
        'meshes: for (mesh_index, mesh) in meshes.iter().enumerate() {
            let Ok(material) = u32::try_from(mesh_index) else {
                break;
            };
            let prepared = PreparedMaterial::new(&mesh.material);
            self.materials.push(prepared);
            self.vertices_in_camera.clear();
            self.vertices_in_camera
                .extend(mesh.vertices_in_robot.iter().map(|v| {
                    rotation_camera_robot * Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
                        + translation_camera_robot
                }));
            for indices in &mesh.triangles {
                let vertex = |i: u32| self.vertices_in_camera.get(i as usize).copied();
                let (Some(p0), Some(p1), Some(p2)) =
                    (vertex(indices[0]), vertex(indices[1]), vertex(indices[2]))
                else {
                    continue;
                };
                let mut normal = (p1 - p0).cross(&(p2 - p0));
                let mut plane_offset = normal.dot(&p0);
                // The camera is at the origin: `normal · p0 < 0` means the normal faces it.
                let (faces_camera, faces_away) = (plane_offset < 0.0, plane_offset > 0.0);
                if !faces_camera {
                    if !faces_away || mesh.cull_back_faces {
                        // Edge-on, non-finite, or a culled back face.
                        continue;
                    }
                    normal = -normal;
                    plane_offset = -plane_offset;
                }
                let normal_norm = normal.norm();
                if !(normal_norm.is_finite() && -plane_offset > 1e-12 * normal_norm * p0.norm()) {
                    continue;
                }
                let polygon = clip_triangle([p0, p1, p2], &planes);
                let Ok(face) = u32::try_from(self.faces.len()) else {
                    // Over 4 billion visible faces: draw what fits.
                    break 'meshes;
                };
                // Plane n · p = d with p = z (x', y', 1), x' = (u - cx) / fx, y' = (v - cy) / fy.
                let d = plane_offset;
                let plane = DepthPlane {
                    w_du: normal.x / (k.fx_px * d),
                    w_dv: normal.y / (k.fy_px * d),
                    w_0: (normal.z - normal.x * k.cx_px / k.fx_px - normal.y * k.cy_px / k.fy_px) / d,
                };
                let mut projected = [ScreenVertex {
                    x: 0,
                    y: 0,
                    inverse_depth: 0.0,
                }; 8];
                let mut all_projected = true;
                for (slot, p) in projected.iter_mut().zip(polygon.points()) {
                    match project(p, k) {
                        Some(vertex) => *slot = vertex,
                        None => all_projected = false,
                    }
                }
                let projected = projected.get(..polygon.len).unwrap_or(&[]);
                if !all_projected {
                    continue;
                }
                let mut emitted = false;
                for i in 1..projected.len().saturating_sub(1) {
                    let fan = [projected[0], projected[i], projected[i + 1]];
                    if let Some(t) = ScreenTriangle::new(fan, plane, face, k.width_px, k.height_px) {
                        self.triangles.push(t);
                        emitted = true;
                    }
                }
                if emitted {
                    let n = rotation_robot_camera * (normal / normal_norm);
                    let shade = lighting.shade_rgb([n.x, n.y, n.z], light);
                    let albedos = prepared.colours();
                    self.faces.push(Face {
                        colour_srgb: albedos
                            .map(|albedo| [0, 1, 2].map(|c| srgb[srgb_index(albedo[c] * shade[c])])),
                        luminance: albedos.map(luminance),
                        material,
                        object_id: mesh.object_id,
                        uniform: prepared.is_uniform(),
                    });
                }
            }
        }
        self.bin(k.height_px as usize);
    }

    /// Counting sort of triangles into row bands.
    fn bin(&mut self, height_px: usize) {
        let bands = height_px.div_ceil(BAND_ROWS);
        self.band_start.clear();
        self.band_start.resize(bands + 1, 0);
        let band_range =
            |t: &ScreenTriangle| (t.row_min as usize / BAND_ROWS)..=(t.row_max as usize / BAND_ROWS);
        for t in &self.triangles {
            for band in band_range(t) {
                if let Some(count) = self.band_start.get_mut(band + 1) {
                    *count += 1;
                }
            }
        }
        for band in 0..bands {
            self.band_start[band + 1] += self.band_start[band];
        }
        self.band_items.clear();
        self.band_items
            .resize(self.band_start.last().copied().unwrap_or(0), 0);
        let mut cursor: Vec<usize> = self.band_start.clone();
        for (index, t) in self.triangles.iter().enumerate() {
            for band in band_range(t) {
                if let (Some(slot), Some(item)) = (cursor.get_mut(band), u32::try_from(index).ok()) {
                    if let Some(entry) = self.band_items.get_mut(*slot) {
                        *entry = item;
                    }
                    *slot += 1;
                }
            }
        }
    }

    /// Clears a band's buffers (which start at image row `band * BAND_ROWS`) and rasterises
    /// every triangle overlapping it, in scene order.
    pub(crate) fn rasterize_band(
        &self,
        band: usize,
        width: usize,
        inverse_depth: &mut [f32],
        face_of_pixel: &mut [u32],
    ) {
        inverse_depth.fill(0.0);
        let (Some(&start), Some(&end)) = (self.band_start.get(band), self.band_start.get(band + 1)) else {
            return;
        };
        for &index in self.band_items.get(start..end).unwrap_or(&[]) {
            if let Some(t) = self.triangles.get(index as usize) {
                t.rasterize(band * BAND_ROWS, width, inverse_depth, face_of_pixel);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics() -> Intrinsics {
        Intrinsics {
            width_px: 64,
            height_px: 48,
            fx_px: 50.0,
            fy_px: 50.0,
            cx_px: 31.5,
            cy_px: 23.5,
        }
    }

    #[test]
    fn near_plane_clipping_keeps_the_part_in_front() {
        let planes = clip_planes(&intrinsics());
        // A triangle on the plane y = 0.1 reaching from behind the camera to 2 m ahead.
        let polygon = clip_triangle(
            [
                Vector3::new(-0.5, 0.1, -1.0),
                Vector3::new(0.5, 0.1, -1.0),
                Vector3::new(0.0, 0.1, 2.0),
            ],
            &planes,
        );
        assert!(polygon.len >= 3);
        for p in polygon.points() {
            assert!(p.z >= NEAR_CLIP_M - 1e-12, "{p:?}");
            assert!((p.y - 0.1).abs() < 1e-12);
        }
        assert!(polygon.points().iter().any(|p| (p.z - 2.0).abs() < 1e-12));
        let behind = clip_triangle(
            [
                Vector3::new(0.0, 0.0, -1.0),
                Vector3::new(1.0, 0.0, -1.0),
                Vector3::new(0.0, 1.0, -2.0),
            ],
            &planes,
        );
        assert_eq!(behind.len, 0);
    }

    #[test]
    fn shared_edges_cover_each_pixel_once() {
        // A quad split along its diagonal, plus a fan around an interior vertex: every pixel
        // centre inside is written exactly once per covering surface.
        let k = intrinsics();
        let plane = DepthPlane {
            w_du: 0.0,
            w_dv: 0.0,
            w_0: 1.0,
        };
        let vertex = |x: f64, y: f64| ScreenVertex {
            x: (x * SUBPIXEL_SCALE) as i64,
            y: (y * SUBPIXEL_SCALE) as i64,
            inverse_depth: 1.0,
        };
        // Vertices on exact pixel centres and edges through many pixel centres.
        let (a, b, c, d, m) = (
            vertex(2.0, 2.0),
            vertex(40.0, 2.0),
            vertex(40.0, 30.0),
            vertex(2.0, 30.0),
            vertex(21.0, 16.0),
        );
        let triangles: Vec<ScreenTriangle> =
            [[a, b, m], [b, c, m], [c, d, m], [d, a, m], [a, b, c], [a, c, d]]
                .into_iter()
                .enumerate()
                .filter_map(|(i, v)| ScreenTriangle::new(v, plane, i as u32, k.width_px, k.height_px))
                .collect();
        let width = k.width_px as usize;
        let count = |tris: &[ScreenTriangle]| {
            let mut hits = vec![0u32; width * k.height_px as usize];
            for t in tris {
                let mut depth = vec![0.0f32; hits.len()];
                let mut face = vec![0u32; hits.len()];
                t.rasterize(0, width, &mut depth, &mut face);
                for (h, w) in hits.iter_mut().zip(&depth) {
                    *h += u32::from(*w > 0.0);
                }
            }
            hits
        };
        for set in [&triangles[..4], &triangles[4..]] {
            let hits = count(set);
            let mut inside = 0;
            for row in 0..k.height_px as usize {
                for col in 0..width {
                    let h = hits[row * width + col];
                    assert!(h <= 1, "pixel ({col}, {row}) covered {h} times");
                    // The quad's closed area is [2, 40] × [2, 30]; its own outer edges follow
                    // the tie rule, so only the strict interior must be covered.
                    if (3..40).contains(&col) && (3..30).contains(&row) {
                        assert_eq!(h, 1, "hole at ({col}, {row})");
                        inside += 1;
                    }
                }
            }
            assert_eq!(inside, 37 * 27);
        }
    }
}
