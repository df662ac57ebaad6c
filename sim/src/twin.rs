//! The running twin: the arm and the world behind one lock, a stepping thread that owns the
//! simulated clock, and completion notices for the servers that wait on commands.
//!
//! Clock: by default the twin steps as fast as the CPU allows while anything moves (a 6 s move
//! takes milliseconds) and idles when the arm is still and every body is at rest; with
//! `realtime` it keeps simulated time at wall-clock pace, which tests that stop a move midway
//! need. The servers never step the world themselves; they start commands on the arm and wait
//! for the matching [`Outcome`].

use crate::arm::{Arm, Finished, Outcome};
use crate::world::World;
use pillow_protocol::site::Site;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tokio::sync::watch;

/// Everything the stepping thread advances.
pub struct TwinState {
    pub arm: Arm,
    pub world: World,
    pub site: Site,
    /// Outcomes of finished commands not yet collected by a waiter.
    finished: HashMap<u64, Outcome>,
    /// Fast clock only: commands that ended while the world still moves, published once it
    /// rests (or the settling budget runs out), with the simulated seconds of budget left.
    settling: Option<(Vec<Finished>, f64)>,
    pub sim_time_s: f64,
    /// Pillows moving fast at the last step (diagnostics only).
    fast: Vec<u32>,
    /// Trace diagnostics: where each object (first box per id) was at the last look, and when.
    seen_at: (f64, Vec<(u16, [f64; 3])>),
}

impl TwinState {
    pub fn new(arm: Arm, world: World, site: Site) -> TwinState {
        TwinState {
            arm,
            world,
            site,
            finished: HashMap::new(),
            settling: None,
            sim_time_s: 0.0,
            fast: Vec::new(),
            seen_at: (0.0, Vec::new()),
        }
    }

    /// Whether the clock must run. Realtime: while anything moves. Fast clock: while a command
    /// runs or settles, never between commands: otherwise a world that never quite rests (a
    /// pillow held in the closed fingers jitters above the rest speed) would be stepped for as
    /// long as the edge takes between two commands, so simulated time, the CPU the twin burns
    /// and the outcome would depend on wall-clock latency (measured 2026-12-15: 423 simulated
    /// seconds in a 2 s Pillow Drag, and the edge's Modbus reads starved on 2 cores).
    fn busy(&self, realtime: bool) -> bool {
        self.arm.is_busy() || self.settling.is_some() || (realtime && !self.world.is_at_rest())
    }

    /// Fast clock: a finished command whose outcome waits for the world to rest. The Modbus
    /// server reports the command as still executing meanwhile, as the TCP server's answer
    /// waits for it, so the next command always starts from a rested world.
    pub fn settling(&self) -> bool {
        self.settling.is_some()
    }

    /// Steps the world (the arm idle) for at most `steps` steps of the settling budget; true
    /// once the world rests, the budget is spent or a new command started.
    fn settle_world(&mut self, steps: usize) -> bool {
        let dt = self.world.params().dt_s as f64;
        let left = |s: &TwinState| s.settling.as_ref().map_or(0.0, |(_, left_s)| *left_s);
        if self.settling.is_none() {
            return true;
        }
        for _ in 0..steps {
            if left(self) <= 0.0 || self.arm.is_busy() || self.world.is_at_rest() {
                return true;
            }
            if let Some(e) = self.world.step(&mut self.arm) {
                tracing::debug!(event = ?e, sim_s = self.sim_time_s, "grasp");
            }
            self.sim_time_s += dt;
            if let Some((_, left_s)) = self.settling.as_mut() {
                *left_s -= dt;
            }
            self.log_fast_pillows();
        }
        left(self) <= 0.0 || self.arm.is_busy() || self.world.is_at_rest()
    }

    /// Makes the outcomes held back by settling collectable; true if there were any.
    fn publish_settled(&mut self) -> bool {
        match self.settling.take() {
            Some((done, _)) => {
                for f in done {
                    self.finished.insert(f.id, f.outcome);
                }
                true
            }
            None => false,
        }
    }

    /// One physics step of the arm and the world.
    fn step(&mut self) -> Option<Finished> {
        let dt = self.world.params().dt_s as f64;
        let finished = self.arm.step(dt);
        if let Some(e) = self.world.step(&mut self.arm) {
            tracing::debug!(event = ?e, sim_s = self.sim_time_s, "grasp");
        }
        self.sim_time_s += dt;
        self.log_fast_pillows();
        self.log_moved_objects();
        finished
    }

