//! Configuration: the edge's TOML file (`deploy/edge.toml`) and the command-line flags are read
//! raw, merged (a flag overrides the file), then validated once into [`EdgeConfig`], the type
//! the program uses. An invalid value is rejected at start with its field named. Reads only
//! the files it is given.

use crate::driver::modbus::CommandTiming;
use crate::driver::{Backoff, DriverConfig, Timeouts};
use crate::macros::{MacroParams, PARK};
use crate::node::EdgeSettings;
use crate::safety::SafetyParams;
use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches};
use niryo_one::kinematics::{JointLimits, Joints};
use pillow_protocol::keys::RobotId;
use pillow_protocol::node::{Mode, ZenohArgs};
use pillow_protocol::site::{Site, SiteError, ToolName};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The command line. Every flag overrides the same setting of `--edge-config`.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "edge-controller",
    version,
    about = "Drives a Niryo One (or its twin) for the pillow-placement system and obeys one owning host over Zenoh",
    long_about = "Runs next to the robot (on its Raspberry Pi). Motions go through the robot's Modbus server \
(port 5020), so they can be stopped at any moment; queries through its 2.x TCP server (port 40001). \
Commands arrive on pillow/<robot>/edge/command; every one is checked (regions, joint limits, bed \
clearance, speed cap, time-to-live, owner) before the arm moves, and the arm is stopped when the \
owner's heartbeats stop for longer than the watchdog timeout.\n\n\
Settings come from --edge-config (see deploy/edge.toml) and the flags below; a flag wins. \
Logging: RUST_LOG (default info)."
)]
pub struct Flags {
    /// The edge's TOML configuration file (example: deploy/edge.toml).
    #[arg(long = "edge-config", value_name = "FILE", env = "EDGE_CONFIG")]
    pub edge_config: Option<PathBuf>,
    /// The site file: bed size and pose, camera mount, tool (example: deploy/site.toml).
    #[arg(long = "site", value_name = "FILE")]
    pub site_file: Option<PathBuf>,
    /// This robot's id, the key namespace pillow/<ROBOT_ID>/... (letters, digits, - _ .).
    #[arg(long = "robot-id", value_name = "ROBOT_ID")]
    pub robot_id: Option<String>,
    /// Host name or IP address of the robot (default 127.0.0.1: the edge runs on the robot).
    #[arg(long = "robot-host", value_name = "HOST")]
    pub robot_host: Option<String>,
    /// The robot's 2.x TCP server port (default 40001).
    #[arg(long = "tcp-port", value_name = "PORT")]
    pub tcp_port: Option<u16>,
    /// The robot's Modbus TCP server port (default 5020).
    #[arg(long = "modbus-port", value_name = "PORT")]
    pub modbus_port: Option<u16>,
    /// The mounted tool: GRIPPER_1, GRIPPER_2 or GRIPPER_3 (default: the site file's).
    #[arg(long = "tool", value_name = "TOOL")]
    pub tool: Option<String>,
    /// How long the owner's heartbeats may stop before the arm is stopped, ms (default 500).
    #[arg(long = "watchdog-timeout-ms", value_name = "MS")]
    pub watchdog_timeout_ms: Option<u64>,
    /// Highest joint speed a command may ask for, percent of the joint limits (default 50).
    #[arg(long = "speed-cap-percent", value_name = "PERCENT")]
    pub speed_cap_percent: Option<u64>,
    /// Validate the configuration, print it and exit (nothing is connected).
    #[arg(long = "check-config")]
    pub check_config: bool,
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// Set when --mode was given on the command line (so the file's mode does not win).
    #[arg(skip)]
    pub mode_given: bool,
}

impl Flags {
    /// Parses `args` (the first is the program name); `--help` and `--version` print and exit.
    pub fn parse_from_args<I, T>(args: I) -> Result<Flags, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        let matches = Flags::command().try_get_matches_from(args)?;
        let mut flags = Flags::from_arg_matches(&matches)?;
        flags.mode_given = matches.value_source("mode") == Some(ValueSource::CommandLine);
        Ok(flags)
    }
}

