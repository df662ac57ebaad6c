//! The twin's integration-test binary (see TESTING.md).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod physics;
mod servers;
mod services;
