//! Twin control (`pillow/<robot>/sim/...`): reset a scenario, read the ground truth.
//!
//! Only the twin serves these keys, and only benchmarks and tests query them; the pipeline
//! (edge controller, vision host) never does.

use crate::envelope::{Message, MessageKind};
use crate::geometry::{BedPose, PillowSize, Pose3};
use serde::{Deserialize, Serialize};

/// A pillow model: size and pillowcase colour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PillowKind {
    pub name: String,
    pub size: PillowSize,
    pub color_rgb: [u8; 3],
}

impl PillowKind {
    /// The paper's orange pillow: 13 × 20 × 6.5 cm.
    pub fn paper_orange() -> PillowKind {
        PillowKind {
            name: "orange".to_owned(),
            size: PillowSize {
                length_m: 0.20,
                width_m: 0.13,
                height_m: 0.065,
            },
            color_rgb: [235, 120, 30],
        }
    }

    /// The paper's green pillow: 13 × 20 × 7.5 cm.
    pub fn paper_green() -> PillowKind {
        PillowKind {
            name: "green".to_owned(),
            size: PillowSize {
                length_m: 0.20,
                width_m: 0.13,
                height_m: 0.075,
            },
            color_rgb: [70, 170, 60],
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Placement {
    /// Starts and goals given (one goal per pillow at least).
    Explicit {
        starts: Vec<BedPose>,
        goals: Vec<BedPose>,
    },
    /// The paper's protocol (Sec. 4.3): starts uniform over R_A by area, goals in R_P, no two
    /// pillows overlapping at the start or at the goals.
    PaperProtocol,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenario {
    pub seed: u64,
    pub pillows: u8,
    /// Kinds used in order, cycled; empty means the paper's orange and green.
    pub kinds: Vec<PillowKind>,
    /// 0 none, 1 a fold and a toy, 2 folds and toys, 3 heavy.
    pub clutter: u8,
    pub placement: Placement,
}

impl Scenario {
    /// The paper's protocol (starts uniform over R_A, goals in R_P) with the paper's orange and
    /// green pillows: what `pillowctl bench` resets the twin with.
    pub fn paper_protocol(seed: u64, pillows: u8, clutter: u8) -> Scenario {
        Scenario {
            seed,
            pillows,
            kinds: vec![],
            clutter,
            placement: Placement::PaperProtocol,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimReset {
    pub scenario: Scenario,
}

impl Message for SimReset {
    const KIND: MessageKind = MessageKind::SimReset;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SimResetReply {
    Ready {
        starts: Vec<BedPose>,
        goals: Vec<BedPose>,
        kinds: Vec<PillowKind>,
    },
    Invalid {
        field: String,
        reason: String,
    },
}

impl Message for SimResetReply {
    const KIND: MessageKind = MessageKind::SimResetReply;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct TruthRequest {}

impl Message for TruthRequest {
    const KIND: MessageKind = MessageKind::TruthRequest;
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruePillow {
    pub pillow_id: u32,
    pub kind: String,
    /// Centre and long-axis angle from the physics state.
    pub pose: BedPose,
    pub top_z_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    pub sim_time_s: f64,
    pub pillows: Vec<TruePillow>,
    /// The camera's true optical-frame pose in the robot frame.
    pub robot_from_camera: Pose3,
    pub joints_rad: [f64; 6],
}

impl Message for Truth {
    const KIND: MessageKind = MessageKind::Truth;
}