/// The file as written: every field optional so that a missing one can be named.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    pub robot_id: Option<String>,
    pub site_file: Option<PathBuf>,
    pub tool: Option<String>,
    #[serde(default)]
    pub robot: RawRobot,
    #[serde(default)]
    pub zenoh: RawZenoh,
    #[serde(default)]
    pub safety: RawSafety,
    #[serde(default)]
    pub regions: RawRegions,
    #[serde(default)]
    pub joint_state: RawJointState,
    #[serde(default)]
    pub macros: RawMacros,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRobot {
    pub host: Option<String>,
    pub tcp_port: Option<u16>,
    pub modbus_port: Option<u16>,
    pub connect_timeout_ms: Option<u64>,
    pub answer_timeout_ms: Option<u64>,
    pub gripper_speed: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawZenoh {
    pub mode: Option<String>,
    pub connect: Option<Vec<String>>,
    pub listen: Option<Vec<String>>,
    pub config: Option<PathBuf>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSafety {
    pub watchdog_timeout_ms: Option<u64>,
    pub speed_cap_percent: Option<u64>,
    pub bed_clearance_m: Option<f64>,
    pub grasp_floor_m: Option<f64>,
    pub drag_target_margin_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRegions {
    pub pillow_height_m: Option<f64>,
    pub resolution_m: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawJointState {
    pub busy_hz: Option<f64>,
    pub idle_hz: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMacros {
    pub park_joints_rad: Option<[f64; 6]>,
    pub approach_clearance_m: Option<f64>,
    pub grasp_depth_m: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read the edge configuration {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the edge configuration {path} is not valid: {reason}")]
    Parse { path: String, reason: String },
    #[error("`{field}` is missing: {hint}")]
    Missing { field: &'static str, hint: &'static str },
    #[error("`{field}` = {value} is invalid: {why}")]
    Invalid {
        field: &'static str,
        value: String,
        why: String,
    },
    #[error("the site file {path}: {source}")]
    Site {
        path: String,
        #[source]
        source: SiteError,
    },
}

/// Everything the program uses, validated.
#[derive(Debug, Clone)]
pub struct EdgeConfig {
    pub site_file: PathBuf,
    pub driver: DriverConfig,
    pub zenoh: ZenohArgs,
    pub settings: EdgeSettings,
}

fn invalid(field: &'static str, value: impl std::fmt::Display, why: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        field,
        value: value.to_string(),
        why: why.into(),
    }
}

fn in_range_u64(field: &'static str, value: u64, lo: u64, hi: u64) -> Result<u64, ConfigError> {
    if (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(invalid(field, value, format!("must be {lo}..={hi}")))
    }
}

fn in_range_f64(field: &'static str, value: f64, lo: f64, hi: f64) -> Result<f64, ConfigError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(invalid(field, value, format!("must be a number in {lo}..={hi}")))
    }
}

fn tool_named(field: &'static str, name: &str) -> Result<ToolName, ConfigError> {
    match name {
        "GRIPPER_1" => Ok(ToolName::Gripper1),
        "GRIPPER_2" => Ok(ToolName::Gripper2),
        "GRIPPER_3" => Ok(ToolName::Gripper3),
        other => Err(invalid(
            field,
            format!("{other:?}"),
            "must be GRIPPER_1, GRIPPER_2 or GRIPPER_3",
        )),
    }
}

fn mode_named(name: &str) -> Result<Mode, ConfigError> {
    match name {
        "peer" => Ok(Mode::Peer),
        "client" => Ok(Mode::Client),
        "router" => Ok(Mode::Router),
        other => Err(invalid(
            "zenoh.mode",
            format!("{other:?}"),
            "must be peer, client or router",
        )),
    }
}

impl RawConfig {
    /// Parses the TOML text of an edge configuration (`path` names it in errors).
    pub fn from_toml_str(text: &str, path: &str) -> Result<RawConfig, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            reason: e.to_string(),
        })
    }

    pub fn load(path: &Path) -> Result<RawConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        RawConfig::from_toml_str(&text, &path.display().to_string())
    }
}

impl EdgeConfig {
    /// Reads `--edge-config` (if given) and the site file, merges the flags, validates.
    pub fn load(flags: &Flags) -> Result<EdgeConfig, ConfigError> {
        let raw = match &flags.edge_config {
            Some(path) => RawConfig::load(path)?,
            None => RawConfig::default(),
        };
        let site_file = flags
            .site_file
            .clone()
            .or_else(|| {
                // A relative site path in the file is relative to the file.
                raw.site_file
                    .as_ref()
                    .map(|p| match (&flags.edge_config, p.is_relative()) {
                        (Some(cfg), true) => cfg.parent().map_or_else(|| p.clone(), |d| d.join(p)),
                        _ => p.clone(),
                    })
            })
            .ok_or(ConfigError::Missing {
                field: "site_file",
                hint: "give --site FILE or site_file in the edge configuration (e.g. deploy/site.toml)",
            })?;
        let site = Site::load(&site_file).map_err(|source| ConfigError::Site {
            path: site_file.display().to_string(),
            source,
        })?;
        EdgeConfig::validate(raw, flags, site, site_file)
    }

