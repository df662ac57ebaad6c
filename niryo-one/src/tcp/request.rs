//! Requests: the client writes them with [`Request::to_wire`], the server reads them with
//! [`parse_request`] and answers a refusal with [`RequestError::answer_text`], byte for byte as
//! `niryo_one_tcp_server` 2.x does.

use super::answer::{Answer, AnswerShape};
use super::{format_float, parse_python_float, parse_python_int, rstrip_crlf};
use crate::tool::Tool;

/// Every command name the 2.x server knows. Those without a [`Request`] variant are answered
/// [`RequestError::NotServed`] by this crate's server side.
pub const KNOWN_COMMANDS: [&str; 40] = [
    "CALIBRATE",
    "SET_LEARNING_MODE",
    "MOVE_JOINTS",
    "MOVE_POSE",
    "SHIFT_POSE",
    "SET_ARM_MAX_VELOCITY",
    "ENABLE_JOYSTICK",
    "SET_PIN_MODE",
    "DIGITAL_WRITE",
    "DIGITAL_READ",
    "CHANGE_TOOL",
    "OPEN_GRIPPER",
    "CLOSE_GRIPPER",
    "PULL_AIR_VACUUM_PUMP",
    "PUSH_AIR_VACUUM_PUMP",
    "SETUP_ELECTROMAGNET",
    "ACTIVATE_ELECTROMAGNET",
    "DEACTIVATE_ELECTROMAGNET",
    "GET_JOINTS",
    "GET_POSE",
    "GET_HARDWARE_STATUS",
    "GET_LEARNING_MODE",
    "GET_DIGITAL_IO_STATE",
    "GET_IMAGE_COMPRESSED",
    "CREATE_WORKSPACE",
    "REMOVE_WORKSPACE",
    "GET_TARGET_POSE_FROM_REL",
    "GET_TARGET_POSE_FROM_CAM",
    "DETECT_OBJECT",
    "GET_CURRENT_TOOL_ID",
    "GET_WORKSPACE_RATIO",
    "GET_WORKSPACE_LIST",
    "VISION_PICK",
    "MOVE_TO_OBJECT",
    "PICK_FROM_POSE",
    "PLACE_FROM_POSE",
    "SET_CONVEYOR",
    "CONTROL_CONVEYOR",
    "UPDATE_CONVEYOR_ID",
    "GET_CALIBRATION_OBJECT",
];

/// The joint ranges the robot's command validator checks for MOVE_JOINTS ([lower, upper] per
/// joint, rad): the URDF limits except joint 2, which it accepts down to -1.91986 rad
/// (`niryo-one.md` §2). Motion planning should use the stricter
/// [`crate::kinematics::JointLimits::NIRYO_ONE_V2`]. (The robot's own roundings, hence the
/// clippy allowance.)
#[allow(clippy::approx_constant)]
pub const ROBOT_VALIDATOR_JOINT_LIMITS_RAD: [[f64; 2]; 6] = [
    [-3.05433, 3.05433],
    [-1.91986, 0.640187],
    [-1.397485, 1.570796],
    [-3.05433, 3.05433],
    [-1.74533, 1.91986],
    [-2.57436, 2.57436],
];

/// MOVE_POSE position bounds the robot validates (m).
pub const MAX_POSE_XY_M: f64 = 0.5;
pub const MIN_POSE_Z_M: f64 = -0.15;
pub const MAX_POSE_Z_M: f64 = 0.65;

/// Gripper speeds accepted by this crate (`niryo-one.md` §1: 100..1000, never 0).
pub const MIN_GRIPPER_SPEED: u16 = 100;
pub const MAX_GRIPPER_SPEED: u16 = 1000;

/// CALIBRATE's mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrateMode {
    Auto,
    Manual,
}

impl CalibrateMode {
    pub fn wire_name(self) -> &'static str {
        match self {
            CalibrateMode::Auto => "AUTO",
            CalibrateMode::Manual => "MANUAL",
        }
    }
}

/// SHIFT_POSE's axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShiftAxis {
    X,
    Y,
    Z,
    Roll,
    Pitch,
    Yaw,
}

impl ShiftAxis {
    pub const ALL: [ShiftAxis; 6] = [
        ShiftAxis::X,
        ShiftAxis::Y,
        ShiftAxis::Z,
        ShiftAxis::Roll,
        ShiftAxis::Pitch,
        ShiftAxis::Yaw,
    ];

