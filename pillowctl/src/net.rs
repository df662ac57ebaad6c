//! pillowctl's conversations over Zenoh: is a robot alive (its edge's liveliness token or
//! hello), submit a task (a query on `task`), follow its progress (`vision/progress`), stop the
//! arm (a `Stop` command on `edge/command`, followed on `edge/status`), and — for the demo and
//! the benchmark only — the twin's `sim/reset` and `sim/truth`. Touches the network only.

use crate::task::sequence_now;
use anyhow::Context;
use pillow_protocol::edge_to_host::{CommandState, CommandStatus, Hello, HelloRequest};
use pillow_protocol::host_to_edge::{Action, Command};
use pillow_protocol::keys::{HostId, RobotId, Role};
use pillow_protocol::node::{Node, NodeError};
use pillow_protocol::operator::{TaskProgress, TaskReply, TaskRequest};
use pillow_protocol::sim::{Scenario, SimReset, SimResetReply, Truth, TruthRequest};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// The id pillowctl signs its commands with.
pub const SENDER: &str = "pillowctl";

/// How a robot showed it is alive.
#[derive(Debug, Clone)]
pub struct Alive {
    /// `pillow/<robot>/alive/edge` is declared.
    pub token: bool,
    /// The edge's hello, when it answered.
    pub hello: Option<Hello>,
}

/// Waits up to `wait` for the robot's edge: its liveliness token or its hello (asked again
/// every 300 ms: right after a session opens its routes may not exist yet). Err says why the
/// robot counts as not alive and what to check.
pub async fn robot_alive(node: &Node, robot: &RobotId, wait: Duration) -> anyhow::Result<Alive> {
    let deadline = Instant::now() + wait;
    let token_key = robot.alive(Role::Edge);
    let hello_key = robot.edge_hello();
    let mut token = false;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let step = left.clamp(Duration::from_millis(200), Duration::from_secs(1));
        let (alive, hello) = tokio::join!(
            node.alive_now(&token_key, step),
            node.query::<HelloRequest, Hello>(&hello_key, &HelloRequest {}, step)
        );
        token |= alive.map(|keys| !keys.is_empty()).unwrap_or(false);
        match hello {
            Ok(h) => {
                return Ok(Alive {
                    token,
                    hello: Some(h),
                });
            }
            Err(NodeError::NoReply { .. }) => {}
            Err(e) => return Err(e).context("asking for the edge's hello"),
        }
        if Instant::now() >= deadline {
            if token {
                return Ok(Alive { token, hello: None });
            }
            anyhow::bail!(
                "robot {robot} is not alive: no liveliness token on {token_key} and no hello on {} within {:.1} s. \
                 Is `edge-controller` running for robot {robot}, and does --connect reach its network?",
                hello_key,
                wait.as_secs_f64()
            );
        }
        tokio::time::sleep(Duration::from_millis(300).min(left)).await;
    }
}

/// Subscribes to a robot's task progress; decoded messages arrive on the channel (malformed
/// ones are logged and skipped). Declared before it returns, so nothing published after is lost.
pub async fn progress_channel(
    node: &Node,
    robot: &RobotId,
) -> anyhow::Result<mpsc::UnboundedReceiver<TaskProgress>> {
    let key = robot.vision_progress();
    let sub = node.subscribe::<TaskProgress>(&key).await?;
    let (tx, rx) = mpsc::unbounded_channel();
    tokio::spawn(async move {
        while let Ok(received) = sub.recv().await {
            match received {
                Ok(p) => {
                    if tx.send(p).is_err() {
                        break;
                    }
                }
                Err(e) => tracing::warn!("a progress message on {key} does not decode: {e}"),
            }
        }
    });
    Ok(rx)
}

/// Submits a task; asks again while no host answers, for up to `wait`.
pub async fn submit(
    node: &Node,
    robot: &RobotId,
    request: &TaskRequest,
    wait: Duration,
) -> anyhow::Result<TaskReply> {
    let deadline = Instant::now() + wait;
    let key = robot.task();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let step = left.clamp(Duration::from_millis(500), Duration::from_secs(5));
        match node.query::<TaskRequest, TaskReply>(&key, request, step).await {
            Ok(reply) => return Ok(reply),
            Err(NodeError::NoReply { .. }) if Instant::now() < deadline => {
                tokio::time::sleep(Duration::from_millis(300)).await;
            }
            Err(NodeError::NoReply { .. }) => anyhow::bail!(
                "no vision host answered the task on {key} within {:.0} s: is `vision-host run --robot {robot}` running (its log says `serving tasks`)?",
                wait.as_secs_f64()
            ),
            Err(e) => return Err(e).with_context(|| format!("submitting task {}", request.task_id)),
        }
    }
}

