//! Key expressions: one robot is one namespace, `pillow/<robot>/...`.
//!
//! Every key is built from a [`RobotId`] that was validated once, so no process can publish on
//! a key that another process would not subscribe to (or on a wildcard by accident).

use serde::{Deserialize, Serialize};
use std::fmt;

/// The root of every key.
pub const ROOT: &str = "pillow";
/// Longest robot id accepted, bytes.
pub const MAX_ROBOT_ID_BYTES: usize = 64;

/// A robot id that is safe to put in a key expression.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct RobotId(String);

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RobotIdError {
    #[error("robot id is empty; give a name such as `niryo-1`")]
    Empty,
    #[error("robot id `{0}` starts with `@`, which zenoh reserves; choose another name")]
    StartsWithAt(String),
    #[error("robot id `{id}` contains `{ch}`; use letters, digits, `-`, `_` or `.`")]
    ForbiddenChar { id: String, ch: char },
    #[error("robot id is {len} bytes long; at most {MAX_ROBOT_ID_BYTES} are allowed")]
    TooLong { len: usize },
}

impl RobotId {
    pub fn new(id: impl Into<String>) -> Result<Self, RobotIdError> {
        let id = id.into();
        if id.is_empty() {
            return Err(RobotIdError::Empty);
        }
        if id.len() > MAX_ROBOT_ID_BYTES {
            return Err(RobotIdError::TooLong { len: id.len() });
        }
        if id.starts_with('@') {
            return Err(RobotIdError::StartsWithAt(id));
        }
        if let Some(ch) = id
            .chars()
            .find(|c| matches!(c, '/' | '*' | '$' | '#' | '?') || c.is_whitespace() || c.is_control())
        {
            return Err(RobotIdError::ForbiddenChar { id, ch });
        }
        Ok(Self(id))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    fn key(&self, suffix: &str) -> String {
        format!("{ROOT}/{}/{suffix}", self.0)
    }

    pub fn edge_hello(&self) -> String {
        self.key("edge/hello")
    }
    pub fn edge_command(&self) -> String {
        self.key("edge/command")
    }
    pub fn edge_heartbeat(&self) -> String {
        self.key("edge/heartbeat")
    }
    pub fn edge_status(&self) -> String {
        self.key("edge/status")
    }
    pub fn edge_joints(&self) -> String {
        self.key("edge/joints")
    }
    pub fn camera_rgbd(&self) -> String {
        self.key("camera/rgbd")
    }
    pub fn camera_capture(&self) -> String {
        self.key("camera/capture")
    }
    pub fn vision_observation(&self) -> String {
        self.key("vision/observation")
    }
    pub fn vision_progress(&self) -> String {
        self.key("vision/progress")
    }
    pub fn task(&self) -> String {
        self.key("task")
    }
    pub fn alive(&self, role: Role) -> String {
        self.key(&format!("alive/{}", role.as_str()))
    }
    pub fn sim_reset(&self) -> String {
        self.key("sim/reset")
    }
    pub fn sim_truth(&self) -> String {
        self.key("sim/truth")
    }
}

/// The id a host (or an operator) signs its commands with; the same rules as a robot id.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct HostId(String);

impl HostId {
    pub fn new(id: impl Into<String>) -> Result<Self, RobotIdError> {
        Ok(Self(RobotId::new(id)?.0))
    }
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for HostId {
    type Error = RobotIdError;
    fn try_from(value: String) -> Result<Self, Self::Error> {
        HostId::new(value)
    }
}

impl From<HostId> for String {
    fn from(value: HostId) -> Self {
        value.0
    }
}

impl std::str::FromStr for HostId {
    type Err = RobotIdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        HostId::new(s)
    }
}

impl fmt::Display for HostId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl TryFrom<String> for RobotId {
    type Error = RobotIdError;
    fn try_from(value: String) -> Result<Self, Self::Error> {
        RobotId::new(value)
    }
}

impl From<RobotId> for String {
    fn from(value: RobotId) -> Self {
        value.0
    }
}

impl std::str::FromStr for RobotId {
    type Err = RobotIdError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RobotId::new(s)
    }
}

impl fmt::Display for RobotId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The processes that declare liveliness tokens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    Edge,
    Host,
    Camera,
    Sim,
}

impl Role {
    pub fn as_str(&self) -> &'static str {
        match self {
            Role::Edge => "edge",
            Role::Host => "host",
            Role::Camera => "camera",
            Role::Sim => "sim",
        }
    }
}

/// Every robot's liveliness tokens, for fleet status: `pillow/*/alive/**`.
pub fn all_alive_pattern() -> String {
    format!("{ROOT}/*/alive/**")
}

/// Extracts `(robot, role)` from a liveliness key such as `pillow/niryo-1/alive/edge`.
pub fn parse_alive_key(key: &str) -> Option<(RobotId, Role)> {
    let mut parts = key.split('/');
    let (root, robot, alive, role) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if root != ROOT || alive != "alive" || parts.next().is_some() {
        return None;
    }
    let role = match role {
        "edge" => Role::Edge,
        "host" => Role::Host,
        "camera" => Role::Camera,
        "sim" => Role::Sim,
        _ => return None,
    };
    Some((RobotId::new(robot).ok()?, role))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_ordinary_ids() {
        for id in ["niryo-1", "site_a.bed3", "R2", &"x".repeat(64)] {
            assert!(RobotId::new(id).is_ok(), "{id}");
        }
    }

    #[test]
    fn rejects_bad_ids_with_reason() {
        assert_eq!(RobotId::new(""), Err(RobotIdError::Empty));
        assert!(matches!(
            RobotId::new("@admin"),
            Err(RobotIdError::StartsWithAt(_))
        ));
        for bad in ["a/b", "a*", "a$", "a#b", "what?", "a b", "tab\t", "nl\n"] {
            assert!(
                matches!(RobotId::new(bad), Err(RobotIdError::ForbiddenChar { .. })),
                "{bad:?}"
            );
        }
        assert_eq!(
            RobotId::new("x".repeat(65)),
            Err(RobotIdError::TooLong { len: 65 })
        );
        let msg = RobotId::new("a/b").unwrap_err().to_string();
        assert!(msg.contains("a/b") && msg.contains('/'), "{msg}");
    }

    #[test]
    fn keys_follow_the_brief() {
        let r = RobotId::new("niryo-1").unwrap();
        assert_eq!(r.edge_command(), "pillow/niryo-1/edge/command");
        assert_eq!(r.camera_capture(), "pillow/niryo-1/camera/capture");
        assert_eq!(r.alive(Role::Host), "pillow/niryo-1/alive/host");
        assert_eq!(r.sim_reset(), "pillow/niryo-1/sim/reset");
        assert_eq!(
            parse_alive_key("pillow/niryo-1/alive/edge"),
            Some((r, Role::Edge))
        );
        assert_eq!(parse_alive_key("pillow/niryo-1/alive/edge/x"), None);
        assert_eq!(parse_alive_key("other/niryo-1/alive/edge"), None);
    }

    #[test]
    fn deserialising_validates() {
        let ok: Result<RobotId, _> = serde_json_like("niryo-1");
        assert!(ok.is_ok());
        let bad: Result<RobotId, _> = serde_json_like("a/b");
        assert!(bad.is_err());
    }

    fn serde_json_like(s: &str) -> Result<RobotId, toml::de::Error> {
        #[derive(Deserialize)]
        struct W {
            id: RobotId,
        }
        toml::from_str::<W>(&format!("id = {s:?}")).map(|w| w.id)
    }
}
