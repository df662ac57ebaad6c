//! The site description: the one file that says where the bed, the camera and the tool are.
//!
//! The twin builds its world from it and the edge controller computes its regions from it; the
//! edge announces the site it uses in its hello so the host can check it against its own
//! calibration. Parsing goes raw TOML → [`RawSite`] → validated [`Site`]; a bad value is rejected
//! with the field named. No I/O beyond reading the file the caller names.

use crate::geometry::{PointInRobot2, Pose3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The tools a Niryo One 2.x knows, by their 2.x names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ToolName {
    #[serde(rename = "GRIPPER_1")]
    Gripper1,
    #[serde(rename = "GRIPPER_2")]
    Gripper2,
    #[serde(rename = "GRIPPER_3")]
    Gripper3,
}

impl ToolName {
    pub fn as_str(&self) -> &'static str {
        match self {
            ToolName::Gripper1 => "GRIPPER_1",
            ToolName::Gripper2 => "GRIPPER_2",
            ToolName::Gripper3 => "GRIPPER_3",
        }
    }
}

/// The bed: a rectangle whose centre and yaw are given in the robot frame. `width_m` runs along
/// the bed frame's x axis (towards/away from the robot when `yaw_rad` = 0), `length_m` along y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bed {
    pub width_m: f64,
    pub length_m: f64,
    pub centre_x_m: f64,
    pub centre_y_m: f64,
    pub yaw_rad: f64,
    /// Height of the bed's top surface in the robot frame.
    pub top_z_m: f64,
}

impl Bed {
    /// Corners in the robot frame, counter-clockwise, starting at the near-right corner.
    pub fn corners_in_robot(&self) -> [PointInRobot2; 4] {
        let (s, c) = self.yaw_rad.sin_cos();
        let (hw, hl) = (self.width_m / 2.0, self.length_m / 2.0);
        [(-hw, -hl), (hw, -hl), (hw, hl), (-hw, hl)].map(|(bx, by)| PointInRobot2 {
            x_m: self.centre_x_m + c * bx - s * by,
            y_m: self.centre_y_m + s * bx + c * by,
        })
    }

    /// True when the point lies on the bed (inclusive), `margin_m` inside the edges.
    pub fn contains(&self, x_m: f64, y_m: f64, margin_m: f64) -> bool {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (x_m - self.centre_x_m, y_m - self.centre_y_m);
        let (bx, by) = (c * dx + s * dy, -s * dx + c * dy);
        bx.abs() <= self.width_m / 2.0 - margin_m && by.abs() <= self.length_m / 2.0 - margin_m
    }
}

/// The whole physical set-up.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Site {
    pub name: String,
    pub bed: Bed,
    /// Nominal camera mount: the camera's optical frame (OpenCV: x right, y down, z forward)
    /// in the robot frame, `robot_from_camera`. Calibration refines it.
    pub camera_mount: Pose3,
    pub tool: ToolName,
}

/// What a site file holds before validation (every field optional so a missing one is named).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSite {
    pub name: Option<String>,
    pub bed: Option<RawBed>,
    pub camera_mount: Option<Pose3>,
    pub tool: Option<ToolName>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBed {
    pub width_m: Option<f64>,
    pub length_m: Option<f64>,
    pub centre_x_m: Option<f64>,
    pub centre_y_m: Option<f64>,
    pub yaw_rad: Option<f64>,
    pub top_z_m: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum SiteError {
    #[error("cannot read site file {path}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("site file is not valid TOML for a site: {0}")]
    Parse(String),
    #[error("site field `{field}` is missing")]
    Missing { field: &'static str },
    #[error("site field `{field}` = {value} is invalid: {why}")]
    Invalid {
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

fn finite(field: &'static str, v: f64) -> Result<f64, SiteError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SiteError::Invalid {
            field,
            value: v.to_string(),
            why: "must be a finite number",
        })
    }
}

fn in_range(field: &'static str, v: f64, lo: f64, hi: f64, why: &'static str) -> Result<f64, SiteError> {
    let v = finite(field, v)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(SiteError::Invalid {
            field,
            value: v.to_string(),
            why,
        })
    }
}

