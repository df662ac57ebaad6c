//! The edge controller's integration-test binary (see TESTING.md): the drivers against the
//! twin's real servers, and the node over real Zenoh sessions on loopback.
#![allow(clippy::unwrap_used, clippy::expect_used)]
// Twin tests hold `support::serial()` for their whole run, across awaits, on purpose.
#![allow(clippy::await_holding_lock)]

mod driver_modbus;
mod driver_tcp;
mod host;
mod macros_twin;
mod node;
mod support;