    /// Merges `flags` over `raw` and validates against `site`.
    pub fn validate(
        raw: RawConfig,
        flags: &Flags,
        site: Site,
        site_file: PathBuf,
    ) -> Result<EdgeConfig, ConfigError> {
        let robot_id = flags
            .robot_id
            .clone()
            .or(raw.robot_id)
            .ok_or(ConfigError::Missing {
                field: "robot_id",
                hint: "give --robot-id or robot_id in the edge configuration",
            })?;
        let robot = RobotId::new(robot_id.clone())
            .map_err(|e| invalid("robot_id", format!("{robot_id:?}"), e.to_string()))?;
        let tool = match flags.tool.as_deref().or(raw.tool.as_deref()) {
            Some(name) => tool_named("tool", name)?,
            None => site.tool,
        };
        if tool != site.tool {
            return Err(invalid(
                "tool",
                tool.as_str(),
                format!(
                    "differs from the site file's tool {}; the hello announces the site",
                    site.tool.as_str()
                ),
            ));
        }

        let r = &raw.robot;
        let host = flags
            .robot_host
            .clone()
            .or(r.host.clone())
            .unwrap_or_else(|| "127.0.0.1".to_owned());
        if host.trim().is_empty() {
            return Err(invalid(
                "robot.host",
                format!("{host:?}"),
                "must be a host name or an IP address",
            ));
        }
        let port = |field: &'static str, v: Option<u16>, default: u16| match v.unwrap_or(default) {
            0 => Err(invalid(field, 0, "must be 1..=65535")),
            p => Ok(p),
        };
        let tcp_port = port(
            "robot.tcp_port",
            flags.tcp_port.or(r.tcp_port),
            niryo_one::tcp::PORT,
        )?;
        let modbus_port = port(
            "robot.modbus_port",
            flags.modbus_port.or(r.modbus_port),
            niryo_one::modbus::PORT,
        )?;
        let connect_ms = in_range_u64(
            "robot.connect_timeout_ms",
            r.connect_timeout_ms.unwrap_or(2000),
            100,
            60_000,
        )?;
        let answer_ms = in_range_u64(
            "robot.answer_timeout_ms",
            r.answer_timeout_ms.unwrap_or(2000),
            100,
            60_000,
        )?;
        let gripper_speed = in_range_u64("robot.gripper_speed", r.gripper_speed.unwrap_or(500), 100, 1000)?;
        let driver = DriverConfig {
            host,
            tcp_port,
            modbus_port,
            timeouts: Timeouts {
                connect: Duration::from_millis(connect_ms),
                answer: Duration::from_millis(answer_ms),
                ..Timeouts::default()
            },
            backoff: Backoff::default(),
            timing: CommandTiming::default(),
            gripper_speed: gripper_speed as u16,
        };

        let s = &raw.safety;
        let watchdog_ms = in_range_u64(
            "safety.watchdog_timeout_ms",
            flags.watchdog_timeout_ms.or(s.watchdog_timeout_ms).unwrap_or(500),
            50,
            10_000,
        )?;
        let cap = in_range_u64(
            "safety.speed_cap_percent",
            flags.speed_cap_percent.or(s.speed_cap_percent).unwrap_or(50),
            1,
            100,
        )?;
        let defaults = SafetyParams::default();
        let clearance = in_range_f64(
            "safety.bed_clearance_m",
            s.bed_clearance_m.unwrap_or(defaults.bed_clearance_m),
            0.0,
            0.2,
        )?;
        let floor = in_range_f64(
            "safety.grasp_floor_m",
            s.grasp_floor_m.unwrap_or(defaults.grasp_floor_m),
            0.0,
            clearance,
        )?;
        let margin = in_range_f64(
            "safety.drag_target_margin_m",
            s.drag_target_margin_m.unwrap_or(defaults.drag_target_margin_m),
            0.0,
            0.1,
        )?;
        let safety = SafetyParams {
            speed_cap_percent: cap as u8,
            bed_clearance_m: clearance,
            grasp_floor_m: floor,
            drag_target_margin_m: margin,
            ..defaults
        };

        let pillow_height_m = in_range_f64(
            "regions.pillow_height_m",
            raw.regions.pillow_height_m.unwrap_or(0.065),
            0.01,
            0.3,
        )?;
        let resolution_m = in_range_f64(
            "regions.resolution_m",
            raw.regions.resolution_m.unwrap_or(0.01),
            0.002,
            0.1,
        )?;
        let busy_hz = in_range_f64(
            "joint_state.busy_hz",
            raw.joint_state.busy_hz.unwrap_or(20.0),
            10.0,
            100.0,
        )?;
        let idle_hz = in_range_f64(
            "joint_state.idle_hz",
            raw.joint_state.idle_hz.unwrap_or(10.0),
            10.0,
            100.0,
        )?;

