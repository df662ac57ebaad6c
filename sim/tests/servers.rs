//! Conformance of the twin's robot servers, through a raw TCP client and a Modbus client.

use niryo_one::kinematics::Joints;
use niryo_one::modbus::{decode_sm, encode_sm, holding, input};
use pillow_protocol::site::Site;
use pillow_sim::arm::{Arm, ArmConfig};
use pillow_sim::params::PhysicsParams;
use pillow_sim::twin::{Twin, TwinState};
use pillow_sim::world::World;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::timeout;
use tokio_modbus::client::{Reader, Writer};

const T: Duration = Duration::from_secs(20);

struct Robot {
    twin: Arc<Twin>,
    tcp: SocketAddr,
    modbus: SocketAddr,
}

async fn robot(realtime: bool, arm: Arm) -> Robot {
    let site = Site::paper_default();
    let world = World::new(&site, PhysicsParams::default());
    let twin = Twin::new(TwinState::new(arm, world, site), realtime);
    twin.spawn().unwrap();
    let (tcp, modbus) = pillow_sim::start_robot_servers(Arc::clone(&twin), [127, 0, 0, 1].into(), 0, 0)
        .await
        .unwrap();
    Robot { twin, tcp, modbus }
}

impl Drop for Robot {
    fn drop(&mut self) {
        self.twin.shutdown();
    }
}

async fn ask(stream: &mut TcpStream, request: &str) -> String {
    stream.write_all(request.as_bytes()).await.unwrap();
    let mut buf = vec![0u8; 4096];
    let n = timeout(T, stream.read(&mut buf)).await.unwrap().unwrap();
    String::from_utf8(buf[..n].to_vec()).unwrap()
}