impl RawSite {
    /// Validates every field once, naming the first one that is wrong.
    pub fn validate(self) -> Result<Site, SiteError> {
        let bed = self.bed.ok_or(SiteError::Missing { field: "bed" })?;
        let need = |v: Option<f64>, field: &'static str| v.ok_or(SiteError::Missing { field });
        let bed = Bed {
            width_m: in_range(
                "bed.width_m",
                need(bed.width_m, "bed.width_m")?,
                0.05,
                5.0,
                "must be 0.05..5 m",
            )?,
            length_m: in_range(
                "bed.length_m",
                need(bed.length_m, "bed.length_m")?,
                0.05,
                5.0,
                "must be 0.05..5 m",
            )?,
            centre_x_m: in_range(
                "bed.centre_x_m",
                need(bed.centre_x_m, "bed.centre_x_m")?,
                -5.0,
                5.0,
                "must be within ±5 m of the robot",
            )?,
            centre_y_m: in_range(
                "bed.centre_y_m",
                need(bed.centre_y_m, "bed.centre_y_m")?,
                -5.0,
                5.0,
                "must be within ±5 m of the robot",
            )?,
            yaw_rad: in_range(
                "bed.yaw_rad",
                bed.yaw_rad.unwrap_or(0.0),
                -std::f64::consts::PI,
                std::f64::consts::PI,
                "must be within ±π",
            )?,
            top_z_m: in_range(
                "bed.top_z_m",
                need(bed.top_z_m, "bed.top_z_m")?,
                -1.0,
                1.0,
                "must be within ±1 m of the robot base",
            )?,
        };
        let cam = self.camera_mount.ok_or(SiteError::Missing {
            field: "camera_mount",
        })?;
        for (field, v) in [
            ("camera_mount.x_m", cam.x_m),
            ("camera_mount.y_m", cam.y_m),
            ("camera_mount.z_m", cam.z_m),
            ("camera_mount.roll_rad", cam.roll_rad),
            ("camera_mount.pitch_rad", cam.pitch_rad),
            ("camera_mount.yaw_rad", cam.yaw_rad),
        ] {
            finite(field, v)?;
        }
        let name = self.name.unwrap_or_else(|| "unnamed".to_owned());
        Ok(Site {
            name,
            bed,
            camera_mount: cam,
            tool: self.tool.unwrap_or(ToolName::Gripper1),
        })
    }
}

impl Site {
    /// Parses and validates a site from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Site, SiteError> {
        let raw: RawSite = toml::from_str(text).map_err(|e| SiteError::Parse(e.to_string()))?;
        raw.validate()
    }

    /// Reads, parses and validates a site file.
    pub fn load(path: &Path) -> Result<Site, SiteError> {
        let text = std::fs::read_to_string(path).map_err(|source| SiteError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Site::from_toml_str(&text)
    }

    /// The site shipped in `deploy/site.toml`: the paper's 2:5 set-up.
    pub fn paper_default() -> Site {
        // Kept in sync with deploy/site.toml by a test.
        #[allow(clippy::expect_used)]
        Site::from_toml_str(PAPER_SITE_TOML).expect("the built-in site is valid")
    }
}

/// The paper's set-up (Sec. 4.1), the same text as `deploy/site.toml`.
pub const PAPER_SITE_TOML: &str = include_str!("../../deploy/site.toml");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_site_is_valid_and_matches_the_paper() {
        let s = Site::paper_default();
        assert!((s.bed.width_m - 0.50).abs() < 1e-12);
        assert!((s.bed.length_m - 0.75).abs() < 1e-12);
        // robot halfway along the long side
        assert!(s.bed.centre_y_m.abs() < 1e-12);
    }

    #[test]
    fn missing_and_invalid_fields_are_named() {
        let err = Site::from_toml_str("name = 'x'").unwrap_err();
        assert!(err.to_string().contains("`bed`"), "{err}");
        let text = PAPER_SITE_TOML.replace("width_m = 0.50", "width_m = -1.0");
        let err = Site::from_toml_str(&text).unwrap_err();
        assert!(err.to_string().contains("bed.width_m"), "{err}");
        let err = Site::from_toml_str("[bed]\nwidht_m = 1").unwrap_err();
        assert!(err.to_string().contains("widht_m"), "{err}");
    }

    #[test]
    fn corners_and_contains_agree() {
        let s = Site::paper_default();
        for c in s.bed.corners_in_robot() {
            assert!(s.bed.contains(c.x_m, c.y_m, -1e-9));
            assert!(!s.bed.contains(c.x_m, c.y_m, 0.01));
        }
        assert!(s.bed.contains(s.bed.centre_x_m, s.bed.centre_y_m, 0.1));
    }
}
