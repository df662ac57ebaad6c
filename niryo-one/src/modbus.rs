//! The register map of the Niryo One's Modbus TCP server (port 5020, `niryo-one.md` §1b) and
//! its sign-magnitude number encoding.
//!
//! This is the stoppable command path: the edge controller writes targets and start/stop
//! registers and polls the state, the twin serves the same registers. Sharing the addresses,
//! the result codes and the encoding here keeps the two in step. No I/O: a Modbus client or
//! server library does the framing.
//!
//! Holding registers hold the *last command given* (read 0x03, write single 0x06 only); input
//! registers hold the *robot's state* (read 0x04). Addresses start at 0.

/// The robot's Modbus TCP port.
pub const PORT: u16 = 5020;

/// Holding registers: commands (read 0x03, write **single** register 0x06).
pub mod holding {
    /// Joint targets 1-6 at 0..=5, mrad (sign-magnitude).
    pub const JOINT_TARGET_BASE: u16 = 0;
    /// Pose target: x, y, z (mm) at 10..=12, then roll, pitch, yaw (mrad) at 13..=15.
    pub const POSE_TARGET_BASE: u16 = 10;
    /// Write anything: start a joint move to registers 0..=5.
    pub const MOVE_JOINTS: u16 = 100;
    /// Write anything: start a pose move to registers 10..=15.
    pub const MOVE_POSE: u16 = 101;
    /// Write anything: stop the command that Modbus started (not a move from port 40001).
    pub const STOP: u16 = 110;
    /// 1 while a Modbus-started command executes.
    pub const IS_EXECUTING: u16 = 150;
    /// Result of the last Modbus-started command: a [`super::CommandResult`].
    pub const LAST_RESULT: u16 = 151;
    /// Learning mode 1 / 0.
    pub const LEARNING_MODE: u16 = 300;
    /// Request a new calibration.
    pub const CALIBRATION_REQUEST: u16 = 310;
    /// Start an automatic calibration.
    pub const CALIBRATION_START_AUTO: u16 = 311;
    /// Start a manual calibration.
    pub const CALIBRATION_START_MANUAL: u16 = 312;
    /// Gripper open speed, 100..=1000.
    pub const GRIPPER_OPEN_SPEED: u16 = 401;
    /// Gripper close speed, 100..=1000.
    pub const GRIPPER_CLOSE_SPEED: u16 = 402;
    /// Select a tool by robot-side id ([`crate::Tool::robot_id`]; 0 detaches).
    pub const SELECT_TOOL: u16 = 500;
    /// Open the gripper with the id written.
    pub const OPEN_GRIPPER: u16 = 510;
    /// Close the gripper with the id written.
    pub const CLOSE_GRIPPER: u16 = 511;

    /// The holding register of joint `joint` (1..=6) target.
    pub fn joint_target(joint: usize) -> Option<u16> {
        (1..=6)
            .contains(&joint)
            .then(|| JOINT_TARGET_BASE + joint as u16 - 1)
    }
}

/// Input registers: the robot's state (read 0x04), refreshed from ROS topics.
pub mod input {
    /// Current joints 1-6 at 0..=5, mrad (from `/joint_states`, 50 Hz).
    pub const CURRENT_JOINTS_BASE: u16 = 0;
    /// Current tool_link position x, y, z (mm) at 10..=12, roll, pitch, yaw (mrad) at 13..=15.
    pub const CURRENT_POSE_BASE: u16 = 10;
    /// Selected tool id.
    pub const SELECTED_TOOL: u16 = 200;
    /// Learning mode 1 / 0.
    pub const LEARNING_MODE: u16 = 300;
    /// Joystick enabled 1 / 0.
    pub const JOYSTICK: u16 = 301;
    /// Motors connection up 1 / 0.
    pub const MOTORS_CONNECTED: u16 = 400;
    /// Calibration needed 1 / 0.
    pub const CALIBRATION_NEEDED: u16 = 401;
    /// Calibration in progress 1 / 0.
    pub const CALIBRATION_IN_PROGRESS: u16 = 402;
    /// Raspberry Pi temperature, °C.
    pub const RPI_TEMPERATURE: u16 = 403;
    /// Hardware version (1 or 2).
    pub const HARDWARE_VERSION: u16 = 409;
}

