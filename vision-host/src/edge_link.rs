//! The host's side of one robot's edge controller: the hello, ownership (liveliness token
//! `pillow/<robot>/alive/host/<host-id>`, Claim), heartbeats at ~10 Hz from their own task —
//! which inference cannot stall, because inference runs on blocking threads — commands with
//! their lifecycle followed to the end, and the latest joint state.

use pillow_protocol::edge_to_host::{CommandState, CommandStatus, Hello, HelloRequest, JointState};
use pillow_protocol::host_to_edge::{Action, Command, Heartbeat};
use pillow_protocol::keys::{HostId, RobotId, Role};
use pillow_protocol::node::{Node, NodeError, TypedPublisher, TypedSubscriber};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::task::JoinHandle;
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::Sample;

pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);
/// A command must start within this long after it reaches the edge.
pub const COMMAND_TTL_MS: u32 = 3000;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error(
        "no edge controller answered on {key} within {timeout_ms} ms: is `edge-controller` running for robot {robot}, and do the Zenoh endpoints meet (--connect)?"
    )]
    NoEdge {
        key: String,
        robot: String,
        timeout_ms: u64,
    },
    #[error("robot {robot} is owned by host {owner}; stop that host, or wait for its liveliness to lapse")]
    Owned { robot: String, owner: String },
    #[error("the edge refused the claim: {0}")]
    Claim(String),
    #[error("no final status for command {sequence} ({what}) within {timeout_s} s; the edge may be down")]
    Timeout {
        sequence: u64,
        what: String,
        timeout_s: u64,
    },
    #[error(transparent)]
    Node(#[from] NodeError),
}

/// The owner's link to one robot.
pub struct EdgeLink {
    pub robot: RobotId,
    pub host: HostId,
    pub hello: Hello,
    node: Arc<Node>,
    commands: TypedPublisher<Command>,
    statuses: TypedSubscriber<CommandStatus, FifoChannelHandler<Sample>>,
    joints: Arc<Mutex<Option<JointState>>>,
    next_sequence: u64,
    _token: zenoh::liveliness::LivelinessToken,
    tasks: Vec<JoinHandle<()>>,
}

/// The liveliness key of a named host.
pub fn host_token_key(robot: &RobotId, host: &HostId) -> String {
    format!("{}/{}", robot.alive(Role::Host), host.as_str())
}

/// The edge's hello (who it is, its site, its regions, its owner), asked again every 300 ms
/// until `timeout`: right after a session opens, its routes to the edge may not exist yet.
pub async fn hello(node: &Node, robot: &RobotId, timeout: Duration) -> Result<Hello, LinkError> {
    let deadline = tokio::time::Instant::now() + timeout;
    let key = robot.edge_hello();
    loop {
        let left = deadline.saturating_duration_since(tokio::time::Instant::now());
        match node
            .query::<HelloRequest, Hello>(&key, &HelloRequest {}, left.min(Duration::from_secs(2)))
            .await
        {
            Ok(h) => return Ok(h),
            Err(NodeError::NoReply { .. }) if !left.is_zero() => {
                tokio::time::sleep(Duration::from_millis(300).min(left)).await;
            }
            Err(NodeError::NoReply { .. }) => {
                return Err(LinkError::NoEdge {
                    key,
                    robot: robot.to_string(),
                    timeout_ms: timeout.as_millis() as u64,
                });
            }
            Err(e) => return Err(LinkError::Node(e)),
        }
    }
}

