//! What the renderer draws: triangle meshes in the robot frame with a material and an object id,
//! and builders for the shapes the twin needs (boxes, rounded boxes, cylinders, pillows).
//!
//! Pure data and geometry, no I/O. Builders wind every triangle counter-clockwise seen from
//! outside (`(b - a) × (c - a)` points out of the solid), which lets the renderer cull faces
//! pointing away from the camera on closed meshes ([`Mesh::cull_back_faces`]).

use nalgebra::{Isometry3, Point3, Vector3};

/// How a surface's colour varies. Patterns are evaluated at the surface point's robot-frame
/// `(x, y)`, i.e. projected straight down onto the x-y plane: right for things lying on the bed
/// (a calibration checkerboard, a striped blanket); vertical faces show the pattern smeared along
/// z. Degenerate parameters (a period or square ≤ 0 or not finite) render as [`Pattern::Solid`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pattern {
    /// The albedo everywhere.
    Solid,
    /// Parallel bands: half a period of the albedo, then half a period of `color2_rgb`.
    Stripes {
        /// The second band colour, linear 0..1.
        color2_rgb: [f32; 3],
        /// One full cycle (both bands), in metres, measured along `direction`.
        period_m: f32,
        /// The direction across the bands, in the robot x-y plane (any length; zero means +x).
        direction: [f32; 2],
        /// A robot-frame (x, y) point where an albedo band begins.
        origin_m: [f32; 2],
    },
    /// A checkerboard of squares alternating between the albedo and `color2_rgb`.
    Checker {
        /// The second square colour, linear 0..1.
        color2_rgb: [f32; 3],
        /// Side of one square, in metres.
        square_m: f32,
        /// Direction of the board's first axis in the robot x-y plane (any length; zero means +x);
        /// the second axis is its counter-clockwise perpendicular.
        x_axis: [f32; 2],
        /// A robot-frame (x, y) corner of the grid; the square just beyond it along both axes has
        /// the albedo.
        origin_m: [f32; 2],
    },
}

/// Cloth shading: a pillowcase is never the flat plane its cells are drawn as. Its wrinkles,
/// seams and puffed shape turn the surface toward and away from the light by a few degrees
/// over a few centimetres, so a plain fabric photographs as a mottle of lighter and darker
/// patches. The renderer multiplies the seen (encoded) colour by `1 + amplitude · n(p)`, where
/// `n` is two octaves of smooth value noise in [-1, 1] of the point `p` in the fabric's own
/// x-y frame (so the mottle moves and turns with the pillow), coarsest wavelength
/// `wavelength_m`. Degenerate parameters (a wavelength ≤ 0, an amplitude not in 0..=1, not
/// finite) render without it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fabric {
    /// The largest brightness change, as a fraction of the colour (0..=1).
    pub amplitude: f32,
    /// Wavelength of the coarse octave, metres; the fine octave's is 0.43 of it.
    pub wavelength_m: f32,
    /// The fabric frame's origin in the robot x-y plane.
    pub origin_m: [f32; 2],
    /// Direction of the fabric frame's first axis in the robot x-y plane (any length; zero
    /// means +x).
    pub x_axis: [f32; 2],
    /// Chooses the mottle: two fabrics with different seeds wrinkle differently.
    pub seed: u32,
}

/// Surface appearance: a diffuse (Lambertian) albedo, an optional pattern and optional cloth
/// shading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Diffuse reflectance per channel, *linear* 0..1 (not sRGB; see [`Material::from_srgb8`]).
    pub albedo_rgb: [f32; 3],
    pub pattern: Pattern,
    pub fabric: Option<Fabric>,
}

impl Material {
    /// A uniform material with a linear albedo.
    pub fn solid(albedo_rgb: [f32; 3]) -> Self {
        Self {
            albedo_rgb,
            pattern: Pattern::Solid,
            fabric: None,
        }
    }

    /// A uniform material that renders (fully lit, white light) close to the given sRGB colour.
    pub fn from_srgb8(srgb: [u8; 3]) -> Self {
        Self::solid(srgb.map(crate::shading::srgb8_to_linear))
    }

    /// This material with a pattern.
    pub fn with_pattern(self, pattern: Pattern) -> Self {
        Self { pattern, ..self }
    }

    /// This material with cloth shading.
    pub fn with_fabric(self, fabric: Fabric) -> Self {
        Self {
            fabric: Some(fabric),
            ..self
        }
    }
}

