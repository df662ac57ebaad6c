//! `pillow-protocol`: the one contract every pillow-placement process shares.
//!
//! Message types (one module per direction), key expressions, the site description and the
//! versioned envelope with its single [`encode`] / [`decode`] pair. Without features the crate
//! does no I/O; the `zenoh` feature adds [`node`], the typed Zenoh layer every binary uses.
//! The wire format is specified in `docs/protocol.md`.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod camera;
pub mod edge_to_host;
pub mod envelope;
pub mod geometry;
pub mod host_to_edge;
pub mod keys;
pub mod operator;
pub mod sim;
pub mod site;
pub mod vision;

#[cfg(feature = "zenoh")]
pub mod node;

pub use envelope::{
    DecodeError, EncodeError, HEADER_LEN, MAGIC, MAX_CONTROL_BYTES, MAX_FRAME_BYTES, Message, MessageKind,
    PROTOCOL_VERSION, decode, encode,
};
pub use keys::{HostId, RobotId, Role};