#[tokio::test(flavor = "multi_thread")]
async fn tcp_commands_and_error_shapes() {
    let r = robot(false, Arm::new(ArmConfig::default())).await;
    let mut c = TcpStream::connect(r.tcp).await.unwrap();
    assert_eq!(
        ask(&mut c, "GET_JOINTS").await,
        "GET_JOINTS:OK,0.0,0.640187,-1.397485,0.0,0.0,0.0"
    );
    assert_eq!(ask(&mut c, "FOO").await, "FOO: KO,\"Unknown command\"");
    assert_eq!(
        ask(&mut c, "MOVE_JOINTS:1:2").await,
        "MOVE_JOINTS:1:2:KO,Incorrect command format."
    );
    assert_eq!(
        ask(&mut c, "SET_LEARNING_MODE").await,
        "SET_LEARNING_MODE:KO,\"Incorrect number of parameter(s) given.\""
    );
    // two requests in one segment are one malformed command
    let two = ask(&mut c, "GET_JOINTSGET_POSE").await;
    assert!(two.contains("KO"), "{two}");
    // power-up: learning mode on, calibration needed, motion refused with the robot's reason
    assert_eq!(
        ask(&mut c, "GET_LEARNING_MODE").await,
        "GET_LEARNING_MODE:OK,True"
    );
    let refused = ask(&mut c, "MOVE_JOINTS:0,0,0,0,0,0").await;
    assert!(
        refused.starts_with("MOVE_JOINTS:KO,An error occured while executing the last command. Error: "),
        "{refused}"
    );
    assert_eq!(ask(&mut c, "CALIBRATE:AUTO").await, "CALIBRATE:OK");
    assert_eq!(
        ask(&mut c, "SET_LEARNING_MODE:FALSE").await,
        "SET_LEARNING_MODE:OK"
    );
    assert_eq!(
        ask(&mut c, "SET_ARM_MAX_VELOCITY:0").await.split(':').next(),
        Some("SET_ARM_MAX_VELOCITY")
    );
    assert_eq!(
        ask(&mut c, "SET_ARM_MAX_VELOCITY:100").await,
        "SET_ARM_MAX_VELOCITY:OK"
    );
    assert_eq!(ask(&mut c, "MOVE_JOINTS:0,0,0,0,0,0").await, "MOVE_JOINTS:OK");
    assert_eq!(
        ask(&mut c, "GET_JOINTS").await,
        "GET_JOINTS:OK,0.0,0.0,0.0,0.0,0.0,0.0"
    );
    let pose = ask(&mut c, "GET_POSE").await;
    let v: Vec<f64> = pose
        .trim_start_matches("GET_POSE:OK,")
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    assert!(
        (v[0] - 0.2452).abs() < 1e-4 && v[1].abs() < 1e-4 && (v[2] - 0.4175).abs() < 1e-4,
        "{pose}"
    );
    // poses: MOVE_POSE to a reachable pose, SHIFT_POSE relative to it, out-of-range refused
    assert_eq!(
        ask(&mut c, "MOVE_POSE:0.25,0.05,0.2,0.0,1.5707,0.0").await,
        "MOVE_POSE:OK"
    );
    let pose = ask(&mut c, "GET_POSE").await;
    let v: Vec<f64> = pose
        .trim_start_matches("GET_POSE:OK,")
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    assert!(
        (v[0] - 0.25).abs() < 1e-3 && (v[1] - 0.05).abs() < 1e-3 && (v[2] - 0.2).abs() < 1e-3,
        "{pose}"
    );
    assert_eq!(ask(&mut c, "SHIFT_POSE:Z,0.05").await, "SHIFT_POSE:OK");
    let pose = ask(&mut c, "GET_POSE").await;
    let z: f64 = pose
        .trim_start_matches("GET_POSE:OK,")
        .split(',')
        .nth(2)
        .unwrap()
        .parse()
        .unwrap();
    assert!((z - 0.25).abs() < 1e-3, "{pose}");
    assert!(ask(&mut c, "SHIFT_POSE:Z,0").await.starts_with("SHIFT_POSE:KO,"));
    assert!(
        ask(&mut c, "MOVE_POSE:0.9,0,0.2,0,1.57,0")
            .await
            .starts_with("MOVE_POSE:KO,")
    );
    assert!(
        ask(&mut c, "MOVE_POSE:0.45,0.3,0.6,0,1.57,0")
            .await
            .starts_with("MOVE_POSE:KO,"),
        "unreachable"
    );
    assert_eq!(ask(&mut c, "MOVE_JOINTS:0,0,0,0,0,0").await, "MOVE_JOINTS:OK");
    // beyond the URDF limit of joint 2 (the robot's validator alone would accept -1.7)
    let limit = ask(&mut c, "MOVE_JOINTS:0,-1.7,0,0,0,0").await;
    assert!(limit.starts_with("MOVE_JOINTS:KO,"), "{limit}");
    // tools
    assert_eq!(
        ask(&mut c, "GET_CURRENT_TOOL_ID").await,
        "GET_CURRENT_TOOL_ID:OK,NONE"
    );
    assert_eq!(ask(&mut c, "CHANGE_TOOL:GRIPPER_1").await, "CHANGE_TOOL:OK");
    let wrong = ask(&mut c, "CLOSE_GRIPPER:GRIPPER_2,500").await;
    assert!(wrong.starts_with("CLOSE_GRIPPER:KO,\""), "{wrong}");
    assert_eq!(
        ask(&mut c, "CLOSE_GRIPPER:GRIPPER_1,500").await,
        "CLOSE_GRIPPER:OK"
    );
    assert_eq!(ask(&mut c, "OPEN_GRIPPER:GRIPPER_1,500").await, "OPEN_GRIPPER:OK");
    let hw = ask(&mut c, "GET_HARDWARE_STATUS").await;
    assert!(hw.starts_with("GET_HARDWARE_STATUS:OK,"), "{hw}");
    // a move over 15 s of simulated time is cancelled with KO
    assert_eq!(ask(&mut c, "MOVE_JOINTS:-3.0,0,0,0,0,0").await, "MOVE_JOINTS:OK");
    assert_eq!(
        ask(&mut c, "SET_ARM_MAX_VELOCITY:5").await,
        "SET_ARM_MAX_VELOCITY:OK"
    );
    let slow = ask(&mut c, "MOVE_JOINTS:3.0,0,0,0,0,0").await;
    assert!(
        slow.starts_with("MOVE_JOINTS:KO,") && slow.contains("timeout"),
        "{slow}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn a_second_tcp_client_waits_for_the_first() {
    let r = robot(false, Arm::ready(ArmConfig::default(), Joints::RESTING)).await;
    let mut first = TcpStream::connect(r.tcp).await.unwrap();
    assert!(ask(&mut first, "GET_JOINTS").await.starts_with("GET_JOINTS:OK"));
    let mut second = TcpStream::connect(r.tcp).await.unwrap(); // connect succeeds
    second.write_all(b"GET_JOINTS").await.unwrap();
    let mut buf = [0u8; 256];
    assert!(
        timeout(Duration::from_millis(400), second.read(&mut buf))
            .await
            .is_err(),
        "answered too early"
    );
    drop(first);
    let n = timeout(T, second.read(&mut buf)).await.unwrap().unwrap();
    assert!(
        std::str::from_utf8(&buf[..n])
            .unwrap()
            .starts_with("GET_JOINTS:OK")
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn a_client_that_disconnects_mid_move_leaves_a_consistent_state() {
    let r = robot(true, Arm::ready(ArmConfig::default(), Joints::STRAIGHT_FORWARD)).await;
    let mut c = TcpStream::connect(r.tcp).await.unwrap();
    c.write_all(b"MOVE_JOINTS:1.0,0,0,0,0,0").await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    drop(c); // the move goes on: disconnecting does not stop the robot
    let mut c = TcpStream::connect(r.tcp).await.unwrap();
    // served once the first client's move has ended
    let joints = ask(&mut c, "GET_JOINTS").await;
    assert_eq!(joints, "GET_JOINTS:OK,1.0,0.0,0.0,0.0,0.0,0.0");
    assert_eq!(ask(&mut c, "MOVE_JOINTS:0,0,0,0,0,0").await, "MOVE_JOINTS:OK");
}

async fn modbus(addr: SocketAddr) -> tokio_modbus::client::Context {
    tokio_modbus::client::tcp::connect(addr).await.unwrap()
}

async fn wait_result(m: &mut tokio_modbus::client::Context) -> u16 {
    for _ in 0..2000 {
        let r = m
            .read_holding_registers(holding::IS_EXECUTING, 2)
            .await
            .unwrap()
            .unwrap();
        if r[0] == 0 && r[1] != 0 {
            return r[1];
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    panic!("no result");
}

#[tokio::test(flavor = "multi_thread")]
async fn modbus_reads_writes_moves_and_stops() {
    let r = robot(true, Arm::ready(ArmConfig::default(), Joints::RESTING)).await;
    let mut m = modbus(r.modbus).await;
    // live joints in sign-magnitude mrad
    let q = m
        .read_input_registers(input::CURRENT_JOINTS_BASE, 6)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(q, vec![0, 640, 32768 + 1397, 0, 0, 0]);
    assert_eq!(decode_sm(q[2]), -1397);
    let tool = m
        .read_input_registers(input::SELECTED_TOOL, 1)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(tool, vec![11]);
    // an asynchronous joint move: the write returns at once, 150 reads 1, 151 the result
    for (i, v) in [0.5f64, 0.0, 0.0, 0.0, 0.0, 0.0].iter().enumerate() {
        let reg = encode_sm((v * 1000.0).round() as i32).unwrap();
        m.write_single_register(holding::JOINT_TARGET_BASE + i as u16, reg)
            .await
            .unwrap()
            .unwrap();
    }
    m.write_single_register(holding::MOVE_JOINTS, 1)
        .await
        .unwrap()
        .unwrap();
    let busy = m
        .read_holding_registers(holding::IS_EXECUTING, 1)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(busy, vec![1]);
    assert_eq!(wait_result(&mut m).await, 1);
    let q = m
        .read_input_registers(input::CURRENT_JOINTS_BASE, 6)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(q, vec![500, 0, 0, 0, 0, 0]);
    // the holding registers keep the last command
    let targets = m
        .read_holding_registers(holding::JOINT_TARGET_BASE, 6)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(targets, vec![500, 0, 0, 0, 0, 0]);
    // a long move stopped with 110 ends cancelled, short of its target
    m.write_single_register(holding::JOINT_TARGET_BASE, encode_sm(-2500).unwrap())
        .await
        .unwrap()
        .unwrap();
    m.write_single_register(holding::MOVE_JOINTS, 1)
        .await
        .unwrap()
        .unwrap();
    tokio::time::sleep(Duration::from_millis(600)).await;
    m.write_single_register(holding::STOP, 1).await.unwrap().unwrap();
    assert_eq!(wait_result(&mut m).await, 4);
    let j1 = decode_sm(m.read_input_registers(0, 1).await.unwrap().unwrap()[0]);
    assert!(j1 > -2000 && j1 < 400, "stopped at {j1} mrad");
    // unsupported functions get an exception, the server keeps serving
    let multi = m.write_multiple_registers(0, &[1, 2]).await.unwrap();
    assert!(multi.is_err());
    let far = m.read_holding_registers(5000, 1).await.unwrap();
    assert!(far.is_err());
    assert!(m.read_input_registers(0, 1).await.unwrap().is_ok());
}

#[tokio::test(flavor = "multi_thread")]
async fn register_110_does_not_stop_a_tcp_move() {
    let r = robot(true, Arm::ready(ArmConfig::default(), Joints::STRAIGHT_FORWARD)).await;
    let mut c = TcpStream::connect(r.tcp).await.unwrap();
    let mut m = modbus(r.modbus).await;
    let tcp_move = tokio::spawn(async move { ask(&mut c, "MOVE_JOINTS:1.5,0,0,0,0,0").await });
    tokio::time::sleep(Duration::from_millis(500)).await;
    let executing = m
        .read_holding_registers(holding::IS_EXECUTING, 1)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(executing, vec![0], "TCP moves do not show in 150");
    m.write_single_register(holding::STOP, 1).await.unwrap().unwrap();
    assert_eq!(timeout(T, tcp_move).await.unwrap().unwrap(), "MOVE_JOINTS:OK");
    let q = m.read_input_registers(0, 1).await.unwrap().unwrap();
    assert_eq!(q, vec![1500]);
    let result = m
        .read_holding_registers(holding::LAST_RESULT, 1)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(result, vec![0]);
}

/// Fast clock: a gripper command (0.5 simulated seconds) ends within a millisecond of wall
/// time, before a client's next poll; the first read of 150 still shows it executing, with
/// 151 as it was before, as on the robot, whose commands always take real time.
#[tokio::test(flavor = "multi_thread")]
async fn fast_clock_commands_are_seen_executing_once() {
    let r = robot(false, Arm::ready(ArmConfig::default(), Joints::RESTING)).await;
    let mut m = modbus(r.modbus).await;
    let before = m
        .read_holding_registers(holding::IS_EXECUTING, 2)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(before, vec![0, 0], "nothing ran yet");
    m.write_single_register(holding::CLOSE_GRIPPER, 11)
        .await
        .unwrap()
        .unwrap();
    // let the twin finish it (and settle) before the first poll
    tokio::time::sleep(Duration::from_millis(300)).await;
    let first = m
        .read_holding_registers(holding::IS_EXECUTING, 2)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(first, vec![1, 0], "seen executing, 151 as before the command");
    let second = m
        .read_holding_registers(holding::IS_EXECUTING, 2)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(second, vec![0, 1], "then ended with success");
    // a refused command is not shown executing: 151 tells
    m.write_single_register(holding::CLOSE_GRIPPER, 12)
        .await
        .unwrap()
        .unwrap();
    let refused = m
        .read_holding_registers(holding::IS_EXECUTING, 2)
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        refused,
        vec![0, 2],
        "rejected: the selected tool is GRIPPER_1 (11)"
    );
}
