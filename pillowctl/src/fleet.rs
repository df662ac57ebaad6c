//! `pillowctl status`: the robots seen on the network, from their liveliness tokens
//! (`pillow/*/alive/**`) and their edges' hellos (`pillow/*/edge/hello`). [`fleet`] is pure
//! (keys and hellos in, rows out); [`gather`] asks the network.

use pillow_protocol::edge_to_host::{Hello, HelloRequest};
use pillow_protocol::keys::{ROOT, all_alive_pattern};
use pillow_protocol::node::Node;
use pillow_protocol::{PROTOCOL_VERSION, decode};
use std::collections::BTreeMap;
use std::time::Duration;

/// One liveliness key, parsed: `pillow/<robot>/alive/<role>[/<id>]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AliveKey {
    pub robot: String,
    pub role: String,
    /// A host's own id (`alive/host/<host-id>`), if the key carries one.
    pub id: Option<String>,
}

pub fn parse_alive(key: &str) -> Option<AliveKey> {
    let mut parts = key.splitn(5, '/');
    let (root, robot, alive, role) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if root != ROOT || alive != "alive" || robot.is_empty() || role.is_empty() {
        return None;
    }
    Some(AliveKey {
        robot: robot.to_owned(),
        role: role.to_owned(),
        id: parts.next().map(str::to_owned),
    })
}

/// What `status` shows for one robot.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RobotRow {
    pub robot: String,
    pub edge_alive: bool,
    /// Host ids alive for this robot (`host` when a host declared the bare key).
    pub hosts: Vec<String>,
    /// Other roles alive (camera, sim).
    pub others: Vec<String>,
    pub hello: Option<HelloSummary>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct HelloSummary {
    pub owner: Option<String>,
    pub tool: String,
    pub arm_model: String,
    pub software_version: String,
    pub protocol_version: u16,
    pub accessible_m2: f64,
    pub placeable_m2: f64,
}

impl HelloSummary {
    pub fn of(h: &Hello) -> HelloSummary {
        HelloSummary {
            owner: h.owner.as_ref().map(|o| o.to_string()),
            tool: h.tool.as_str().to_owned(),
            arm_model: h.arm_model.clone(),
            software_version: h.software_version.clone(),
            protocol_version: h.protocol_version,
            accessible_m2: h.regions.accessible.iter().map(|p| p.area_m2()).sum(),
            placeable_m2: h.regions.placeable.iter().map(|p| p.area_m2()).sum(),
        }
    }
}

/// Combines liveliness keys and hellos into one row per robot, sorted by robot id.
pub fn fleet(alive_keys: &[String], hellos: &[Hello]) -> Vec<RobotRow> {
    let mut rows: BTreeMap<String, RobotRow> = BTreeMap::new();
    fn row<'a>(rows: &'a mut BTreeMap<String, RobotRow>, robot: &str) -> &'a mut RobotRow {
        rows.entry(robot.to_owned()).or_insert_with(|| RobotRow {
            robot: robot.to_owned(),
            ..RobotRow::default()
        })
    }
    for key in alive_keys {
        let Some(k) = parse_alive(key) else { continue };
        let r = row(&mut rows, &k.robot);
        match k.role.as_str() {
            "edge" => r.edge_alive = true,
            "host" => r.hosts.push(k.id.unwrap_or_else(|| "host".to_owned())),
            other => r.others.push(other.to_owned()),
        }
    }
    for h in hellos {
        let r = row(&mut rows, h.robot.as_str());
        r.hello = Some(HelloSummary::of(h));
    }
    for r in rows.values_mut() {
        r.hosts.sort();
        r.hosts.dedup();
        r.others.sort();
        r.others.dedup();
    }
    rows.into_values().collect()
}

/// The status table, one robot per block.
pub fn format_rows(rows: &[RobotRow]) -> String {
    let mut out = String::new();
    for r in rows {
        out.push_str(&format!("{}\n", r.robot));
        let edge = match (r.edge_alive, &r.hello) {
            (true, _) => "alive",
            (false, Some(_)) => "answers hello, no liveliness token",
            (false, None) => "not alive",
        };
        out.push_str(&format!("  edge:      {edge}\n"));
        let hosts = if r.hosts.is_empty() {
            "none".to_owned()
        } else {
            r.hosts.join(", ")
        };
        out.push_str(&format!("  hosts:     {hosts}\n"));
        if !r.others.is_empty() {
            out.push_str(&format!("  also:      {}\n", r.others.join(", ")));
        }
        match &r.hello {
            Some(h) => {
                let owner = h.owner.as_deref().unwrap_or("none");
                out.push_str(&format!("  owner:     {owner}\n"));
                out.push_str(&format!("  arm/tool:  {} / {}\n", h.arm_model, h.tool));
                let proto = if h.protocol_version == PROTOCOL_VERSION {
                    format!("protocol {}", h.protocol_version)
                } else {
                    format!(
                        "protocol {} (pillowctl speaks {PROTOCOL_VERSION})",
                        h.protocol_version
                    )
                };
                out.push_str(&format!("  software:  {} ({proto})\n", h.software_version));
                out.push_str(&format!(
                    "  regions:   R_P {:.3} m², R_A {:.3} m²\n",
                    h.placeable_m2, h.accessible_m2
                ));
            }
            None => out.push_str("  hello:     no answer\n"),
        }
    }
    out
}

/// Asks the network for every liveliness token and hello within `wait`.
pub async fn gather(node: &Node, wait: Duration) -> anyhow::Result<(Vec<String>, Vec<Hello>)> {
    let hello_key = format!("{ROOT}/*/edge/hello");
    let alive_pattern = all_alive_pattern();
    let (alive, replies) = tokio::join!(
        node.alive_now(&alive_pattern, wait),
        node.query_bytes(&hello_key, &HelloRequest {}, wait)
    );
    let alive = alive?;
    let mut hellos = Vec::new();
    for bytes in replies? {
        match decode::<Hello>(&bytes) {
            Ok(h) => hellos.push(h),
            Err(e) => tracing::warn!("a hello reply does not decode: {e}"),
        }
    }
    Ok((alive, hellos))
}
