//! System tests: the binaries as separate processes on loopback (see the crate's helpers).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod calibrate;
mod demo;
