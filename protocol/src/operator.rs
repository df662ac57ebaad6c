//! Operator ↔ host: tasks (goal poses, as a query whose reply accepts or rejects) and task
//! progress, which `pillowctl watch` reads.

use crate::envelope::{Message, MessageKind};
use crate::geometry::{BedPose, Tolerance};
use crate::keys::RobotId;
use serde::{Deserialize, Serialize};

/// Which placement method to use, selectable everywhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Strategy {
    /// The paper's process as published.
    Paper,
    /// This project's improvements.
    #[default]
    Default,
}

/// Place the pillows on these goals.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRequest {
    pub task_id: u64,
    pub goals: Vec<BedPose>,
    pub tolerance: Tolerance,
    pub strategy: Strategy,
    pub max_actions_per_pillow: u16,
    pub max_actions: u16,
}

impl Message for TaskRequest {
    const KIND: MessageKind = MessageKind::TaskRequest;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TaskReply {
    Accepted { task_id: u64 },
    Rejected { task_id: u64, reason: String },
}

impl Message for TaskReply {
    const KIND: MessageKind = MessageKind::TaskReply;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TaskState {
    Running,
    Finished,
    Stopped(String),
    Failed(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PillowOutcome {
    Pending,
    Placed,
    Unreachable,
    GaveUp,
    /// Seen earlier in the task, not in view now (looked again twice): e.g. off the bed.
    Lost,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PillowProgress {
    pub pillow_id: u32,
    pub goal_index: Option<u16>,
    pub estimate: Option<BedPose>,
    pub outcome: PillowOutcome,
    pub actions: u16,
}

/// Published on `vision/progress` after every step of a task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskProgress {
    pub robot: RobotId,
    pub task_id: u64,
    pub state: TaskState,
    pub iteration: u32,
    pub actions: u32,
    pub pillows: Vec<PillowProgress>,
    pub message: String,
}

impl Message for TaskProgress {
    const KIND: MessageKind = MessageKind::TaskProgress;
}
