//! The edge node over real Zenoh sessions on loopback, driving the twin's real servers:
//! hello and joint state, ownership, every rejection, Stop, the deadman, a robot failure.

use crate::host::*;
use crate::support::*;
use niryo_one::kinematics::Joints;
use niryo_one::modbus::CommandResult;
use pillow_protocol::edge_to_host::{CommandState, Hello, HelloRequest, RejectReason};
use pillow_protocol::geometry::{BedPose, PillowSize, PointInRobot3};
use pillow_protocol::host_to_edge::{Action, PillowMove, PillowRef, PointMove};
use pillow_protocol::keys::Role;
use std::time::Duration;
use tokio::time::timeout;

fn point(x_m: f64, y_m: f64, z_m: f64, speed_percent: u8) -> Action {
    Action::PointMove(PointMove {
        marker_in_robot: PointInRobot3 { x_m, y_m, z_m },
        speed_percent,
    })
}

fn orange_move(from: BedPose, to: BedPose) -> Action {
    Action::PillowMove(PillowMove {
        pillow: PillowRef {
            id: 0,
            pose: from,
            size: PillowSize {
                length_m: 0.20,
                width_m: 0.13,
                height_m: 0.065,
            },
        },
        target: to,
        grasp_offset_m: [0.0, 0.0],
        via: None,
        speed_percent: 50,
    })
}

