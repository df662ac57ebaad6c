//! The pinhole camera: intrinsics, pose, and the projection conventions shared by the renderer and
//! by whoever reads its frames (the vision host's R2O reprojection).
//!
//! Pure math, no I/O. The conventions are stated once in the crate header; [`CameraModel::project`]
//! and [`CameraModel::back_project`] are their executable form, and the renderer samples exactly
//! the rays they describe.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Largest accepted image side. Keeps the rasterizer's fixed-point arithmetic far from overflow
/// and buffer sizes sane (16384² pixels would already be 1.3 GB of output).
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// Why a camera description cannot be used.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error(
        "camera image size {width_px} x {height_px} px is invalid: each side must be between 1 and {MAX_IMAGE_SIDE_PX} px"
    )]
    ImageSize { width_px: u32, height_px: u32 },
    #[error(
        "camera intrinsic `{field}` = {value} is invalid: focal lengths must be finite and > 0 px, the principal point finite"
    )]
    Intrinsic { field: &'static str, value: f64 },
    #[error("camera pose `robot_from_camera` has a non-finite translation or rotation: {pose}")]
    Pose { pose: Isometry3<f64> },
    #[error("look_at from eye {eye:?} to target {target:?} with up {up:?} is degenerate: {reason}")]
    LookAt {
        eye: [f64; 3],
        target: [f64; 3],
        up: [f64; 3],
        reason: &'static str,
    },
}

/// Pinhole intrinsics of the colour-aligned image, in pixels, without distortion (the D415's
/// colour stream is rectified; aligned depth shares these intrinsics).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub width_px: u32,
    pub height_px: u32,
    /// Focal length along u, in pixels.
    pub fx_px: f64,
    /// Focal length along v, in pixels.
    pub fy_px: f64,
    /// Principal point column, in pixels (pixel centres are integers).
    pub cx_px: f64,
    /// Principal point row, in pixels (pixel centres are integers).
    pub cy_px: f64,
}

impl Intrinsics {
    /// Typical D415 colour intrinsics at 1280 × 720 (about 69° × 43° field of view).
    pub fn d415_1280x720() -> Self {
        Self {
            width_px: 1280,
            height_px: 720,
            fx_px: 920.0,
            fy_px: 925.0,
            cx_px: 639.5,
            cy_px: 359.5,
        }
    }

    /// Number of pixels, `width * height`.
    pub fn pixel_count(&self) -> usize {
        self.width_px as usize * self.height_px as usize
    }

    /// Checks the image size and that the focal lengths and principal point are usable.
    pub fn validate(&self) -> Result<(), CameraError> {
        let side_ok = |side_px: u32| (1..=MAX_IMAGE_SIDE_PX).contains(&side_px);
        if !side_ok(self.width_px) || !side_ok(self.height_px) {
            return Err(CameraError::ImageSize {
                width_px: self.width_px,
                height_px: self.height_px,
            });
        }
        for (field, value) in [("fx_px", self.fx_px), ("fy_px", self.fy_px)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(CameraError::Intrinsic { field, value });
            }
        }
        for (field, value) in [("cx_px", self.cx_px), ("cy_px", self.cy_px)] {
            if !value.is_finite() {
                return Err(CameraError::Intrinsic { field, value });
            }
        }
        Ok(())
    }
}

/// One camera: intrinsics plus its pose in the robot frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    pub intrinsics: Intrinsics,
    /// Maps a point in the camera's optical frame (x right, y down, z forward) to the robot frame.
    pub robot_from_camera: Isometry3<f64>,
}

