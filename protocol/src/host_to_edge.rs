//! Host → edge: macro-action commands and the owner's heartbeat.
//!
//! Every command carries the sender's id, a sequence number and a time-to-live that the edge
//! counts from *arrival* on its own clock: no absolute timestamps cross machines. The edge
//! validates everything here again (regions, limits, clearance, speed): these types only carry.

use crate::envelope::{Message, MessageKind};
use crate::geometry::{BedPose, PillowSize, PointInRobot3};
use crate::keys::HostId;
use serde::{Deserialize, Serialize};

/// One request to the edge controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Who sends it: the owning host, or an operator for `Stop`.
    pub sender: HostId,
    /// Strictly increasing per sender; a repeated number is not executed again.
    pub sequence: u64,
    /// How long after arrival the command may still start, ms.
    pub ttl_ms: u32,
    pub action: Action,
}

impl Message for Command {
    const KIND: MessageKind = MessageKind::Command;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Action {
    /// Become the robot's owner (accepted when it has none, or already is this sender).
    Claim,
    /// Give the robot up.
    Release,
    PillowMove(PillowMove),
    PillowDrag(PillowDrag),
    /// Put the gripper marker at a point above the bed (calibration).
    PointMove(PointMove),
    /// Go to the pose that leaves the camera's view of the bed clear.
    Park,
    /// Accepted from the owner or an operator at any time; preempts what runs.
    Stop,
}

/// What the host believes about the pillow it asks the edge to handle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PillowRef {
    pub id: u32,
    pub pose: BedPose,
    pub size: PillowSize,
}

/// Grasp the top of the pillow from above, slide it at constant height to `target` while turning
/// joint 6, release, retract (paper Sec. 3.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PillowMove {
    pub pillow: PillowRef,
    pub target: BedPose,
    /// Grasp point relative to the estimated centre, in the pillow's frame (x along the long
    /// edge), m. Zero is the paper's centre grasp.
    pub grasp_offset_m: [f64; 2],
    /// An intermediate pose the grasp passes through before `target` (an overshoot), if any.
    pub via: Option<BedPose>,
    /// Joint speed, percent of the limits; the edge caps it.
    pub speed_percent: u8,
}

/// Side grasp at the edge facing the robot, pull the pillow towards the robot so its centre
/// ends at `target`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PillowDrag {
    pub pillow: PillowRef,
    /// Where the pillow's centre should end (inside the placeable region).
    pub target: BedPose,
    /// How far along the grasped edge the side grasp moves from the edge's middle, m
    /// (positive: anticlockwise round the pillow seen from above; the edge keeps it 3 cm from
    /// the corners; a grasp along the line from the base moves across that line). Zero is the
    /// paper's grasp at the middle.
    pub grasp_shift_m: f64,
    pub speed_percent: u8,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointMove {
    pub marker_in_robot: PointInRobot3,
    pub speed_percent: u8,
}

/// The owner's "still here", ~10 Hz, from a task that inference cannot stall.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub sender: HostId,
    pub sequence: u64,
}

impl Message for Heartbeat {
    const KIND: MessageKind = MessageKind::Heartbeat;
}