    pub fn wire_name(self) -> &'static str {
        match self {
            ShiftAxis::X => "X",
            ShiftAxis::Y => "Y",
            ShiftAxis::Z => "Z",
            ShiftAxis::Roll => "ROLL",
            ShiftAxis::Pitch => "PITCH",
            ShiftAxis::Yaw => "YAW",
        }
    }

    fn from_wire_name(name: &str) -> Option<ShiftAxis> {
        ShiftAxis::ALL.into_iter().find(|a| a.wire_name() == name)
    }
}

/// A request the pillow process sends (the commands of `niryo-one.md` §1).
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    Calibrate(CalibrateMode),
    /// true = learning mode on (torque off).
    SetLearningMode(bool),
    /// Percent of the joint velocity limits, 1..=100.
    SetArmMaxVelocity(u8),
    /// Joints 1-6, rad.
    MoveJoints([f64; 6]),
    /// tool_link pose in base_link: x, y, z (m), roll, pitch, yaw (rad).
    MovePose([f64; 6]),
    /// Relative move along or about one axis: m or rad, non-zero, within [-1, 1].
    ShiftPose(ShiftAxis, f64),
    ChangeTool(Tool),
    /// Gripper and speed (100..=1000).
    OpenGripper(Tool, u16),
    CloseGripper(Tool, u16),
    GetJoints,
    GetPose,
    GetHardwareStatus,
    GetLearningMode,
    GetCurrentToolId,
}

fn join_floats(values: &[f64]) -> String {
    values
        .iter()
        .map(|v| format_float(*v))
        .collect::<Vec<_>>()
        .join(",")
}

fn wire_bool(value: bool) -> &'static str {
    if value { "TRUE" } else { "FALSE" }
}

impl Request {
    /// The command name.
    pub fn name(&self) -> &'static str {
        match self {
            Request::Calibrate(_) => "CALIBRATE",
            Request::SetLearningMode(_) => "SET_LEARNING_MODE",
            Request::SetArmMaxVelocity(_) => "SET_ARM_MAX_VELOCITY",
            Request::MoveJoints(_) => "MOVE_JOINTS",
            Request::MovePose(_) => "MOVE_POSE",
            Request::ShiftPose(..) => "SHIFT_POSE",
            Request::ChangeTool(_) => "CHANGE_TOOL",
            Request::OpenGripper(..) => "OPEN_GRIPPER",
            Request::CloseGripper(..) => "CLOSE_GRIPPER",
            Request::GetJoints => "GET_JOINTS",
            Request::GetPose => "GET_POSE",
            Request::GetHardwareStatus => "GET_HARDWARE_STATUS",
            Request::GetLearningMode => "GET_LEARNING_MODE",
            Request::GetCurrentToolId => "GET_CURRENT_TOOL_ID",
        }
    }

    /// The exact text to send (no terminator).
    pub fn to_wire(&self) -> String {
        let name = self.name();
        match self {
            Request::Calibrate(mode) => format!("{name}:{}", mode.wire_name()),
            Request::SetLearningMode(on) => format!("{name}:{}", wire_bool(*on)),
            Request::SetArmMaxVelocity(percent) => format!("{name}:{percent}"),
            Request::MoveJoints(values) | Request::MovePose(values) => {
                format!("{name}:{}", join_floats(values))
            }
            Request::ShiftPose(axis, value) => {
                format!("{name}:{},{}", axis.wire_name(), format_float(*value))
            }
            Request::ChangeTool(tool) => format!("{name}:{}", tool.wire_name()),
            Request::OpenGripper(tool, speed) | Request::CloseGripper(tool, speed) => {
                format!("{name}:{},{speed}", tool.wire_name())
            }
            Request::GetJoints
            | Request::GetPose
            | Request::GetHardwareStatus
            | Request::GetLearningMode
            | Request::GetCurrentToolId => name.to_owned(),
        }
    }

    /// What a successful answer to this request looks like.
    pub fn answer_shape(&self) -> AnswerShape {
        match self {
            Request::GetJoints | Request::GetPose => AnswerShape::Floats(6),
            Request::GetHardwareStatus => AnswerShape::HardwareStatus,
            Request::GetLearningMode => AnswerShape::Bool,
            Request::GetCurrentToolId => AnswerShape::ToolName,
            _ => AnswerShape::Empty,
        }
    }

    /// The checks the robot applies to the values after parsing (its Python API and motion
    /// commander), with the robot's reasons. On the robot they come after the state checks
    /// (calibration, learning mode, busy), so a server that models state runs
    /// [`parse_request_syntax`], its state checks, then this. A client can run it before
    /// sending.
    pub fn validate(&self) -> Result<(), RequestError> {
        let name = self.name();
        let rejected = |reason: String| {
            Err(RequestError::Rejected {
                name: name.to_owned(),
                reason,
            })
        };
        match self {
            Request::SetArmMaxVelocity(percent) => {
                if *percent > 100 {
                    return Err(RequestError::ExpectedChoice {
                        name: name.to_owned(),
                        choices: "[0 => 100]",
                        given: percent.to_string(),
                    });
                }
                if *percent == 0 {
                    return rejected("Value must be between 1 and 100".to_owned());
                }
            }
            Request::MoveJoints(q) => {
                if q.iter().any(|v| !v.is_finite()) {
                    return rejected(
                        "Goal has been rejected : joint values must be finite numbers".to_owned(),
                    );
                }
                for (i, (v, [lo, hi])) in q.iter().zip(ROBOT_VALIDATOR_JOINT_LIMITS_RAD).enumerate() {
                    if *v < lo || *v > hi {
                        return rejected(format!(
                            "Goal has been rejected : joint {} not in range ( {} , {} )",
                            i + 1,
                            format_float(lo),
                            format_float(hi)
                        ));
                    }
                }
            }
            Request::MovePose(pose) => {
                if pose.iter().any(|v| !v.is_finite()) {
                    return rejected(
                        "Goal has been rejected : pose values must be finite numbers".to_owned(),
                    );
                }
                let bounds = [
                    ("x", -MAX_POSE_XY_M, MAX_POSE_XY_M),
                    ("y", -MAX_POSE_XY_M, MAX_POSE_XY_M),
                    ("z", MIN_POSE_Z_M, MAX_POSE_Z_M),
                ];
                for (v, (axis, lo, hi)) in pose.iter().zip(bounds) {
                    if *v < lo || *v > hi {
                        return rejected(format!(
                            "Goal has been rejected : {axis} not in range ( {} , {} )",
                            format_float(lo),
                            format_float(hi)
                        ));
                    }
                }
            }
            Request::ShiftPose(_, value)
                if !(value.is_finite() && *value != 0.0 && (-1.0..=1.0).contains(value)) =>
            {
                return rejected(
                    "Goal has been rejected : shift value can't be null and < -1 or > 1".to_owned(),
                );
            }
            Request::OpenGripper(_, speed) | Request::CloseGripper(_, speed)
                if !(MIN_GRIPPER_SPEED..=MAX_GRIPPER_SPEED).contains(speed) =>
            {
                return rejected(gripper_speed_reason());
            }
            _ => {}
        }
        Ok(())
    }
}

