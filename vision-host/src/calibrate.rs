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
        "{0}; points: {1}. Check that the marker on the gripper is visible to the camera and lit, or add points (--points)"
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
