//! The status table from liveliness keys and hellos (no network).

use pillow_protocol::PROTOCOL_VERSION;
use pillow_protocol::edge_to_host::{EdgeLimits, Hello, Regions};
use pillow_protocol::geometry::PolygonInRobot;
use pillow_protocol::keys::{HostId, RobotId};
use pillow_protocol::site::{Site, ToolName};
use pillowctl::fleet::{AliveKey, fleet, format_rows, parse_alive};

fn square(side_m: f64) -> PolygonInRobot {
    PolygonInRobot {
        vertices_m: vec![[0.0, 0.0], [side_m, 0.0], [side_m, side_m], [0.0, side_m]],
    }
}

fn hello(robot: &str, owner: Option<&str>) -> Hello {
    Hello {
        protocol_version: PROTOCOL_VERSION,
        robot: RobotId::new(robot).unwrap(),
        arm_model: "niryo-one-v2".into(),
        tool: ToolName::Gripper1,
        site: Site::paper_default(),
        regions: Regions {
            pillow_height_m: 0.065,
            resolution_m: 0.01,
            accessible: vec![square(0.5)],
            placeable: vec![square(0.3)],
        },
        limits: EdgeLimits {
            speed_cap_percent: 50,
            watchdog_timeout_ms: 500,
            bed_clearance_m: 0.02,
        },
        owner: owner.map(|o| HostId::new(o).unwrap()),
        software_version: "edge-controller 0.1.0".into(),
    }
}

#[test]
fn alive_keys_parse_with_and_without_a_host_id() {
    assert_eq!(
        parse_alive("pillow/niryo-1/alive/edge"),
        Some(AliveKey {
            robot: "niryo-1".into(),
            role: "edge".into(),
            id: None
        })
    );
    assert_eq!(
        parse_alive("pillow/niryo-1/alive/host/vision-host").map(|k| k.id),
        Some(Some("vision-host".into()))
    );
    for bad in [
        "pillow/niryo-1/edge/hello",
        "other/x/alive/edge",
        "pillow/x/alive",
        "pillow//alive/edge",
    ] {
        assert_eq!(parse_alive(bad), None, "{bad}");
    }
}

#[test]
fn one_row_per_robot_from_tokens_and_hellos() {
    let keys: Vec<String> = [
        "pillow/niryo-2/alive/edge",
        "pillow/niryo-1/alive/edge",
        "pillow/niryo-1/alive/host/vision-host",
        "pillow/niryo-1/alive/sim",
        "pillow/niryo-1/alive/camera",
        "pillow/niryo-3/alive/host/h",
        "not/a/token",
    ]
    .iter()
    .map(|s| (*s).to_owned())
    .collect();
    let rows = fleet(
        &keys,
        &[hello("niryo-1", Some("vision-host")), hello("niryo-4", None)],
    );
    let names: Vec<&str> = rows.iter().map(|r| r.robot.as_str()).collect();
    assert_eq!(names, ["niryo-1", "niryo-2", "niryo-3", "niryo-4"]);
    let r1 = &rows[0];
    assert!(r1.edge_alive);
    assert_eq!(r1.hosts, ["vision-host"]);
    assert_eq!(r1.others, ["camera", "sim"]);
    let h = r1.hello.as_ref().unwrap();
    assert_eq!(h.owner.as_deref(), Some("vision-host"));
    assert_eq!(h.tool, "GRIPPER_1");
    assert!((h.accessible_m2 - 0.25).abs() < 1e-12 && (h.placeable_m2 - 0.09).abs() < 1e-12);
    assert!(rows[1].edge_alive && rows[1].hello.is_none());
    assert!(!rows[2].edge_alive && rows[2].hosts == ["h"]);
    assert!(!rows[3].edge_alive && rows[3].hello.is_some());

    let text = format_rows(&rows);
    for want in [
        "niryo-1\n  edge:      alive",
        "owner:     vision-host",
        "GRIPPER_1",
        "edge-controller 0.1.0",
        "R_P 0.090 m², R_A 0.250 m²",
        "niryo-2\n  edge:      alive\n  hosts:     none\n  hello:     no answer",
        "niryo-4\n  edge:      answers hello, no liveliness token",
        "owner:     none",
    ] {
        assert!(text.contains(want), "{want:?} missing from\n{text}");
    }
}