fn gripper_speed_reason() -> String {
    format!("Goal has been rejected : gripper speed must be in ( {MIN_GRIPPER_SPEED} , {MAX_GRIPPER_SPEED} )")
}

/// Why the server refuses a request. [`RequestError::answer_text`] is the robot's answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    /// The text holds two or more `:`. Answer: `<whole text>:KO,Incorrect command format.`
    #[error("request {text:?} holds more than one ':'")]
    IncorrectFormat { text: String },
    /// Answer: `NAME: KO,"Unknown command"` (with the space).
    #[error("unknown command {name:?}")]
    UnknownCommand { name: String },
    /// A 2.x command this crate does not model. Answer (this crate's, not the robot's):
    /// `NAME:KO,"NAME is not served by this server"`.
    #[error("command {name} is not served by this server")]
    NotServed { name: String },
    /// Parameters given to a getter, or none to a command that needs some (also what the robot
    /// answers when a float list does not parse). Answer:
    /// `NAME:KO,"Incorrect number of parameter(s) given."`
    #[error("{name}: incorrect number of parameter(s) given")]
    IncorrectParameterCount { name: String },
    /// A list of the wrong length. Answer: `NAME:KO,"6 parameters expected, given: 5"`.
    #[error("{name}: {expected} parameters expected, given: {given}")]
    ParametersExpected {
        name: String,
        expected: usize,
        given: usize,
    },
    /// A value not among the allowed ones. Answer:
    /// `NAME:KO,"Expected one of the following: [MANUAL, AUTO].\nGiven: X"` (a real newline).
    #[error("{name}: expected one of {choices}, given {given:?}")]
    ExpectedChoice {
        name: String,
        choices: &'static str,
        given: String,
    },
    /// A value of the wrong type. Answer: `NAME:KO,"Expected the following type: integer.\nGiven: X"`.
    #[error("{name}: expected a value of type {expected_type}, given {given:?}")]
    ExpectedType {
        name: String,
        expected_type: &'static str,
        given: String,
    },
    /// Refused by the robot's API or motion commander. Answer: `NAME:KO,"<reason>"`.
    #[error("{name} rejected: {reason}")]
    Rejected { name: String, reason: String },
}

