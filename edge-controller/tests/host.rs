//! A minimal host for the node tests: a Zenoh peer that claims, sends heartbeats and commands,
//! and collects the statuses of its commands. Plus starting an edge on a twin.

use crate::support::*;
use edge_controller::driver::NiryoOneDriver;
use edge_controller::macros::MacroParams;
use edge_controller::node::{EdgeHandle, EdgeSettings, start};
use edge_controller::owner::Ownership;
use edge_controller::safety::SafetyParams;
use pillow_protocol::edge_to_host::{CommandState, CommandStatus, JointState};
use pillow_protocol::host_to_edge::{Action, Command, Heartbeat};
use pillow_protocol::keys::{HostId, RobotId, Role};
use pillow_protocol::node::{Node, TypedPublisher, TypedSubscriber, ZenohArgs, open};
use pillow_protocol::site::{Site, ToolName};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::task::JoinHandle;
use tokio::time::{Instant, timeout};
use zenoh::handlers::FifoChannelHandler;
use zenoh::sample::Sample;

pub struct Edge {
    pub handle: EdgeHandle,
    pub robot: RobotId,
    /// Where hosts connect.
    pub endpoint: String,
}

pub fn settings(robot: &RobotId, watchdog_ms: u64) -> EdgeSettings {
    EdgeSettings {
        robot: robot.clone(),
        site: Site::paper_default(),
        tool: ToolName::Gripper1,
        watchdog_timeout: Duration::from_millis(watchdog_ms),
        safety: SafetyParams::default(),
        macros: MacroParams::default(),
        pillow_height_m: 0.065,
        regions_resolution_m: 0.02,
        joint_state_busy_hz: 20.0,
        joint_state_idle_hz: 10.0,
    }
}

/// An edge on `robot`'s twin, listening on a fresh loopback port.
pub async fn edge_with(robot: &Robot, settings: EdgeSettings) -> Edge {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let driver = Arc::new(
        timeout(T, NiryoOneDriver::connect(&robot.driver_config()))
            .await
            .unwrap()
            .unwrap(),
    );
    let args = ZenohArgs::loopback_peer(vec![endpoint.clone()], vec![]);
    let robot_id = settings.robot.clone();
    let handle = timeout(T, start(settings, driver, &args)).await.unwrap().unwrap();
    Edge {
        handle,
        robot: robot_id,
        endpoint,
    }
}

pub async fn edge(robot: &Robot, watchdog_ms: u64) -> Edge {
    let id = RobotId::new(format!("t{}", free_port())).unwrap();
    edge_with(robot, settings(&id, watchdog_ms)).await
}

/// Which liveliness token a host declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Token {
    Named,
    Anonymous,
    None,
}

pub struct Host {
    pub id: HostId,
    pub robot: RobotId,
    pub node: Node,
    commands: TypedPublisher<Command>,
    heartbeats: TypedPublisher<Heartbeat>,
    statuses: TypedSubscriber<CommandStatus, FifoChannelHandler<Sample>>,
    pub joints: TypedSubscriber<JointState, zenoh::handlers::RingChannelHandler<Sample>>,
    next_sequence: u64,
    token: Option<zenoh::liveliness::LivelinessToken>,
    /// Every status of this host's commands seen so far.
    pub log: Vec<CommandStatus>,
}

impl Host {
    pub async fn join(edge: &Edge, id: &str, token: Token) -> Host {
        let node = timeout(
            T,
            open(&ZenohArgs::loopback_peer(vec![], vec![edge.endpoint.clone()])),
        )
        .await
        .unwrap()
        .unwrap();
        let id = HostId::new(id).unwrap();
        let robot = edge.robot.clone();
        let token = match token {
            Token::Named => Some(
                node.liveliness_token(&Ownership::named_token_key(&robot, &id))
                    .await
                    .unwrap(),
            ),
            Token::Anonymous => Some(node.liveliness_token(&robot.alive(Role::Host)).await.unwrap()),
            Token::None => None,
        };
        let commands = node.publisher(&robot.edge_command(), false).await.unwrap();
        let heartbeats = node.publisher(&robot.edge_heartbeat(), false).await.unwrap();
        let statuses = node.subscribe(&robot.edge_status()).await.unwrap();
        let joints = node.subscribe_latest(&robot.edge_joints()).await.unwrap();
        // let the declarations propagate both ways
        tokio::time::sleep(Duration::from_millis(300)).await;
        Host {
            id,
            robot,
            node,
            commands,
            heartbeats,
            statuses,
            joints,
            next_sequence: 1,
            token,
            log: Vec::new(),
        }
    }

