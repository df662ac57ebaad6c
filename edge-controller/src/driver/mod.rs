//! The robot drivers: one trait, [`RobotDriver`], for everything the edge asks of an arm, and
//! the Niryo One 2.x implementation behind it ([`NiryoOneDriver`]).
//!
//! Why a trait: the macro executor, the watchdog and the node only need "move to these joints,
//! stoppable", "open / close the gripper", "stop now", "where are the joints" and a start-up
//! routine. A Ned (pyniryo JSON) driver can implement the same trait later without touching
//! them.
//!
//! The Niryo One has two command paths (`niryo-one.md` §1, §1b) and the driver uses both:
//! motions, the gripper, calibration and learning mode go through **Modbus TCP** ([`modbus`]),
//! because a Modbus-started command can be stopped at any moment with register 110; the 2.x
//! **TCP** server ([`tcp`]) serves what Modbus lacks (hardware status, tool checks, velocity,
//! start-up checks). This module and its children are the only code that touches the robot's
//! sockets.

pub mod modbus;
pub mod niryo;
pub mod tcp;

pub use niryo::{DriverConfig, NiryoOneDriver};

use niryo_one::kinematics::Joints;
use niryo_one::modbus::{CommandResult, RangeError};
use niryo_one::tool::Tool;
use std::future::Future;
use std::net::SocketAddr;
use std::time::Duration;

/// Which of the robot's servers a failure concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Link {
    /// The 2.x ASCII server, port 40001.
    Tcp,
    /// The Modbus TCP server, port 5020.
    Modbus,
}

impl std::fmt::Display for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Link::Tcp => "TCP (2.x)",
            Link::Modbus => "Modbus",
        })
    }
}

/// Everything that can go wrong talking to the robot. Robot-side refusals carry the robot's
/// own reason; answers that do not parse carry the raw text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverError {
    #[error(
        "cannot connect to the robot's {link} server at {addr}: {reason}; check the robot host and port and that the robot is powered"
    )]
    Connect {
        link: Link,
        addr: SocketAddr,
        reason: String,
    },
    #[error("the robot's {link} server at {addr} did not accept a connection within {timeout_ms} ms")]
    ConnectTimeout {
        link: Link,
        addr: SocketAddr,
        timeout_ms: u64,
    },
    #[error("cannot resolve the robot host `{host}`: {reason}")]
    Resolve { host: String, reason: String },
    #[error("no complete answer to `{request}` within {timeout_ms} ms (received so far: {partial:?})")]
    AnswerTimeout {
        request: String,
        timeout_ms: u64,
        partial: String,
    },
    #[error("the {link} connection failed during `{request}`: {reason}")]
    Io {
        link: Link,
        request: String,
        reason: String,
    },
    #[error("the robot refused `{request}`: {reason}")]
    Refused { request: String, reason: String },
    #[error("the robot's answer to `{request}` does not parse: {raw:?}")]
    Unparsable { request: String, raw: String },
    #[error("the robot's Modbus server refused {operation} at register {register}: {exception}")]
    ModbusException {
        operation: &'static str,
        register: u16,
        exception: String,
    },
    #[error("{operation} ended on the robot with result {code} ({result:?})")]
    CommandFailed {
        operation: String,
        result: CommandResult,
        code: u16,
    },
    #[error("{operation} did not finish within {timeout_ms} ms")]
    CompletionTimeout { operation: String, timeout_ms: u64 },
    #[error("cannot encode {what} for the robot: {source}")]
    Range {
        what: String,
        #[source]
        source: RangeError,
    },
    #[error("the robot is not ready: {0}")]
    NotReady(String),
}

impl DriverError {
    /// True when the robot's controller cancelled the command because it was told to stop
    /// (Modbus register 110): the outcome of a stop the edge asked for, not a failure.
    pub fn is_cancelled(&self) -> bool {
        matches!(
            self,
            DriverError::CommandFailed {
                result: CommandResult::Cancelled,
                ..
            }
        )
    }

    /// True when the link itself failed (a reconnect may help), as opposed to the robot
    /// answering with a refusal.
    pub fn is_link_failure(&self) -> bool {
        matches!(
            self,
            DriverError::Connect { .. }
                | DriverError::ConnectTimeout { .. }
                | DriverError::Resolve { .. }
                | DriverError::AnswerTimeout { .. }
                | DriverError::Io { .. }
        )
    }
}

/// Open or close the selected gripper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperAction {
    Open,
    Close,
}

/// What the robot reports about its hardware, in robot-neutral terms.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotHealth {
    pub motors_connected: bool,
    pub calibration_needed: bool,
    pub calibration_in_progress: bool,
    pub hardware_version: i64,
    /// The robot's own error message, empty when none.
    pub error_message: String,
    pub motor_temperatures_c: Vec<i64>,
}

/// What start-up did.
#[derive(Debug, Clone, PartialEq)]
pub struct StartUpReport {
    pub health: RobotHealth,
    /// Calibration was needed and has been run.
    pub calibrated: bool,
    pub tool: Tool,
    pub joints: Joints,
}

/// Connection timing shared by every link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeouts {
    /// How long one TCP connect may take.
    pub connect: Duration,
    /// How long a query's answer may take (moves and calibration have their own).
    pub answer: Duration,
    /// A TCP answer whose end cannot be seen is complete after this much silence.
    pub quiet: Duration,
}

