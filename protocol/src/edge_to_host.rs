//! Edge → host: the hello (capabilities, site, regions), command lifecycle and joint state.

use crate::envelope::{Message, MessageKind};
use crate::geometry::PolygonInRobot;
use crate::keys::{HostId, RobotId};
use crate::site::{Site, ToolName};
use serde::{Deserialize, Serialize};

/// What an edge controller announces at start, and answers on `edge/hello` as a queryable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub protocol_version: u16,
    pub robot: RobotId,
    /// E.g. `niryo-one-v2`.
    pub arm_model: String,
    pub tool: ToolName,
    pub site: Site,
    pub regions: Regions,
    pub limits: EdgeLimits,
    pub owner: Option<HostId>,
    /// The edge controller's own version, for logs.
    pub software_version: String,
}

impl Message for Hello {
    const KIND: MessageKind = MessageKind::Hello;
}

/// A query for the hello (the reply is a [`Hello`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct HelloRequest {}

impl Message for HelloRequest {
    const KIND: MessageKind = MessageKind::HelloRequest;
}

/// R_A and R_P on the bed plane in the robot frame, for a pillow height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Regions {
    pub pillow_height_m: f64,
    pub resolution_m: f64,
    pub accessible: Vec<PolygonInRobot>,
    pub placeable: Vec<PolygonInRobot>,
}

impl Regions {
    pub fn in_accessible(&self, x_m: f64, y_m: f64) -> bool {
        self.accessible.iter().any(|p| p.contains(x_m, y_m))
    }
    pub fn in_placeable(&self, x_m: f64, y_m: f64) -> bool {
        self.placeable.iter().any(|p| p.contains(x_m, y_m))
    }
}

/// The limits the edge enforces, announced so a host can plan within them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgeLimits {
    pub speed_cap_percent: u8,
    pub watchdog_timeout_ms: u32,
    pub bed_clearance_m: f64,
}

/// The lifecycle of one command, published on `edge/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandStatus {
    pub sender: HostId,
    pub sequence: u64,
    pub state: CommandState,
}

impl Message for CommandStatus {
    const KIND: MessageKind = MessageKind::CommandStatus;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum CommandState {
    Accepted,
    Rejected(RejectReason),
    /// Step `step` of `of` started (1-based), with what it does.
    Progress {
        step: u16,
        of: u16,
        what: String,
    },
    Done,
    /// The robot failed it; carries the robot's own reason.
    Failed(String),
    /// Stopped before the end (stop command, deadman); carries why.
    Aborted(String),
}

/// Why a command was not executed; each names the violated constraint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum RejectReason {
    /// Another command is running.
    Busy { running_sequence: u64 },
    /// The robot is owned by another host.
    NotOwner { owner: Option<HostId> },
    /// The time-to-live ran out before it could start.
    Expired { ttl_ms: u32, waited_ms: u32 },
    /// The point is outside the region the action needs.
    OutsideRegion {
        what: String,
        region: String,
        x_m: f64,
        y_m: f64,
    },
    /// A waypoint needs a joint beyond its limit, or is unreachable.
    Kinematics(String),
    /// The path would bring the gripper too close to the bed.
    BedClearance { z_m: f64, min_z_m: f64 },
    /// Requested speed above the cap.
    SpeedCap { requested: u8, cap: u8 },
    /// A value that cannot be right (NaN, negative size, ...).
    Invalid(String),
    /// The edge is not ready (calibrating, holding after a deadman stop, ...).
    NotReady(String),
}

impl std::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RejectReason::Busy { running_sequence } => {
                write!(f, "busy with command {running_sequence}")
            }
            RejectReason::NotOwner { owner: Some(o) } => write!(f, "robot is owned by {o}"),
            RejectReason::NotOwner { owner: None } => write!(f, "robot has no owner; claim it first"),
            RejectReason::Expired { ttl_ms, waited_ms } => {
                write!(f, "time-to-live {ttl_ms} ms expired after {waited_ms} ms")
            }
            RejectReason::OutsideRegion {
                what,
                region,
                x_m,
                y_m,
            } => {
                write!(f, "{what} ({x_m:.3}, {y_m:.3}) m is outside {region}")
            }
            RejectReason::Kinematics(s) => write!(f, "kinematics: {s}"),
            RejectReason::BedClearance { z_m, min_z_m } => {
                write!(
                    f,
                    "gripper would reach z = {z_m:.3} m, below the {min_z_m:.3} m clearance"
                )
            }
            RejectReason::SpeedCap { requested, cap } => {
                write!(f, "speed {requested}% is over the {cap}% cap")
            }
            RejectReason::Invalid(s) => write!(f, "invalid command: {s}"),
            RejectReason::NotReady(s) => write!(f, "not ready: {s}"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum GripperState {
    Open,
    Closed,
    Moving,
    Unknown,
}

/// The arm's state, ≥ 10 Hz while moving.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub sequence: u64,
    pub joints_rad: [f64; 6],
    pub gripper: GripperState,
    pub moving: bool,
    /// The command being executed, if any.
    pub executing: Option<u64>,
}

impl Message for JointState {
    const KIND: MessageKind = MessageKind::JointState;
}