fn rejected(state: &CommandState) -> &RejectReason {
    match state {
        CommandState::Rejected(r) => r,
        other => panic!("expected a rejection, got {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn hello_joint_state_and_liveliness() {
    let _serial = serial();
    let r = ready_robot(false, edge_controller::macros::PARK).await;
    let edge = edge(&r, 500).await;
    let host = Host::join(&edge, "viewer", Token::None).await;
    let hello: Hello = timeout(
        T,
        host.node
            .query(&edge.robot.edge_hello(), &HelloRequest {}, Duration::from_secs(5)),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(hello.protocol_version, pillow_protocol::PROTOCOL_VERSION);
    assert_eq!(hello.robot, edge.robot);
    assert_eq!(hello.owner, None);
    assert_eq!(hello.limits.watchdog_timeout_ms, 500);
    assert_eq!(hello.limits.speed_cap_percent, 50);
    assert!((hello.regions.resolution_m - 0.02).abs() < 1e-12);
    assert!((hello.regions.pillow_height_m - 0.065).abs() < 1e-12);
    assert!(hello.regions.in_placeable(0.25, 0.0));
    assert!(hello.regions.in_accessible(0.47, 0.0) && !hello.regions.in_placeable(0.50, 0.0));
    assert_eq!(&hello, edge.handle.hello());
    let alive = timeout(
        T,
        host.node
            .alive_now(&edge.robot.alive(Role::Edge), Duration::from_secs(2)),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(alive, vec![edge.robot.alive(Role::Edge)]);
    // joint state at ≥ 10 Hz while idle
    let first = timeout(T, host.joints.recv()).await.unwrap().unwrap().unwrap();
    let started = std::time::Instant::now();
    let mut last = first.sequence;
    while started.elapsed() < Duration::from_secs(1) {
        last = timeout(T, host.joints.recv())
            .await
            .unwrap()
            .unwrap()
            .unwrap()
            .sequence;
    }
    assert!(
        last - first.sequence >= 9,
        "{} states in 1 s",
        last - first.sequence
    );
    assert!(
        first
            .joints_rad
            .iter()
            .zip(edge_controller::macros::PARK.0)
            .all(|(a, b)| (a - b).abs() < 0.002)
    );
    assert!(!first.moving && first.executing.is_none());
    edge.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn one_owner_foreign_hosts_are_told_who_owns() {
    let _serial = serial();
    let r = ready_robot(false, edge_controller::macros::PARK).await;
    let edge = edge(&r, 500).await;
    let mut a = Host::join(&edge, "host-a", Token::Named).await;
    let mut b = Host::join(&edge, "host-b", Token::Named).await;
    let mut tokenless = Host::join(&edge, "host-c", Token::None).await;
    let seq = tokenless.send(Action::Claim).await;
    let state = tokenless.outcome(seq, 10).await;
    assert!(matches!(rejected(&state), RejectReason::NotReady(s) if s.contains("liveliness")));
    a.claim().await;
    let seq = b.send(Action::Claim).await;
    assert_eq!(
        rejected(&b.outcome(seq, 10).await),
        &RejectReason::NotOwner {
            owner: Some(a.id.clone())
        }
    );
    b.beat().await;
    let seq = b.send(point(0.3, 0.0, 0.1, 30)).await;
    assert_eq!(
        rejected(&b.outcome(seq, 10).await),
        &RejectReason::NotOwner {
            owner: Some(a.id.clone())
        }
    );
    let seq = b.send(Action::Release).await;
    assert!(matches!(
        rejected(&b.outcome(seq, 10).await),
        RejectReason::NotOwner { .. }
    ));
    let hello: Hello = timeout(
        T,
        b.node
            .query(&edge.robot.edge_hello(), &HelloRequest {}, Duration::from_secs(5)),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(hello.owner, Some(a.id.clone()));
    // the owner's token goes: the robot is free, b may claim it
    a.drop_token();
    let mut claimed = false;
    for _ in 0..50 {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let seq = b.send(Action::Claim).await;
        if b.outcome(seq, 10).await == CommandState::Done {
            claimed = true;
            break;
        }
    }
    assert!(claimed, "ownership did not lapse when the owner's token went");
    // a motion from the old owner is now refused, naming the new one
    a.beat().await;
    let seq = a.send(point(0.3, 0.0, 0.1, 30)).await;
    assert_eq!(
        rejected(&a.outcome(seq, 10).await),
        &RejectReason::NotOwner {
            owner: Some(b.id.clone())
        }
    );
    // release, and a claims again
    let seq = b.send(Action::Release).await;
    assert_eq!(b.outcome(seq, 10).await, CommandState::Done);
    let mut a2 = Host::join(&edge, "host-a2", Token::Anonymous).await;
    a2.claim().await;
    edge.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn rejections_name_the_constraint_and_the_arm_does_not_move() {
    let _serial = serial();
    let r = ready_robot(false, edge_controller::macros::PARK).await;
    let edge = edge(&r, 500).await;
    let mut h = Host::join(&edge, "host", Token::Named).await;
    h.claim().await;
    // no heartbeat yet: not ready
    let seq = h.send(point(0.3, 0.0, 0.1, 30)).await;
    assert!(
        matches!(rejected(&h.outcome(seq, 10).await), RejectReason::NotReady(s) if s.contains("heartbeat"))
    );
    let (beats, _) = h.heartbeat(Duration::from_millis(50));
    tokio::time::sleep(Duration::from_millis(150)).await;
    let before = r.joints();
    // outside the regions
    let seq = h
        .send(orange_move(
            BedPose::new(0.30, 0.0, 0.0),
            BedPose::new(0.58, 0.30, 0.0),
        ))
        .await;
    match rejected(&h.outcome(seq, 10).await) {
        RejectReason::OutsideRegion { what, region, .. } => {
            assert_eq!(what, "target");
            assert!(region.contains("R_P"));
        }
        other => panic!("{other:?}"),
    }
    // over the speed cap
    let seq = h.send(point(0.3, 0.0, 0.1, 90)).await;
    assert_eq!(
        rejected(&h.outcome(seq, 10).await),
        &RejectReason::SpeedCap {
            requested: 90,
            cap: 50
        }
    );
    // below the bed clearance
    let seq = h.send(point(0.3, 0.0, -0.015, 30)).await;
    assert!(matches!(
        rejected(&h.outcome(seq, 10).await),
        RejectReason::BedClearance { .. }
    ));
    assert_eq!(r.joints(), before, "a rejected command does not move the arm");
    // a good one, then the same sequence again: replayed, not executed again
    let seq = h.send(point(0.3, 0.05, 0.1, 50)).await;
    assert_eq!(h.outcome(seq, 20).await, CommandState::Done);
    let states = h.states(seq);
    assert_eq!(states.first(), Some(&CommandState::Accepted));
    assert!(
        states
            .iter()
            .any(|s| matches!(s, CommandState::Progress { step: 1, .. }))
    );
    let at_point = r.joints();
    let moves_before = r.twin.with(|s| s.sim_time_s);
    h.send_as(seq, point(0.2, -0.2, 0.2, 50), 5000).await;
    let replay = h.wait_for(seq, 10, |s| *s == CommandState::Done).await;
    assert_eq!(replay, CommandState::Done);
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(r.joints(), at_point, "a repeated sequence is not executed again");
    let _ = moves_before;
    // an older sequence than the last, never seen: refused (a seen one is replayed)
    h.send_as(0, Action::Park, 5000).await;
    let state = h
        .wait_for(0, 10, |s| matches!(s, CommandState::Rejected(_)))
        .await;
    assert!(matches!(rejected(&state), RejectReason::Invalid(s) if s.contains("not above")));
    // malformed and wrong-version messages are counted and ignored, never answered
    let key = edge.robot.edge_command();
    timeout(T, h.node.session().put(key.clone(), vec![1u8, 2, 3]))
        .await
        .unwrap()
        .unwrap();
    let mut wrong_version = pillow_protocol::encode(&pillow_protocol::host_to_edge::Command {
        sender: h.id.clone(),
        sequence: 999,
        ttl_ms: 1000,
        action: Action::Park,
    })
    .unwrap();
    wrong_version[2] = 0x7f;
    timeout(T, h.node.session().put(key, wrong_version))
        .await
        .unwrap()
        .unwrap();
    // commands that queued up while the loop was busy are not executed late: hold the twin
    // (so the edge's joint read for the first command blocks the loop), queue a second
    let twin = std::sync::Arc::clone(&r.twin);
    let hold = std::thread::spawn(move || twin.with(|_| std::thread::sleep(Duration::from_millis(600))));
    tokio::time::sleep(Duration::from_millis(50)).await;
    let first = h.send(point(0.25, 0.0, 0.12, 50)).await;
    let late = h.send_ttl(point(0.25, 0.1, 0.12, 50), 200).await;
    hold.join().unwrap();
    match rejected(&h.outcome(late, 20).await) {
        RejectReason::Expired { ttl_ms, waited_ms } => {
            assert_eq!(*ttl_ms, 200);
            assert!(*waited_ms > 200);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(h.outcome(first, 20).await, CommandState::Done);
    assert_eq!(edge.handle.metrics().bad_messages(), 2);
    assert!(h.log.iter().all(|s| s.sequence != 999));
    beats.abort();
    edge.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn stop_preempts_and_busy_is_rejected() {
    let _serial = serial();
    let r = ready_robot(true, edge_controller::macros::PARK).await;
    let edge = edge(&r, 500).await;
    let mut h = Host::join(&edge, "host", Token::Named).await;
    let mut operator = Host::join(&edge, "operator", Token::None).await;
    h.claim().await;
    let (beats, _) = h.heartbeat(Duration::from_millis(50));
    tokio::time::sleep(Duration::from_millis(150)).await;
    // a long, slow move
    let seq = h.send(point(0.30, -0.25, 0.10, 15)).await;
    h.wait_for(seq, 10, |s| matches!(s, CommandState::Progress { .. }))
        .await;
    tokio::time::sleep(Duration::from_millis(700)).await;
    // a second command while it runs: busy
    let second = h.send(Action::Park).await;
    assert_eq!(
        rejected(&h.outcome(second, 10).await),
        &RejectReason::Busy {
            running_sequence: seq
        }
    );
    // Stop from anyone preempts it
    let stop = operator.send(Action::Stop).await;
    assert_eq!(operator.outcome(stop, 10).await, CommandState::Done);
    let state = h.outcome(seq, 10).await;
    assert!(
        matches!(&state, CommandState::Aborted(s) if s.contains("operator")),
        "{state:?}"
    );
    // the arm came to rest short of the target, the robot's own result says cancelled
    for _ in 0..100 {
        if !r.twin.with(|s| s.arm.is_busy()) {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(
        r.twin.with(|s| s.arm.modbus_last_result()),
        CommandResult::Cancelled
    );
    // the edge is busy until the arm has come to rest; the joint stream says when it is free
    loop {
        let state = timeout(T, h.joints.recv()).await.unwrap().unwrap().unwrap();
        if state.executing.is_none() {
            break;
        }
    }
    // no hold after a Stop: the next command runs
    let next = h.send(Action::Park).await;
    assert_eq!(h.outcome(next, 30).await, CommandState::Done);
    beats.abort();
    edge.handle.shutdown().await;
}

/// Joint 1 of the twin with the twin's own clock, sampled every `every` (wall time of the
/// sample, simulated time, joint 1) until `until` returns true or 10 s pass.
async fn sample_joint_1(
    r: &Robot,
    every: Duration,
    mut until: impl FnMut(f64) -> bool,
) -> Vec<(std::time::Instant, f64, f64)> {
    let mut samples = Vec::new();
    let started = std::time::Instant::now();
    while started.elapsed() < Duration::from_secs(10) {
        let (sim_s, q) = r.twin.with(|s| (s.sim_time_s, s.arm.joints()));
        samples.push((std::time::Instant::now(), sim_s, q.0[0]));
        if until(q.0[0]) {
            break;
        }
        tokio::time::sleep(every).await;
    }
    samples
}

/// Joint speeds between consecutive twin steps: (wall time seen, speed).
fn step_speeds(samples: &[(std::time::Instant, f64, f64)]) -> Vec<(std::time::Instant, f64)> {
    let mut out = Vec::new();
    let mut previous: Option<(f64, f64)> = None;
    for (wall, sim, q) in samples {
        if let Some((ps, pq)) = previous {
            if sim - ps > 1e-9 {
                out.push((*wall, (q - pq) / (sim - ps)));
                previous = Some((*sim, *q));
            }
        } else {
            previous = Some((*sim, *q));
        }
    }
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn deadman_stops_the_arm_short_and_holds_until_claimed_again() {
    let _serial = serial();
    let watchdog_ms = 300;
    // start far round joint 1 from park: parking is a long swing of joint 1
    let far = Joints([-2.6, 0.62, 0.85, 0.0, -0.2, 0.0]);
    let r = ready_robot(true, far).await;
    let edge = edge(&r, watchdog_ms).await;
    let mut h = Host::join(&edge, "host", Token::Named).await;
    h.claim().await;
    let (beats, last_beat) = h.heartbeat(Duration::from_millis(50));
    tokio::time::sleep(Duration::from_millis(150)).await;
    let seq = h.send(Action::Park).await;
    h.wait_for(seq, 10, |s| matches!(s, CommandState::Progress { .. }))
        .await;
    // let it get going (cruising), then the host goes silent
    let moving = sample_joint_1(&r, Duration::from_millis(5), |q1| q1 > -2.0).await;
    assert!(moving.last().unwrap().2 > -2.0);
    beats.abort();
    let _ = beats.await;
    let silent_from = last_beat.lock().unwrap().unwrap();
    let during = sample_joint_1(&r, Duration::from_millis(2), {
        let mut previous = f64::NAN;
        let mut still = 0;
        move |q1| {
            still = if (q1 - previous).abs() < 1e-9 {
                still + 1
            } else {
                0
            };
            previous = q1;
            still > 30
        }
    })
    .await;
    let state = h.outcome(seq, 10).await;
    let aborted_at = std::time::Instant::now();
    assert!(
        matches!(&state, CommandState::Aborted(s) if s.contains("deadman")),
        "{state:?}"
    );
    // the stop reached the robot within the watchdog + 100 ms: the arm started braking then
    let speeds = step_speeds(&during);
    let cruise = speeds.iter().take(5).map(|(_, v)| *v).fold(0.0, f64::max);
    assert!(
        cruise > 0.5,
        "not cruising when the host went silent: {cruise} rad/s"
    );
    let braking = speeds
        .iter()
        .find(|(_, v)| *v < 0.995 * cruise)
        .map(|(t, _)| t.duration_since(silent_from))
        .expect("the arm never slowed down");
    assert!(
        braking <= Duration::from_millis(watchdog_ms + 100),
        "braking began {braking:?} after the last heartbeat"
    );
    assert!(
        braking >= Duration::from_millis(watchdog_ms),
        "stopped before the watchdog ran out: {braking:?}"
    );
    eprintln!("deadman: braking seen {braking:?} after the last heartbeat (watchdog {watchdog_ms} ms)");
    // it ended well short of the target (park: joint 1 at 0)
    let end = r.joints();
    assert!(end.0[0] < -0.3, "stopped at joint 1 = {}", end.0[0]);
    assert!(edge_controller::macros::PARK.distance_rad(&end) >= 0.3);
    assert!(aborted_at.duration_since(silent_from) < Duration::from_secs(10));
    assert_eq!(edge.handle.metrics().deadman_stops(), 1);
    // it holds: no motion until the owner claims again, even with heartbeats back
    let (beats, _) = h.heartbeat(Duration::from_millis(50));
    tokio::time::sleep(Duration::from_millis(150)).await;
    let seq = h.send(Action::Park).await;
    assert!(
        matches!(rejected(&h.outcome(seq, 10).await), RejectReason::NotReady(s) if s.contains("deadman"))
    );
    assert_eq!(r.joints(), end, "it never resumes on its own");
    h.claim().await;
    let seq = h.send(Action::Park).await;
    assert_eq!(h.outcome(seq, 30).await, CommandState::Done);
    beats.abort();
    edge.handle.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_robot_failure_mid_macro_fails_with_its_reason_and_parks() {
    let _serial = serial();
    let start = BedPose::new(0.30, -0.05, 0.0);
    let r = robot_with(
        true,
        pillow_sim::arm::Arm::ready(
            pillow_sim::arm::ArmConfig::default(),
            edge_controller::macros::PARK,
        ),
        &[start],
    )
    .await;
    let edge = edge(&r, 500).await;
    let mut h = Host::join(&edge, "host", Token::Named).await;
    h.claim().await;
    let (beats, _) = h.heartbeat(Duration::from_millis(50));
    tokio::time::sleep(Duration::from_millis(150)).await;
    let seq = h.send(orange_move(start, BedPose::new(0.28, 0.08, 0.0))).await;
    h.wait_for(
        seq,
        30,
        |s| matches!(s, CommandState::Progress { what, .. } if what.starts_with("close")),
    )
    .await;
    // while the gripper closes, someone switches learning mode on at the robot: the next move
    // (the first slide) is rejected; as soon as the robot reports that, it is switched off
    // again, so the recovery (open, lift, park) can run
    r.twin.with(|s| s.arm.set_learning_mode(true)).unwrap();
    let mut seen = false;
    for _ in 0..3000 {
        if r.twin.with(|s| s.arm.modbus_last_result()) == CommandResult::Rejected {
            r.twin.with(|s| s.arm.set_learning_mode(false)).unwrap();
            seen = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    assert!(seen, "the robot never rejected the slide");
    let state = h.outcome(seq, 60).await;
    match &state {
        CommandState::Failed(reason) => {
            assert!(reason.contains("slide"), "{reason}");
            assert!(reason.contains("Rejected"), "{reason}");
            assert!(reason.contains("released and parked"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    assert!(r.joints().max_abs_difference_rad(&edge_controller::macros::PARK) < 0.002);
    assert!(r.twin.with(|s| s.arm.gripper_opening()) > 0.99);
    beats.abort();
    edge.handle.shutdown().await;
}