impl EdgeLink {
    /// Reads the hello, declares this host alive, starts the heartbeats and claims the robot.
    pub async fn connect(
        node: Arc<Node>,
        robot: RobotId,
        host: HostId,
        timeout: Duration,
    ) -> Result<EdgeLink, LinkError> {
        let hello = hello(&node, &robot, timeout).await?;
        if let Some(owner) = &hello.owner
            && owner != &host
        {
            return Err(LinkError::Owned {
                robot: robot.to_string(),
                owner: owner.to_string(),
            });
        }
        let token = node.liveliness_token(&host_token_key(&robot, &host)).await?;
        let commands = node.publisher(&robot.edge_command(), false).await?;
        let statuses = node.subscribe(&robot.edge_status()).await?;
        let joints_sub = node.subscribe_latest::<JointState>(&robot.edge_joints()).await?;
        let joints = Arc::new(Mutex::new(None));
        let mut tasks = Vec::new();
        let latest = Arc::clone(&joints);
        tasks.push(tokio::spawn(async move {
            while let Ok(r) = joints_sub.recv().await {
                if let Ok(j) = r
                    && let Ok(mut slot) = latest.lock()
                {
                    *slot = Some(j);
                }
            }
        }));
        let heartbeats = node
            .publisher::<Heartbeat>(&robot.edge_heartbeat(), false)
            .await?;
        let sender = host.clone();
        tasks.push(tokio::spawn(async move {
            let mut interval = tokio::time::interval(HEARTBEAT_PERIOD);
            interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
            let mut sequence = 0;
            loop {
                interval.tick().await;
                sequence += 1;
                let beat = Heartbeat {
                    sender: sender.clone(),
                    sequence,
                };
                if let Err(e) = heartbeats.put(&beat).await {
                    tracing::warn!("heartbeat not sent: {e}");
                }
            }
        }));
        // Sequence numbers strictly increase per sender across restarts of this host.
        let next_sequence = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_millis() as u64 * 1000);
        let mut link = EdgeLink {
            robot,
            host,
            hello,
            node,
            commands,
            statuses,
            joints,
            next_sequence,
            _token: token,
            tasks,
        };
        // let the declarations reach the edge before the claim
        tokio::time::sleep(Duration::from_millis(300)).await;
        match link.run(Action::Claim, timeout, |_| {}).await? {
            CommandState::Done => Ok(link),
            CommandState::Rejected(r) => Err(LinkError::Claim(r.to_string())),
            other => Err(LinkError::Claim(format!("{other:?}"))),
        }
    }

    pub fn node(&self) -> &Arc<Node> {
        &self.node
    }

    /// The shared slot the joint stream writes into (read it while a command runs).
    pub fn joints_handle(&self) -> Arc<Mutex<Option<JointState>>> {
        Arc::clone(&self.joints)
    }

    pub fn latest_joints(&self) -> Option<JointState> {
        self.joints.lock().ok().and_then(|j| j.clone())
    }

    /// Sends `action` and follows its statuses to the final one (rejected, done, failed or
    /// aborted), calling `on_status` on each.
    pub async fn run(
        &mut self,
        action: Action,
        within: Duration,
        mut on_status: impl FnMut(&CommandState),
    ) -> Result<CommandState, LinkError> {
        let sequence = self.next_sequence;
        self.next_sequence += 1;
        let what = action_name(&action);
        // drop statuses left from earlier commands
        while self.statuses.try_recv().is_some() {}
        self.commands
            .put(&Command {
                sender: self.host.clone(),
                sequence,
                ttl_ms: COMMAND_TTL_MS,
                action,
            })
            .await?;
        let deadline = tokio::time::Instant::now() + within;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            let status = match tokio::time::timeout(left, self.statuses.recv()).await {
                Ok(r) => r?,
                Err(_) => {
                    return Err(LinkError::Timeout {
                        sequence,
                        what: what.into(),
                        timeout_s: within.as_secs(),
                    });
                }
            };
            let Ok(status) = status else { continue };
            if status.sender != self.host || status.sequence != sequence {
                continue;
            }
            on_status(&status.state);
            if !matches!(
                status.state,
                CommandState::Accepted | CommandState::Progress { .. }
            ) {
                return Ok(status.state);
            }
        }
    }

    /// Releases the robot and stops the heartbeats.
    pub async fn release(mut self) {
        let _ = self.run(Action::Release, Duration::from_secs(3), |_| {}).await;
        for t in &self.tasks {
            t.abort();
        }
    }
}

impl Drop for EdgeLink {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

pub fn action_name(a: &Action) -> &'static str {
    match a {
        Action::Claim => "claim",
        Action::Release => "release",
        Action::PillowMove(_) => "Pillow Move",
        Action::PillowDrag(_) => "Pillow Drag",
        Action::PointMove(_) => "point move",
        Action::Park => "park",
        Action::Stop => "stop",
    }
}
