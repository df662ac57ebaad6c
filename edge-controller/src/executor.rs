//! Runs a checked [`Plan`] on a [`RobotDriver`], one step at a time, preemptible at any moment.
//!
//! An abort (a Stop command, the deadman, the owner leaving) makes the executor write the stop
//! (register 110) unless it was already written, report the command aborted at once, and then
//! wait for the robot to finish braking; the gripper is left as it is. A robot failure (a
//! rejected or aborted result, a timeout) fails the command with the robot's reason, and the
//! arm is then taken to a safe point: gripper open, lifted clear of the pillow, parked (each
//! of these checked like any plan; skipped when the link itself is down). Talks to the robot
//! only through the driver.

use crate::driver::{DriverError, GripperAction, RobotDriver};
use crate::macros::{Plan, Step, StepKind, Workspace, plan_recovery};
use crate::safety::check_plan;
use pillow_protocol::edge_to_host::GripperState;
use std::sync::atomic::{AtomicU8, Ordering};
use std::time::Duration;
use tokio::sync::watch;
use tokio::time::Instant;

/// How long an aborted step may take to come to rest before it is given up on.
pub const REST_TIMEOUT: Duration = Duration::from_secs(5);

/// Why a running plan must stop.
#[derive(Debug, Clone, PartialEq)]
pub struct Abort {
    pub reason: String,
    /// Register 110 has already been written (the watchdog and Stop write it themselves).
    pub stopped: bool,
}

/// What the executor reports while it runs.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The command's first request to the robot is about to go out: for a move, the write of
    /// the first joint-target register; before a gripper action, one read of 150/151 precedes
    /// its write.
    FirstWrite(Instant),
    /// Step `step` of `of` (1-based) starts.
    Progress {
        step: u16,
        of: u16,
        what: String,
    },
    /// The command is aborted: the stop is written, the arm may still be braking.
    Aborted(String),
    Gripper(GripperState),
}

/// How a plan ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    Done,
    /// Already reported through [`Event::Aborted`].
    Aborted(String),
    /// The robot failed it; the reason includes the robot's own, and what recovery did.
    Failed(String),
}

/// The abort signal a running plan watches.
pub type AbortReceiver = watch::Receiver<Option<Abort>>;

enum StepEnd {
    Ok,
    Aborted(String),
    Failed(DriverError),
}

/// How a plan ended, with the driver's error on failure.
enum End {
    Done,
    Aborted(String),
    Failed { reason: String, error: DriverError },
}

/// Runs `plan`, reporting through `report`; `velocity` holds the robot's current velocity
/// setting (set before the first move when the plan's speed differs).
pub async fn run<D: RobotDriver>(
    driver: &D,
    plan: &Plan,
    velocity: &AtomicU8,
    abort: &mut AbortReceiver,
    report: &mut (impl FnMut(Event) + Send),
) -> Outcome {
    match run_steps(driver, plan, velocity, abort, report).await {
        End::Done => Outcome::Done,
        End::Aborted(reason) => Outcome::Aborted(reason),
        End::Failed { reason, .. } => Outcome::Failed(reason),
    }
}

async fn run_steps<D: RobotDriver>(
    driver: &D,
    plan: &Plan,
    velocity: &AtomicU8,
    abort: &mut AbortReceiver,
    report: &mut (impl FnMut(Event) + Send),
) -> End {
    let of = u16::try_from(plan.steps.len()).unwrap_or(u16::MAX);
    let mut first_write = true;
    let mut announce_first_write = |report: &mut (dyn FnMut(Event) + Send)| {
        if std::mem::take(&mut first_write) {
            report(Event::FirstWrite(Instant::now()));
        }
    };
    if velocity.load(Ordering::Relaxed) != plan.speed_percent {
        announce_first_write(report);
        let set = guarded(
            driver,
            driver.set_velocity(plan.speed_percent),
            abort,
            report,
            false,
        )
        .await;
        match set {
            StepEnd::Ok => velocity.store(plan.speed_percent, Ordering::Relaxed),
            StepEnd::Aborted(reason) => return End::Aborted(reason),
            StepEnd::Failed(error) => {
                return End::Failed {
                    reason: format!("setting the velocity: {error}"),
                    error,
                };
            }
        }
    }
    for (index, step) in plan.steps.iter().enumerate() {
        let step_no = u16::try_from(index + 1).unwrap_or(u16::MAX);
        report(Event::Progress {
            step: step_no,
            of,
            what: step.what.clone(),
        });
        announce_first_write(report);
        let end = match &step.kind {
            StepKind::Move { target, .. } => {
                guarded(driver, driver.move_joints(*target), abort, report, false).await
            }
            StepKind::Gripper(action) => {
                report(Event::Gripper(GripperState::Moving));
                let end = guarded(driver, driver.gripper(*action), abort, report, true).await;
                if matches!(end, StepEnd::Ok) {
                    report(Event::Gripper(match action {
                        GripperAction::Open => GripperState::Open,
                        GripperAction::Close => GripperState::Closed,
                    }));
                }
                end
            }
        };
        match end {
            StepEnd::Ok => {}
            StepEnd::Aborted(reason) => return End::Aborted(reason),
            StepEnd::Failed(error) => {
                return End::Failed {
                    reason: failure_text(step_no, of, step, &error),
                    error,
                };
            }
        }
    }
    End::Done
}

