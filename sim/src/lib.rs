//! `pillow-sim`: the digital twin of the pillow-placement set-up.
//!
//! A Niryo One that serves the robot's own TCP (2.x, port 40001) and Modbus (port 5020) servers
//! with their real semantics, a physics world of bed, deformable pillows and clutter, and a
//! D415 that renders RGB-D frames. Every other process talks to it exactly as to hardware.

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod arm;
pub mod modbus_server;
pub mod params;
pub mod scenario;
pub mod tcp_server;
pub mod twin;
pub mod world;

use std::net::SocketAddr;
use std::sync::Arc;

/// Binds the robot's TCP (2.x) and Modbus servers for `twin` and serves them in the
/// background; port 0 picks a free port. Returns the bound addresses.
pub async fn start_robot_servers(
    twin: Arc<twin::Twin>,
    bind_ip: std::net::IpAddr,
    tcp_port: u16,
    modbus_port: u16,
) -> std::io::Result<(SocketAddr, SocketAddr)> {
    let tcp = tokio::net::TcpListener::bind((bind_ip, tcp_port)).await?;
    let modbus = tokio::net::TcpListener::bind((bind_ip, modbus_port)).await?;
    let addrs = (tcp.local_addr()?, modbus.local_addr()?);
    tokio::spawn(tcp_server::serve(tcp, Arc::clone(&twin)));
    let state = modbus_server::ModbusState::new(twin);
    tokio::spawn(async move {
        if let Err(e) = modbus_server::serve(modbus, state).await {
            tracing::error!("Modbus server stopped: {e}");
        }
    });
    Ok(addrs)
}
pub mod camera;
pub mod dataset;
pub mod experiments;
pub mod node;