        let mut macros = MacroParams::default();
        let m = &raw.macros;
        let park = Joints(m.park_joints_rad.unwrap_or(PARK.0));
        if let Err(v) = JointLimits::NIRYO_ONE_V2.check(&park) {
            return Err(invalid(
                "macros.park_joints_rad",
                format!("{:?}", park.0),
                v.to_string(),
            ));
        }
        macros.park = park;
        macros.approach_clearance_m = in_range_f64(
            "macros.approach_clearance_m",
            m.approach_clearance_m.unwrap_or(macros.approach_clearance_m),
            0.01,
            0.2,
        )?;
        macros.grasp_depth_m = in_range_f64(
            "macros.grasp_depth_m",
            m.grasp_depth_m.unwrap_or(macros.grasp_depth_m),
            0.0,
            0.05,
        )?;
        if macros.grasp_depth_m >= pillow_height_m {
            return Err(invalid(
                "macros.grasp_depth_m",
                macros.grasp_depth_m,
                "must be less than regions.pillow_height_m",
            ));
        }

        let z = &raw.zenoh;
        let mut zenoh = flags.zenoh.clone();
        if !flags.mode_given
            && let Some(mode) = &z.mode
        {
            zenoh.mode = mode_named(mode)?;
        }
        if zenoh.connect.is_empty() {
            zenoh.connect = z.connect.clone().unwrap_or_default();
        }
        if zenoh.listen.is_empty() {
            zenoh.listen = z.listen.clone().unwrap_or_default();
        }
        if zenoh.config.is_none() {
            zenoh.config = z.config.clone();
        }
        for (field, endpoints) in [("zenoh.connect", &zenoh.connect), ("zenoh.listen", &zenoh.listen)] {
            if let Some(bad) = endpoints.iter().find(|e| !e.contains('/')) {
                return Err(invalid(
                    field,
                    format!("{bad:?}"),
                    "an endpoint looks like tcp/192.168.1.10:7447",
                ));
            }
        }
        if zenoh.mode == Mode::Client && zenoh.connect.is_empty() {
            return Err(invalid(
                "zenoh.connect",
                "[]",
                "a client needs the router's endpoint (--connect)",
            ));
        }

