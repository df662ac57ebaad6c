//! The Niryo One's end effectors: one enum for the names the TCP server speaks, the ids the
//! Modbus server and ROS use, and the grasp points the kinematics need.
//!
//! Kept apart from the protocol modules because all three ([`crate::kinematics`],
//! [`crate::tcp`], [`crate::modbus`]) name tools and must agree on them.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// The calibration marker's centre in the tool_link frame: a 16 mm square on the back of the
/// gripper, facing up when the gripper points down. The vision host's PnP calibration reads
/// the arm's joints and puts the marker here; the twin draws it here.
pub const CALIBRATION_MARKER_IN_TOOL_M: [f64; 3] = [0.045, 0.0, 0.028];

/// The calibration marker's centre in the robot frame for the arm at `joints`.
pub fn calibration_marker_in_robot(joints: &crate::kinematics::Joints) -> Point3<f64> {
    let [x, y, z] = CALIBRATION_MARKER_IN_TOOL_M;
    crate::kinematics::forward(joints) * Point3::new(x, y, z)
}

/// A tool the 2.x software knows.
///
/// The robot-side ids are those of `niryo_one_python_api` (`TOOL_NONE = 0`,
/// `TOOL_GRIPPER_1_ID = 11` ... `TOOL_ELECTROMAGNET_1_ID = 30`, `TOOL_VACUUM_PUMP_1_ID = 31`),
/// used by Modbus holding register 500 and input register 200.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Tool {
    /// No tool: the "grasp point" is the tool_link origin itself.
    #[serde(rename = "NONE")]
    None,
    /// The standard gripper.
    #[serde(rename = "GRIPPER_1")]
    Gripper1,
    /// The large gripper.
    #[serde(rename = "GRIPPER_2")]
    Gripper2,
    /// The adaptive gripper.
    #[serde(rename = "GRIPPER_3")]
    Gripper3,
    #[serde(rename = "ELECTROMAGNET_1")]
    Electromagnet1,
    #[serde(rename = "VACUUM_PUMP_1")]
    VacuumPump1,
}

impl Tool {
    /// Every tool, in the order of the 2.x documentation.
    pub const ALL: [Tool; 6] = [
        Tool::None,
        Tool::Gripper1,
        Tool::Gripper2,
        Tool::Gripper3,
        Tool::Electromagnet1,
        Tool::VacuumPump1,
    ];

    /// The name the TCP server uses (`GRIPPER_1`, ...).
    pub fn wire_name(self) -> &'static str {
        match self {
            Tool::None => "NONE",
            Tool::Gripper1 => "GRIPPER_1",
            Tool::Gripper2 => "GRIPPER_2",
            Tool::Gripper3 => "GRIPPER_3",
            Tool::Electromagnet1 => "ELECTROMAGNET_1",
            Tool::VacuumPump1 => "VACUUM_PUMP_1",
        }
    }

    /// The tool named `name` on the wire (exact, case-sensitive, as the robot compares).
    pub fn from_wire_name(name: &str) -> Option<Tool> {
        Tool::ALL.into_iter().find(|t| t.wire_name() == name)
    }

    /// The robot-side tool id (Modbus registers 500 / 200, ROS `change_tool`).
    pub fn robot_id(self) -> u16 {
        match self {
            Tool::None => 0,
            Tool::Gripper1 => 11,
            Tool::Gripper2 => 12,
            Tool::Gripper3 => 13,
            Tool::Electromagnet1 => 30,
            Tool::VacuumPump1 => 31,
        }
    }

    /// The tool with robot-side id `id`.
    pub fn from_robot_id(id: u16) -> Option<Tool> {
        Tool::ALL.into_iter().find(|t| t.robot_id() == id)
    }

    /// True for the three grippers (the tools OPEN_GRIPPER / CLOSE_GRIPPER accept).
    pub fn is_gripper(self) -> bool {
        matches!(self, Tool::Gripper1 | Tool::Gripper2 | Tool::Gripper3)
    }

    /// The grasp point (between the fingertips) in the tool_link frame, metres.
    ///
    /// From `niryo-one.md` §2 (derived from Niryo's grip files). [`Tool::None`] grasps at the
    /// tool_link origin. The electromagnet and the vacuum pump have no documented offset:
    /// `None`, so that nobody plans with a made-up one.
    pub fn grasp_offset_in_tool_m(self) -> Option<Vector3<f64>> {
        match self {
            Tool::None => Some(Vector3::zeros()),
            Tool::Gripper1 => Some(Vector3::new(0.085, 0.0, -0.0075)),
            Tool::Gripper2 => Some(Vector3::new(0.117, 0.0, -0.0125)),
            Tool::Gripper3 => Some(Vector3::new(0.130, 0.0, -0.0175)),
            Tool::Electromagnet1 | Tool::VacuumPump1 => None,
        }
    }
}

impl std::fmt::Display for Tool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.wire_name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_ids_round_trip() {
        for t in Tool::ALL {
            assert_eq!(Tool::from_wire_name(t.wire_name()), Some(t));
            assert_eq!(Tool::from_robot_id(t.robot_id()), Some(t));
        }
        assert_eq!(Tool::from_wire_name("gripper_1"), None);
        assert_eq!(Tool::from_robot_id(14), None);
        assert_eq!(Tool::Gripper1.robot_id(), 11);
        assert_eq!(Tool::Gripper3.robot_id(), 13);
    }

    #[test]
    fn no_wire_name_is_a_prefix_of_another() {
        // The answer parser relies on this to know when GET_CURRENT_TOOL_ID is complete.
        for a in Tool::ALL {
            for b in Tool::ALL {
                if a != b {
                    assert!(!b.wire_name().starts_with(a.wire_name()), "{a} / {b}");
                }
            }
        }
    }

    #[test]
    fn grasp_offsets_follow_the_table() {
        let g1 = Tool::Gripper1.grasp_offset_in_tool_m().unwrap();
        assert_eq!(g1, Vector3::new(0.085, 0.0, -0.0075));
        assert!(Tool::VacuumPump1.grasp_offset_in_tool_m().is_none());
        assert_eq!(Tool::None.grasp_offset_in_tool_m().unwrap(), Vector3::zeros());
    }
}
