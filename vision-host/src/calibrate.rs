//! `vision-host calibrate`: the paper's Sec. 3.3 calibration on a live robot. The edge's point
//! move puts the gripper's marker above the bed at each of N points; the marker's position in
//! the robot frame comes from the joints the edge reports (forward kinematics, not the
//! requested point, so IK or tracking error does not bias it); the host finds the marker in a
//! fresh RGB frame; PnP with RANSAC gives `robot_from_camera` and its residuals.

use crate::calibration::{Calibration, PinholeIntrinsics, find_marker, solve};
use crate::edge_link::EdgeLink;
use crate::frames::capture;
use nalgebra::Point3;
use niryo_one::kinematics::Joints;
use niryo_one::tool::calibration_marker_in_robot;
use pillow_protocol::edge_to_host::CommandState;
use pillow_protocol::geometry::PointInRobot3;
use pillow_protocol::host_to_edge::{Action, PointMove};
use std::time::Duration;

/// The calibration poses: a 4 × 4 × 2 grid of marker positions above the reachable bed, high
/// enough that the fingers keep the edge's bed clearance.
pub fn default_points() -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    for x in [0.18, 0.25, 0.32, 0.39] {
        for y in [-0.15, -0.05, 0.05, 0.15] {
            for z in [0.07, 0.16] {
                out.push(Point3::new(x, y, z));
            }
        }
    }
    out
}

/// What happened at one calibration point.
#[derive(Debug, Clone)]
pub struct PointReport {
    pub requested: Point3<f64>,
    pub marker_in_robot: Option<Point3<f64>>,
    pub pixel: Option<[f64; 2]>,
    pub note: String,
}

#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    #[error(transparent)]
    Link(#[from] crate::edge_link::LinkError),
    #[error(transparent)]
    Frame(#[from] crate::frames::FrameError),
    #[error(
        "{0}; points: {1}. Check that the marker on the gripper is visible to the camera and lit, and that the edge accepted the point moves (see the points above)"
    )]
    Solve(crate::calibration::CalibrationError, String),
}