    /// Trace diagnostics: every 0.25 simulated seconds, the objects (pillows, toys, folds: the
    /// first of each one's boxes) that moved more than 5 mm since the last look, with the
    /// gripper's position (what pushed what, when a pillow moves without being held); and
    /// while the gripper holds a pillow, that pillow's true pose, the fingers' yaw and what its
    /// filling touches (why a turn did not take).
    fn log_moved_objects(&mut self) {
        if !tracing::enabled!(tracing::Level::TRACE) || self.sim_time_s - self.seen_at.0 < 0.25 {
            return;
        }
        let mut now: Vec<(u16, [f64; 3])> = Vec::new();
        for b in self.world.draw_boxes() {
            if b.object_id != 0 && now.last().is_none_or(|(id, _)| *id != b.object_id) {
                let t = b.pose_in_robot.translation.vector;
                now.push((b.object_id, [t.x, t.y, t.z]));
            }
        }
        let moved: Vec<String> = now
            .iter()
            .filter_map(|(id, p)| {
                let (_, q) = self.seen_at.1.iter().find(|(j, _)| j == id)?;
                ((p[0] - q[0]).hypot(p[1] - q[1]) > 0.005).then(|| {
                    format!(
                        "{id}: ({:.3}, {:.3}) → ({:.3}, {:.3}, z {:.3})",
                        q[0], q[1], p[0], p[1], p[2]
                    )
                })
            })
            .collect();
        if !moved.is_empty() {
            let tool = niryo_one::kinematics::forward(&self.arm.joints())
                .translation
                .vector;
            tracing::trace!(
                sim_s = self.sim_time_s,
                gripper = ?[(tool.x * 1e3).round() / 1e3, (tool.y * 1e3).round() / 1e3, (tool.z * 1e3).round() / 1e3],
                pinched = ?self.world.pinched_pillow(),
                "moved (object id: 1.. pillow id + 1, 100.. toys, 200.. folds): {}",
                moved.join("; ")
            );
        }
        if let Some((truth, contacts)) = self.world.pinch_contacts() {
            let q = self.arm.joints();
            let fingers = niryo_one::kinematics::forward(&q).rotation * nalgebra::Vector3::y();
            tracing::trace!(
                sim_s = self.sim_time_s,
                pillow = truth.pillow_id,
                "pinch: pillow at ({:.3}, {:.3}, {:.1}°), finger yaw {:.1}°, touching {}",
                truth.pose.x_m,
                truth.pose.y_m,
                truth.pose.theta_rad.to_degrees(),
                fingers.y.atan2(fingers.x).to_degrees(),
                contacts
                    .iter()
                    .map(|(n, i)| format!("{n} {:.4}", i))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        self.seen_at = (self.sim_time_s, now);
    }

    /// Debug diagnostics: a pillow that starts moving faster than 1 m/s (thrown by a contact),
    /// once until it slows down again.
    fn log_fast_pillows(&mut self) {
        if !tracing::enabled!(tracing::Level::DEBUG) {
            return;
        }
        let fast = self.world.fast_pillows(1.0);
        for (id, speed, z) in &fast {
            if !self.fast.contains(id) {
                tracing::debug!(
                    pillow = id,
                    speed_m_s = speed,
                    height_m = z,
                    pinched = ?self.world.pinched_pillow(),
                    joints = ?self.arm.joints().0,
                    sim_s = self.sim_time_s,
                    "pillow moving fast"
                );
            }
        }
        self.fast = fast.iter().map(|f| f.0).collect();
    }
}

/// Longest settling after a command in fast-clock mode.
const SETTLE_AFTER_COMMAND_S: f64 = 3.0;
/// Fast clock: physics steps per hold of the lock (the servers wait at most this long).
const STEPS_PER_LOCK: usize = 12;

pub struct Twin {
    state: Mutex<TwinState>,
    wake: Condvar,
    generation: watch::Sender<u64>,
    realtime: bool,
    stop: AtomicBool,
}

impl Twin {
    pub fn new(state: TwinState, realtime: bool) -> Arc<Twin> {
        let (generation, _) = watch::channel(0);
        Arc::new(Twin {
            state: Mutex::new(state),
            wake: Condvar::new(),
            generation,
            realtime,
            stop: AtomicBool::new(false),
        })
    }

    pub fn realtime(&self) -> bool {
        self.realtime
    }

    fn lock(&self) -> MutexGuard<'_, TwinState> {
        // A panic while holding the lock would be a bug in the twin; keep serving regardless.
        self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Runs `f` on the state and wakes the stepping thread (something may have started).
    pub fn with<R>(&self, f: impl FnOnce(&mut TwinState) -> R) -> R {
        let r = f(&mut self.lock());
        self.wake.notify_all();
        r
    }

    /// Waits until command `id` has finished and returns its outcome.
    pub async fn wait_for(&self, id: u64) -> Outcome {
        let mut rx = self.generation.subscribe();
        loop {
            if let Some(outcome) = self.lock().finished.remove(&id) {
                return outcome;
            }
            if rx.changed().await.is_err() {
                return Outcome::Rejected("the twin stopped".into());
            }
        }
    }

    /// Forgets the outcome of a command nobody will wait for (Modbus-started commands).
    pub fn discard(&self, id: u64) {
        self.lock().finished.remove(&id);
    }

    pub fn shutdown(&self) {
        self.stop.store(true, Ordering::SeqCst);
        self.wake.notify_all();
    }

    /// Steps for `sim_s` of simulated time regardless of activity (tests, settling). The lock
    /// is released between batches of steps so that the servers keep answering.
    pub fn advance(&self, sim_s: f64) {
        let dt = self.lock().world.params().dt_s as f64;
        let mut steps = (sim_s / dt).round() as usize;
        while steps > 0 {
            let mut state = self.lock();
            let mut any = state.publish_settled();
            for _ in 0..steps.min(STEPS_PER_LOCK) {
                if let Some(f) = state.step() {
                    state.finished.insert(f.id, f.outcome);
                    any = true;
                }
            }
            steps = steps.saturating_sub(STEPS_PER_LOCK);
            drop(state);
            if any {
                self.generation.send_modify(|g| *g += 1);
            }
        }
    }

    /// The stepping thread's body; returns when [`Twin::shutdown`] is called.
    pub fn run(self: &Arc<Self>) {
        // (wall instant, simulated time) at the start of the current burst of activity
        let mut anchor: Option<(Instant, f64)> = None;
        while !self.stop.load(Ordering::SeqCst) {
            let mut state = self.lock();
            if !state.busy(self.realtime) {
                anchor = None;
                // idle: wait for a command (or a periodic check, e.g. a body starting to fall)
                let (guard, _) = self
                    .wake
                    .wait_timeout(state, Duration::from_millis(20))
                    .unwrap_or_else(|poisoned| poisoned.into_inner());
                drop(guard);
                continue;
            }
            let (wall0, sim0) = *anchor.get_or_insert((Instant::now(), state.sim_time_s));
            let mut any = false;
            if state.settling.is_some() {
                // Fast clock: let the world come to rest before anyone hears that the command
                // ended, so the next command starts from a state that does not depend on
                // wall-clock timing (same seed and commands → same truth). In batches, so that
                // register reads are answered meanwhile.
                if state.settle_world(STEPS_PER_LOCK) {
                    let left_s = state.settling.as_ref().map_or(0.0, |(_, left)| *left);
                    tracing::debug!(
                        settled_sim_s = SETTLE_AFTER_COMMAND_S - left_s,
                        wall_ms = wall0.elapsed().as_secs_f64() * 1e3,
                        sim_s = state.sim_time_s - sim0,
                        "command outcome published"
                    );
                    any = state.publish_settled();
                }
            } else {
                let batch = if self.realtime { 1 } else { STEPS_PER_LOCK };
                let mut ended = Vec::new();
                for _ in 0..batch {
                    if let Some(f) = state.step() {
                        ended.push(f);
                    }
                }
                if !ended.is_empty() {
                    if self.realtime {
                        for f in ended {
                            state.finished.insert(f.id, f.outcome);
                        }
                        any = true;
                    } else {
                        state.settling = Some((ended, SETTLE_AFTER_COMMAND_S));
                    }
                }
            }
            let sim_elapsed_s = state.sim_time_s - sim0;
            drop(state);
            if any {
                self.generation.send_modify(|g| *g += 1);
            }
            if self.realtime {
                let target = wall0 + Duration::from_secs_f64(sim_elapsed_s.max(0.0));
                if let Some(wait) = target.checked_duration_since(Instant::now()) {
                    std::thread::sleep(wait);
                }
            }
        }
    }

    /// Starts the stepping thread.
    pub fn spawn(self: &Arc<Self>) -> std::io::Result<std::thread::JoinHandle<()>> {
        let twin = Arc::clone(self);
        std::thread::Builder::new()
            .name("twin-clock".into())
            .spawn(move || twin.run())
    }
}
