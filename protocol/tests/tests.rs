//! The protocol crate's one integration-test binary (see TESTING.md).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod arbitrary;
mod malformed;
mod roundtrip;
mod snapshots;
#[cfg(feature = "zenoh")]
mod zenoh_node;
