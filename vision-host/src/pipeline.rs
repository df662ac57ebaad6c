//! One frame through the perception chain: R2O with the calibrated camera pose → YOLOv4-tiny on
//! the overhead colour image → orientation and position per detection (paper or default
//! method) → pillow estimates in the robot frame, with the time each stage took.

use crate::detector::{Detection, Detector, DetectorError};
use crate::frames::Frame;
use crate::orientation::{BoxPx, Method, OrientationError, PillowFit, estimate};
use crate::r2o::{CameraPose, Overhead, OverheadGrid, R2oError, reproject};
use nalgebra::Isometry3;
use pillow_protocol::site::Site;
use std::time::Instant;

/// The overhead grid the whole system uses for a site: the bed plus 2 cm, 2 mm per pixel.
pub const GRID_MARGIN_M: f64 = 0.02;
pub const GRID_RESOLUTION_M: f64 = 0.002;

pub fn grid_for(site: &Site, margin_m: f64, resolution_m: f64) -> OverheadGrid {
    let corners: Vec<[f64; 2]> = site
        .bed
        .corners_in_robot()
        .iter()
        .map(|c| [c.x_m, c.y_m])
        .collect();
    OverheadGrid::covering(&corners, margin_m, resolution_m, site.bed.top_z_m)
}

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("R2O failed: {0}")]
    R2o(#[from] R2oError),
    #[error("detection failed: {0}")]
    Detector(#[from] DetectorError),
}

/// One detected pillow and what the orientation method made of it.
#[derive(Debug, Clone)]
pub struct Seen {
    pub detection: Detection,
    pub fit: Result<PillowFit, OrientationError>,
}

impl Seen {
    pub fn box_px(&self) -> BoxPx {
        box_of(&self.detection)
    }
}

pub fn box_of(d: &Detection) -> BoxPx {
    BoxPx {
        cx: d.cx_px as f64,
        cy: d.cy_px as f64,
        w: d.w_px as f64,
        h: d.h_px as f64,
    }
}

/// Milliseconds per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timings {
    pub r2o_ms: f64,
    pub detect_ms: f64,
    pub orient_ms: f64,
}

pub struct Perceived {
    pub overhead: Overhead,
    pub seen: Vec<Seen>,
    pub timings: Timings,
}

/// The perception chain for one camera.
pub struct Perception {
    pub grid: OverheadGrid,
    pub robot_from_camera: Isometry3<f64>,
    pub detector: Detector,
    pub method: Method,
    pub r2o_threads: usize,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

impl Perception {
    pub fn camera_for(&self, frame: &Frame) -> CameraPose {
        CameraPose {
            fx_px: frame.fx_px,
            fy_px: frame.fy_px,
            cx_px: frame.cx_px,
            cy_px: frame.cy_px,
            width_px: frame.width_px,
            height_px: frame.height_px,
            robot_from_camera: self.robot_from_camera,
        }
    }

    /// R2O, detection and orientation of one frame.
    pub fn perceive(&mut self, frame: &Frame) -> Result<Perceived, PipelineError> {
        let cam = self.camera_for(frame);
        self.perceive_with(&cam, &frame.rgb, &frame.depth, frame.depth_scale_m)
    }

    /// The same on raw images with an explicit camera (datasets, benchmarks).
    pub fn perceive_with(
        &mut self,
        cam: &CameraPose,
        rgb: &[u8],
        depth: &[u16],
        depth_scale_m: f64,
    ) -> Result<Perceived, PipelineError> {
        let t = Instant::now();
        let overhead = reproject(cam, &self.grid, rgb, depth, depth_scale_m, self.r2o_threads)?;
        let r2o_ms = ms(t);
        let t = Instant::now();
        let detections =
            self.detector
                .detect(&overhead.rgb, overhead.grid.width_px, overhead.grid.height_px)?;
        let detect_ms = ms(t);
        let t = Instant::now();
        let seen = detections
            .into_iter()
            .map(|detection| Seen {
                fit: estimate(self.method, &overhead, &box_of(&detection)),
                detection,
            })
            .collect();
        let orient_ms = ms(t);
        Ok(Perceived {
            overhead,
            seen,
            timings: Timings {
                r2o_ms,
                detect_ms,
                orient_ms,
            },
        })
    }
}
