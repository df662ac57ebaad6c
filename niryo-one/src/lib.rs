//! `niryo-one`: the Niryo One (hardware V2, software 2.x) as a library with no I/O.
//!
//! The edge controller drives the robot with this crate and the digital twin serves the robot
//! with it, so the two sides share one model and cannot drift apart:
//!
//! - [`kinematics`]: the URDF chain, joint limits, forward and inverse kinematics, the robot's
//!   roll/pitch/yaw convention and joint-space paths;
//! - [`regions`]: the bed-plane regions R_P (placeable) and R_A (accessible) for a site;
//! - [`tcp`]: the ASCII grammar of the robot's TCP server (port 40001), requests and answers,
//!   both sides, with the robot's error quirks;
//! - [`modbus`]: the register map of the robot's Modbus server (port 5020) and its
//!   sign-magnitude encoding;
//! - [`tool`]: the end effectors, their 2.x names, robot-side ids and grasp points.
//!
//! The facts come from `shared/design/niryo-one.md`; where this crate had to choose, the item's
//! documentation says so.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod kinematics;
pub mod modbus;
pub mod regions;
pub mod tcp;
pub mod tool;

pub use kinematics::{IkError, JointLimits, Joints};
pub use tool::Tool;
