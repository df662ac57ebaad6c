//! [`NiryoOneDriver`]: the Niryo One 2.x behind [`RobotDriver`], over its two servers.
//!
//! Three Modbus connections and one TCP connection, each behind its own lock, so that no
//! operation waits behind another it has nothing to do with:
//! - *motion*: joint moves and gripper actions, awaited through registers 150/151;
//! - *stop*: only register 110, so a stop never queues behind the move it must stop;
//! - *monitor*: live joints for the joint-state stream and for planning;
//! - *TCP*: hardware status, tool and learning-mode checks, velocity (the robot serves one TCP
//!   client at a time; this is it).

use super::modbus::{CommandTiming, ModbusLink, NiryoModbus};
use super::tcp::TcpClient;
use super::{Backoff, DriverError, GripperAction, RobotDriver, RobotHealth, StartUpReport, Timeouts};
use niryo_one::kinematics::Joints;
use niryo_one::tcp::HardwareStatus;
use niryo_one::tool::Tool;
use std::net::SocketAddr;
use tokio::sync::Mutex;

/// Where the robot is and how to talk to it.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverConfig {
    /// Host name or IP address of the robot (its Raspberry Pi).
    pub host: String,
    pub tcp_port: u16,
    pub modbus_port: u16,
    pub timeouts: Timeouts,
    pub backoff: Backoff,
    pub timing: CommandTiming,
    /// Gripper open and close speed, 100..=1000.
    pub gripper_speed: u16,
}

impl DriverConfig {
    /// The robot's standard ports on `host`, default timings.
    pub fn for_host(host: impl Into<String>) -> DriverConfig {
        DriverConfig {
            host: host.into(),
            tcp_port: niryo_one::tcp::PORT,
            modbus_port: niryo_one::modbus::PORT,
            timeouts: Timeouts::default(),
            backoff: Backoff::default(),
            timing: CommandTiming::default(),
            gripper_speed: 500,
        }
    }
}

/// The Niryo One 2.x driver.
pub struct NiryoOneDriver {
    tcp: Mutex<TcpClient>,
    motion: Mutex<NiryoModbus>,
    stopper: Mutex<NiryoModbus>,
    monitor: Mutex<NiryoModbus>,
    /// The tool selected at start-up; gripper actions name it.
    tool: std::sync::Mutex<Tool>,
    gripper_speed: u16,
    addrs: (SocketAddr, SocketAddr),
}

async fn resolve(host: &str, port: u16) -> Result<SocketAddr, DriverError> {
    let mut addrs = tokio::net::lookup_host((host, port))
        .await
        .map_err(|e| DriverError::Resolve {
            host: host.to_owned(),
            reason: e.to_string(),
        })?;
    addrs.next().ok_or_else(|| DriverError::Resolve {
        host: host.to_owned(),
        reason: "no address".to_owned(),
    })
}

impl NiryoOneDriver {
    /// Resolves the robot's address and opens every connection (so an unreachable robot is
    /// reported at start, naming the server).
    pub async fn connect(config: &DriverConfig) -> Result<NiryoOneDriver, DriverError> {
        let tcp_addr = resolve(&config.host, config.tcp_port).await?;
        let modbus_addr = resolve(&config.host, config.modbus_port).await?;
        let modbus = || {
            NiryoModbus::new(
                ModbusLink::new(modbus_addr, config.timeouts, config.backoff),
                config.timing,
            )
        };
        let (mut motion, mut stopper, mut monitor) = (modbus(), modbus(), modbus());
        let mut tcp = TcpClient::new(tcp_addr, config.timeouts, config.backoff);
        tcp.connect().await?;
        for link in [&mut motion, &mut stopper, &mut monitor] {
            link.link().connect().await?;
        }
        tracing::info!(tcp = %tcp_addr, modbus = %modbus_addr, "connected to the robot");
        Ok(NiryoOneDriver {
            tcp: Mutex::new(tcp),
            motion: Mutex::new(motion),
            stopper: Mutex::new(stopper),
            monitor: Mutex::new(monitor),
            tool: std::sync::Mutex::new(Tool::Gripper1),
            gripper_speed: config.gripper_speed.clamp(100, 1000),
            addrs: (tcp_addr, modbus_addr),
        })
    }