/// Runs the procedure; the arm is parked at the end whatever happens.
pub async fn calibrate(
    link: &mut EdgeLink,
    points: &[Point3<f64>],
    max_rms_px: f64,
    speed_percent: u8,
) -> Result<(Calibration, Vec<PointReport>), CalibrateError> {
    let result = visit(link, points, speed_percent).await;
    let parked = link.run(Action::Park, Duration::from_secs(60), |_| {}).await;
    let (reports, intrinsics) = result?;
    if let Ok(state) = parked
        && state != CommandState::Done
    {
        tracing::warn!("park after calibration ended {state:?}");
    }
    let (pts, px): (Vec<Point3<f64>>, Vec<[f64; 2]>) = reports
        .iter()
        .filter_map(|r| Some((r.marker_in_robot?, r.pixel?)))
        .unzip();
    let summary = reports
        .iter()
        .map(|r| {
            format!(
                "({:.2}, {:.2}, {:.2}) {}",
                r.requested.x, r.requested.y, r.requested.z, r.note
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let Some(k) = intrinsics else {
        return Err(CalibrateError::Solve(
            crate::calibration::CalibrationError::TooFewPoints(0),
            summary,
        ));
    };
    let c = solve(&pts, &px, &k, max_rms_px).map_err(|e| CalibrateError::Solve(e, summary))?;
    Ok((c, reports))
}

async fn visit(
    link: &mut EdgeLink,
    points: &[Point3<f64>],
    speed_percent: u8,
) -> Result<(Vec<PointReport>, Option<PinholeIntrinsics>), CalibrateError> {
    let mut reports = Vec::new();
    let mut intrinsics = None;
    for (i, p) in points.iter().enumerate() {
        let action = Action::PointMove(PointMove {
            marker_in_robot: PointInRobot3 {
                x_m: p.x,
                y_m: p.y,
                z_m: p.z,
            },
            speed_percent,
        });
        let mut report = PointReport {
            requested: *p,
            marker_in_robot: None,
            pixel: None,
            note: String::new(),
        };
        match link.run(action, Duration::from_secs(60), |_| {}).await? {
            CommandState::Done => {}
            other => {
                report.note = format!("skipped: the point move ended {other:?}");
                tracing::warn!("calibration point {}/{}: {}", i + 1, points.len(), report.note);
                reports.push(report);
                continue;
            }
        }
        // the joint stream runs at ~10 Hz when idle: take a reading made after the move ended
        tokio::time::sleep(Duration::from_millis(250)).await;
        let Some(j) = link.latest_joints().filter(|j| !j.moving) else {
            report.note = "skipped: no joint state from the edge".into();
            reports.push(report);
            continue;
        };
        let marker = calibration_marker_in_robot(&Joints(j.joints_rad));
        report.marker_in_robot = Some(marker);
        let frame = capture(link.node(), &link.robot, Duration::from_secs(3), 3).await?;
        intrinsics.get_or_insert(PinholeIntrinsics {
            fx_px: frame.fx_px,
            fy_px: frame.fy_px,
            cx_px: frame.cx_px,
            cy_px: frame.cy_px,
        });
        let (uv, n) = find_marker(&frame.rgb, frame.width_px, frame.height_px);
        report.pixel = uv;
        report.note = match uv {
            Some([u, v]) => format!("marker at ({u:.1}, {v:.1}) px from {n} px"),
            None => format!("marker not found ({n} marker-coloured px)"),
        };
        tracing::info!("calibration point {}/{}: {}", i + 1, points.len(), report.note);
        reports.push(report);
    }
    Ok((reports, intrinsics))
}

/// The bed-plane cross-check: a checkerboard lying on the bed, its inner corners found in the
/// colour image, lifted to 3D with the depth image and moved into the robot frame with the new
/// calibration; they should lie on the bed top, one square apart.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneCheck {
    pub corners: usize,
    /// Mean and largest |z − bed top| of the corners, m.
    pub mean_abs_z_m: f64,
    pub max_abs_z_m: f64,
    /// Mean neighbour spacing of the corners minus the square size, m.
    pub spacing_error_m: f64,
}

/// Runs the check on one frame; `inner` is the board's inner-corner count (columns, rows).
pub fn bed_plane_check(
    frame: &crate::frames::Frame,
    robot_from_camera: &nalgebra::Isometry3<f64>,
    bed_top_z_m: f64,
    inner: (i32, i32),
    square_m: f64,
) -> Result<PlaneCheck, String> {
    use opencv::core::{Mat, Point2f, Size, TermCriteria, Vector};
    use opencv::prelude::*;
    let (w, h) = (frame.width_px, frame.height_px);
    let cv = |e: opencv::Error| e.to_string();
    let rgb = Mat::from_slice(&frame.rgb).map_err(cv)?;
    let rgb = rgb.reshape(3, h as i32).map_err(cv)?;
    let mut grey = Mat::default();
    opencv::imgproc::cvt_color_def(&rgb, &mut grey, opencv::imgproc::COLOR_RGB2GRAY).map_err(cv)?;
    let mut corners: Vector<Point2f> = Vector::new();
    let size = Size::new(inner.0, inner.1);
    let found = opencv::calib3d::find_chessboard_corners(
        &grey,
        size,
        &mut corners,
        opencv::calib3d::CALIB_CB_ADAPTIVE_THRESH | opencv::calib3d::CALIB_CB_NORMALIZE_IMAGE,
    )
    .map_err(cv)?;
    if !found {
        return Err(format!(
            "no {}×{} checkerboard found in the frame: is it on the bed and in view?",
            inner.0 + 1,
            inner.1 + 1
        ));
    }
    let criteria = TermCriteria::new(3, 30, 0.01).map_err(cv)?;
    opencv::imgproc::corner_sub_pix(&grey, &mut corners, Size::new(5, 5), Size::new(-1, -1), criteria)
        .map_err(cv)?;
    let depth_at = |u: f32, v: f32| -> Option<f64> {
        let (cu, cv) = (u.round() as i64, v.round() as i64);
        let mut d: Vec<u16> = Vec::new();
        for dv in -2..=2 {
            for du in -2..=2 {
                let (x, y) = (cu + du, cv + dv);
                if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                    let z = frame.depth[y as usize * w + x as usize];
                    if z > 0 {
                        d.push(z);
                    }
                }
            }
        }
        d.sort_unstable();
        d.get(d.len() / 2).map(|z| *z as f64 * frame.depth_scale_m)
    };
    let mut pts: Vec<Option<nalgebra::Point3<f64>>> = Vec::new();
    for c in corners.iter() {
        pts.push(depth_at(c.x, c.y).map(|z| {
            let p = nalgebra::Point3::new(
                (c.x as f64 - frame.cx_px) / frame.fx_px * z,
                (c.y as f64 - frame.cy_px) / frame.fy_px * z,
                z,
            );
            robot_from_camera * p
        }));
    }
    let zs: Vec<f64> = pts.iter().flatten().map(|p| (p.z - bed_top_z_m).abs()).collect();
    if zs.len() < 4 {
        return Err("the checkerboard's corners have no depth readings".into());
    }
    let mut spacing = Vec::new();
    let cols = inner.0 as usize;
    for (k, p) in pts.iter().enumerate() {
        let Some(p) = p else { continue };
        if (k + 1) % cols != 0
            && let Some(Some(q)) = pts.get(k + 1)
        {
            spacing.push((p - q).norm());
        }
        if let Some(Some(q)) = pts.get(k + cols) {
            spacing.push((p - q).norm());
        }
    }
    Ok(PlaneCheck {
        corners: zs.len(),
        mean_abs_z_m: zs.iter().sum::<f64>() / zs.len() as f64,
        max_abs_z_m: zs.iter().copied().fold(0.0, f64::max),
        spacing_error_m: spacing.iter().sum::<f64>() / spacing.len().max(1) as f64 - square_m,
    })
}
