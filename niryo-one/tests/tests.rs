//! Cross-module checks: what the edge controller (client) sends, the twin (server) parses and
//! answers, and the client reads back, through the crate's public API only.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Point3;
use niryo_one::kinematics::{
    RESTING, forward, ik_top_down, tool_pose_for_grasp, top_down_rotation, xyz_rpy_from_pose,
};
use niryo_one::modbus::{joints_to_registers, registers_to_joints};
use niryo_one::tcp::{
    Answer, AnswerParser, CalibrateMode, Feed, HardwareStatus, Request, ShiftAxis, parse_request,
};
use niryo_one::{Joints, Tool};

/// A minimal server: what the twin answers to each request.
fn serve(text: &str, joints: &Joints) -> String {
    match parse_request(text) {
        Err(e) => e.answer_text(),
        Ok(request) => {
            let name = request.name();
            let answer = match request {
                Request::GetJoints => Answer::ok_floats(name, &joints.0),
                Request::GetPose => Answer::ok_floats(name, &xyz_rpy_from_pose(&forward(joints))),
                Request::GetHardwareStatus => Answer::ok_hardware_status(&HardwareStatus::nominal()),
                Request::GetLearningMode => Answer::ok_bool(name, false),
                Request::GetCurrentToolId => Answer::ok_tool(name, Tool::Gripper1),
                _ => Answer::ok(name),
            };
            answer.to_wire()
        }
    }
}

/// The client side: feed the answer in uneven segments, finish on quiet if needed.
fn read_answer(request: &Request, wire: &str) -> Answer {
    let mut parser = AnswerParser::for_request(request);
    let bytes = wire.as_bytes();
    let mut verdict = Feed::Incomplete;
    let mut start = 0;
    let mut size = 1;
    while start < bytes.len() {
        let end = (start + size).min(bytes.len());
        verdict = parser.feed(&bytes[start..end]);
        assert!(!matches!(verdict, Feed::Error(_)), "{wire:?}: {verdict:?}");
        start = end;
        size = size % 7 + 3;
    }
    match verdict {
        Feed::Complete(answer) => answer,
        Feed::CompleteIfQuiet(_) => parser.finish_on_quiet().unwrap(),
        other => panic!("{wire:?}: {other:?}"),
    }
}

#[test]
fn a_session_of_requests_round_trips_between_client_and_server() {
    let joints = Joints([0.1, -0.3, 0.2, 0.4, -0.5, 0.6]);
    let requests = [
        Request::Calibrate(CalibrateMode::Auto),
        Request::SetLearningMode(false),
        Request::SetArmMaxVelocity(50),
        Request::ChangeTool(Tool::Gripper1),
        Request::OpenGripper(Tool::Gripper1, 500),
        Request::MoveJoints(RESTING.0),
        Request::ShiftPose(ShiftAxis::Z, 0.02),
        Request::CloseGripper(Tool::Gripper1, 500),
        Request::GetJoints,
        Request::GetPose,
        Request::GetHardwareStatus,
        Request::GetLearningMode,
        Request::GetCurrentToolId,
        // Refused ones.
        Request::SetArmMaxVelocity(0),
        Request::MovePose([0.7, 0.0, 0.2, 0.0, 0.0, 0.0]),
    ];
    for request in requests {
        let answer = read_answer(&request, &serve(&request.to_wire(), &joints));
        assert_eq!(answer.name(), request.name());
        match request {
            Request::GetJoints => assert_eq!(answer.floats::<6>().unwrap(), joints.0),
            Request::GetPose => {
                let pose = answer.floats::<6>().unwrap();
                let expected = xyz_rpy_from_pose(&forward(&joints));
                assert_eq!(pose, expected);
            }
            Request::GetHardwareStatus => {
                assert_eq!(answer.hardware_status().unwrap(), HardwareStatus::nominal())
            }
            Request::GetLearningMode => assert!(!answer.bool_value().unwrap()),
            Request::GetCurrentToolId => assert_eq!(answer.tool().unwrap(), Tool::Gripper1),
            Request::SetArmMaxVelocity(0) | Request::MovePose(_) => assert!(!answer.is_ok(), "{answer:?}"),
            _ => assert!(answer.is_ok(), "{answer:?}"),
        }
    }
}

#[test]
fn a_planned_grasp_travels_as_move_pose_and_as_modbus_registers() {
    let grasp = Point3::new(0.25, 0.05, 0.05);
    let q = ik_top_down(&grasp, 0.3, Tool::Gripper1, &RESTING).unwrap();
    // The same grasp as a MOVE_POSE target the robot accepts.
    let pose = tool_pose_for_grasp(&grasp, &top_down_rotation(0.3), Tool::Gripper1).unwrap();
    let request = Request::MovePose(xyz_rpy_from_pose(&pose));
    assert_eq!(parse_request(&request.to_wire()), Ok(request));
    assert!((forward(&q).translation.vector - pose.translation.vector).norm() < 1e-6);
    // The joint target through Modbus loses at most half a milliradian per joint.
    let back = registers_to_joints(&joints_to_registers(&q.0).unwrap());
    for (a, b) in q.0.iter().zip(back) {
        assert!((a - b).abs() <= 0.0005 + 1e-12);
    }
}