fn failure_text(step: u16, of: u16, s: &Step, e: &DriverError) -> String {
    format!("step {step}/{of} ({}): {e}", s.what)
}

/// Awaits one driver operation, or the abort signal: then stops the arm (unless already
/// stopped), reports the abort at once, and lets the operation come to rest.
async fn guarded<D: RobotDriver, F>(
    driver: &D,
    operation: F,
    abort: &mut AbortReceiver,
    report: &mut (impl FnMut(Event) + Send),
    gripper: bool,
) -> StepEnd
where
    F: std::future::Future<Output = Result<(), DriverError>> + Send,
{
    let pending = abort.borrow_and_update().clone();
    if let Some(a) = pending {
        return aborted(driver, a, None::<std::pin::Pin<&mut F>>, report, gripper).await;
    }
    let operation = std::pin::pin!(operation);
    let mut operation = operation;
    let signal = loop {
        tokio::select! {
            biased;
            changed = abort.changed() => {
                match changed {
                    Ok(()) => {
                        let signal = abort.borrow_and_update().clone();
                        if let Some(a) = signal {
                            break a;
                        }
                    }
                    Err(_) => break Abort {
                        reason: "the edge's control loop is gone".to_owned(),
                        stopped: false,
                    },
                }
            }
            result = &mut operation => {
                return match result {
                    Ok(()) => StepEnd::Ok,
                    Err(e) if e.is_cancelled() => {
                        // Someone else stopped the robot (register 110 from another client):
                        // not a failure to recover from by moving.
                        let reason = format!("the robot cancelled the command: {e}");
                        report(Event::Aborted(reason.clone()));
                        if gripper {
                            report(Event::Gripper(GripperState::Unknown));
                        }
                        StepEnd::Aborted(reason)
                    }
                    Err(e) => {
                        if gripper {
                            report(Event::Gripper(GripperState::Unknown));
                        }
                        StepEnd::Failed(e)
                    }
                };
            }
        }
    };
    aborted(driver, signal, Some(operation), report, gripper).await
}

async fn aborted<F>(
    driver: &impl RobotDriver,
    abort: Abort,
    operation: Option<std::pin::Pin<&mut F>>,
    report: &mut (impl FnMut(Event) + Send),
    gripper: bool,
) -> StepEnd
where
    F: std::future::Future<Output = Result<(), DriverError>>,
{
    if !abort.stopped
        && let Err(e) = driver.stop().await
    {
        tracing::error!("could not stop the arm (register 110): {e:#}");
    }
    report(Event::Aborted(abort.reason.clone()));
    if let Some(operation) = operation {
        match tokio::time::timeout(REST_TIMEOUT, operation).await {
            Ok(Ok(())) => tracing::debug!("the stopped step had already finished"),
            Ok(Err(e)) if e.is_cancelled() => tracing::debug!("the robot cancelled the step"),
            Ok(Err(e)) => tracing::warn!("after the stop, the step ended with: {e:#}"),
            Err(_) => tracing::warn!(
                "the stopped step did not end within {} s; its link is reset",
                REST_TIMEOUT.as_secs()
            ),
        }
    }
    if gripper {
        report(Event::Gripper(GripperState::Unknown));
    }
    StepEnd::Aborted(abort.reason)
}

/// [`run`], then, when the robot failed a step, the way to a safe point: open, lift, park.
/// The returned failure names the robot's reason and what the recovery did.
pub async fn run_with_recovery<D: RobotDriver>(
    driver: &D,
    plan: &Plan,
    ws: &Workspace,
    velocity: &AtomicU8,
    abort: &mut AbortReceiver,
    report: &mut (impl FnMut(Event) + Send),
) -> Outcome {
    let (reason, error) = match run_steps(driver, plan, velocity, abort, report).await {
        End::Done => return Outcome::Done,
        End::Aborted(reason) => return Outcome::Aborted(reason),
        End::Failed { reason, error } => (reason, error),
    };
    // Logged once, by whoever reports the returned failure.
    if error.is_link_failure() {
        return Outcome::Failed(format!(
            "{reason}; no recovery attempted: the link to the robot is down"
        ));
    }
    let recovery = async {
        let current = driver
            .joints()
            .await
            .map_err(|e| format!("cannot read the joints: {e}"))?;
        let recovery = plan_recovery(current, ws).map_err(|e| format!("no safe path: {e}"))?;
        check_plan(&recovery, ws).map_err(|e| format!("the safe path fails its check: {e}"))?;
        // Progress of the recovery is not the command's progress.
        let mut quiet = |event: Event| {
            if let Event::Gripper(_) | Event::Aborted(_) = event {
                report(event);
            }
        };
        match run(driver, &recovery, velocity, abort, &mut quiet).await {
            Outcome::Done => Ok(()),
            Outcome::Aborted(why) => Err(format!("aborted: {why}")),
            Outcome::Failed(why) => Err(why),
        }
    };
    match recovery.await {
        Ok(()) => Outcome::Failed(format!("{reason}; the arm was released and parked")),
        Err(why) => Outcome::Failed(format!("{reason}; recovery to a safe point failed: {why}")),
    }
}