impl RequestError {
    /// The robot's answer to the refused request.
    pub fn answer(&self) -> Answer {
        match self {
            RequestError::IncorrectFormat { text } => {
                Answer::ko_unquoted(text.clone(), "Incorrect command format.")
            }
            RequestError::UnknownCommand { name } => Answer::Ko {
                name: name.clone(),
                reason: "Unknown command".to_owned(),
                quoted: true,
                space_after_colon: true,
            },
            RequestError::NotServed { name } => {
                Answer::ko(name.clone(), format!("{name} is not served by this server"))
            }
            RequestError::IncorrectParameterCount { name } => {
                Answer::ko(name.clone(), "Incorrect number of parameter(s) given.")
            }
            RequestError::ParametersExpected {
                name,
                expected,
                given,
            } => Answer::ko(
                name.clone(),
                format!("{expected} parameters expected, given: {given}"),
            ),
            RequestError::ExpectedChoice { name, choices, given } => Answer::ko(
                name.clone(),
                format!("Expected one of the following: {choices}.\nGiven: {given}"),
            ),
            RequestError::ExpectedType {
                name,
                expected_type,
                given,
            } => Answer::ko(
                name.clone(),
                format!("Expected the following type: {expected_type}.\nGiven: {given}"),
            ),
            RequestError::Rejected { name, reason } => Answer::ko(name.clone(), reason.clone()),
        }
    }

    /// The robot's answer text, exactly as sent.
    pub fn answer_text(&self) -> String {
        self.answer().to_wire()
    }
}

/// Parses a request as the robot's server does, then applies [`Request::validate`]. The
/// server answers an error with [`RequestError::answer_text`]. Never panics.
pub fn parse_request(text: &str) -> Result<Request, RequestError> {
    let request = parse_request_syntax(text)?;
    request.validate()?;
    Ok(request)
}

