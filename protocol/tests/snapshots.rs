//! Byte-exact snapshots of representative messages: an accidental wire change fails here.
//! A deliberate one bumps `PROTOCOL_VERSION` and updates these files (docs/protocol.md).

use pillow_protocol::camera::*;
use pillow_protocol::edge_to_host::*;
use pillow_protocol::geometry::*;
use pillow_protocol::host_to_edge::*;
use pillow_protocol::operator::*;
use pillow_protocol::sim::*;
use pillow_protocol::*;

fn hex(bytes: &[u8]) -> String {
    bytes
        .chunks(16)
        .map(|c| c.iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" "))
        .collect::<Vec<_>>()
        .join("\n")
}

fn host() -> HostId {
    HostId::new("host-a").unwrap()
}

/// The host's command number `sequence`, with a 2 s time to live.
fn host_command(sequence: u64, action: Action) -> Command {
    Command {
        sender: host(),
        sequence,
        ttl_ms: 2000,
        action,
    }
}

/// A 20 × 13 × 6.5 cm pillow.
fn orange(id: u32, pose: BedPose) -> PillowRef {
    PillowRef {
        id,
        pose,
        size: PillowSize {
            length_m: 0.2,
            width_m: 0.13,
            height_m: 0.065,
        },
    }
}

#[test]
fn command_pillow_move() {
    let m = host_command(
        7,
        Action::PillowMove(PillowMove {
            pillow: orange(1, BedPose::new(0.30, -0.10, 0.5)),
            target: BedPose::new(0.25, 0.05, -0.25),
            grasp_offset_m: [0.0, 0.0],
            via: None,
            speed_percent: 60,
        }),
    );
    insta::assert_snapshot!("command_pillow_move", hex(&encode(&m).unwrap()));
}

#[test]
fn command_pillow_drag() {
    let m = host_command(
        8,
        Action::PillowDrag(PillowDrag {
            pillow: orange(2, BedPose::new(0.47, 0.0, 1.5)),
            target: BedPose::new(0.35, 0.0, 1.5),
            grasp_shift_m: 0.06,
            speed_percent: 40,
        }),
    );
    insta::assert_snapshot!("command_pillow_drag", hex(&encode(&m).unwrap()));
}

#[test]
fn command_stop_and_heartbeat() {
    let stop = Command {
        sender: HostId::new("operator").unwrap(),
        sequence: 1,
        ttl_ms: 500,
        action: Action::Stop,
    };
    insta::assert_snapshot!("command_stop", hex(&encode(&stop).unwrap()));
    let hb = Heartbeat {
        sender: host(),
        sequence: 300,
    };
    insta::assert_snapshot!("heartbeat", hex(&encode(&hb).unwrap()));
}

#[test]
fn status_rejected() {
    let m = CommandStatus {
        sender: host(),
        sequence: 8,
        state: CommandState::Rejected(RejectReason::OutsideRegion {
            what: "target".into(),
            region: "R_P".into(),
            x_m: 0.6,
            y_m: 0.3,
        }),
    };
    insta::assert_snapshot!("status_rejected", hex(&encode(&m).unwrap()));
}

#[test]
fn tiny_frame() {
    let m = RgbdFrame {
        sequence: 42,
        capture_time_ns: 1_000_000,
        intrinsics: Intrinsics::d415_like(2, 1),
        depth_scale_m: 0.001,
        color_encoding: ColorEncoding::Rgb8,
        color: vec![255, 0, 0, 0, 255, 0],
        depth_encoding: DepthEncoding::DeltaVarint,
        depth: depth_codec::compress(&[800, 801]),
    };
    insta::assert_snapshot!("tiny_frame", hex(&encode(&m).unwrap()));
}

#[test]
fn task_and_reset() {
    let t = TaskRequest {
        task_id: 3,
        goals: vec![BedPose::new(0.25, 0.1, 0.0)],
        tolerance: Tolerance::default(),
        strategy: Strategy::Default,
        max_actions_per_pillow: 8,
        max_actions: 20,
    };
    insta::assert_snapshot!("task_request", hex(&encode(&t).unwrap()));
    let r = SimReset {
        scenario: Scenario {
            seed: 11,
            pillows: 2,
            kinds: vec![],
            clutter: 1,
            placement: Placement::PaperProtocol,
        },
    };
    insta::assert_snapshot!("sim_reset", hex(&encode(&r).unwrap()));
}
