//! Goal files: the poses a task should put the pillows on, as TOML or JSON (chosen by the
//! file's extension), checked once into [`BedPose`]s. Touches files only (reading one).
//!
//! ```toml
//! [[goal]]
//! x_m = 0.30        # robot frame, metres
//! y_m = -0.10
//! theta_deg = 0     # the long edge's angle about +z; wrapped to [-90°, 90°]
//! ```
//!
//! or `{"goal": [{"x_m": 0.30, "y_m": -0.10, "theta_deg": 0}]}`.

use pillow_protocol::geometry::BedPose;
use serde_json::Value;
use std::path::Path;

/// Most goals a file may hold (the vision host accepts at most 16 per task).
pub const MAX_GOALS: usize = 16;

/// The formats a goal file can be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalFormat {
    Toml,
    Json,
}

impl GoalFormat {
    /// The format the file's extension names.
    pub fn of(path: &Path) -> anyhow::Result<GoalFormat> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("toml") => Ok(GoalFormat::Toml),
            Some("json") => Ok(GoalFormat::Json),
            _ => anyhow::bail!(
                "goal file {}: unknown format; name it *.toml or *.json",
                path.display()
            ),
        }
    }
}

/// Reads and checks a goal file.
pub fn load(path: &Path) -> anyhow::Result<Vec<BedPose>> {
    let format = GoalFormat::of(path)?;
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read the goal file {}: {e}", path.display()))?;
    parse(&text, format).map_err(|e| anyhow::anyhow!("goal file {}: {e}", path.display()))
}

/// Parses goal-file text; the error names the field (`goal[1].y_m`) and what is wrong with it.
pub fn parse(text: &str, format: GoalFormat) -> Result<Vec<BedPose>, String> {
    let value: Value = match format {
        GoalFormat::Toml => {
            let table: toml::Table = toml::from_str(text).map_err(|e| format!("not valid TOML: {e}"))?;
            serde_json::to_value(table).map_err(|e| format!("not valid TOML: {e}"))?
        }
        GoalFormat::Json => serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?,
    };
    goals_from_value(&value, format)
}

fn goals_from_value(value: &Value, format: GoalFormat) -> Result<Vec<BedPose>, String> {
    let hint = match format {
        GoalFormat::Toml => "add `[[goal]]` tables with x_m, y_m and theta_deg",
        GoalFormat::Json => r#"write {"goal": [{"x_m": .., "y_m": .., "theta_deg": ..}]}"#,
    };
    let Value::Object(top) = value else {
        return Err(format!("the top level must be a table; {hint}"));
    };
    if let Some(other) = top.keys().find(|k| k.as_str() != "goal") {
        return Err(format!("unknown key `{other}`; the only key is `goal` ({hint})"));
    }
    let Some(list) = top.get("goal") else {
        return Err(format!("no goals: {hint}"));
    };
    let Value::Array(list) = list else {
        return Err(format!("`goal` must be a list of goals; {hint}"));
    };
    if list.is_empty() {
        return Err(format!("no goals: {hint}"));
    }
    if list.len() > MAX_GOALS {
        return Err(format!("{} goals; at most {MAX_GOALS} are allowed", list.len()));
    }
    list.iter()
        .enumerate()
        .map(|(i, g)| goal_from_value(i, g))
        .collect()
}

fn goal_from_value(i: usize, g: &Value) -> Result<BedPose, String> {
    let Value::Object(fields) = g else {
        return Err(format!("goal[{i}] must be a table with x_m, y_m and theta_deg"));
    };
    if let Some(other) = fields
        .keys()
        .find(|k| !matches!(k.as_str(), "x_m" | "y_m" | "theta_deg"))
    {
        return Err(format!(
            "goal[{i}].{other}: unknown field; a goal has x_m, y_m (metres, robot frame) and theta_deg"
        ));
    }
    let number = |name: &str| -> Result<f64, String> {
        let v = fields
            .get(name)
            .ok_or_else(|| format!("goal[{i}].{name}: missing"))?;
        let x = v
            .as_f64()
            .ok_or_else(|| format!("goal[{i}].{name}: {v} is not a number"))?;
        if !x.is_finite() {
            return Err(format!("goal[{i}].{name}: {x} is not finite"));
        }
        Ok(x)
    };
    let (x_m, y_m, theta_deg) = (number("x_m")?, number("y_m")?, number("theta_deg")?);
    for (name, v) in [("x_m", x_m), ("y_m", y_m)] {
        if v.abs() > 10.0 {
            return Err(format!(
                "goal[{i}].{name}: {v} m is not on a bed within reach; positions are in metres"
            ));
        }
    }
    Ok(BedPose::new(x_m, y_m, theta_deg.to_radians()))
}

/// The goals as a TOML goal file (what `load` reads back).
pub fn to_toml(goals: &[BedPose]) -> String {
    let mut out = String::new();
    for g in goals {
        out.push_str(&format!(
            "[[goal]]\nx_m = {:.4}\ny_m = {:.4}\ntheta_deg = {:.2}\n\n",
            g.x_m,
            g.y_m,
            g.theta_rad.to_degrees()
        ));
    }
    out
}