    /// The TCP and Modbus addresses in use.
    pub fn addrs(&self) -> (SocketAddr, SocketAddr) {
        self.addrs
    }

    /// The TCP client, for diagnostics.
    pub fn tcp(&self) -> &Mutex<TcpClient> {
        &self.tcp
    }

    fn selected_tool(&self) -> Tool {
        *self.tool.lock().unwrap_or_else(|p| p.into_inner())
    }
}

fn health_from(status: &HardwareStatus) -> RobotHealth {
    RobotHealth {
        motors_connected: status.connection_up,
        calibration_needed: status.calibration_needed != 0,
        calibration_in_progress: status.calibration_in_progress,
        hardware_version: status.hardware_version,
        error_message: status.error_message.clone(),
        motor_temperatures_c: status.temperatures_c.clone(),
    }
}

impl RobotDriver for NiryoOneDriver {
    async fn start_up(&self, tool: Tool, velocity_percent: u8) -> Result<StartUpReport, DriverError> {
        if !tool.is_gripper() {
            return Err(DriverError::NotReady(format!(
                "tool {tool} is not a gripper; the pillow macros need GRIPPER_1, GRIPPER_2 or GRIPPER_3"
            )));
        }
        let health = health_from(&self.tcp.lock().await.hardware_status().await?);
        tracing::info!(
            hardware_version = health.hardware_version,
            motors_connected = health.motors_connected,
            calibration_needed = health.calibration_needed,
            temperatures_c = ?health.motor_temperatures_c,
            "robot hardware status"
        );
        if !health.motors_connected {
            return Err(DriverError::NotReady(format!(
                "the motors are not connected (robot says: {:?})",
                health.error_message
            )));
        }
        if health.hardware_version != 2 {
            return Err(DriverError::NotReady(format!(
                "hardware version {} reported; this edge has the kinematics of hardware V2 only",
                health.hardware_version
            )));
        }
        let mut motion = self.motion.lock().await;
        let mut calibrated = false;
        let (needed, running) = motion.calibration_state().await?;
        if needed || running || health.calibration_needed {
            tracing::info!("the robot needs calibration: starting an automatic calibration");
            motion.calibrate(false).await?;
            calibrated = true;
            tracing::info!("calibration finished");
        }
        motion.set_learning_mode(false).await?;
        motion.select_tool(tool).await?;
        motion
            .set_gripper_speeds(self.gripper_speed, self.gripper_speed)
            .await?;
        drop(motion);
        {
            let mut tcp = self.tcp.lock().await;
            if tcp.learning_mode().await? {
                return Err(DriverError::NotReady(
                    "learning mode is still on after writing register 300 = 0".to_owned(),
                ));
            }
            let selected = tcp.current_tool().await?;
            if selected != tool {
                return Err(DriverError::NotReady(format!(
                    "the robot reports tool {selected} after selecting {tool}; check that {tool} is mounted"
                )));
            }
            tcp.set_arm_max_velocity(velocity_percent).await?;
        }
        *self.tool.lock().unwrap_or_else(|p| p.into_inner()) = tool;
        let joints = self.joints().await?;
        Ok(StartUpReport {
            health,
            calibrated,
            tool,
            joints,
        })
    }

    async fn set_velocity(&self, percent: u8) -> Result<(), DriverError> {
        self.tcp.lock().await.set_arm_max_velocity(percent).await
    }

    async fn move_joints(&self, target: Joints) -> Result<(), DriverError> {
        self.motion.lock().await.move_joints(&target).await
    }

    async fn gripper(&self, action: GripperAction) -> Result<(), DriverError> {
        let tool = self.selected_tool();
        self.motion
            .lock()
            .await
            .gripper(tool, action == GripperAction::Close)
            .await
    }

    async fn stop(&self) -> Result<(), DriverError> {
        self.stopper.lock().await.stop().await
    }

    async fn joints(&self) -> Result<Joints, DriverError> {
        self.monitor.lock().await.current_joints().await
    }

    async fn health(&self) -> Result<RobotHealth, DriverError> {
        Ok(health_from(&self.tcp.lock().await.hardware_status().await?))
    }
}
