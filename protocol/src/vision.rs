//! Host → observers: the pillow estimates of each iteration.

use crate::envelope::{Message, MessageKind};
use crate::geometry::{BedPose, PillowSize};
use serde::{Deserialize, Serialize};

/// An axis-aligned box in the overhead (R2O) image, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoxPx {
    pub centre_u_px: f32,
    pub centre_v_px: f32,
    pub width_px: f32,
    pub height_px: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PillowEstimate {
    /// Kept from one iteration to the next for the same pillow.
    pub pillow_id: u32,
    pub pose: BedPose,
    pub size: PillowSize,
    pub box_in_overhead: BoxPx,
    pub confidence: f32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    pub task_id: u64,
    pub iteration: u32,
    pub frame_sequence: u64,
    pub pillows: Vec<PillowEstimate>,
}

impl Message for Observation {
    const KIND: MessageKind = MessageKind::Observation;
}