/// Parses a request as the robot's TCP server does (`command_interpreter.py` of
/// `niryo_one_tcp_server` 2.x): split at `:`, name (trailing `\r\n` stripped) looked up,
/// parameters split at `,` and converted as Python's `int()` / `float()` would. Value checks
/// that happen later on the robot are [`Request::validate`].
pub fn parse_request_syntax(text: &str) -> Result<Request, RequestError> {
    let parts: Vec<&str> = text.split(':').collect();
    if parts.len() > 2 {
        return Err(RequestError::IncorrectFormat {
            text: text.to_owned(),
        });
    }
    let name = rstrip_crlf(parts.first().copied().unwrap_or(""));
    let params = parts.get(1).copied();
    if !KNOWN_COMMANDS.contains(&name) {
        return Err(RequestError::UnknownCommand {
            name: name.to_owned(),
        });
    }
    let owned_name = || name.to_owned();
    let count_error = || RequestError::IncorrectParameterCount { name: owned_name() };

    // Getters take no parameter: "GET_JOINTS:" (even empty) is a wrong count.
    let getter = |request: Request| match params {
        None => Ok(request),
        Some(_) => Err(count_error()),
    };
    match name {
        "GET_JOINTS" => return getter(Request::GetJoints),
        "GET_POSE" => return getter(Request::GetPose),
        "GET_HARDWARE_STATUS" => return getter(Request::GetHardwareStatus),
        "GET_LEARNING_MODE" => return getter(Request::GetLearningMode),
        "GET_CURRENT_TOOL_ID" => return getter(Request::GetCurrentToolId),
        _ => {}
    }
    let known_but_not_served = !matches!(
        name,
        "CALIBRATE"
            | "SET_LEARNING_MODE"
            | "SET_ARM_MAX_VELOCITY"
            | "MOVE_JOINTS"
            | "MOVE_POSE"
            | "SHIFT_POSE"
            | "CHANGE_TOOL"
            | "OPEN_GRIPPER"
            | "CLOSE_GRIPPER"
    );
    if known_but_not_served {
        return Err(RequestError::NotServed { name: owned_name() });
    }
    let Some(params) = params else {
        return Err(count_error());
    };
    let choice_error = |choices: &'static str, given: &str| RequestError::ExpectedChoice {
        name: owned_name(),
        choices,
        given: given.to_owned(),
    };
    let type_error = |expected_type: &'static str, given: &str| RequestError::ExpectedType {
        name: owned_name(),
        expected_type,
        given: given.to_owned(),
    };
    let list = |expected: usize| -> Result<Vec<&str>, RequestError> {
        let items: Vec<&str> = params.split(',').collect();
        if items.len() == expected {
            Ok(items)
        } else {
            Err(RequestError::ParametersExpected {
                name: owned_name(),
                expected,
                given: items.len(),
            })
        }
    };
    // The robot reports a float that does not parse in a 6-list as a wrong count (its error
    // message concatenates a list to a string, which raises the TypeError it catches).
    let six_floats = || -> Result<[f64; 6], RequestError> {
        let items = list(6)?;
        let mut values = [0.0; 6];
        for (v, item) in values.iter_mut().zip(items) {
            *v = parse_python_float(item).ok_or_else(count_error)?;
        }
        Ok(values)
    };
    let gripper = |choices: &'static str| -> Result<(Tool, u16), RequestError> {
        let items = list(2)?;
        let tool_text = items.first().copied().unwrap_or("");
        let tool = Tool::from_wire_name(tool_text)
            .filter(|t| t.is_gripper() || *t == Tool::None)
            .ok_or_else(|| choice_error(choices, tool_text))?;
        let speed_text = items.get(1).copied().unwrap_or("");
        let speed = parse_python_int(speed_text).ok_or_else(|| type_error("integer", speed_text))?;
        // Speeds that do not even fit the type are refused as the validation would.
        let speed = u16::try_from(speed).map_err(|_| RequestError::Rejected {
            name: owned_name(),
            reason: gripper_speed_reason(),
        })?;
        Ok((tool, speed))
    };

    match name {
        "CALIBRATE" => match rstrip_crlf(params) {
            "AUTO" => Ok(Request::Calibrate(CalibrateMode::Auto)),
            "MANUAL" => Ok(Request::Calibrate(CalibrateMode::Manual)),
            _ => Err(choice_error("[MANUAL, AUTO]", params)),
        },
        "SET_LEARNING_MODE" => match rstrip_crlf(params) {
            "TRUE" => Ok(Request::SetLearningMode(true)),
            "FALSE" => Ok(Request::SetLearningMode(false)),
            _ => Err(choice_error("[TRUE, FALSE]", params)),
        },
        "SET_ARM_MAX_VELOCITY" => {
            let value = parse_python_int(params).ok_or_else(|| type_error("integer", params))?;
            let percent = u8::try_from(value)
                .ok()
                .filter(|p| *p <= 100)
                .ok_or_else(|| choice_error("[0 => 100]", params))?;
            Ok(Request::SetArmMaxVelocity(percent))
        }
        "MOVE_JOINTS" => Ok(Request::MoveJoints(six_floats()?)),
        "MOVE_POSE" => Ok(Request::MovePose(six_floats()?)),
        "SHIFT_POSE" => {
            let items = list(2)?;
            let axis_text = items.first().copied().unwrap_or("");
            let axis = ShiftAxis::from_wire_name(axis_text)
                .ok_or_else(|| choice_error("[X, Y, Z, ROLL, PITCH, YAW]", axis_text))?;
            let value_text = items.get(1).copied().unwrap_or("");
            let value = parse_python_float(value_text).ok_or_else(|| type_error("float", value_text))?;
            Ok(Request::ShiftPose(axis, value))
        }
        "CHANGE_TOOL" => Tool::from_wire_name(rstrip_crlf(params))
            .map(Request::ChangeTool)
            .ok_or_else(|| {
                choice_error(
                    "[NONE, GRIPPER_1, GRIPPER_2, GRIPPER_3, ELECTROMAGNET_1, VACUUM_PUMP_1]",
                    params,
                )
            }),
        // The robot's own choice list for OPEN_GRIPPER lacks its opening bracket.
        "OPEN_GRIPPER" => {
            let (tool, speed) = gripper("GRIPPER_1, GRIPPER_2, GRIPPER_3]")?;
            Ok(Request::OpenGripper(tool, speed))
        }
        "CLOSE_GRIPPER" => {
            let (tool, speed) = gripper("[GRIPPER_1, GRIPPER_2, GRIPPER_3]")?;
            Ok(Request::CloseGripper(tool, speed))
        }
        _ => Err(RequestError::NotServed { name: owned_name() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn every_request() -> Vec<(Request, &'static str)> {
        vec![
            (Request::Calibrate(CalibrateMode::Auto), "CALIBRATE:AUTO"),
            (Request::Calibrate(CalibrateMode::Manual), "CALIBRATE:MANUAL"),
            (Request::SetLearningMode(false), "SET_LEARNING_MODE:FALSE"),
            (Request::SetLearningMode(true), "SET_LEARNING_MODE:TRUE"),
            (Request::SetArmMaxVelocity(50), "SET_ARM_MAX_VELOCITY:50"),
            (
                Request::MoveJoints([0.03, 0.0123, 0.456, 0.987, 0.654, 0.321]),
                "MOVE_JOINTS:0.03,0.0123,0.456,0.987,0.654,0.321",
            ),
            (
                Request::MoveJoints([0.0, 0.640187, -1.397485, 0.0, 0.0, 0.0]),
                "MOVE_JOINTS:0.0,0.640187,-1.397485,0.0,0.0,0.0",
            ),
            (
                Request::MovePose([0.25, -0.1, 0.2, 0.0, 1.25, 1e-7]),
                "MOVE_POSE:0.25,-0.1,0.2,0.0,1.25,0.0000001",
            ),
            (Request::ShiftPose(ShiftAxis::X, 0.05), "SHIFT_POSE:X,0.05"),
            (Request::ShiftPose(ShiftAxis::Roll, -0.1), "SHIFT_POSE:ROLL,-0.1"),
            (Request::ShiftPose(ShiftAxis::Yaw, 1.0), "SHIFT_POSE:YAW,1.0"),
            (Request::ChangeTool(Tool::Gripper1), "CHANGE_TOOL:GRIPPER_1"),
            (
                Request::ChangeTool(Tool::VacuumPump1),
                "CHANGE_TOOL:VACUUM_PUMP_1",
            ),
            (
                Request::OpenGripper(Tool::Gripper1, 500),
                "OPEN_GRIPPER:GRIPPER_1,500",
            ),
            (
                Request::OpenGripper(Tool::Gripper3, 200),
                "OPEN_GRIPPER:GRIPPER_3,200",
            ),
            (
                Request::CloseGripper(Tool::Gripper2, 1000),
                "CLOSE_GRIPPER:GRIPPER_2,1000",
            ),
            (Request::GetJoints, "GET_JOINTS"),
            (Request::GetPose, "GET_POSE"),
            (Request::GetHardwareStatus, "GET_HARDWARE_STATUS"),
            (Request::GetLearningMode, "GET_LEARNING_MODE"),
            (Request::GetCurrentToolId, "GET_CURRENT_TOOL_ID"),
        ]
    }

    #[test]
    fn every_command_has_its_exact_wire_text_and_parses_back() {
        for (request, wire) in every_request() {
            assert_eq!(request.to_wire(), wire);
            assert_eq!(parse_request(wire), Ok(request.clone()), "{wire}");
            assert!(wire.starts_with(request.name()));
            assert!(KNOWN_COMMANDS.contains(&request.name()));
        }
    }

    fn answer_of(text: &str) -> String {
        parse_request(text).unwrap_err().answer_text()
    }

    #[test]
    fn format_and_name_errors_have_the_robot_shapes() {
        assert_eq!(
            answer_of("MOVE_JOINTS:1:2"),
            "MOVE_JOINTS:1:2:KO,Incorrect command format."
        );
        assert_eq!(
            answer_of("GET_JOINTS\nGET_POSE:a:b"),
            "GET_JOINTS\nGET_POSE:a:b:KO,Incorrect command format."
        );
        assert_eq!(answer_of("FOO"), "FOO: KO,\"Unknown command\"");
        assert_eq!(answer_of("FOO:1,2"), "FOO: KO,\"Unknown command\"");
        assert_eq!(
            answer_of("move_joints:1,2,3,4,5,6"),
            "move_joints: KO,\"Unknown command\""
        );
        // Two requests in one segment are one malformed command.
        assert_eq!(
            answer_of("GET_JOINTSGET_POSE"),
            "GET_JOINTSGET_POSE: KO,\"Unknown command\""
        );
        assert_eq!(answer_of(""), ": KO,\"Unknown command\"");
        assert_eq!(
            answer_of("DIGITAL_READ:GPIO_1A"),
            "DIGITAL_READ:KO,\"DIGITAL_READ is not served by this server\""
        );
    }

    #[test]
    fn trailing_newlines_are_tolerated_where_the_robot_strips_them() {
        assert_eq!(parse_request("GET_JOINTS\r\n"), Ok(Request::GetJoints));
        assert_eq!(
            parse_request("CALIBRATE:AUTO\n"),
            Ok(Request::Calibrate(CalibrateMode::Auto))
        );
        assert_eq!(
            parse_request("SET_ARM_MAX_VELOCITY: 50\n"),
            Ok(Request::SetArmMaxVelocity(50))
        );
        assert_eq!(
            parse_request("MOVE_JOINTS:0,0,0,0,0,0\n"),
            Ok(Request::MoveJoints([0.0; 6]))
        );
    }

    #[test]
    fn parameter_count_errors() {
        let count = |name: &str| format!("{name}:KO,\"Incorrect number of parameter(s) given.\"");
        assert_eq!(answer_of("SET_LEARNING_MODE"), count("SET_LEARNING_MODE"));
        assert_eq!(answer_of("CALIBRATE"), count("CALIBRATE"));
        assert_eq!(answer_of("MOVE_JOINTS"), count("MOVE_JOINTS"));
        assert_eq!(answer_of("GET_JOINTS:"), count("GET_JOINTS"));
        assert_eq!(answer_of("GET_POSE:1"), count("GET_POSE"));
        assert_eq!(answer_of("GET_CURRENT_TOOL_ID:x"), count("GET_CURRENT_TOOL_ID"));
        // A float that does not parse in a 6-list: the robot's TypeError quirk.
        assert_eq!(answer_of("MOVE_JOINTS:a,0,0,0,0,0"), count("MOVE_JOINTS"));
        assert_eq!(
            answer_of("MOVE_JOINTS:1,2,3,4,5"),
            "MOVE_JOINTS:KO,\"6 parameters expected, given: 5\""
        );
        assert_eq!(
            answer_of("MOVE_POSE:"),
            "MOVE_POSE:KO,\"6 parameters expected, given: 1\""
        );
        assert_eq!(
            answer_of("SHIFT_POSE:X"),
            "SHIFT_POSE:KO,\"2 parameters expected, given: 1\""
        );
        assert_eq!(
            answer_of("OPEN_GRIPPER:GRIPPER_1,500,1"),
            "OPEN_GRIPPER:KO,\"2 parameters expected, given: 3\""
        );
    }

    #[test]
    fn choice_and_type_errors_quote_the_given_text() {
        assert_eq!(
            answer_of("CALIBRATE:auto"),
            "CALIBRATE:KO,\"Expected one of the following: [MANUAL, AUTO].\nGiven: auto\""
        );
        assert_eq!(
            answer_of("SET_LEARNING_MODE:True"),
            "SET_LEARNING_MODE:KO,\"Expected one of the following: [TRUE, FALSE].\nGiven: True\""
        );
        assert_eq!(
            answer_of("SET_ARM_MAX_VELOCITY:fast"),
            "SET_ARM_MAX_VELOCITY:KO,\"Expected the following type: integer.\nGiven: fast\""
        );
        assert_eq!(
            answer_of("SET_ARM_MAX_VELOCITY:101"),
            "SET_ARM_MAX_VELOCITY:KO,\"Expected one of the following: [0 => 100].\nGiven: 101\""
        );
        assert_eq!(
            answer_of("SET_ARM_MAX_VELOCITY:-1"),
            "SET_ARM_MAX_VELOCITY:KO,\"Expected one of the following: [0 => 100].\nGiven: -1\""
        );
        assert_eq!(
            answer_of("SHIFT_POSE:W,0.1"),
            "SHIFT_POSE:KO,\"Expected one of the following: [X, Y, Z, ROLL, PITCH, YAW].\nGiven: W\""
        );
        assert_eq!(
            answer_of("SHIFT_POSE:X,far"),
            "SHIFT_POSE:KO,\"Expected the following type: float.\nGiven: far\""
        );
        assert_eq!(
            answer_of("CHANGE_TOOL:GRIPPER_9"),
            "CHANGE_TOOL:KO,\"Expected one of the following: [NONE, GRIPPER_1, GRIPPER_2, GRIPPER_3, ELECTROMAGNET_1, VACUUM_PUMP_1].\nGiven: GRIPPER_9\""
        );
        assert_eq!(
            answer_of("OPEN_GRIPPER:VACUUM_PUMP_1,500"),
            "OPEN_GRIPPER:KO,\"Expected one of the following: GRIPPER_1, GRIPPER_2, GRIPPER_3].\nGiven: VACUUM_PUMP_1\""
        );
        assert_eq!(
            answer_of("CLOSE_GRIPPER:GRIPPER_1,fast"),
            "CLOSE_GRIPPER:KO,\"Expected the following type: integer.\nGiven: fast\""
        );
    }

    #[test]
    fn value_errors_are_quoted_reasons() {
        assert_eq!(
            answer_of("SET_ARM_MAX_VELOCITY:0"),
            "SET_ARM_MAX_VELOCITY:KO,\"Value must be between 1 and 100\""
        );
        let speed = "KO,\"Goal has been rejected : gripper speed must be in ( 100 , 1000 )\"";
        assert_eq!(
            answer_of("OPEN_GRIPPER:GRIPPER_1,0"),
            format!("OPEN_GRIPPER:{speed}")
        );
        assert_eq!(
            answer_of("CLOSE_GRIPPER:GRIPPER_1,1001"),
            format!("CLOSE_GRIPPER:{speed}")
        );
        assert_eq!(
            answer_of("CLOSE_GRIPPER:GRIPPER_1,-5"),
            format!("CLOSE_GRIPPER:{speed}")
        );
        assert_eq!(
            answer_of("OPEN_GRIPPER:GRIPPER_1,99"),
            format!("OPEN_GRIPPER:{speed}")
        );
        let shift = "KO,\"Goal has been rejected : shift value can't be null and < -1 or > 1\"";
        assert_eq!(answer_of("SHIFT_POSE:Z,0"), format!("SHIFT_POSE:{shift}"));
        assert_eq!(answer_of("SHIFT_POSE:Z,1.5"), format!("SHIFT_POSE:{shift}"));
        assert_eq!(answer_of("SHIFT_POSE:Z,-1.01"), format!("SHIFT_POSE:{shift}"));
        assert_eq!(
            answer_of("MOVE_POSE:0.6,0,0.3,0,0,0"),
            "MOVE_POSE:KO,\"Goal has been rejected : x not in range ( -0.5 , 0.5 )\""
        );
        assert_eq!(
            answer_of("MOVE_POSE:0.2,-0.51,0.3,0,0,0"),
            "MOVE_POSE:KO,\"Goal has been rejected : y not in range ( -0.5 , 0.5 )\""
        );
        assert_eq!(
            answer_of("MOVE_POSE:0.2,0,0.7,0,0,0"),
            "MOVE_POSE:KO,\"Goal has been rejected : z not in range ( -0.15 , 0.65 )\""
        );
        assert_eq!(
            answer_of("MOVE_POSE:0.2,0,-0.2,0,0,0"),
            "MOVE_POSE:KO,\"Goal has been rejected : z not in range ( -0.15 , 0.65 )\""
        );
        assert_eq!(
            answer_of("MOVE_JOINTS:0,-1.95,0,0,0,0"),
            "MOVE_JOINTS:KO,\"Goal has been rejected : joint 2 not in range ( -1.91986 , 0.640187 )\""
        );
        // The robot's validator accepts joint 2 below the URDF limit.
        assert!(parse_request("MOVE_JOINTS:0,-1.8,0,0,0,0").is_ok());
        assert!(matches!(
            parse_request("MOVE_JOINTS:nan,0,0,0,0,0"),
            Err(RequestError::Rejected { .. })
        ));
        // Edge values are accepted.
        assert!(parse_request("MOVE_POSE:-0.5,0.5,-0.15,0,0,0").is_ok());
        assert!(parse_request("SHIFT_POSE:PITCH,-1").is_ok());
        assert!(parse_request("SET_ARM_MAX_VELOCITY:100").is_ok());
    }

    #[test]
    fn syntax_only_parsing_leaves_value_checks_to_validate() {
        assert_eq!(
            parse_request_syntax("SET_ARM_MAX_VELOCITY:0"),
            Ok(Request::SetArmMaxVelocity(0))
        );
        assert!(Request::SetArmMaxVelocity(0).validate().is_err());
        assert!(Request::SetArmMaxVelocity(150).validate().is_err());
        assert!(Request::OpenGripper(Tool::Gripper1, 500).validate().is_ok());
        // A gripper command naming NONE parses: the robot refuses it later, by state.
        assert_eq!(
            parse_request("OPEN_GRIPPER:NONE,500"),
            Ok(Request::OpenGripper(Tool::None, 500))
        );
    }

    proptest! {
        #[test]
        fn parse_request_never_panics(text in "\\PC{0,80}") {
            if let Err(e) = parse_request(&text) {
                let answer = e.answer_text();
                prop_assert!(answer.contains("KO,"));
            }
        }

        #[test]
        fn move_joints_round_trip(q in proptest::array::uniform6(-1.3f64..0.6)) {
            let request = Request::MoveJoints(q);
            prop_assert_eq!(parse_request(&request.to_wire()), Ok(request));
        }
    }
}
