//! The TCP (2.x, port 40001) client against the twin's real server: every request the edge
//! sends and every error shape the robot answers with; then framing against a scripted socket
//! for what the twin never sends (split segments, the long `OK,<len>,` form, garbage).

use crate::support::*;
use edge_controller::driver::DriverError;
use edge_controller::driver::tcp::TcpClient;
use niryo_one::tcp::{Answer, AnswerShape, CalibrateMode};
use niryo_one::tool::Tool;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

fn refused_reason(result: Result<(), DriverError>) -> String {
    match result {
        Err(DriverError::Refused { reason, .. }) => reason,
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn every_request_and_error_shape_against_the_twin() {
    let _serial = serial();
    let r = power_up_robot().await;
    let mut c = r.tcp_client();
    // power-up state, read through the queries
    let hw = within("status", c.hardware_status()).await.unwrap();
    assert_eq!(hw.calibration_needed, 1);
    assert!(hw.connection_up);
    assert_eq!(hw.hardware_version, 2);
    assert!(within("learning", c.learning_mode()).await.unwrap());
    assert_eq!(within("tool", c.current_tool()).await.unwrap(), Tool::None);
    assert_eq!(
        within("joints", c.joints()).await.unwrap(),
        [0.0, 0.640187, -1.397485, 0.0, 0.0, 0.0]
    );
    // a commander failure: unquoted, with the robot's prefix
    let reason = refused_reason(within("move", c.move_joints([0.0; 6])).await);
    assert!(
        reason.starts_with("An error occured while executing the last command. Error: "),
        "{reason}"
    );
    assert!(reason.contains("calibration"), "{reason}");
    within("calibrate", c.calibrate(CalibrateMode::Auto))
        .await
        .unwrap();
    within("learning off", c.set_learning_mode(false)).await.unwrap();
    assert!(!within("learning", c.learning_mode()).await.unwrap());
    // a parameter check: refused by value
    let reason = refused_reason(within("velocity 0", c.set_arm_max_velocity(0)).await);
    assert!(reason.contains("1 and 100"), "{reason}");
    within("velocity", c.set_arm_max_velocity(100)).await.unwrap();
    within("move", c.move_joints([0.0; 6])).await.unwrap();
    assert_eq!(within("joints", c.joints()).await.unwrap(), [0.0; 6]);
    let pose = within("pose", c.pose()).await.unwrap();
    assert!(
        (pose[0] - 0.2452).abs() < 1e-4 && (pose[2] - 0.4175).abs() < 1e-4,
        "{pose:?}"
    );
    within("pose move", c.move_pose([0.25, 0.05, 0.30, 0.0, 1.2, 0.2]))
        .await
        .unwrap();
    let pose = within("pose", c.pose()).await.unwrap();
    assert!(
        (pose[0] - 0.25).abs() < 1e-3 && (pose[1] - 0.05).abs() < 1e-3,
        "{pose:?}"
    );
    // tools: a gripper command naming another tool is refused, quoted
    within("tool", c.change_tool(Tool::Gripper1)).await.unwrap();
    assert_eq!(within("tool", c.current_tool()).await.unwrap(), Tool::Gripper1);
    let reason = refused_reason(within("wrong tool", c.close_gripper(Tool::Gripper2, 500)).await);
    assert!(reason.contains("not the selected tool"), "{reason}");
    within("close", c.close_gripper(Tool::Gripper1, 500))
        .await
        .unwrap();
    within("open", c.open_gripper(Tool::Gripper1, 500)).await.unwrap();
    // the robot's own error shapes, read through raw requests
    let unknown = within(
        "unknown",
        c.request_raw("FOO", "FOO", AnswerShape::Empty, Duration::from_secs(2)),
    )
    .await
    .unwrap();
    assert_eq!(
        unknown,
        Answer::Ko {
            name: "FOO".into(),
            reason: "Unknown command".into(),
            quoted: true,
            space_after_colon: true
        }
    );
    let format = within(
        "format",
        c.request_raw(
            "MOVE_JOINTS:1:2",
            "MOVE_JOINTS",
            AnswerShape::Empty,
            Duration::from_secs(2),
        ),
    )
    .await
    .unwrap();
    assert_eq!(format.to_wire(), "MOVE_JOINTS:1:2:KO,Incorrect command format.");
    let count = within(
        "count",
        c.request_raw(
            "SET_LEARNING_MODE",
            "SET_LEARNING_MODE",
            AnswerShape::Empty,
            Duration::from_secs(2),
        ),
    )
    .await
    .unwrap();
    assert_eq!(
        count,
        Answer::ko("SET_LEARNING_MODE", "Incorrect number of parameter(s) given.")
    );
    // a move over 15 s is cancelled by the robot and answered KO
    within("move", c.move_joints([-3.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .await
        .unwrap();
    within("slow", c.set_arm_max_velocity(5)).await.unwrap();
    let reason = refused_reason(within("timeout", c.move_joints([3.0, 0.0, 0.0, 0.0, 0.0, 0.0])).await);
    assert!(reason.contains("timeout"), "{reason}");
}

#[tokio::test(flavor = "multi_thread")]
async fn answer_timeout_while_another_client_is_served_then_reconnect() {
    let _serial = serial();
    let r = ready_robot(false, niryo_one::kinematics::Joints::RESTING).await;
    let mut first = r.tcp_client();
    within("first", first.joints()).await.unwrap();
    // the robot serves one client at a time: a second one connects but gets no answer
    let mut second = r.tcp_client();
    let started = Instant::now();
    let err = within("second", second.learning_mode()).await.unwrap_err();
    assert!(
        matches!(&err, DriverError::AnswerTimeout { request, .. } if request == "GET_LEARNING_MODE"),
        "{err:?}"
    );
    // a query is retried once on a fresh connection: two answer timeouts
    assert!(
        started.elapsed() >= Duration::from_millis(2900),
        "{:?}",
        started.elapsed()
    );
    assert!(
        !second.is_connected(),
        "a timed-out exchange drops the connection"
    );
    first.disconnect();
    // the next request reconnects and is answered (and no stale answer is read)
    assert!(!within("second again", second.learning_mode()).await.unwrap());
    assert_eq!(
        within("tool", second.current_tool()).await.unwrap(),
        Tool::Gripper1
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn connect_failure_is_typed_after_backoff() {
    let addr: std::net::SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let mut c = TcpClient::new(addr, fast_timeouts(), fast_backoff());
    let started = Instant::now();
    let err = within("connect", c.joints()).await.unwrap_err();
    assert!(
        matches!(err, DriverError::Connect { addr: a, .. } if a == addr),
        "{err:?}"
    );
    // three attempts, 50 + 100 ms apart
    assert!(
        started.elapsed() >= Duration::from_millis(150),
        "{:?}",
        started.elapsed()
    );
    assert!(err.to_string().contains(&addr.to_string()));
}

/// A socket that answers each request with `script` pieces, pausing between them.
async fn scripted(pieces: Vec<(Vec<u8>, u64)>) -> std::net::SocketAddr {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(async move {
        let (mut s, _) = listener.accept().await.unwrap();
        let mut buf = [0u8; 512];
        let _ = s.read(&mut buf).await;
        for (bytes, pause_ms) in pieces {
            s.write_all(&bytes).await.unwrap();
            s.flush().await.unwrap();
            tokio::time::sleep(Duration::from_millis(pause_ms)).await;
        }
        tokio::time::sleep(Duration::from_secs(5)).await;
    });
    addr
}

fn client(addr: std::net::SocketAddr) -> TcpClient {
    TcpClient::new(addr, fast_timeouts(), fast_backoff())
}

#[tokio::test(flavor = "multi_thread")]
async fn framing_split_segments_long_answers_and_garbage() {
    // floats split mid-number: the quiet gap must not cut the answer early
    let addr = scripted(vec![
        (b"GET_JOINTS:OK,0.1,0.2".to_vec(), 10),
        (b"5,0.3,-0.4,0.".to_vec(), 10),
        (b"5,1.25".to_vec(), 0),
    ])
    .await;
    let joints = within("split", client(addr).joints()).await.unwrap();
    assert_eq!(joints, [0.1, 0.25, 0.3, -0.4, 0.5, 1.25]);

    // the long form: a byte count, then a payload holding commas and colons
    let payload = "ws1,ws2:x,\"q\"";
    let text = format!("GET_WORKSPACE_LIST:OK,{},{payload}", payload.len());
    let (a, b) = text.split_at(25);
    let addr = scripted(vec![(a.as_bytes().to_vec(), 20), (b.as_bytes().to_vec(), 0)]).await;
    let answer = within(
        "long",
        client(addr).request_raw(
            "GET_WORKSPACE_LIST",
            "GET_WORKSPACE_LIST",
            AnswerShape::Long,
            Duration::from_secs(2),
        ),
    )
    .await
    .unwrap();
    assert_eq!(
        answer,
        Answer::Long {
            name: "GET_WORKSPACE_LIST".into(),
            payload: payload.into()
        }
    );

    // a KO whose reason holds commas, quotes and a newline, split across segments
    let addr = scripted(vec![
        (
            b"SET_ARM_MAX_VELOCITY:KO,An error occured, \"really\"".to_vec(),
            10,
        ),
        (b"\nsecond line".to_vec(), 0),
    ])
    .await;
    let err = within("ko", client(addr).set_arm_max_velocity(50))
        .await
        .unwrap_err();
    assert_eq!(
        err,
        DriverError::Refused {
            request: "SET_ARM_MAX_VELOCITY:50".into(),
            reason: "An error occured, \"really\"\nsecond line".into()
        }
    );

    // an answer that does not parse is an error naming the raw text
    let addr = scripted(vec![(b"HELLO THERE".to_vec(), 0)]).await;
    let err = within("garbage", client(addr).current_tool()).await.unwrap_err();
    match &err {
        DriverError::Unparsable { request, raw } => {
            assert_eq!(request, "GET_CURRENT_TOOL_ID");
            assert!(raw.contains("HELLO"), "{raw}");
        }
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains("HELLO"));

    // a well-formed answer carrying a value that is not what was asked
    let addr = scripted(vec![(b"GET_LEARNING_MODE:OK,Maybe".to_vec(), 0)]).await;
    let err = within("bad value", client(addr).learning_mode())
        .await
        .unwrap_err();
    assert!(matches!(err, DriverError::Unparsable { .. }), "{err:?}");

    // an answer cut off: the request times out (once per attempt) and names what came
    let addr = scripted(vec![(b"GET_POSE:OK,0.1,0.2".to_vec(), 0)]).await;
    let err = within("cut off", client(addr).pose()).await.unwrap_err();
    assert!(
        matches!(&err, DriverError::AnswerTimeout { request, .. } if request == "GET_POSE"),
        "{err:?}"
    );
}
