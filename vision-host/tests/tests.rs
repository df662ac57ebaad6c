//! The vision host's integration-test binary (see TESTING.md).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod calibration;
mod dataset;
mod detector;
mod frames;
mod orientation;
mod r2o;
