//! The Niryo One twin's controller: what the robot's ROS commander does with a command.
//!
//! Pure state, advanced by [`Arm::step`] with simulated time; no I/O. The TCP and Modbus
//! servers start commands here and wait for their outcome; the physics world reads the joints
//! and the gripper opening each step. Behaviour copied from the robot (`niryo-one.md`):
//!
//! - joint moves follow a synchronised trapezoidal profile (a straight line in joint space)
//!   under the V2 velocity and acceleration limits, velocity scaled by SET_ARM_MAX_VELOCITY;
//! - a move running over 15 s is cancelled (result 6 / "Action Server timeout");
//! - one command at a time: another one while a command executes is rejected (an assumption:
//!   the 2.x commander refuses a goal while one is active);
//! - the Modbus stop (register 110) cancels only a command that Modbus started; a move started
//!   on port 40001 cannot be stopped from here, exactly as on the robot;
//! - a stop decelerates along the path at the profile's acceleration: the arm does not teleport;
//! - at power-up the motors need calibration and learning mode is on (torque off); moves are
//!   refused until both are dealt with.

use niryo_one::kinematics::{JointLimits, Joints};
use niryo_one::modbus::CommandResult;
use niryo_one::tool::Tool;

/// Who started a command: the two command paths of the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    Tcp,
    Modbus,
}

/// How a command ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Success,
    /// Refused before it started (busy, limits, learning mode, calibration needed, wrong tool).
    Rejected(String),
    /// Cancelled by a stop.
    Cancelled,
    /// Ran over the 15 s action timeout and was cancelled.
    Timeout,
}

impl Outcome {
    /// The Modbus result code (holding register 151).
    pub fn modbus_result(&self) -> CommandResult {
        match self {
            Outcome::Success => CommandResult::Success,
            Outcome::Rejected(_) => CommandResult::Rejected,
            Outcome::Cancelled => CommandResult::Cancelled,
            Outcome::Timeout => CommandResult::Timeout,
        }
    }
}

/// The twin's fixed behaviour parameters (see `docs/twin.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmConfig {
    pub limits: JointLimits,
    /// The robot cancels an action that runs longer than this.
    pub action_timeout_s: f64,
    /// Full open ↔ closed travel of the standard gripper at speed 500 (XL-320); time scales
    /// inversely with the speed argument (100..1000).
    pub gripper_travel_s_at_500: f64,
    /// How long motor calibration takes (the real one blocks up to ~40 s).
    pub calibration_s: f64,
}

impl Default for ArmConfig {
    fn default() -> Self {
        ArmConfig {
            limits: JointLimits::NIRYO_ONE_V2,
            action_timeout_s: 15.0,
            gripper_travel_s_at_500: 0.6,
            calibration_s: 8.0,
        }
    }
}

/// A synchronised trapezoidal joint move, parameterised by s ∈ [0, 1] along the straight line.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Trajectory {
    start: Joints,
    goal: Joints,
    s: f64,
    s_dot: f64,
    s_dot_max: f64,
    s_ddot_max: f64,
    stopping: bool,
}

impl Trajectory {
    fn new(start: Joints, goal: Joints, limits: &JointLimits, velocity_scale: f64) -> Trajectory {
        let mut s_dot_max = f64::INFINITY;
        let mut s_ddot_max = f64::INFINITY;
        for i in 0..6 {
            let d = (goal.0[i] - start.0[i]).abs();
            if d > 1e-12 {
                s_dot_max = s_dot_max.min(limits.max_velocity_rad_s[i] * velocity_scale / d);
                s_ddot_max = s_ddot_max.min(limits.max_acceleration_rad_s2[i] / d);
            }
        }
        Trajectory {
            start,
            goal,
            s: if s_dot_max.is_finite() { 0.0 } else { 1.0 },
            s_dot: 0.0,
            s_dot_max,
            s_ddot_max,
            stopping: false,
        }
    }

