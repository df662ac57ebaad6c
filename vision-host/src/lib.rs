//! `vision-host`: the perception side of the pillow-placement system — R2O reprojection,
//! the YOLOv4-tiny runtime, orientation estimation, calibration — and, in time, the
//! placement loop that orchestrates the robots it serves.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod assign;
pub mod calibrate;
pub mod calibration;
pub mod clutter;
pub mod dataset;
pub mod detector;
pub mod edge_link;
pub mod eval;
pub mod frames;
pub mod orientation;
pub mod pipeline;
pub mod placement;
pub mod r2o;
pub mod serve;
pub mod viewer;
pub mod yolo_export;