/// A triangle mesh in the robot frame.
///
/// Triangles with an out-of-range index, a non-finite vertex or zero area are skipped when
/// rendering; they never cause a panic.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    pub vertices_in_robot: Vec<[f32; 3]>,
    /// Vertex indices. For meshes with `cull_back_faces`, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
    pub material: Material,
    /// Written to the object-id buffer where this mesh is visible. Use a non-zero id: 0 is the
    /// background.
    pub object_id: u16,
    /// When true, triangles whose outward normal points away from the camera are skipped. Only
    /// correct for closed meshes with outward winding (everything the builders make); set false
    /// for open surfaces or meshes of unknown winding, which are then drawn two-sided.
    pub cull_back_faces: bool,
}

/// Facets per 45° of a rounded edge in [`Mesh::pillow`].
const PILLOW_ROUNDING_SEGMENTS: u32 = 2;

impl Mesh {
    /// An empty mesh (draws nothing) with the given material and id, to be filled by hand.
    pub fn empty(material: Material, object_id: u16) -> Self {
        Self {
            vertices_in_robot: Vec::new(),
            triangles: Vec::new(),
            material,
            object_id,
            cull_back_faces: true,
        }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// A box with sharp edges (12 triangles), centred at `robot_from_box`'s origin, axes along its
    /// rotation, half extents in metres along those axes.
    pub fn oriented_box(
        robot_from_box: &Isometry3<f64>,
        half_extents_m: Vector3<f64>,
        material: Material,
        object_id: u16,
    ) -> Self {
        Self::rounded_box(robot_from_box, half_extents_m, 0.0, 1, material, object_id)
    }

    /// A box whose edges and corners are rounded with radius `rounding_m` (clamped to the smallest
    /// half extent), each quarter-circle of an edge drawn with `2 * rounding_segments` flat facets
    /// (`rounding_segments` is clamped to 1..=8). Triangles: `12 * (2 * rounding_segments + 1)²`,
    /// or 12 when `rounding_m` is 0.
    pub fn rounded_box(
        robot_from_box: &Isometry3<f64>,
        half_extents_m: Vector3<f64>,
        rounding_m: f64,
        rounding_segments: u32,
        material: Material,
        object_id: u16,
    ) -> Self {
        let mut mesh = Self::empty(material, object_id);
        mesh.push_rounded_box(robot_from_box, half_extents_m, rounding_m, rounding_segments);
        mesh
    }

    /// A pillow made of rigid cells, as the twin simulates it: one rounded box per cell
    /// (`robot_from_cell`, half extents in metres), all sharing one material and id. Neighbouring
    /// cells should touch or overlap slightly; the rounding (a few millimetres to a centimetre)
    /// gives the soft look at the outer edges. Cells are not blended into one surface: where the
    /// simulation opens a gap between cells, the gap is visible.
    pub fn pillow(
        cells: &[(Isometry3<f64>, Vector3<f64>)],
        rounding_m: f64,
        material: Material,
        object_id: u16,
    ) -> Self {
        let mut mesh = Self::empty(material, object_id);
        for (robot_from_cell, half_extents_m) in cells {
            mesh.push_rounded_box(
                robot_from_cell,
                *half_extents_m,
                rounding_m,
                PILLOW_ROUNDING_SEGMENTS,
            );
        }
        mesh
    }

    /// A closed cylinder (side and both caps) from `a_in_robot` to `b_in_robot` with the given
    /// radius, its circle drawn with `segments` sides (clamped to 3..=256). Degenerate input
    /// (`a == b`, non-finite values) gives an empty mesh.
    pub fn cylinder(
        a_in_robot: Point3<f64>,
        b_in_robot: Point3<f64>,
        radius_m: f64,
        segments: u32,
        material: Material,
        object_id: u16,
    ) -> Self {
        let mut mesh = Self::empty(material, object_id);
        let axis = b_in_robot - a_in_robot;
        let length_m = axis.norm();
        if !(length_m > 0.0 && length_m.is_finite() && radius_m.is_finite() && radius_m > 0.0) {
            return mesh;
        }
        let w = axis / length_m;
        let helper = if w.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let u = w.cross(&helper).normalize();
        let v = w.cross(&u);
        let segments = segments.clamp(3, 256);
        let ring = |centre: &Point3<f64>, i: u32| {
            let angle_rad = std::f64::consts::TAU * f64::from(i) / f64::from(segments);
            centre + (u * angle_rad.cos() + v * angle_rad.sin()) * radius_m
        };
        // Layout: ring at a (segments), ring at b (segments), centre a, centre b.
        for centre in [&a_in_robot, &b_in_robot] {
            for i in 0..segments {
                mesh.vertices_in_robot.push(to_f32(&ring(centre, i)));
            }
        }
        mesh.vertices_in_robot.push(to_f32(&a_in_robot));
        mesh.vertices_in_robot.push(to_f32(&b_in_robot));
        let centre_a = 2 * segments;
        let centre_b = centre_a + 1;
        for i in 0..segments {
            let next = (i + 1) % segments;
            let (a_i, a_next, b_i, b_next) = (i, next, segments + i, segments + next);
            mesh.triangles.push([a_i, a_next, b_next]);
            mesh.triangles.push([a_i, b_next, b_i]);
            mesh.triangles.push([centre_b, b_i, b_next]);
            mesh.triangles.push([centre_a, a_next, a_i]);
        }
        mesh
    }

    /// Appends a rounded box's surface (one grid per face, mapped onto the rounded shape).
    fn push_rounded_box(
        &mut self,
        robot_from_box: &Isometry3<f64>,
        half_extents_m: Vector3<f64>,
        rounding_m: f64,
        rounding_segments: u32,
    ) {
        let half_m = [
            half_extents_m.x.abs(),
            half_extents_m.y.abs(),
            half_extents_m.z.abs(),
        ];
        let smallest_half_m = half_m[0].min(half_m[1]).min(half_m[2]);
        let radius_m = if rounding_m.is_finite() {
            rounding_m.clamp(0.0, smallest_half_m)
        } else {
            0.0
        };
        let segments = rounding_segments.clamp(1, 8);
        let coords_m = half_m.map(|h| axis_coords_m(h, radius_m, segments));
        let inner_m = half_m.map(|h| h - radius_m);
        for axis in 0..3 {
            for sign in [1.0, -1.0] {
                // (u, v) tangent axes with u × v = sign · e_axis, so grid quads wind outward.
                let (u_axis, v_axis) = if sign > 0.0 {
                    ((axis + 1) % 3, (axis + 2) % 3)
                } else {
                    ((axis + 2) % 3, (axis + 1) % 3)
                };
                let (us, vs) = (&coords_m[u_axis], &coords_m[v_axis]);
                let Ok(base) = u32::try_from(self.vertices_in_robot.len()) else {
                    return;
                };
                for &v_m in vs {
                    for &u_m in us {
                        let mut q = [0.0; 3];
                        q[axis] = sign * half_m[axis];
                        q[u_axis] = u_m;
                        q[v_axis] = v_m;
                        let p = round_onto_box(q, inner_m, radius_m);
                        let point = robot_from_box * Point3::new(p[0], p[1], p[2]);
                        self.vertices_in_robot.push(to_f32(&point));
                    }
                }
                let (nu, nv) = (us.len() as u32, vs.len() as u32);
                for j in 0..nv.saturating_sub(1) {
                    for i in 0..nu.saturating_sub(1) {
                        let a = base + j * nu + i;
                        let (b, c, d) = (a + 1, a + nu + 1, a + nu);
                        self.triangles.push([a, b, c]);
                        self.triangles.push([a, c, d]);
                    }
                }
            }
        }
    }
}

/// Grid coordinates along one box axis: the two faces, and with rounding, the edges of the flat
/// part plus points spaced so that the rounded arc is split into equal angles.
fn axis_coords_m(half_m: f64, radius_m: f64, segments: u32) -> Vec<f64> {
    if radius_m <= 0.0 {
        return vec![-half_m, half_m];
    }
    let inner_m = half_m - radius_m;
    let arc: Vec<f64> = (1..=segments)
        .map(|j| {
            if j == segments {
                half_m
            } else {
                let angle_rad = std::f64::consts::FRAC_PI_4 * f64::from(j) / f64::from(segments);
                inner_m + radius_m * angle_rad.tan()
            }
        })
        .collect();
    let mut coords: Vec<f64> = arc.iter().rev().map(|c| -c).collect();
    coords.extend([-inner_m, inner_m]);
    coords.extend(arc);
    coords.dedup();
    coords
}

/// Maps a point on the sharp box's surface onto the rounded box: the nearest point of the inner
/// box plus `radius_m` along the direction toward the original point.
fn round_onto_box(q: [f64; 3], inner_m: [f64; 3], radius_m: f64) -> [f64; 3] {
    if radius_m <= 0.0 {
        return q;
    }
    let c = [0, 1, 2].map(|k| q[k].clamp(-inner_m[k], inner_m[k]));
    let d = [q[0] - c[0], q[1] - c[1], q[2] - c[2]];
    let length_m = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if length_m > 0.0 {
        let scale = radius_m / length_m;
        [c[0] + d[0] * scale, c[1] + d[1] * scale, c[2] + d[2] * scale]
    } else {
        q
    }
}

fn to_f32(point: &Point3<f64>) -> [f32; 3] {
    [point.x as f32, point.y as f32, point.z as f32]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn vertex(mesh: &Mesh, index: u32) -> Vector3<f64> {
        let v = mesh.vertices_in_robot[index as usize];
        Vector3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
    }

    /// For a convex solid: every non-degenerate triangle's normal points away from the centre.
    fn assert_outward(mesh: &Mesh, centre: Vector3<f64>) {
        let mut checked = 0;
        for t in &mesh.triangles {
            let (a, b, c) = (vertex(mesh, t[0]), vertex(mesh, t[1]), vertex(mesh, t[2]));
            let n = (b - a).cross(&(c - a));
            if n.norm() < 1e-12 {
                continue;
            }
            assert!(
                n.dot(&((a + b + c) / 3.0 - centre)) > 0.0,
                "inward triangle {t:?}"
            );
            checked += 1;
        }
        assert!(checked > 0);
    }

    fn pose() -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.3, -0.1, 0.05),
            UnitQuaternion::from_euler_angles(0.2, -0.1, 0.7),
        )
    }

    #[test]
    fn boxes_are_wound_outward_and_have_the_right_size() {
        let material = Material::solid([0.5; 3]);
        let sharp = Mesh::oriented_box(&pose(), Vector3::new(0.1, 0.05, 0.02), material, 3);
        assert_eq!(sharp.triangle_count(), 12);
        assert_outward(&sharp, Vector3::new(0.3, -0.1, 0.05));
        let rounded = Mesh::rounded_box(&pose(), Vector3::new(0.1, 0.05, 0.02), 0.01, 2, material, 3);
        assert_eq!(rounded.triangle_count(), 12 * 25);
        assert_outward(&rounded, Vector3::new(0.3, -0.1, 0.05));
        // Every rounded vertex lies inside the sharp box and on the rounded surface.
        let box_from_robot = pose().inverse();
        for v in &rounded.vertices_in_robot {
            let p = box_from_robot * Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]));
            let c = Vector3::new(
                p.x.clamp(-0.09, 0.09),
                p.y.clamp(-0.04, 0.04),
                p.z.clamp(-0.01, 0.01),
            );
            assert!(((p.coords - c).norm() - 0.01).abs() < 1e-6, "{p:?}");
        }
    }

    #[test]
    fn cylinders_are_wound_outward() {
        let a = Point3::new(0.1, 0.2, 0.0);
        let b = Point3::new(0.2, 0.1, 0.3);
        let cylinder = Mesh::cylinder(a, b, 0.03, 16, Material::solid([0.5; 3]), 2);
        assert_eq!(cylinder.triangle_count(), 64);
        assert_outward(&cylinder, (a.coords + b.coords) / 2.0);
        let along_x = Mesh::cylinder(
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            0.1,
            8,
            cylinder.material,
            2,
        );
        assert_outward(&along_x, Vector3::new(0.5, 0.0, 0.0));
        let degenerate = Mesh::cylinder(a, a, 0.03, 16, cylinder.material, 2);
        assert_eq!(degenerate.triangle_count(), 0);
    }

    #[test]
    fn a_pillow_has_one_rounded_box_per_cell() {
        let cells: Vec<_> = (0..6)
            .map(|i| {
                (
                    Isometry3::translation(0.065 * f64::from(i % 2), 0.066 * f64::from(i / 2), 0.0),
                    Vector3::new(0.0325, 0.0333, 0.0325),
                )
            })
            .collect();
        let pillow = Mesh::pillow(&cells, 0.01, Material::solid([0.9; 3]), 5);
        assert_eq!(pillow.triangle_count(), 6 * 300);
        assert!(
            pillow
                .triangles
                .iter()
                .flatten()
                .all(|&i| (i as usize) < pillow.vertices_in_robot.len())
        );
    }
}