impl CameraModel {
    /// A camera at `eye_in_robot` whose optical axis points at `target_in_robot`, rolled so that
    /// `up_in_robot` (usually +z) appears toward the top of the image (smaller v).
    ///
    /// The optical frame follows OpenCV: z from the eye toward the target, x = z × up (image
    /// right), y = z × x (image down).
    pub fn look_at(
        eye_in_robot: Point3<f64>,
        target_in_robot: Point3<f64>,
        up_in_robot: Vector3<f64>,
        intrinsics: Intrinsics,
    ) -> Result<Self, CameraError> {
        let degenerate = |reason| CameraError::LookAt {
            eye: eye_in_robot.coords.into(),
            target: target_in_robot.coords.into(),
            up: up_in_robot.into(),
            reason,
        };
        let forward = target_in_robot - eye_in_robot;
        let all_finite = forward.iter().chain(up_in_robot.iter()).all(|c| c.is_finite())
            && eye_in_robot.coords.iter().all(|c| c.is_finite());
        if !all_finite {
            return Err(degenerate("a coordinate is not finite"));
        }
        let forward_norm_m = forward.norm();
        if forward_norm_m < 1e-9 {
            return Err(degenerate("eye and target coincide"));
        }
        let z_axis = forward / forward_norm_m;
        let right = z_axis.cross(&up_in_robot);
        let right_norm = right.norm();
        if right_norm <= 1e-9 * up_in_robot.norm() {
            return Err(degenerate("up is zero or parallel to the viewing direction"));
        }
        let x_axis = right / right_norm;
        let y_axis = z_axis.cross(&x_axis);
        let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x_axis, y_axis, z_axis]));
        let camera = Self {
            intrinsics,
            robot_from_camera: Isometry3::from_parts(
                Translation3::from(eye_in_robot.coords),
                UnitQuaternion::from_rotation_matrix(&rotation),
            ),
        };
        camera.validate()?;
        Ok(camera)
    }

    /// Checks the intrinsics and that the pose is finite.
    pub fn validate(&self) -> Result<(), CameraError> {
        self.intrinsics.validate()?;
        let pose = &self.robot_from_camera;
        let finite = pose.translation.vector.iter().all(|c| c.is_finite())
            && pose.rotation.coords.iter().all(|c| c.is_finite());
        if !finite {
            return Err(CameraError::Pose { pose: *pose });
        }
        Ok(())
    }

    /// The camera's optical centre in the robot frame.
    pub fn eye_in_robot(&self) -> Point3<f64> {
        Point3::from(self.robot_from_camera.translation.vector)
    }

    /// Continuous pixel coordinates `[u, v]` of a robot-frame point, or `None` when the point is
    /// not in front of the camera (z ≤ 0 in the camera frame). The point may lie outside the
    /// image; the pixel that sees it is `(u.round(), v.round())` when that is inside.
    pub fn project(&self, point_in_robot: &Point3<f64>) -> Option<[f64; 2]> {
        let p = self.robot_from_camera.inverse_transform_point(point_in_robot);
        if p.z.is_nan() || p.z <= 0.0 {
            return None;
        }
        let k = &self.intrinsics;
        Some([k.fx_px * p.x / p.z + k.cx_px, k.fy_px * p.y / p.z + k.cy_px])
    }

    /// The robot-frame point seen at pixel coordinates `(u_px, v_px)` with aligned depth
    /// `depth_m` (camera-frame z, i.e. `depth_mm / 1000`).
    pub fn back_project(&self, u_px: f64, v_px: f64, depth_m: f64) -> Point3<f64> {
        let k = &self.intrinsics;
        let point_in_camera = Point3::new(
            (u_px - k.cx_px) * depth_m / k.fx_px,
            (v_px - k.cy_px) * depth_m / k.fy_px,
            depth_m,
        );
        self.robot_from_camera * point_in_camera
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> CameraModel {
        CameraModel::look_at(
            Point3::new(-0.12, 0.16, 0.62),
            Point3::new(0.40, 0.0, -0.02),
            Vector3::z(),
            Intrinsics::d415_1280x720(),
        )
        .unwrap()
    }

    #[test]
    fn look_at_puts_the_target_on_the_principal_point_and_up_at_the_top() {
        let camera = camera();
        let [u, v] = camera.project(&Point3::new(0.40, 0.0, -0.02)).unwrap();
        assert!((u - 639.5).abs() < 1e-9 && (v - 359.5).abs() < 1e-9, "{u} {v}");
        let [_, v_above] = camera.project(&Point3::new(0.40, 0.0, 0.10)).unwrap();
        assert!(
            v_above < v,
            "a point above the target appears higher in the image"
        );
        // Looking along +x with z up, the robot's -y side is on the image's right.
        let flat = CameraModel::look_at(
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Vector3::z(),
            Intrinsics::d415_1280x720(),
        )
        .unwrap();
        let [u_right, _] = flat.project(&Point3::new(1.0, -0.1, 0.0)).unwrap();
        assert!(u_right > 639.5);
        assert!(
            flat.project(&Point3::new(-1.0, 0.0, 0.0)).is_none(),
            "behind the camera"
        );
    }

    #[test]
    fn back_projection_inverts_projection() {
        let camera = camera();
        let point = Point3::new(0.31, -0.07, 0.013);
        let [u, v] = camera.project(&point).unwrap();
        let depth_m = camera.robot_from_camera.inverse_transform_point(&point).z;
        let back = camera.back_project(u, v, depth_m);
        assert!((back - point).norm() < 1e-12);
    }

    #[test]
    fn degenerate_cameras_are_rejected_with_the_field_named() {
        let k = Intrinsics {
            width_px: 0,
            ..Intrinsics::d415_1280x720()
        };
        assert!(matches!(k.validate(), Err(CameraError::ImageSize { .. })));
        let k = Intrinsics {
            fy_px: f64::NAN,
            ..Intrinsics::d415_1280x720()
        };
        assert!(matches!(
            k.validate(),
            Err(CameraError::Intrinsic { field: "fy_px", .. })
        ));
        let eye = Point3::new(0.0, 0.0, 1.0);
        let looking_down =
            CameraModel::look_at(eye, Point3::origin(), Vector3::z(), Intrinsics::d415_1280x720());
        assert!(matches!(looking_down, Err(CameraError::LookAt { .. })));
        let same = CameraModel::look_at(eye, eye, Vector3::x(), Intrinsics::d415_1280x720());
        assert!(matches!(same, Err(CameraError::LookAt { .. })));
    }
}