/// Holding register 151: the result of the last Modbus-started command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum CommandResult {
    /// 0: no command has finished yet.
    None,
    /// 1
    Success,
    /// 2: rejected before execution (invalid parameters, calibration needed, ...).
    Rejected,
    /// 3
    Aborted,
    /// 4: cancelled (register 110).
    Cancelled,
    /// 5
    UnexpectedError,
    /// 6: the command ran past 15 s.
    Timeout,
    /// 7
    InternalError,
}

impl CommandResult {
    pub const ALL: [CommandResult; 8] = [
        CommandResult::None,
        CommandResult::Success,
        CommandResult::Rejected,
        CommandResult::Aborted,
        CommandResult::Cancelled,
        CommandResult::UnexpectedError,
        CommandResult::Timeout,
        CommandResult::InternalError,
    ];

    /// The register value.
    pub fn to_u16(self) -> u16 {
        match self {
            CommandResult::None => 0,
            CommandResult::Success => 1,
            CommandResult::Rejected => 2,
            CommandResult::Aborted => 3,
            CommandResult::Cancelled => 4,
            CommandResult::UnexpectedError => 5,
            CommandResult::Timeout => 6,
            CommandResult::InternalError => 7,
        }
    }

    /// The result a register value stands for, if any.
    pub fn from_u16(value: u16) -> Option<CommandResult> {
        CommandResult::ALL.into_iter().find(|r| r.to_u16() == value)
    }
}

impl From<CommandResult> for u16 {
    fn from(result: CommandResult) -> u16 {
        result.to_u16()
    }
}

impl TryFrom<u16> for CommandResult {
    type Error = RangeError;

    fn try_from(value: u16) -> Result<CommandResult, RangeError> {
        CommandResult::from_u16(value).ok_or(RangeError::UnknownResult(value))
    }
}

/// Largest magnitude a sign-magnitude register holds.
pub const MAX_MAGNITUDE: i32 = 32767;

/// A value that does not fit a register.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RangeError {
    #[error("{0} does not fit a sign-magnitude register (|v| <= 32767)")]
    OutOfRange(i64),
    #[error("{0} is not a finite number")]
    NotFinite(f64),
    #[error("{0} is not a command result code (0..=7)")]
    UnknownResult(u16),
}

/// Encodes `value` sign-magnitude: 0..=32767 as is, a negative v as 32768 + |v|.
pub fn encode_sm(value: i32) -> Result<u16, RangeError> {
    let magnitude = value.unsigned_abs();
    if magnitude > MAX_MAGNITUDE as u32 {
        return Err(RangeError::OutOfRange(i64::from(value)));
    }
    // magnitude <= 32767, so it fits.
    let magnitude = magnitude as u16;
    Ok(if value < 0 { 0x8000 | magnitude } else { magnitude })
}

/// Decodes a sign-magnitude register: bit 15 is the sign. 0x8000 (-0) decodes as 0.
pub fn decode_sm(register: u16) -> i32 {
    let magnitude = i32::from(register & 0x7FFF);
    if register & 0x8000 != 0 {
        -magnitude
    } else {
        magnitude
    }
}

/// Rounds a float to the nearest integer that a register can hold.
fn round_to_register(value: f64) -> Result<u16, RangeError> {
    if !value.is_finite() {
        return Err(RangeError::NotFinite(value));
    }
    let rounded = value.round();
    if rounded.abs() > f64::from(MAX_MAGNITUDE) {
        return Err(RangeError::OutOfRange(rounded as i64));
    }
    encode_sm(rounded as i32)
}