    /// Drops this host's liveliness token.
    pub fn drop_token(&mut self) {
        self.token = None;
    }

    pub async fn send_as(&mut self, sequence: u64, action: Action, ttl_ms: u32) {
        let command = Command {
            sender: self.id.clone(),
            sequence,
            ttl_ms,
            action,
        };
        timeout(T, self.commands.put(&command)).await.unwrap().unwrap();
    }

    /// Sends `action` with the next sequence number; returns the number.
    pub async fn send(&mut self, action: Action) -> u64 {
        let sequence = self.next_sequence;
        self.next_sequence += 1;
        self.send_as(sequence, action, 5000).await;
        sequence
    }

    pub async fn send_ttl(&mut self, action: Action, ttl_ms: u32) -> u64 {
        let sequence = self.next_sequence;
        self.next_sequence += 1;
        self.send_as(sequence, action, ttl_ms).await;
        sequence
    }

    /// Waits for a status of `sequence` that satisfies `pred`, keeping all statuses in `log`.
    pub async fn wait_for(
        &mut self,
        sequence: u64,
        within_s: u64,
        pred: impl Fn(&CommandState) -> bool,
    ) -> CommandState {
        if let Some(s) = self.log.iter().find(|s| s.sequence == sequence && pred(&s.state)) {
            return s.state.clone();
        }
        let deadline = Instant::now() + Duration::from_secs(within_s);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let status = match timeout(left, self.statuses.recv()).await {
                Ok(r) => r.unwrap().unwrap(),
                Err(_) => panic!(
                    "no matching status for {sequence} within {within_s} s; seen: {:?}",
                    self.log
                        .iter()
                        .filter(|s| s.sequence == sequence)
                        .collect::<Vec<_>>()
                ),
            };
            if status.sender != self.id {
                continue;
            }
            self.log.push(status.clone());
            if status.sequence == sequence && pred(&status.state) {
                return status.state;
            }
        }
    }

    /// The final state of `sequence`: rejected, done, failed or aborted.
    pub async fn outcome(&mut self, sequence: u64, within_s: u64) -> CommandState {
        self.wait_for(sequence, within_s, |s| {
            !matches!(s, CommandState::Accepted | CommandState::Progress { .. })
        })
        .await
    }

    /// Every state seen for `sequence`, in order.
    pub fn states(&self, sequence: u64) -> Vec<CommandState> {
        self.log
            .iter()
            .filter(|s| s.sequence == sequence)
            .map(|s| s.state.clone())
            .collect()
    }

    /// Sends heartbeats every `period` until the handle is aborted; the time of the last one
    /// sent is kept.
    pub fn heartbeat(&self, period: Duration) -> (JoinHandle<()>, Arc<Mutex<Option<std::time::Instant>>>) {
        let last = Arc::new(Mutex::new(None));
        let (publisher_node, robot, id, last_sent) = (
            self.node.clone(),
            self.robot.clone(),
            self.id.clone(),
            Arc::clone(&last),
        );
        let task = tokio::spawn(async move {
            let publisher = publisher_node
                .publisher::<Heartbeat>(&robot.edge_heartbeat(), false)
                .await
                .unwrap();
            let mut sequence = 0;
            loop {
                sequence += 1;
                let hb = Heartbeat {
                    sender: id.clone(),
                    sequence,
                };
                if publisher.put(&hb).await.is_ok() {
                    *last_sent.lock().unwrap() = Some(std::time::Instant::now());
                }
                tokio::time::sleep(period).await;
            }
        });
        (task, last)
    }

    /// One heartbeat now.
    pub async fn beat(&self) {
        let hb = Heartbeat {
            sender: self.id.clone(),
            sequence: 0,
        };
        timeout(T, self.heartbeats.put(&hb)).await.unwrap().unwrap();
    }

    /// Claims the robot and waits for the claim to be done.
    pub async fn claim(&mut self) {
        let seq = self.send(Action::Claim).await;
        assert_eq!(self.outcome(seq, 10).await, CommandState::Done);
    }
}
