//! A fixed, representative scene — bed with a striped blanket, two pillows of six cells each, a
//! Niryo-One-sized arm reaching over the bed, three toys — seen by the D415 over the robot's
//! shoulder.
//!
//! It exists so that the benchmark, the tests and the twin's authors share one concrete picture
//! of what the renderer is for (and what its performance target refers to); the twin builds its
//! own scenes from its physics state. No I/O.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::camera::{CameraModel, Intrinsics};
use crate::mesh::{Material, Mesh, Pattern};
use crate::sensor::SensorModel;
use crate::shading::{Lighting, srgb8_to_linear};

/// Bed top height in the robot frame, metres.
pub const BED_TOP_Z_M: f64 = -0.02;
/// Object ids used by [`bedroom`].
pub const BED_ID: u16 = 1;
pub const PILLOW_IDS: [u16; 2] = [10, 11];
pub const ARM_ID_FIRST: u16 = 20;
pub const TOY_ID_FIRST: u16 = 30;

/// A scene plus the camera, light and sensor to render it with.
#[derive(Clone, Debug)]
pub struct ReferenceScene {
    pub meshes: Vec<Mesh>,
    pub camera: CameraModel,
    pub lighting: Lighting,
    pub sensor: SensorModel,
}

/// The D415 over the robot's left shoulder: at (-0.12, 0.16, 0.62) m looking at the bed centre
/// (0.40, 0, -0.02), 1280 × 720.
pub fn shoulder_camera() -> CameraModel {
    let eye = Point3::new(-0.12, 0.16, 0.62);
    let target = Point3::new(0.40, 0.0, BED_TOP_Z_M);
    CameraModel::look_at(eye, target, Vector3::z(), Intrinsics::d415_1280x720()).unwrap_or(CameraModel {
        // Unreachable for these constants; a valid fallback keeps this function total.
        intrinsics: Intrinsics::d415_1280x720(),
        robot_from_camera: Isometry3::translation(eye.x, eye.y, eye.z),
    })
}

/// The bed: a 0.50 × 0.75 m box, top at z = -0.02 m, centred at (0.37, 0) in the robot frame,
/// 0.20 m thick, under a striped blanket.
pub fn bed() -> Mesh {
    let blanket = Material::from_srgb8([226, 214, 190]).with_pattern(Pattern::Stripes {
        color2_rgb: [140, 160, 196].map(srgb8_to_linear),
        period_m: 0.06,
        direction: [1.0, 0.35],
        origin_m: [0.0, 0.0],
    });
    Mesh::oriented_box(
        &Isometry3::translation(0.37, 0.0, BED_TOP_Z_M - 0.10),
        Vector3::new(0.25, 0.375, 0.10),
        blanket,
        BED_ID,
    )
}

/// A 13 × 20 × 6.5 cm pillow of 2 × 3 rounded cells lying on the bed at `(x_m, y_m)` with yaw
/// `yaw_rad`, each cell slightly tilted as if deformed.
pub fn pillow(x_m: f64, y_m: f64, yaw_rad: f64, material: Material, object_id: u16) -> Mesh {
    let half_cell_m = Vector3::new(0.0325, 0.0345, 0.0325);
    let robot_from_pillow = Isometry3::from_parts(
        Translation3::new(x_m, y_m, BED_TOP_Z_M + 0.0325),
        UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad),
    );
    let cells: Vec<_> = (0..6)
        .map(|i| {
            let (column, row) = (f64::from(i % 2), f64::from(i / 2));
            let tilt_rad = 0.04 * (f64::from(i) * 1.7).sin();
            let pillow_from_cell = Isometry3::from_parts(
                Translation3::new(0.0325 * (2.0 * column - 1.0), 0.0667 * (row - 1.0), 0.0),
                UnitQuaternion::from_euler_angles(tilt_rad, -tilt_rad * 0.5, 0.0),
            );
            (robot_from_pillow * pillow_from_cell, half_cell_m)
        })
        .collect();
    Mesh::pillow(&cells, 0.012, material, object_id)
}

