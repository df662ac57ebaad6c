//! `edge-controller`: the process on the robot's Raspberry Pi.
//!
//! It drives the Niryo One (or the twin, which serves the robot's real servers) through
//! [`driver`], turns host commands into joint-waypoint plans ([`macros`]) that are checked
//! before the first motion ([`safety`]) and run preemptibly ([`executor`]), obeys one owning
//! host ([`owner`], [`sequences`]) and stops the arm when that host's heartbeats stop
//! ([`node`]). [`config`] turns the TOML file and the flags into validated settings; the
//! binary's `main.rs` is glue over these modules.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod config;
pub mod driver;
pub mod executor;
pub mod macros;
pub mod metrics;
pub mod node;
pub mod owner;
pub mod regions;
pub mod safety;
pub mod sequences;
