//! The task options an operator gives (ε in cm and degrees, strategy, action bounds), checked
//! once into the [`TaskRequest`] the vision host receives. Pure: no I/O.

use pillow_protocol::geometry::{BedPose, Tolerance};
use pillow_protocol::operator::{Strategy, TaskRequest};

/// The flags as given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawTaskOptions {
    pub strategy: Strategy,
    pub epsilon_cm: f64,
    pub epsilon_deg: f64,
    pub max_actions: u16,
    pub max_actions_per_pillow: u16,
}

impl Default for RawTaskOptions {
    fn default() -> Self {
        RawTaskOptions {
            strategy: Strategy::Default,
            epsilon_cm: 3.7,
            epsilon_deg: 15.0,
            max_actions: 40,
            max_actions_per_pillow: 8,
        }
    }
}

/// Checked options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskOptions {
    pub strategy: Strategy,
    pub tolerance: Tolerance,
    pub max_actions: u16,
    pub max_actions_per_pillow: u16,
}

impl RawTaskOptions {
    /// Checks the values; the error names the flag.
    pub fn validate(self) -> Result<TaskOptions, String> {
        if !(self.epsilon_cm.is_finite() && self.epsilon_cm > 0.0 && self.epsilon_cm <= 100.0) {
            return Err(format!(
                "--epsilon-cm {}: the position tolerance must be in (0, 100] cm",
                self.epsilon_cm
            ));
        }
        if !(self.epsilon_deg.is_finite() && self.epsilon_deg > 0.0 && self.epsilon_deg <= 90.0) {
            return Err(format!(
                "--epsilon-deg {}: the angle tolerance must be in (0, 90] degrees",
                self.epsilon_deg
            ));
        }
        if self.max_actions == 0 {
            return Err("--max-actions 0: a task needs at least one action".into());
        }
        if self.max_actions_per_pillow == 0 {
            return Err("--max-actions-per-pillow 0: each pillow needs at least one action".into());
        }
        Ok(TaskOptions {
            strategy: self.strategy,
            tolerance: Tolerance {
                position_m: self.epsilon_cm / 100.0,
                angle_rad: self.epsilon_deg.to_radians(),
            },
            max_actions: self.max_actions,
            max_actions_per_pillow: self.max_actions_per_pillow,
        })
    }
}

impl TaskOptions {
    pub fn request(&self, task_id: u64, goals: Vec<BedPose>) -> TaskRequest {
        TaskRequest {
            task_id,
            goals,
            tolerance: self.tolerance,
            strategy: self.strategy,
            max_actions_per_pillow: self.max_actions_per_pillow,
            max_actions: self.max_actions,
        }
    }
}

/// Milliseconds since the Unix epoch (task ids by default).
pub fn wall_clock_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_millis() as u64)
}

/// A command sequence number that strictly increases for this sender across runs of
/// pillowctl: wall-clock milliseconds × 1000 (the edge refuses numbers not above the last).
pub fn sequence_now() -> u64 {
    wall_clock_ms().saturating_mul(1000)
}

pub fn strategy_name(s: Strategy) -> &'static str {
    match s {
        Strategy::Paper => "paper",
        Strategy::Default => "default",
    }
}
