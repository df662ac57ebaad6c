//! Shared by the benches: a twin serving the robot's real servers on loopback from its own
//! runtime (as the robot is another machine), the edge's settings, a minimal host, statistics.

#![allow(dead_code)]

use edge_controller::driver::modbus::CommandTiming;
use edge_controller::driver::{Backoff, DriverConfig, Timeouts};
use edge_controller::macros::MacroParams;
use edge_controller::node::EdgeSettings;
use edge_controller::safety::SafetyParams;
use niryo_one::kinematics::Joints;
use pillow_protocol::edge_to_host::{CommandState, CommandStatus};
use pillow_protocol::geometry::BedPose;
use pillow_protocol::host_to_edge::{Action, Command};
use pillow_protocol::keys::{HostId, RobotId};
use pillow_protocol::node::{Node, TypedPublisher, TypedSubscriber, ZenohArgs, open};
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::{Site, ToolName};
use pillow_sim::arm::{Arm, ArmConfig};
use pillow_sim::params::PhysicsParams;
use pillow_sim::twin::{Twin, TwinState};
use pillow_sim::world::World;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

pub type BenchResult<T> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

pub struct Robot {
    pub twin: Arc<Twin>,
    pub tcp: SocketAddr,
    pub modbus: SocketAddr,
    _stop: std::sync::mpsc::Sender<()>,
}

impl Drop for Robot {
    fn drop(&mut self) {
        self.twin.shutdown();
    }
}

/// A ready twin of the paper's site at `joints`, with orange pillows at `pillows`.
pub fn robot(realtime: bool, joints: Joints, pillows: &[BedPose]) -> BenchResult<Robot> {
    let site = Site::paper_default();
    let mut world = World::new(&site, PhysicsParams::default());
    for (i, pose) in pillows.iter().enumerate() {
        world.add_pillow(i as u32, &PillowKind::paper_orange(), *pose);
    }
    world.settle(2.0);
    let twin = Twin::new(
        TwinState::new(Arm::ready(ArmConfig::default(), joints), world, site),
        realtime,
    );
    twin.spawn()?;
    let (addrs_tx, addrs_rx) = std::sync::mpsc::channel();
    let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
    let served = Arc::clone(&twin);
    std::thread::spawn(move || {
        let Ok(runtime) = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
        else {
            return;
        };
        let addrs = runtime.block_on(pillow_sim::start_robot_servers(
            served,
            [127, 0, 0, 1].into(),
            0,
            0,
        ));
        let _ = addrs_tx.send(addrs.map_err(|e| e.to_string()));
        let _ = stop_rx.recv();
        runtime.shutdown_background();
    });
    let (tcp, modbus) = addrs_rx.recv()??;
    Ok(Robot {
        twin,
        tcp,
        modbus,
        _stop: stop_tx,
    })
}

impl Robot {
    pub fn driver_config(&self) -> DriverConfig {
        DriverConfig {
            host: "127.0.0.1".to_owned(),
            tcp_port: self.tcp.port(),
            modbus_port: self.modbus.port(),
            timeouts: Timeouts::default(),
            backoff: Backoff::default(),
            timing: CommandTiming::default(),
            gripper_speed: 500,
        }
    }
}

pub fn settings(robot: &RobotId, watchdog_ms: u64, resolution_m: f64) -> EdgeSettings {
    EdgeSettings {
        robot: robot.clone(),
        site: Site::paper_default(),
        tool: ToolName::Gripper1,
        watchdog_timeout: Duration::from_millis(watchdog_ms),
        safety: SafetyParams::default(),
        macros: MacroParams::default(),
        pillow_height_m: 0.065,
        regions_resolution_m: resolution_m,
        joint_state_busy_hz: 20.0,
        joint_state_idle_hz: 10.0,
    }
}

pub fn free_port() -> BenchResult<u16> {
    Ok(pillow_protocol::node::free_loopback_port()?)
}

/// Sends commands as `id` and reads their statuses.
pub struct Host {
    pub id: HostId,
    pub node: Node,
    commands: TypedPublisher<Command>,
    statuses: TypedSubscriber<CommandStatus, zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    next: u64,
}

impl Host {
    pub async fn join(endpoint: &str, robot: &RobotId, id: &str) -> BenchResult<Host> {
        let node = open(&ZenohArgs::loopback_peer(vec![], vec![endpoint.to_owned()])).await?;
        let commands = node.publisher(&robot.edge_command(), false).await?;
        let statuses = node.subscribe(&robot.edge_status()).await?;
        tokio::time::sleep(Duration::from_millis(300)).await;
        Ok(Host {
            id: HostId::new(id)?,
            node,
            commands,
            statuses,
            next: 1_000_000,
        })
    }

    pub async fn send(&mut self, action: Action) -> BenchResult<u64> {
        self.next += 1;
        let command = Command {
            sender: self.id.clone(),
            sequence: self.next,
            ttl_ms: 5000,
            action,
        };
        self.commands.put(&command).await?;
        Ok(self.next)
    }

    /// Waits for a status of `sequence` matching `pred`, at most `within`.
    pub async fn wait(
        &mut self,
        sequence: u64,
        within: Duration,
        pred: impl Fn(&CommandState) -> bool,
    ) -> BenchResult<(CommandState, std::time::Instant)> {
        let deadline = tokio::time::Instant::now() + within;
        loop {
            let status = tokio::time::timeout_at(deadline, self.statuses.recv())
                .await
                .map_err(|_| format!("no status for {sequence} within {within:?}"))???;
            if status.sender == self.id && status.sequence == sequence && pred(&status.state) {
                return Ok((status.state, std::time::Instant::now()));
            }
        }
    }

    pub async fn outcome(&mut self, sequence: u64, within: Duration) -> BenchResult<CommandState> {
        Ok(self
            .wait(sequence, within, |s| {
                !matches!(s, CommandState::Accepted | CommandState::Progress { .. })
            })
            .await?
            .0)
    }
}

/// min / median / p90 / max of `values`, sorted copy.
pub fn summary(values: &[f64]) -> (f64, f64, f64, f64) {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let at = |p: f64| {
        v.get(((v.len().saturating_sub(1)) as f64 * p).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    (at(0.0), at(0.5), at(0.9), at(1.0))
}