/// An angle in radians as a milliradian register (rounded to the nearest mrad).
pub fn rad_to_mrad_register(angle_rad: f64) -> Result<u16, RangeError> {
    round_to_register(angle_rad * 1000.0)
}

/// A milliradian register as radians.
pub fn mrad_register_to_rad(register: u16) -> f64 {
    f64::from(decode_sm(register)) / 1000.0
}

/// A length in metres as a millimetre register (rounded to the nearest mm).
pub fn m_to_mm_register(length_m: f64) -> Result<u16, RangeError> {
    round_to_register(length_m * 1000.0)
}

/// A millimetre register as metres.
pub fn mm_register_to_m(register: u16) -> f64 {
    f64::from(decode_sm(register)) / 1000.0
}

/// The six joint registers (0..=5) for a joint target.
pub fn joints_to_registers(joints_rad: &[f64; 6]) -> Result<[u16; 6], RangeError> {
    let mut out = [0u16; 6];
    for (r, q) in out.iter_mut().zip(joints_rad) {
        *r = rad_to_mrad_register(*q)?;
    }
    Ok(out)
}

/// Joints from the six joint registers.
pub fn registers_to_joints(registers: &[u16; 6]) -> [f64; 6] {
    registers.map(mrad_register_to_rad)
}

/// The six pose registers (10..=15) for a pose `[x, y, z, roll, pitch, yaw]` (m, rad).
pub fn pose_to_registers(xyz_rpy: &[f64; 6]) -> Result<[u16; 6], RangeError> {
    let mut out = [0u16; 6];
    for (i, (r, v)) in out.iter_mut().zip(xyz_rpy).enumerate() {
        *r = if i < 3 {
            m_to_mm_register(*v)?
        } else {
            rad_to_mrad_register(*v)?
        };
    }
    Ok(out)
}