/// Waits for task `task_id` to end (a state other than running), calling `each` on every
/// progress message of that task. `None` when `within` ran out first.
pub async fn wait_end(
    progress: &mut mpsc::UnboundedReceiver<TaskProgress>,
    task_id: u64,
    within: Duration,
    mut each: impl FnMut(&TaskProgress),
) -> anyhow::Result<Option<TaskProgress>> {
    let deadline = Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let p = match tokio::time::timeout(left, progress.recv()).await {
            Err(_) => return Ok(None),
            Ok(None) => anyhow::bail!("the progress subscription closed (the Zenoh session ended)"),
            Ok(Some(p)) => p,
        };
        if p.task_id != task_id {
            continue;
        }
        each(&p);
        if p.state != pillow_protocol::operator::TaskState::Running {
            return Ok(Some(p));
        }
    }
}

/// Sends `Stop` to the robot's edge and follows it to its final status.
pub async fn stop(node: &Node, robot: &RobotId, wait: Duration) -> anyhow::Result<CommandState> {
    let sender = HostId::new(SENDER)?;
    let statuses = node.subscribe::<CommandStatus>(&robot.edge_status()).await?;
    let commands = node.publisher::<Command>(&robot.edge_command(), false).await?;
    // also lets the routes to the edge form before the command goes out
    robot_alive(node, robot, wait).await?;
    let command = Command {
        sender: sender.clone(),
        sequence: sequence_now(),
        ttl_ms: 3000,
        action: Action::Stop,
    };
    let deadline = Instant::now() + wait;
    let mut heard = false;
    loop {
        // Until the edge is heard from, the same command goes again every 500 ms: a repeated
        // sequence is not executed twice, the edge replays its status.
        if !heard {
            commands.put(&command).await?;
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            anyhow::bail!(
                "no final status from {robot}'s edge for the stop within {:.0} s; the stop may not have been applied — use the robot's own emergency stop",
                wait.as_secs_f64()
            );
        }
        let step = if heard {
            left
        } else {
            left.min(Duration::from_millis(500))
        };
        let status = match tokio::time::timeout(step, statuses.recv()).await {
            Err(_) => continue,
            Ok(r) => r?,
        };
        let Ok(status) = status else { continue };
        if status.sender != sender || status.sequence != command.sequence {
            continue;
        }
        heard = true;
        if !matches!(
            status.state,
            CommandState::Accepted | CommandState::Progress { .. }
        ) {
            return Ok(status.state);
        }
    }
}

/// Lays the twin's bed out for a scenario: the drawn starts and goals (twin only).
pub async fn sim_reset(
    node: &Node,
    robot: &RobotId,
    scenario: Scenario,
    wait: Duration,
) -> anyhow::Result<(
    Vec<pillow_protocol::geometry::BedPose>,
    Vec<pillow_protocol::geometry::BedPose>,
)> {
    let key = robot.sim_reset();
    let reply = node
        .query::<SimReset, SimResetReply>(&key, &SimReset { scenario }, wait)
        .await
        .with_context(|| {
            format!("resetting the twin on {key}: is `pillow-sim serve --robot {robot}` running?")
        })?;
    match reply {
        SimResetReply::Ready { starts, goals, .. } => Ok((starts, goals)),
        SimResetReply::Invalid { field, reason } => {
            anyhow::bail!("the twin refused the scenario: {field}: {reason}")
        }
    }
}

/// The twin's ground truth (twin only).
pub async fn sim_truth(node: &Node, robot: &RobotId, wait: Duration) -> anyhow::Result<Truth> {
    let key = robot.sim_truth();
    node.query::<TruthRequest, Truth>(&key, &TruthRequest {}, wait)
        .await
        .with_context(|| format!("reading the twin's truth on {key}"))
}