    /// Advances by `dt_s`; returns true when at rest (arrived, or stopped).
    fn step(&mut self, dt_s: f64) -> bool {
        if self.s >= 1.0 {
            return true;
        }
        if self.stopping {
            let v = (self.s_dot - self.s_ddot_max * dt_s).max(0.0);
            self.s = (self.s + 0.5 * (self.s_dot + v) * dt_s).min(1.0);
            self.s_dot = v;
            return v <= 0.0;
        }
        // brake when the next step would leave less than the braking distance, with the
        // deceleration that lands exactly on s = 1
        let remaining = 1.0 - self.s;
        let brake = self.s_dot * self.s_dot / (2.0 * self.s_ddot_max);
        let v = if self.s_dot > 0.0 && remaining - self.s_dot * dt_s <= brake {
            let needed = (self.s_dot * self.s_dot / (2.0 * remaining.max(1e-12))).min(self.s_ddot_max * 1.02);
            (self.s_dot - needed * dt_s).max(0.0)
        } else {
            (self.s_dot + self.s_ddot_max * dt_s).min(self.s_dot_max)
        };
        let next = self.s + 0.5 * (self.s_dot + v) * dt_s;
        if next >= 1.0 - 1e-9 || (v <= 0.0 && self.s_dot > 0.0) {
            self.s = 1.0;
            self.s_dot = 0.0;
            return true;
        }
        self.s = next;
        self.s_dot = v;
        false
    }

