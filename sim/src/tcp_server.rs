//! The robot's own 2.x TCP server (port 40001), served by the twin with the robot's semantics.
//!
//! One client at a time: a second client's connect succeeds but it gets no answers until the
//! first disconnects. Each request is read with a single `recv(512)`, as the robot's server
//! does, so two requests in one segment are one malformed command. Motion and gripper answers
//! come only when the simulated action has ended; a disconnect does not stop a running move.
//! The grammar and every error shape come from `niryo_one::tcp`.

use crate::arm::{Origin, Outcome};
use crate::twin::Twin;
use niryo_one::kinematics::{forward, ik_pose, pose_from_xyz_rpy, xyz_rpy_from_pose};
use niryo_one::tcp::{Answer, HardwareStatus, Request, ShiftAxis, parse_request};
use std::sync::Arc;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Mutex;

/// What the robot's server prefixes to a failure reported by the commander.
const EXECUTION_ERROR: &str = "An error occured while executing the last command. Error: ";

/// Accepts clients forever; each waits for its turn.
pub async fn serve(listener: TcpListener, twin: Arc<Twin>) {
    let turn = Arc::new(Mutex::new(()));
    loop {
        let Ok((stream, peer)) = listener.accept().await else {
            continue;
        };
        tracing::debug!(%peer, "TCP client connected");
        let (twin, turn) = (Arc::clone(&twin), Arc::clone(&turn));
        tokio::spawn(async move {
            let _serving = turn.lock().await;
            if let Err(e) = serve_client(stream, &twin).await {
                tracing::debug!(%peer, "TCP client ended: {e}");
            }
        });
    }
}

async fn serve_client(mut stream: TcpStream, twin: &Twin) -> std::io::Result<()> {
    let mut buf = [0u8; 512];
    loop {
        let n = stream.read(&mut buf).await?;
        if n == 0 {
            return Ok(());
        }
        let text = String::from_utf8_lossy(buf.get(..n).unwrap_or_default()).into_owned();
        let answer = match parse_request(&text) {
            Err(e) => e.answer(),
            Ok(request) => execute(&request, twin).await,
        };
        stream.write_all(answer.to_wire().as_bytes()).await?;
    }
}

fn failure(name: &str, why: impl std::fmt::Display) -> Answer {
    Answer::ko_unquoted(name, format!("{EXECUTION_ERROR}{why}"))
}

async fn finish(name: &str, started: Result<u64, Outcome>, twin: &Twin) -> Answer {
    let outcome = match started {
        Ok(id) => twin.wait_for(id).await,
        Err(outcome) => outcome,
    };
    match outcome {
        Outcome::Success => Answer::ok(name),
        Outcome::Rejected(why) => failure(name, why),
        Outcome::Cancelled => failure(name, "Command has been aborted"),
        Outcome::Timeout => failure(name, "Action Server timeout : the command took more than 15 s"),
    }
}

async fn move_to_pose(name: &str, xyz_rpy: [f64; 6], twin: &Twin) -> Answer {
    let started = twin.with(|s| {
        let target = pose_from_xyz_rpy(&xyz_rpy);
        match ik_pose(&target, &s.arm.joints()) {
            Ok(q) => s.arm.start_move(Origin::Tcp, q),
            Err(e) => Err(Outcome::Rejected(format!(
                "No IK solution for the goal pose: {e}"
            ))),
        }
    });
    finish(name, started, twin).await
}

/// Executes one parsed request the way the robot's commander would.
pub async fn execute(request: &Request, twin: &Twin) -> Answer {
    let name = request.name();
    match request {
        Request::Calibrate(_) => {
            let started = twin.with(|s| s.arm.start_calibration(Origin::Tcp));
            finish(name, started, twin).await
        }
        Request::SetLearningMode(on) => match twin.with(|s| s.arm.set_learning_mode(*on)) {
            Ok(()) => Answer::ok(name),
            Err(why) => failure(name, why),
        },
        Request::SetArmMaxVelocity(percent) => match twin.with(|s| s.arm.set_velocity_percent(*percent)) {
            Ok(()) => Answer::ok(name),
            Err(why) => Answer::ko(name, why),
        },
        Request::MoveJoints(q) => {
            let started = twin.with(|s| s.arm.start_move(Origin::Tcp, niryo_one::kinematics::Joints(*q)));
            finish(name, started, twin).await
        }
        Request::MovePose(p) => move_to_pose(name, *p, twin).await,
        Request::ShiftPose(axis, value) => {
            let mut p = twin.with(|s| xyz_rpy_from_pose(&forward(&s.arm.joints())));
            let i = match axis {
                ShiftAxis::X => 0,
                ShiftAxis::Y => 1,
                ShiftAxis::Z => 2,
                ShiftAxis::Roll => 3,
                ShiftAxis::Pitch => 4,
                ShiftAxis::Yaw => 5,
            };
            if let Some(v) = p.get_mut(i) {
                *v += value;
            }
            move_to_pose(name, p, twin).await
        }
        Request::ChangeTool(tool) => match twin.with(|s| s.arm.select_tool(*tool)) {
            Ok(()) => Answer::ok(name),
            Err(why) => failure(name, why),
        },
        Request::OpenGripper(tool, speed) | Request::CloseGripper(tool, speed) => {
            let close = matches!(request, Request::CloseGripper(..));
            let started = twin.with(|s| s.arm.start_gripper(Origin::Tcp, *tool, close, *speed));
            match started {
                // the robot checks the tool before anything else and answers in quotes
                Err(Outcome::Rejected(why)) if why.contains("not the selected tool") => Answer::ko(name, why),
                other => finish(name, other, twin).await,
            }
        }
        Request::GetJoints => Answer::ok_floats(name, &twin.with(|s| s.arm.joints()).0),
        Request::GetPose => {
            Answer::ok_floats(name, &twin.with(|s| xyz_rpy_from_pose(&forward(&s.arm.joints()))))
        }
        Request::GetHardwareStatus => {
            let (needed, running) =
                twin.with(|s| (s.arm.calibration_needed(), s.arm.calibration_in_progress()));
            let mut status = HardwareStatus::nominal();
            status.calibration_needed = needed as i64;
            status.calibration_in_progress = running;
            Answer::ok_hardware_status(&status)
        }
        Request::GetLearningMode => Answer::ok_bool(name, twin.with(|s| s.arm.learning_mode())),
        Request::GetCurrentToolId => Answer::ok_tool(name, twin.with(|s| s.arm.tool())),
    }
}