/// A box spanning the segment from `a` to `b` (its x axis along the segment) with the given
/// half width and half height.
fn link_box(
    a: Point3<f64>,
    b: Point3<f64>,
    half_width_m: f64,
    half_height_m: f64,
    material: Material,
    id: u16,
) -> Mesh {
    let along = b - a;
    let rotation =
        UnitQuaternion::rotation_between(&Vector3::x(), &along).unwrap_or_else(UnitQuaternion::identity);
    let centre = nalgebra::center(&a, &b);
    Mesh::oriented_box(
        &Isometry3::from_parts(Translation3::from(centre.coords), rotation),
        Vector3::new(along.norm() / 2.0, half_width_m, half_height_m),
        material,
        id,
    )
}

/// The arm, roughly a Niryo One leaning over the bed: base, shoulder, upper arm, forearm,
/// wrist and two fingers (7 meshes, about 250 triangles).
pub fn arm() -> Vec<Mesh> {
    let white = Material::from_srgb8([225, 225, 228]);
    let dark = Material::from_srgb8([60, 62, 70]);
    let shoulder = Point3::new(0.0, 0.0, 0.183);
    let elbow = Point3::new(0.10, 0.0, 0.37);
    let wrist = Point3::new(0.29, 0.0, 0.31);
    let id = |k: u16| ARM_ID_FIRST + k;
    vec![
        Mesh::cylinder(
            Point3::new(0.0, 0.0, -0.22),
            Point3::new(0.0, 0.0, 0.10),
            0.065,
            32,
            white,
            id(0),
        ),
        Mesh::cylinder(Point3::new(0.0, 0.0, 0.10), shoulder, 0.045, 24, dark, id(1)),
        link_box(shoulder, elbow, 0.03, 0.025, white, id(2)),
        Mesh::cylinder(elbow, wrist, 0.025, 24, white, id(3)),
        Mesh::oriented_box(
            &Isometry3::translation(0.31, 0.0, 0.275),
            Vector3::new(0.02, 0.025, 0.03),
            dark,
            id(4),
        ),
        Mesh::oriented_box(
            &Isometry3::translation(0.31, 0.014, 0.225),
            Vector3::new(0.006, 0.004, 0.02),
            dark,
            id(5),
        ),
        Mesh::oriented_box(
            &Isometry3::translation(0.31, -0.014, 0.225),
            Vector3::new(0.006, 0.004, 0.02),
            dark,
            id(6),
        ),
    ]
}

/// Three toys (small boxes) on the bed.
pub fn toys() -> Vec<Mesh> {
    let on_bed = |x: f64, y: f64, yaw_rad: f64, half_m: Vector3<f64>| {
        Isometry3::from_parts(
            Translation3::new(x, y, BED_TOP_Z_M + half_m.z),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad),
        )
    };
    let specs = [
        (0.56, -0.26, 0.3, Vector3::new(0.03, 0.02, 0.02), [200, 40, 40]),
        (0.19, 0.27, -0.8, Vector3::new(0.02, 0.02, 0.035), [40, 90, 200]),
        (0.58, 0.06, 0.1, Vector3::new(0.015, 0.015, 0.015), [230, 200, 40]),
    ];
    specs
        .iter()
        .zip(TOY_ID_FIRST..)
        .map(|(&(x, y, yaw_rad, half_m, srgb), id)| {
            Mesh::oriented_box(
                &on_bed(x, y, yaw_rad, half_m),
                half_m,
                Material::from_srgb8(srgb),
                id,
            )
        })
        .collect()
}

/// The whole reference scene: about 4,000 triangles.
pub fn bedroom() -> ReferenceScene {
    let mut meshes = vec![
        bed(),
        pillow(
            0.30,
            -0.14,
            0.4,
            Material::from_srgb8([235, 235, 240]),
            PILLOW_IDS[0],
        ),
        pillow(
            0.47,
            0.13,
            -1.2,
            Material::from_srgb8([240, 200, 210]),
            PILLOW_IDS[1],
        ),
    ];
    meshes.extend(arm());
    meshes.extend(toys());
    ReferenceScene {
        meshes,
        camera: shoulder_camera(),
        lighting: Lighting::default(),
        sensor: SensorModel::d415(),
    }
}