        let settings = EdgeSettings {
            robot,
            site,
            tool,
            watchdog_timeout: Duration::from_millis(watchdog_ms),
            safety,
            macros,
            pillow_height_m,
            regions_resolution_m: resolution_m,
            joint_state_busy_hz: busy_hz,
            joint_state_idle_hz: idle_hz,
        };
        Ok(EdgeConfig {
            site_file,
            driver,
            zenoh,
            settings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("../../deploy/edge.toml");

    fn flags(args: &[&str]) -> Flags {
        let mut all = vec!["edge-controller"];
        all.extend_from_slice(args);
        Flags::parse_from_args(all).unwrap()
    }

    fn validate(text: &str, args: &[&str]) -> Result<EdgeConfig, ConfigError> {
        let raw = RawConfig::from_toml_str(text, "test.toml")?;
        EdgeConfig::validate(
            raw,
            &flags(args),
            Site::paper_default(),
            PathBuf::from("site.toml"),
        )
    }

    fn field_of(err: ConfigError) -> String {
        match err {
            ConfigError::Invalid { field, .. } | ConfigError::Missing { field, .. } => field.to_owned(),
            other => panic!("{other}"),
        }
    }

    #[test]
    fn the_shipped_example_is_valid() {
        let c = validate(EXAMPLE, &[]).unwrap();
        assert_eq!(c.settings.robot.as_str(), "niryo-1");
        assert_eq!(c.driver.tcp_port, 40001);
        assert_eq!(c.driver.modbus_port, 5020);
        assert_eq!(c.settings.watchdog_timeout, Duration::from_millis(500));
        assert_eq!(c.settings.safety.speed_cap_percent, 50);
        assert_eq!(c.settings.tool, ToolName::Gripper1);
        assert_eq!(c.settings.macros.park, PARK);
    }

    #[test]
    fn flags_override_the_file() {
        let c = validate(
            EXAMPLE,
            &[
                "--robot-id",
                "bench-2",
                "--robot-host",
                "10.0.0.5",
                "--modbus-port",
                "15020",
                "--watchdog-timeout-ms",
                "250",
                "--speed-cap-percent",
                "30",
                "--mode",
                "peer",
                "--connect",
                "tcp/10.0.0.1:7447",
            ],
        )
        .unwrap();
        assert_eq!(c.settings.robot.as_str(), "bench-2");
        assert_eq!(c.driver.host, "10.0.0.5");
        assert_eq!(c.driver.modbus_port, 15020);
        assert_eq!(c.settings.watchdog_timeout, Duration::from_millis(250));
        assert_eq!(c.settings.safety.speed_cap_percent, 30);
        assert_eq!(c.zenoh.connect, vec!["tcp/10.0.0.1:7447".to_owned()]);
        assert_eq!(c.zenoh.mode, Mode::Peer);
    }

    #[test]
    fn invalid_values_are_rejected_with_the_field_named() {
        let cases: &[(&str, &[&str], &str)] = &[
            ("", &[], "robot_id"),
            ("robot_id = 'a/b'", &[], "robot_id"),
            ("robot_id = 'r'\ntool = 'GRIPPER_9'", &[], "tool"),
            ("robot_id = 'r'\ntool = 'GRIPPER_2'", &[], "tool"),
            (
                "robot_id = 'r'",
                &["--speed-cap-percent", "0"],
                "safety.speed_cap_percent",
            ),
            (
                "robot_id = 'r'",
                &["--speed-cap-percent", "300"],
                "safety.speed_cap_percent",
            ),
            (
                "robot_id = 'r'",
                &["--watchdog-timeout-ms", "5"],
                "safety.watchdog_timeout_ms",
            ),
            (
                "robot_id = 'r'\n[safety]\nbed_clearance_m = -0.1",
                &[],
                "safety.bed_clearance_m",
            ),
            (
                "robot_id = 'r'\n[safety]\nbed_clearance_m = nan",
                &[],
                "safety.bed_clearance_m",
            ),
            (
                "robot_id = 'r'\n[safety]\ngrasp_floor_m = 0.05",
                &[],
                "safety.grasp_floor_m",
            ),
            ("robot_id = 'r'\n[robot]\ntcp_port = 0", &[], "robot.tcp_port"),
            (
                "robot_id = 'r'\n[robot]\ngripper_speed = 0",
                &[],
                "robot.gripper_speed",
            ),
            (
                "robot_id = 'r'\n[regions]\nresolution_m = 0.0",
                &[],
                "regions.resolution_m",
            ),
            (
                "robot_id = 'r'\n[joint_state]\nbusy_hz = 5.0",
                &[],
                "joint_state.busy_hz",
            ),
            (
                "robot_id = 'r'\n[macros]\npark_joints_rad = [0.0, -2.0, 0.0, 0.0, 0.0, 0.0]",
                &[],
                "macros.park_joints_rad",
            ),
            ("robot_id = 'r'\n[zenoh]\nmode = 'mesh'", &[], "zenoh.mode"),
            ("robot_id = 'r'\n[zenoh]\nmode = 'client'", &[], "zenoh.connect"),
            ("robot_id = 'r'", &["--listen", "7447"], "zenoh.listen"),
        ];
        for (text, args, field) in cases {
            let err = validate(text, args).unwrap_err();
            let message = err.to_string();
            assert_eq!(field_of(err), *field, "{text:?} {args:?}: {message}");
            assert!(message.contains(field), "{message}");
        }
        // unknown keys and bad TOML name themselves
        let err = validate("robot_id = 'r'\n[safety]\nwatchdog_ms = 3", &[]).unwrap_err();
        assert!(err.to_string().contains("watchdog_ms"), "{err}");
        assert!(Flags::parse_from_args(["edge-controller", "--speed-cap-percent", "fast"]).is_err());
    }

    #[test]
    fn help_explains_every_flag() {
        let help = Flags::command().render_long_help().to_string();
        for flag in [
            "--edge-config",
            "--site",
            "--robot-id",
            "--robot-host",
            "--tcp-port",
            "--modbus-port",
            "--tool",
            "--watchdog-timeout-ms",
            "--speed-cap-percent",
            "--check-config",
            "--connect",
            "--listen",
            "--mode",
            "--config",
            "--scouting",
        ] {
            let line = help
                .lines()
                .position(|l| l.trim_start().starts_with(flag))
                .unwrap_or_else(|| panic!("{flag} missing from --help"));
            let explained = help.lines().nth(line + 1).is_some_and(|l| !l.trim().is_empty());
            assert!(explained, "{flag} has no explanation");
        }
    }
}