/// A pose `[x, y, z, roll, pitch, yaw]` (m, rad) from the six pose registers.
pub fn registers_to_pose(registers: &[u16; 6]) -> [f64; 6] {
    let mut out = [0.0; 6];
    for (i, (v, r)) in out.iter_mut().zip(registers).enumerate() {
        *v = if i < 3 {
            mm_register_to_m(*r)
        } else {
            mrad_register_to_rad(*r)
        };
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn register_map_matches_the_document() {
        assert_eq!(holding::JOINT_TARGET_BASE, 0);
        assert_eq!(holding::joint_target(6), Some(5));
        assert_eq!(holding::joint_target(0), None);
        assert_eq!(holding::joint_target(7), None);
        assert_eq!(holding::POSE_TARGET_BASE, 10);
        assert_eq!(
            (holding::MOVE_JOINTS, holding::MOVE_POSE, holding::STOP),
            (100, 101, 110)
        );
        assert_eq!((holding::IS_EXECUTING, holding::LAST_RESULT), (150, 151));
        assert_eq!(holding::LEARNING_MODE, 300);
        assert_eq!(
            (
                holding::CALIBRATION_REQUEST,
                holding::CALIBRATION_START_AUTO,
                holding::CALIBRATION_START_MANUAL
            ),
            (310, 311, 312)
        );
        assert_eq!(
            (holding::GRIPPER_OPEN_SPEED, holding::GRIPPER_CLOSE_SPEED),
            (401, 402)
        );
        assert_eq!(
            (
                holding::SELECT_TOOL,
                holding::OPEN_GRIPPER,
                holding::CLOSE_GRIPPER
            ),
            (500, 510, 511)
        );
        assert_eq!((input::CURRENT_JOINTS_BASE, input::CURRENT_POSE_BASE), (0, 10));
        assert_eq!(input::SELECTED_TOOL, 200);
        assert_eq!((input::LEARNING_MODE, input::JOYSTICK), (300, 301));
        assert_eq!(
            (
                input::MOTORS_CONNECTED,
                input::CALIBRATION_NEEDED,
                input::CALIBRATION_IN_PROGRESS
            ),
            (400, 401, 402)
        );
        assert_eq!((input::RPI_TEMPERATURE, input::HARDWARE_VERSION), (403, 409));
    }

    #[test]
    fn command_results_round_trip() {
        for (i, r) in CommandResult::ALL.into_iter().enumerate() {
            assert_eq!(u16::from(r), i as u16);
            assert_eq!(CommandResult::try_from(i as u16), Ok(r));
        }
        assert_eq!(CommandResult::from_u16(6), Some(CommandResult::Timeout));
        assert_eq!(CommandResult::try_from(8), Err(RangeError::UnknownResult(8)));
    }

    #[test]
    fn sign_magnitude_is_not_twos_complement() {
        assert_eq!(encode_sm(0), Ok(0));
        assert_eq!(encode_sm(5), Ok(5));
        assert_eq!(encode_sm(-5), Ok(32768 + 5));
        assert_eq!(encode_sm(32767), Ok(32767));
        assert_eq!(encode_sm(-32767), Ok(65535));
        assert_eq!(encode_sm(32768), Err(RangeError::OutOfRange(32768)));
        assert_eq!(encode_sm(-32768), Err(RangeError::OutOfRange(-32768)));
        assert_eq!(
            encode_sm(i32::MIN),
            Err(RangeError::OutOfRange(i64::from(i32::MIN)))
        );
        assert_eq!(decode_sm(32773), -5);
        assert_eq!(decode_sm(0x8000), 0);
        assert_eq!(decode_sm(65535), -32767);
    }

    #[test]
    fn unit_helpers_round_to_the_register_unit() {
        assert_eq!(rad_to_mrad_register(-1.397485), Ok(32768 + 1397));
        assert_eq!(rad_to_mrad_register(0.640187), Ok(640));
        assert!((mrad_register_to_rad(32768 + 1397) + 1.397).abs() < 1e-12);
        assert_eq!(m_to_mm_register(0.2452), Ok(245));
        assert_eq!(m_to_mm_register(-0.0245), Ok(32768 + 25));
        assert!((mm_register_to_m(245) - 0.245).abs() < 1e-12);
        assert!(matches!(
            rad_to_mrad_register(f64::NAN),
            Err(RangeError::NotFinite(_))
        ));
        assert!(matches!(
            m_to_mm_register(40.0),
            Err(RangeError::OutOfRange(40000))
        ));
        let pose = [0.2452, 0.0, 0.4175, 0.0, -1.2, 3.0];
        let back = registers_to_pose(&pose_to_registers(&pose).unwrap());
        for (a, b) in pose.iter().zip(back) {
            assert!((a - b).abs() <= 0.0005 + 1e-12);
        }
        let q = [0.0, 0.640187, -1.397485, 3.05433, -1.74533, 2.57436];
        let back = registers_to_joints(&joints_to_registers(&q).unwrap());
        for (a, b) in q.iter().zip(back) {
            assert!((a - b).abs() <= 0.0005 + 1e-12);
        }
    }

    proptest! {
        #[test]
        fn sign_magnitude_round_trips(v in -32767i32..=32767) {
            let r = encode_sm(v).unwrap();
            prop_assert_eq!(decode_sm(r), v);
            prop_assert_eq!(r & 0x8000 != 0, v < 0);
        }

        #[test]
        fn every_register_decodes_and_re_encodes(r in any::<u16>()) {
            let v = decode_sm(r);
            let back = encode_sm(v).unwrap();
            // Only -0 (0x8000) changes: it comes back as +0.
            prop_assert!(back == r || (r == 0x8000 && back == 0));
        }

        #[test]
        fn out_of_range_values_are_refused(v in prop_oneof![i32::MIN..=-32768, 32768..=i32::MAX]) {
            prop_assert!(encode_sm(v).is_err());
        }
    }
}
