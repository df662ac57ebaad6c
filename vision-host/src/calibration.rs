//! Camera calibration (paper Sec. 3.3): `robot_from_camera` from 3D-2D correspondences.
//!
//! The edge's point move puts the gripper's marker at known points in the robot frame; the host
//! finds the marker in each colour frame and solves the PnP problem with RANSAC (OpenCV), then
//! refines on the inliers and reports the reprojection residuals. The result is saved to a TOML
//! file the pipeline loads. The marker finder and the solver are pure; saving and loading touch
//! only the file they are given.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2d, Point3d, Vector};
use opencv::prelude::*;
use std::path::Path;

/// The marker's colour: saturated magenta.
fn is_marker(r: u8, g: u8, b: u8) -> bool {
    r > 170 && b > 170 && g < 110 && (r as i32 - g as i32) > 90 && (b as i32 - g as i32) > 90
}

/// Fewest marker pixels accepted as a sighting.
pub const MIN_MARKER_PX: usize = 12;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    #[error(
        "marker not found in frame {index} ({pixels} magenta pixels, need {MIN_MARKER_PX}): is the marker in view and lit?"
    )]
    MarkerNotFound { index: usize, pixels: usize },
    #[error("{0} correspondences; at least 6 are needed — give more calibration points")]
    TooFewPoints(usize),
    #[error("PnP failed: {0}")]
    Solver(String),
    #[error(
        "calibration residuals too large: RMS {rms_px:.2} px (max {max_px:.2} px, {inliers} inliers of {points}); accepted up to {limit_px} px RMS — check the marker offset and that the arm reached each point"
    )]
    Residuals {
        rms_px: f64,
        max_px: f64,
        inliers: usize,
        points: usize,
        limit_px: f64,
    },
    #[error("calibration file {path}: {reason}")]
    File { path: String, reason: String },
}

/// The centroid (u, v) of the marker's pixels in an RGB8 frame, and how many there were.
pub fn find_marker(rgb: &[u8], width: usize, height: usize) -> (Option<[f64; 2]>, usize) {
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0usize);
    for v in 0..height {
        for u in 0..width {
            let i = 3 * (v * width + u);
            if let Some(c) = rgb.get(i..i + 3)
                && is_marker(c[0], c[1], c[2])
            {
                su += u as f64;
                sv += v as f64;
                n += 1;
            }
        }
    }
    if n >= MIN_MARKER_PX {
        (Some([su / n as f64, sv / n as f64]), n)
    } else {
        (None, n)
    }
}

/// Pinhole intrinsics for the solver (the D415's colour stream is rectified: no distortion).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeIntrinsics {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
}

/// A solved calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub robot_from_camera: Isometry3<f64>,
    pub rms_px: f64,
    pub max_px: f64,
    pub inliers: usize,
    pub points: usize,
}

fn cv(e: opencv::Error) -> CalibrationError {
    CalibrationError::Solver(e.to_string())
}