impl Default for Timeouts {
    fn default() -> Self {
        Timeouts {
            connect: Duration::from_millis(2000),
            answer: Duration::from_millis(2000),
            quiet: Duration::from_millis(30),
        }
    }
}

/// Reconnect policy: `attempts` tries, the delay doubling from `initial` up to `max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    pub attempts: u32,
    pub initial: Duration,
    pub max: Duration,
}

impl Default for Backoff {
    fn default() -> Self {
        Backoff {
            attempts: 4,
            initial: Duration::from_millis(100),
            max: Duration::from_millis(2000),
        }
    }
}

impl Backoff {
    /// The delay before attempt `attempt` (0-based; the first attempt has none).
    pub fn delay_before(&self, attempt: u32) -> Duration {
        if attempt == 0 {
            return Duration::ZERO;
        }
        let factor = 1u32
            .checked_shl(attempt.saturating_sub(1).min(16))
            .unwrap_or(u32::MAX);
        self.initial.saturating_mul(factor).min(self.max)
    }
}

/// Connects a TCP stream with the connect timeout, retrying with backoff.
pub(crate) async fn connect_with_backoff(
    link: Link,
    addr: SocketAddr,
    timeouts: &Timeouts,
    backoff: &Backoff,
) -> Result<tokio::net::TcpStream, DriverError> {
    let mut last = DriverError::Connect {
        link,
        addr,
        reason: "no attempt made".to_owned(),
    };
    for attempt in 0..backoff.attempts.max(1) {
        let delay = backoff.delay_before(attempt);
        if !delay.is_zero() {
            tracing::debug!(%link, %addr, attempt, ?delay, "reconnecting after a delay");
            tokio::time::sleep(delay).await;
        }
        match tokio::time::timeout(timeouts.connect, tokio::net::TcpStream::connect(addr)).await {
            Ok(Ok(stream)) => {
                // Small request/answer exchanges: never wait for Nagle.
                let _ = stream.set_nodelay(true);
                return Ok(stream);
            }
            Ok(Err(e)) => {
                last = DriverError::Connect {
                    link,
                    addr,
                    reason: e.to_string(),
                }
            }
            Err(_) => {
                last = DriverError::ConnectTimeout {
                    link,
                    addr,
                    timeout_ms: timeouts.connect.as_millis() as u64,
                }
            }
        }
    }
    Err(last)
}

/// What the edge needs from an arm. Every method takes `&self`: implementations serialise
/// their own connections, so that [`RobotDriver::stop`] can be called while a move is in
/// progress (from the watchdog, from a Stop command) and is never queued behind it.
pub trait RobotDriver: Send + Sync + 'static {
    /// Gets the robot ready for motions: checks the hardware, calibrates when the robot says
    /// so, turns the torque on, selects and checks `tool`, sets the velocity.
    fn start_up(
        &self,
        tool: Tool,
        velocity_percent: u8,
    ) -> impl Future<Output = Result<StartUpReport, DriverError>> + Send;

    /// Sets the arm's velocity, percent of the joint limits (1..=100).
    fn set_velocity(&self, percent: u8) -> impl Future<Output = Result<(), DriverError>> + Send;

    /// Moves along a straight line in joint space to `target` and returns when the robot
    /// reports the move finished: `Ok` on success, the robot's result otherwise (a stop gives
    /// [`DriverError::is_cancelled`]).
    fn move_joints(&self, target: Joints) -> impl Future<Output = Result<(), DriverError>> + Send;

    /// Opens or closes the selected gripper and returns when it has finished.
    fn gripper(&self, action: GripperAction) -> impl Future<Output = Result<(), DriverError>> + Send;

    /// Stops the running motion now. Never waits behind a running command.
    fn stop(&self) -> impl Future<Output = Result<(), DriverError>> + Send;

    /// The arm's current joints.
    fn joints(&self) -> impl Future<Output = Result<Joints, DriverError>> + Send;

    /// The robot's hardware report.
    fn health(&self) -> impl Future<Output = Result<RobotHealth, DriverError>> + Send;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_up_to_the_cap() {
        let b = Backoff {
            attempts: 6,
            initial: Duration::from_millis(100),
            max: Duration::from_millis(500),
        };
        let delays: Vec<u64> = (0..6).map(|a| b.delay_before(a).as_millis() as u64).collect();
        assert_eq!(delays, vec![0, 100, 200, 400, 500, 500]);
        assert_eq!(b.delay_before(40), Duration::from_millis(500));
    }

    #[test]
    fn error_kinds() {
        let cancelled = DriverError::CommandFailed {
            operation: "move".into(),
            result: CommandResult::Cancelled,
            code: 4,
        };
        assert!(cancelled.is_cancelled() && !cancelled.is_link_failure());
        let io = DriverError::Io {
            link: Link::Modbus,
            request: "read".into(),
            reason: "reset".into(),
        };
        assert!(io.is_link_failure() && !io.is_cancelled());
        let text = DriverError::Unparsable {
            request: "GET_JOINTS".into(),
            raw: "GARBAGE".into(),
        }
        .to_string();
        assert!(text.contains("GARBAGE"), "{text}");
    }
}