    fn joints(&self) -> Joints {
        niryo_one::kinematics::interpolate(&self.start, &self.goal, self.s)
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Activity {
    Move(Trajectory),
    Gripper { closing: bool, rate_per_s: f64 },
    Calibration { remaining_s: f64 },
}

#[derive(Debug, Clone, PartialEq)]
struct Active {
    id: u64,
    origin: Origin,
    elapsed_s: f64,
    timed_out: bool,
    cancelled: bool,
    activity: Activity,
}

/// A command that ended during a step.
#[derive(Debug, Clone, PartialEq)]
pub struct Finished {
    pub id: u64,
    pub origin: Origin,
    pub outcome: Outcome,
}

/// The arm, gripper and controller state of the twin.
#[derive(Debug, Clone)]
pub struct Arm {
    config: ArmConfig,
    joints: Joints,
    velocity_percent: u8,
    tool: Tool,
    /// 1 = fully open, 0 = closed.
    gripper_opening: f64,
    /// Where the fingers stopped on an object while closing, if they did.
    gripper_blocked_at: Option<f64>,
    learning_mode: bool,
    calibration_needed: bool,
    active: Option<Active>,
    next_id: u64,
    modbus_executing: bool,
    modbus_last_result: CommandResult,
}

impl Arm {
    /// The robot as it is at power-up: resting pose, calibration needed, learning mode on.
    pub fn new(config: ArmConfig) -> Arm {
        Arm {
            config,
            joints: Joints::RESTING,
            velocity_percent: 100,
            tool: Tool::None,
            gripper_opening: 1.0,
            gripper_blocked_at: None,
            learning_mode: true,
            calibration_needed: true,
            active: None,
            next_id: 1,
            modbus_executing: false,
            modbus_last_result: CommandResult::None,
        }
    }

    /// A calibrated arm with torque on and the standard gripper selected (scenario resets).
    pub fn ready(config: ArmConfig, joints: Joints) -> Arm {
        let mut arm = Arm::new(config);
        arm.joints = joints;
        arm.learning_mode = false;
        arm.calibration_needed = false;
        arm.tool = Tool::Gripper1;
        arm
    }

    pub fn config(&self) -> &ArmConfig {
        &self.config
    }
    pub fn joints(&self) -> Joints {
        self.joints
    }
    pub fn tool(&self) -> Tool {
        self.tool
    }
    pub fn learning_mode(&self) -> bool {
        self.learning_mode
    }
    pub fn calibration_needed(&self) -> bool {
        self.calibration_needed
    }
    pub fn calibration_in_progress(&self) -> bool {
        matches!(
            self.active,
            Some(Active {
                activity: Activity::Calibration { .. },
                ..
            })
        )
    }
    pub fn velocity_percent(&self) -> u8 {
        self.velocity_percent
    }
    /// 1 = open, 0 = closed.
    pub fn gripper_opening(&self) -> f64 {
        self.gripper_opening
    }
    pub fn is_busy(&self) -> bool {
        self.active.is_some()
    }
    /// True while the arm's joints are in motion.
    pub fn is_moving(&self) -> bool {
        matches!(
            self.active,
            Some(Active {
                activity: Activity::Move(_),
                ..
            })
        )
    }
    /// Holding register 150.
    pub fn modbus_executing(&self) -> bool {
        self.modbus_executing
    }
    /// Holding register 151.
    pub fn modbus_last_result(&self) -> CommandResult {
        self.modbus_last_result
    }

    fn begin(&mut self, origin: Origin, activity: Activity) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.active = Some(Active {
            id,
            origin,
            elapsed_s: 0.0,
            timed_out: false,
            cancelled: false,
            activity,
        });
        if origin == Origin::Modbus {
            self.modbus_executing = true;
        }
        id
    }

    fn refuse(&mut self, origin: Origin, why: String) -> Result<u64, Outcome> {
        if origin == Origin::Modbus {
            self.modbus_last_result = CommandResult::Rejected;
        }
        Err(Outcome::Rejected(why))
    }

    fn motion_allowed(&self) -> Result<(), String> {
        if let Some(a) = &self.active {
            return Err(format!("Robot is busy with command {}", a.id));
        }
        if self.calibration_needed {
            return Err("Motors need calibration: send CALIBRATE first".into());
        }
        if self.learning_mode {
            return Err("Learning mode is activated: deactivate it before moving".into());
        }
        Ok(())
    }

    /// Starts a joint move; the id identifies its [`Finished`] event.
    pub fn start_move(&mut self, origin: Origin, goal: Joints) -> Result<u64, Outcome> {
        if let Err(why) = self.motion_allowed() {
            return self.refuse(origin, why);
        }
        if !goal.is_finite() {
            return self.refuse(origin, "Joint target is not a number".into());
        }
        if let Err(v) = self.config.limits.check(&goal) {
            return self.refuse(origin, format!("Goal state is invalid: {v}"));
        }
        let scale = self.velocity_percent as f64 / 100.0;
        let trajectory = Trajectory::new(self.joints, goal, &self.config.limits, scale);
        Ok(self.begin(origin, Activity::Move(trajectory)))
    }

    /// Opens or closes the gripper `tool` (must be the selected tool) at `speed` (100..1000).
    pub fn start_gripper(
        &mut self,
        origin: Origin,
        tool: Tool,
        close: bool,
        speed: u16,
    ) -> Result<u64, Outcome> {
        if let Some(a) = &self.active {
            let why = format!("Robot is busy with command {}", a.id);
            return self.refuse(origin, why);
        }
        if !tool.is_gripper() || tool != self.tool {
            let why = format!(
                "Tool {} is not the selected tool ({})",
                tool.wire_name(),
                self.tool.wire_name()
            );
            return self.refuse(origin, why);
        }
        if !(100..=1000).contains(&speed) {
            return self.refuse(origin, format!("Gripper speed {speed} is outside 100..1000"));
        }
        let rate_per_s = (speed as f64 / 500.0) / self.config.gripper_travel_s_at_500;
        self.gripper_blocked_at = None;
        Ok(self.begin(
            origin,
            Activity::Gripper {
                closing: close,
                rate_per_s,
            },
        ))
    }

    pub fn start_calibration(&mut self, origin: Origin) -> Result<u64, Outcome> {
        if let Some(a) = &self.active {
            let why = format!("Robot is busy with command {}", a.id);
            return self.refuse(origin, why);
        }
        if !self.calibration_needed {
            // The robot answers OK at once when already calibrated.
            let id = self.begin(origin, Activity::Calibration { remaining_s: 0.0 });
            return Ok(id);
        }
        let remaining_s = self.config.calibration_s;
        Ok(self.begin(origin, Activity::Calibration { remaining_s }))
    }

    /// The Modbus server's "new calibration" request: the motors need calibrating again.
    pub fn request_new_calibration(&mut self) {
        if self.active.is_none() {
            self.calibration_needed = true;
        }
    }

    pub fn set_learning_mode(&mut self, on: bool) -> Result<(), String> {
        if on && self.is_moving() {
            return Err("Cannot activate learning mode while moving".into());
        }
        self.learning_mode = on;
        Ok(())
    }

    pub fn set_velocity_percent(&mut self, percent: u8) -> Result<(), String> {
        if !(1..=100).contains(&percent) {
            return Err(format!("Velocity must be in [1, 100], got {percent}"));
        }
        self.velocity_percent = percent;
        Ok(())
    }

    pub fn select_tool(&mut self, tool: Tool) -> Result<(), String> {
        if self.active.is_some() {
            return Err("Cannot change tool while a command executes".into());
        }
        self.tool = tool;
        Ok(())
    }

    /// Modbus register 110: cancels the running command only if Modbus started it.
    pub fn stop_modbus_command(&mut self) {
        if let Some(active) = &mut self.active
            && active.origin == Origin::Modbus
        {
            active.cancelled = true;
            if let Activity::Move(t) = &mut active.activity {
                t.stopping = true;
            }
        }
    }

    /// The physics world reports that the closing fingers met something at this opening.
    pub fn block_gripper_at(&mut self, opening: f64) {
        self.gripper_blocked_at = Some(opening.clamp(0.0, 1.0));
    }

    /// Advances the controller by `dt_s` of simulated time.
    pub fn step(&mut self, dt_s: f64) -> Option<Finished> {
        let timeout_s = self.config.action_timeout_s;
        let active = self.active.as_mut()?;
        active.elapsed_s += dt_s;
        if active.elapsed_s > timeout_s && !active.timed_out {
            active.timed_out = true;
            if let Activity::Move(t) = &mut active.activity {
                t.stopping = true;
            }
        }
        let done = match &mut active.activity {
            Activity::Move(t) => {
                let rest = t.step(dt_s);
                self.joints = t.joints();
                rest
            }
            Activity::Gripper { closing, rate_per_s } => {
                let (closing, rate) = (*closing, *rate_per_s);
                let floor = if closing {
                    self.gripper_blocked_at.unwrap_or(0.0)
                } else {
                    0.0
                };
                if closing {
                    self.gripper_opening = (self.gripper_opening - rate * dt_s).max(floor);
                    self.gripper_opening <= floor + 1e-9 || active.cancelled || active.timed_out
                } else {
                    self.gripper_opening = (self.gripper_opening + rate * dt_s).min(1.0);
                    self.gripper_opening >= 1.0 - 1e-9 || active.cancelled || active.timed_out
                }
            }
            Activity::Calibration { remaining_s } => {
                *remaining_s -= dt_s;
                *remaining_s <= 0.0
            }
        };
        if !done {
            return None;
        }
        let active = self.active.take()?;
        if matches!(active.activity, Activity::Calibration { .. }) && !active.cancelled {
            self.calibration_needed = false;
        }
        let outcome = if active.timed_out {
            Outcome::Timeout
        } else if active.cancelled {
            Outcome::Cancelled
        } else {
            Outcome::Success
        };
        if active.origin == Origin::Modbus {
            self.modbus_executing = false;
            self.modbus_last_result = outcome.modbus_result();
        }
        Some(Finished {
            id: active.id,
            origin: active.origin,
            outcome,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(arm: &mut Arm, max_s: f64) -> (f64, Option<Finished>) {
        let dt = 0.001;
        let mut t = 0.0;
        while t < max_s {
            t += dt;
            if let Some(f) = arm.step(dt) {
                return (t, Some(f));
            }
        }
        (t, None)
    }

    #[test]
    fn power_up_refuses_motion_until_calibrated_and_torque_on() {
        let mut arm = Arm::new(ArmConfig::default());
        assert!(matches!(
            arm.start_move(Origin::Tcp, Joints::STRAIGHT_FORWARD),
            Err(Outcome::Rejected(_))
        ));
        let id = arm.start_calibration(Origin::Tcp).unwrap();
        let (t, f) = run(&mut arm, 20.0);
        assert_eq!(f.unwrap().id, id);
        assert!((t - 8.0).abs() < 0.01);
        assert!(matches!(
            arm.start_move(Origin::Tcp, Joints::STRAIGHT_FORWARD),
            Err(Outcome::Rejected(_))
        ));
        arm.set_learning_mode(false).unwrap();
        assert!(arm.start_move(Origin::Tcp, Joints::STRAIGHT_FORWARD).is_ok());
    }

    #[test]
    fn move_respects_velocity_and_acceleration_limits() {
        let mut arm = Arm::ready(ArmConfig::default(), Joints::STRAIGHT_FORWARD);
        let goal = Joints([1.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        arm.start_move(Origin::Modbus, goal).unwrap();
        assert!(arm.modbus_executing());
        let dt = 0.001;
        let (mut prev, mut prev_v, mut t) = (0.0f64, 0.0f64, 0.0);
        let mut max_v: f64 = 0.0;
        loop {
            t += dt;
            let f = arm.step(dt);
            let q = arm.joints().0[0];
            let v = (q - prev) / dt;
            assert!(v <= 2.2 + 1e-6, "v = {v}");
            assert!(
                (v - prev_v).abs() / dt <= 1.5 * 1.05 + 1e-3 || t < 2.0 * dt,
                "a = {}",
                (v - prev_v) / dt
            );
            max_v = max_v.max(v);
            prev = q;
            prev_v = v;
            if f.is_some() {
                break;
            }
        }
        assert!((arm.joints().0[0] - 1.5).abs() < 1e-9);
        // 1.5 rad at a = 1.5 rad/s²: triangular profile, 2 s, peak 1.5 rad/s
        assert!((t - 2.0).abs() < 0.02, "t = {t}");
        assert!((max_v - 1.5).abs() < 0.02);
        assert!(!arm.modbus_executing());
        assert_eq!(arm.modbus_last_result(), CommandResult::Success);
    }

    #[test]
    fn velocity_scaling_slows_moves() {
        let goal = Joints([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let mut fast = Arm::ready(ArmConfig::default(), Joints([-3.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        let mut slow = fast.clone();
        slow.set_velocity_percent(20).unwrap();
        fast.start_move(Origin::Tcp, goal).unwrap();
        slow.start_move(Origin::Tcp, goal).unwrap();
        let (tf, _) = run(&mut fast, 30.0);
        let (ts, _) = run(&mut slow, 30.0);
        // 6 rad at 0.44 rad/s is ~14 s: under the 15 s timeout
        assert!(ts > 2.5 * tf, "fast {tf} slow {ts}");
        assert!(slow.set_velocity_percent(0).is_err());
    }

    #[test]
    fn a_move_over_15_s_times_out() {
        let mut arm = Arm::ready(ArmConfig::default(), Joints([-3.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        arm.set_velocity_percent(5).unwrap();
        arm.start_move(Origin::Modbus, Joints([3.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap();
        let (t, f) = run(&mut arm, 40.0);
        assert_eq!(f.unwrap().outcome, Outcome::Timeout);
        assert!((15.0..15.5).contains(&t), "t = {t}");
        assert!(arm.joints().0[0] < 2.0);
        assert_eq!(arm.modbus_last_result(), CommandResult::Timeout);
    }

    #[test]
    fn modbus_stop_cancels_only_modbus_moves() {
        let goal = Joints([2.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        // started on port 40001: register 110 does nothing
        let mut arm = Arm::ready(ArmConfig::default(), Joints::STRAIGHT_FORWARD);
        arm.start_move(Origin::Tcp, goal).unwrap();
        run(&mut arm, 0.5);
        arm.stop_modbus_command();
        let (_, f) = run(&mut arm, 10.0);
        assert_eq!(f.unwrap().outcome, Outcome::Success);
        assert!((arm.joints().0[0] - 2.0).abs() < 1e-9);
        assert_eq!(arm.modbus_last_result(), CommandResult::None);
        // started through Modbus: it decelerates and stops short
        arm.start_move(Origin::Modbus, Joints::STRAIGHT_FORWARD).unwrap();
        run(&mut arm, 0.8);
        let at_stop = arm.joints().0[0];
        arm.stop_modbus_command();
        let (t, f) = run(&mut arm, 10.0);
        assert_eq!(f.unwrap().outcome, Outcome::Cancelled);
        assert!(t < 1.0, "braking took {t} s");
        let end = arm.joints().0[0];
        assert!(end < at_stop && end > 0.5, "stopped at {end}");
        assert_eq!(arm.modbus_last_result(), CommandResult::Cancelled);
    }

    #[test]
    fn one_command_at_a_time_and_limits() {
        let mut arm = Arm::ready(ArmConfig::default(), Joints::STRAIGHT_FORWARD);
        arm.start_move(Origin::Tcp, Joints([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
            .unwrap();
        assert!(matches!(
            arm.start_move(Origin::Modbus, Joints::RESTING),
            Err(Outcome::Rejected(_))
        ));
        assert_eq!(arm.modbus_last_result(), CommandResult::Rejected);
        run(&mut arm, 5.0);
        let bad = Joints([0.0, -1.7, 0.0, 0.0, 0.0, 0.0]); // the robot's validator would accept it
        assert!(
            matches!(arm.start_move(Origin::Tcp, bad), Err(Outcome::Rejected(r)) if r.contains("joint 2"))
        );
    }

    #[test]
    fn gripper_travel_and_tool_check() {
        let mut arm = Arm::ready(ArmConfig::default(), Joints::RESTING);
        assert!(arm.start_gripper(Origin::Tcp, Tool::Gripper2, true, 500).is_err());
        assert!(arm.start_gripper(Origin::Tcp, Tool::Gripper1, true, 50).is_err());
        arm.start_gripper(Origin::Tcp, Tool::Gripper1, true, 500).unwrap();
        let (t, _) = run(&mut arm, 5.0);
        assert!((t - 0.6).abs() < 0.01);
        assert!(arm.gripper_opening() < 1e-9);
        arm.start_gripper(Origin::Tcp, Tool::Gripper1, false, 1000)
            .unwrap();
        let (t, _) = run(&mut arm, 5.0);
        assert!((t - 0.3).abs() < 0.01);
        // fingers blocked by an object stop there
        arm.start_gripper(Origin::Tcp, Tool::Gripper1, true, 500).unwrap();
        arm.block_gripper_at(0.3);
        run(&mut arm, 5.0);
        assert!((arm.gripper_opening() - 0.3).abs() < 1e-9);
    }
}
