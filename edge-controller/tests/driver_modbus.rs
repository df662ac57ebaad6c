//! The Modbus (port 5020) client and the whole driver behind `RobotDriver` against the twin's
//! real servers: moves and their results, stop, gripper, tool, calibration, learning mode,
//! exceptions, timeouts, start-up.

use crate::support::*;
use edge_controller::driver::modbus::{ModbusLink, Retry};
use edge_controller::driver::{DriverError, GripperAction, RobotDriver};
use niryo_one::kinematics::Joints;
use niryo_one::modbus::{CommandResult, holding};
use niryo_one::tool::Tool;
use std::time::{Duration, Instant};

fn failed_with(result: Result<(), DriverError>, expected: CommandResult) {
    match result {
        Err(DriverError::CommandFailed { result, .. }) if result == expected => {}
        other => panic!("expected {expected:?}, got {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn moves_results_and_live_joints() {
    let _serial = serial();
    let r = ready_robot(false, Joints::RESTING).await;
    let mut m = r.modbus_client();
    let q = within("joints", m.current_joints()).await.unwrap();
    assert!(q.max_abs_difference_rad(&Joints::RESTING) < 0.001, "{q:?}");
    // a negative joint value goes through sign-magnitude both ways
    let target = Joints([0.4, -0.3, 0.2, -1.0, 0.5, -2.0]);
    within("move", m.move_joints(&target)).await.unwrap();
    assert!(r.joints().max_abs_difference_rad(&target) < 0.001);
    let q = within("joints", m.current_joints()).await.unwrap();
    assert!(q.max_abs_difference_rad(&target) < 0.001, "{q:?}");
    // the same target again: already there, still a success
    within("again", m.move_joints(&target)).await.unwrap();
    // beyond the URDF limit of joint 2: the robot rejects it (result 2) and does not move
    let bad = Joints([0.0, -1.7, 0.0, 0.0, 0.0, 0.0]);
    let started = Instant::now();
    failed_with(within("bad", m.move_joints(&bad)).await, CommandResult::Rejected);
    assert!(
        started.elapsed() < Duration::from_millis(250),
        "a fresh result is seen at once"
    );
    assert!(r.joints().max_abs_difference_rad(&target) < 0.001);
    // a target that does not fit a register is refused before anything is written
    let err = within("range", m.move_joints(&Joints([40.0, 0.0, 0.0, 0.0, 0.0, 0.0])))
        .await
        .unwrap_err();
    assert!(matches!(err, DriverError::Range { .. }), "{err:?}");
    // over 15 s (5 % velocity, set through TCP): the robot times the move out (result 6)
    let mut c = r.tcp_client();
    within("start", m.move_joints(&Joints([-3.0, 0.0, 0.0, 0.0, 0.0, 0.0])))
        .await
        .unwrap();
    within("velocity", c.set_arm_max_velocity(5)).await.unwrap();
    failed_with(
        within("slow", m.move_joints(&Joints([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]))).await,
        CommandResult::Timeout,
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn stop_on_its_own_line_cancels_a_running_move() {
    let _serial = serial();
    let r = ready_robot(true, Joints::STRAIGHT_FORWARD).await;
    let mut motion = r.modbus_client();
    let mut stopper = r.modbus_client();
    let goal = Joints([2.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let running = tokio::spawn(async move { motion.move_joints(&goal).await });
    tokio::time::sleep(Duration::from_millis(500)).await;
    within("stop", stopper.stop()).await.unwrap();
    let result = within("cancelled", running).await.unwrap();
    let err = result.unwrap_err();
    assert!(err.is_cancelled(), "{err:?}");
    let q1 = r.joints().0[0];
    assert!(q1 > 0.05 && q1 < 1.5, "stopped at {q1}");
}

#[tokio::test(flavor = "multi_thread")]
async fn gripper_tool_selection_and_speeds() {
    let _serial = serial();
    let r = ready_robot(false, Joints::RESTING).await;
    let mut m = r.modbus_client();
    within("speeds", m.set_gripper_speeds(1000, 200)).await.unwrap();
    within("select", m.select_tool(Tool::Gripper1)).await.unwrap();
    assert_eq!(
        within("selected", m.selected_tool()).await.unwrap(),
        Some(Tool::Gripper1)
    );
    within("close", m.gripper(Tool::Gripper1, true)).await.unwrap();
    assert!(r.twin.with(|s| s.arm.gripper_opening()) < 1e-6);
    within("open", m.gripper(Tool::Gripper1, false)).await.unwrap();
    assert!(r.twin.with(|s| s.arm.gripper_opening()) > 1.0 - 1e-6);
    // a gripper command for another tool than the selected one is rejected
    within("select 2", m.select_tool(Tool::Gripper2)).await.unwrap();
    failed_with(
        within("wrong", m.gripper(Tool::Gripper1, true)).await,
        CommandResult::Rejected,
    );
    let speeds = within("read", m.link().read_holding(holding::GRIPPER_OPEN_SPEED, 2))
        .await
        .unwrap();
    assert_eq!(speeds, vec![1000, 200]);
}

#[tokio::test(flavor = "multi_thread")]
async fn calibration_learning_mode_and_power_up() {
    let _serial = serial();
    let r = power_up_robot().await;
    let mut m = r.modbus_client();
    assert_eq!(within("cal", m.calibration_state()).await.unwrap(), (true, false));
    assert!(within("learning", m.learning_mode()).await.unwrap());
    assert!(within("motors", m.motors_connected()).await.unwrap());
    // motion is refused until calibrated and torque is on
    failed_with(
        within("refused", m.move_joints(&Joints::STRAIGHT_FORWARD)).await,
        CommandResult::Rejected,
    );
    within("calibrate", m.calibrate(false)).await.unwrap();
    assert_eq!(
        within("cal", m.calibration_state()).await.unwrap(),
        (false, false)
    );
    within("torque", m.set_learning_mode(false)).await.unwrap();
    assert!(!within("learning", m.learning_mode()).await.unwrap());
    within("select", m.select_tool(Tool::Gripper1)).await.unwrap();
    within("move", m.move_joints(&Joints::STRAIGHT_FORWARD))
        .await
        .unwrap();
    // 310: a new calibration is requested; 312 (manual) runs it
    within("request", m.request_new_calibration()).await.unwrap();
    assert!(within("cal", m.calibration_state()).await.unwrap().0);
    within("manual", m.calibrate(true)).await.unwrap();
    assert_eq!(
        within("cal", m.calibration_state()).await.unwrap(),
        (false, false)
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn exceptions_and_link_failures_are_typed() {
    let _serial = serial();
    let r = ready_robot(false, Joints::RESTING).await;
    let mut link = ModbusLink::new(r.modbus, fast_timeouts(), fast_backoff());
    let err = within("far", link.read_holding(5000, 1)).await.unwrap_err();
    match &err {
        DriverError::ModbusException { register, .. } => assert_eq!(*register, 5000),
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains("5000"));
    let err = within("write far", link.write(5000, 1, Retry::Never))
        .await
        .unwrap_err();
    assert!(matches!(err, DriverError::ModbusException { .. }), "{err:?}");
    // the link keeps working after an exception
    assert_eq!(within("ok", link.read_input(200, 1)).await.unwrap(), vec![11]);
    assert!(within("zero", link.read_input(0, 0)).await.is_err());
    // nothing listening: a typed connect error naming the address
    let addr: std::net::SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let mut dead = ModbusLink::new(addr, fast_timeouts(), fast_backoff());
    let err = within("dead", dead.read_input(0, 6)).await.unwrap_err();
    assert!(
        matches!(err, DriverError::Connect { addr: a, .. } if a == addr),
        "{err:?}"
    );
}

#[tokio::test(flavor = "multi_thread")]
async fn driver_start_up_from_power_up_then_every_operation() {
    let _serial = serial();
    let r = power_up_robot().await;
    let driver = r.driver().await;
    let report = within("start-up", driver.start_up(Tool::Gripper1, 40))
        .await
        .unwrap();
    assert!(report.calibrated);
    assert_eq!(report.tool, Tool::Gripper1);
    assert!(report.joints.max_abs_difference_rad(&Joints::RESTING) < 0.001);
    assert!(report.health.motors_connected);
    r.twin.with(|s| {
        assert!(!s.arm.calibration_needed() && !s.arm.learning_mode());
        assert_eq!(s.arm.tool(), Tool::Gripper1);
        assert_eq!(s.arm.velocity_percent(), 40);
    });
    // a second start-up on a ready robot calibrates nothing
    let again = within("again", driver.start_up(Tool::Gripper1, 40))
        .await
        .unwrap();
    assert!(!again.calibrated);
    let target = Joints([0.3, -0.2, 0.1, 0.0, 0.4, 0.0]);
    within("move", driver.move_joints(target)).await.unwrap();
    assert!(
        within("joints", driver.joints())
            .await
            .unwrap()
            .max_abs_difference_rad(&target)
            < 0.001
    );
    within("close", driver.gripper(GripperAction::Close))
        .await
        .unwrap();
    within("open", driver.gripper(GripperAction::Open)).await.unwrap();
    within("velocity", driver.set_velocity(70)).await.unwrap();
    assert_eq!(r.twin.with(|s| s.arm.velocity_percent()), 70);
    within("stop when idle", driver.stop()).await.unwrap();
    assert!(within("health", driver.health()).await.unwrap().motors_connected);
    // a tool that is not a gripper is refused before anything is sent
    let err = within("magnet", driver.start_up(Tool::Electromagnet1, 40))
        .await
        .unwrap_err();
    assert!(matches!(err, DriverError::NotReady(_)), "{err:?}");
}
