//! Shared test set-up: a twin serving the robot's real TCP and Modbus servers on loopback, the
//! edge's driver connected to it, and free ports for Zenoh.

use edge_controller::driver::modbus::{CommandTiming, ModbusLink, NiryoModbus};
use edge_controller::driver::tcp::TcpClient;
use edge_controller::driver::{Backoff, DriverConfig, NiryoOneDriver, Timeouts};
use niryo_one::kinematics::Joints;
use pillow_protocol::geometry::BedPose;
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::arm::{Arm, ArmConfig};
use pillow_sim::params::PhysicsParams;
use pillow_sim::twin::{Twin, TwinState};
use pillow_sim::world::World;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

/// The limit around every await.
pub const T: Duration = Duration::from_secs(30);

/// Tests that run a twin take this lock: the realtime ones measure timings, and a twin on the
/// fast clock next to them would take the CPU they measure with (CI has 2 cores).
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(|p| p.into_inner())
}

pub fn free_port() -> u16 {
    pillow_protocol::node::free_loopback_port().unwrap()
}

/// A twin with its servers; shut down when dropped. The servers run on their own runtime
/// (as the robot is another machine): whatever blocks them cannot stall the edge under test.
pub struct Robot {
    pub twin: Arc<Twin>,
    pub tcp: SocketAddr,
    pub modbus: SocketAddr,
    stop: Option<std::sync::mpsc::Sender<()>>,
}

impl Drop for Robot {
    fn drop(&mut self) {
        self.twin.shutdown();
        self.stop.take();
    }
}

/// A twin of the paper's site with `arm`, pillows at `pillows` (orange ones), settled.
pub async fn robot_with(realtime: bool, arm: Arm, pillows: &[BedPose]) -> Robot {
    let site = Site::paper_default();
    let mut world = World::new(&site, PhysicsParams::default());
    for (i, pose) in pillows.iter().enumerate() {
        world.add_pillow(i as u32, &PillowKind::paper_orange(), *pose);
    }
    world.settle(2.0);
    let twin = Twin::new(TwinState::new(arm, world, site), realtime);
    twin.spawn().unwrap();
    let (addrs_tx, addrs_rx) = tokio::sync::oneshot::channel();
    let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
    let served = Arc::clone(&twin);
    std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .unwrap();
        let addrs = runtime
            .block_on(pillow_sim::start_robot_servers(
                served,
                [127, 0, 0, 1].into(),
                0,
                0,
            ))
            .unwrap();
        let _ = addrs_tx.send(addrs);
        // serve until the robot is dropped
        let _ = stop_rx.recv();
        runtime.shutdown_background();
    });
    let (tcp, modbus) = addrs_rx.await.unwrap();
    Robot {
        twin,
        tcp,
        modbus,
        stop: Some(stop_tx),
    }
}

/// A calibrated, torque-on twin with the standard gripper, at `joints`.
pub async fn ready_robot(realtime: bool, joints: Joints) -> Robot {
    robot_with(realtime, Arm::ready(ArmConfig::default(), joints), &[]).await
}

/// A twin as at power-up: calibration needed, learning mode on, no tool.
pub async fn power_up_robot() -> Robot {
    robot_with(false, Arm::new(ArmConfig::default()), &[]).await
}

pub fn fast_timeouts() -> Timeouts {
    Timeouts {
        connect: Duration::from_millis(1000),
        answer: Duration::from_millis(1500),
        quiet: Duration::from_millis(30),
    }
}

pub fn fast_backoff() -> Backoff {
    Backoff {
        attempts: 3,
        initial: Duration::from_millis(50),
        max: Duration::from_millis(200),
    }
}

impl Robot {
    pub fn tcp_client(&self) -> TcpClient {
        TcpClient::new(self.tcp, fast_timeouts(), fast_backoff())
    }

    pub fn modbus_client(&self) -> NiryoModbus {
        NiryoModbus::new(
            ModbusLink::new(self.modbus, fast_timeouts(), fast_backoff()),
            CommandTiming::default(),
        )
    }

    pub fn driver_config(&self) -> DriverConfig {
        DriverConfig {
            host: "127.0.0.1".to_owned(),
            tcp_port: self.tcp.port(),
            modbus_port: self.modbus.port(),
            timeouts: fast_timeouts(),
            backoff: fast_backoff(),
            timing: CommandTiming::default(),
            gripper_speed: 500,
        }
    }

    pub async fn driver(&self) -> NiryoOneDriver {
        tokio::time::timeout(T, NiryoOneDriver::connect(&self.driver_config()))
            .await
            .unwrap()
            .unwrap()
    }

    pub fn joints(&self) -> Joints {
        self.twin.with(|s| s.arm.joints())
    }

    pub fn truth(&self) -> Vec<pillow_protocol::sim::TruePillow> {
        self.twin.with(|s| s.world.truth())
    }
}

/// Runs `f` with a timeout, panicking with `what` when it runs out.
pub async fn within<F: std::future::Future>(what: &str, f: F) -> F::Output {
    match tokio::time::timeout(T, f).await {
        Ok(v) => v,
        Err(_) => panic!("{what}: timed out after {T:?}"),
    }
}