/// Solves `robot_from_camera` from marker points in the robot frame and their pixels.
pub fn solve(
    points_in_robot: &[Point3<f64>],
    pixels: &[[f64; 2]],
    k: &PinholeIntrinsics,
    max_rms_px: f64,
) -> Result<Calibration, CalibrationError> {
    let n = points_in_robot.len().min(pixels.len());
    if n < 6 {
        return Err(CalibrationError::TooFewPoints(n));
    }
    let object: Vector<Point3d> = points_in_robot
        .iter()
        .take(n)
        .map(|p| Point3d::new(p.x, p.y, p.z))
        .collect();
    let image: Vector<Point2d> = pixels.iter().take(n).map(|p| Point2d::new(p[0], p[1])).collect();
    let camera = Mat::from_slice_2d(&[[k.fx_px, 0.0, k.cx_px], [0.0, k.fy_px, k.cy_px], [0.0, 0.0, 1.0]])
        .map_err(cv)?;
    let dist = Mat::from_slice(&[0.0f64; 5])
        .map_err(cv)?
        .try_clone()
        .map_err(cv)?;
    let mut rvec = Mat::default();
    let mut tvec = Mat::default();
    let mut inliers = Mat::default();
    let ok = opencv::calib3d::solve_pnp_ransac(
        &object,
        &image,
        &camera,
        &dist,
        &mut rvec,
        &mut tvec,
        false,
        500,
        3.0,
        0.999,
        &mut inliers,
        opencv::calib3d::SOLVEPNP_ITERATIVE,
    )
    .map_err(cv)?;
    if !ok {
        return Err(CalibrationError::Solver("RANSAC found no consistent pose".into()));
    }
    let inlier_idx: Vec<usize> = (0..inliers.rows())
        .filter_map(|r| inliers.at_2d::<i32>(r, 0).ok().map(|v| *v as usize))
        .collect();
    let obj_in: Vector<Point3d> = inlier_idx.iter().filter_map(|i| object.get(*i).ok()).collect();
    let img_in: Vector<Point2d> = inlier_idx.iter().filter_map(|i| image.get(*i).ok()).collect();
    if obj_in.len() >= 6 {
        opencv::calib3d::solve_pnp_refine_lm_def(&obj_in, &img_in, &camera, &dist, &mut rvec, &mut tvec)
            .map_err(cv)?;
    }
    let mut projected: Vector<Point2d> = Vector::new();
    opencv::calib3d::project_points_def(&object, &rvec, &tvec, &camera, &dist, &mut projected).map_err(cv)?;
    let (mut sq, mut max, mut m) = (0.0, 0.0f64, 0usize);
    for i in &inlier_idx {
        if let (Ok(p), Ok(q)) = (projected.get(*i), image.get(*i)) {
            let e = (p.x - q.x).hypot(p.y - q.y);
            sq += e * e;
            max = max.max(e);
            m += 1;
        }
    }
    let rms = if m > 0 {
        (sq / m as f64).sqrt()
    } else {
        f64::INFINITY
    };
    let mut rmat = Mat::default();
    opencv::calib3d::rodrigues_def(&rvec, &mut rmat).map_err(cv)?;
    let g = |r: i32, c: i32| rmat.at_2d::<f64>(r, c).copied().map_err(cv);
    let r = Matrix3::new(
        g(0, 0)?,
        g(0, 1)?,
        g(0, 2)?,
        g(1, 0)?,
        g(1, 1)?,
        g(1, 2)?,
        g(2, 0)?,
        g(2, 1)?,
        g(2, 2)?,
    );
    let t = |i: i32| tvec.at_2d::<f64>(i, 0).copied().map_err(cv);
    let camera_from_robot = Isometry3::from_parts(
        Translation3::new(t(0)?, t(1)?, t(2)?),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    );
    let calibration = Calibration {
        robot_from_camera: camera_from_robot.inverse(),
        rms_px: rms,
        max_px: max,
        inliers: m,
        points: n,
    };
    if rms.is_nan() || rms > max_rms_px {
        return Err(CalibrationError::Residuals {
            rms_px: rms,
            max_px: max,
            inliers: m,
            points: n,
            limit_px: max_rms_px,
        });
    }
    Ok(calibration)
}

/// The calibration file: `robot_from_camera` as translation (m) and a rotation matrix, with the
/// residuals it was accepted with.
pub fn save(path: &Path, c: &Calibration) -> Result<(), CalibrationError> {
    let t = c.robot_from_camera.translation.vector;
    let r = c.robot_from_camera.rotation.to_rotation_matrix();
    let m = r.matrix();
    let text = format!(
        "# robot_from_camera: the camera's optical frame (x right, y down, z forward) in the robot frame\n\
         translation_m = [{}, {}, {}]\n\
         rotation = [[{}, {}, {}], [{}, {}, {}], [{}, {}, {}]]\n\
         rms_px = {}\nmax_px = {}\ninliers = {}\npoints = {}\n",
        t.x,
        t.y,
        t.z,
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
        c.rms_px,
        c.max_px,
        c.inliers,
        c.points
    );
    std::fs::write(path, text).map_err(|e| CalibrationError::File {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

#[derive(serde::Deserialize)]
struct CalibrationFile {
    translation_m: [f64; 3],
    rotation: [[f64; 3]; 3],
}

/// Loads a calibration file written by [`save`].
pub fn load(path: &Path) -> Result<Isometry3<f64>, CalibrationError> {
    let err = |reason: String| CalibrationError::File {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let f: CalibrationFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
    let r = Matrix3::from_fn(|i, j| f.rotation[i][j]);
    if !r.iter().chain(f.translation_m.iter()).all(|v| v.is_finite()) || (r.determinant() - 1.0).abs() > 1e-3
    {
        return Err(err(
            "rotation is not a rotation matrix (determinant ≠ 1) or a value is not finite".into(),
        ));
    }
    Ok(Isometry3::from_parts(
        Translation3::from(Vector3::from(f.translation_m)),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    ))
}
