//! The edge's Zenoh node: the only module that talks to the network. Everything goes through
//! the protocol's typed layer (`pillow_protocol::node`).
//!
//! Keys (`pillow/<robot>/...`): `edge/hello` (published at start, and a queryable), `edge/command`
//! and `edge/heartbeat` (subscribed), `edge/status` (accepted → progress k/n → done | failed |
//! aborted, or rejected, each with its reason), `edge/joints` (≥ 10 Hz), the token `alive/edge`,
//! and the hosts' tokens `alive/host[/<host-id>]` (watched, see [`crate::owner`]).
//!
//! Tasks: one per subscription (each stamps arrival and forwards; a malformed message is
//! counted and logged once per kind), the control loop (owner, sequences, time-to-live,
//! planning and checking, one command at a time), one executor per running command, the
//! watchdog (the deadman: it writes the stop itself, without waiting for the control loop), the
//! joint-state publisher and the status publisher (one channel, so statuses keep their order).
//!
//! Start-up: the robot is readied (connect, calibrate when needed, torque on, tool selected and
//! checked) while the regions are computed; then the hello is published and the edge's token
//! declared.

use crate::driver::{DriverError, RobotDriver};
use crate::executor::{self, Abort, Event as ExecEvent, Outcome};
use crate::macros::{MacroParams, Workspace, plan};
use crate::metrics::Metrics;
use crate::owner::{Lapsed, Ownership};
use crate::regions::EdgeRegions;
use crate::safety::{SafetyParams, check_action, check_plan, check_ttl};
use crate::sequences::{History, Verdict};
use niryo_one::kinematics::Joints;
use niryo_one::regions::RegionError;
use niryo_one::tool::Tool;
use pillow_protocol::PROTOCOL_VERSION;
use pillow_protocol::edge_to_host::{
    CommandState, CommandStatus, EdgeLimits, GripperState, Hello, HelloRequest, JointState, RejectReason,
};
use pillow_protocol::host_to_edge::{Action, Command, Heartbeat};
use pillow_protocol::keys::{HostId, RobotId, Role};
use pillow_protocol::node::{Liveliness, Node, NodeError, TypedPublisher, ZenohArgs};
use pillow_protocol::site::{Site, ToolName};
use std::collections::HashMap;
use std::sync::atomic::AtomicU8;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{mpsc, oneshot, watch};
use tokio::task::JoinHandle;
use tokio::time::Instant;

/// Everything the node needs besides the driver and the Zenoh flags (validated beforehand).
#[derive(Debug, Clone)]
pub struct EdgeSettings {
    pub robot: RobotId,
    pub site: Site,
    pub tool: ToolName,
    /// The owner's heartbeats may stop for this long before the arm is stopped.
    pub watchdog_timeout: Duration,
    pub safety: SafetyParams,
    pub macros: MacroParams,
    /// The regions are computed for pillows this high, on a grid this fine.
    pub pillow_height_m: f64,
    pub regions_resolution_m: f64,
    /// Joint-state rate while a command runs, and while idle (both ≥ 10 Hz).
    pub joint_state_busy_hz: f64,
    pub joint_state_idle_hz: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum EdgeError {
    #[error("the robot is not ready: {0}")]
    Robot(#[from] DriverError),
    #[error("cannot compute the regions: {0}")]
    Regions(#[from] RegionError),
    #[error(transparent)]
    Zenoh(#[from] NodeError),
    #[error("tool {0} is not one this edge can plan for (it needs a gripper with a known grasp point)")]
    Tool(String),
    #[error("the regions computation stopped unexpectedly: {0}")]
    Join(String),
}

/// The running edge: keep it to keep the node alive.
pub struct EdgeHandle {
    events: mpsc::UnboundedSender<Event>,
    control: JoinHandle<()>,
    tasks: Vec<JoinHandle<()>>,
    metrics: Arc<Metrics>,
    hello: Hello,
    node: Node,
    _token: zenoh::liveliness::LivelinessToken,
}

impl EdgeHandle {
    pub fn metrics(&self) -> &Arc<Metrics> {
        &self.metrics
    }

    /// The hello as published at start.
    pub fn hello(&self) -> &Hello {
        &self.hello
    }

    /// Stops what runs (register 110), ends every task, closes the session.
    pub async fn shutdown(self) {
        let (done, wait) = oneshot::channel();
        if self.events.send(Event::Shutdown(done)).is_ok() {
            let _ = tokio::time::timeout(executor::REST_TIMEOUT + Duration::from_secs(1), wait).await;
        }
        self.control.abort();
        for t in &self.tasks {
            t.abort();
        }
        drop(self._token);
        self.node.close().await;
    }
}

/// What the control loop reacts to.
enum Event {
    Command { command: Command, arrival: Instant },
    HostAlive(String),
    HostGone(String),
    HostTokens(Vec<String>),
    Deadman { silent_for: Duration, stopped: bool },
    Finished { sequence: u64, outcome: Outcome },
    Shutdown(oneshot::Sender<()>),
}

#[derive(Debug, Clone, Copy)]
struct ArmStatus {
    executing: Option<u64>,
    gripper: GripperState,
}

/// State shared between the tasks (no lock is held across an await).
struct Shared {
    owner: Mutex<Option<HostId>>,
    heartbeats: Mutex<HashMap<HostId, Instant>>,
    arm: Mutex<ArmStatus>,
    velocity_percent: AtomicU8,
    hello: Mutex<Hello>,
    metrics: Arc<Metrics>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Shared {
    fn owner(&self) -> Option<HostId> {
        lock(&self.owner).clone()
    }

    /// When the current owner was last heard from.
    fn owner_heartbeat(&self) -> Option<(HostId, Instant)> {
        let owner = self.owner()?;
        let at = lock(&self.heartbeats).get(&owner).copied()?;
        Some((owner, at))
    }

    fn heartbeat(&self, sender: HostId) {
        let mut beats = lock(&self.heartbeats);
        if !beats.contains_key(&sender)
            && beats.len() >= 64
            && let Some(oldest) = beats.iter().min_by_key(|(_, t)| **t).map(|(h, _)| h.clone())
        {
            beats.remove(&oldest);
        }
        beats.insert(sender, Instant::now());
    }

    fn arm(&self) -> ArmStatus {
        *lock(&self.arm)
    }
}

/// Statuses go out in order through one channel; the latest of each command is remembered
/// for replay.
struct Board {
    history: Mutex<History>,
    out: mpsc::UnboundedSender<CommandStatus>,
}

impl Board {
    fn report(&self, sender: &HostId, sequence: u64, state: CommandState) {
        lock(&self.history).record(sender, sequence, &state);
        self.send(sender, sequence, state);
    }

    fn send(&self, sender: &HostId, sequence: u64, state: CommandState) {
        match &state {
            CommandState::Rejected(r) => tracing::info!(%sender, sequence, "command rejected: {r}"),
            CommandState::Failed(r) => tracing::error!(%sender, sequence, "command failed: {r}"),
            CommandState::Aborted(r) => tracing::warn!(%sender, sequence, "command aborted: {r}"),
            CommandState::Progress { step, of, what } => {
                tracing::debug!(%sender, sequence, "step {step}/{of}: {what}")
            }
            CommandState::Accepted => tracing::info!(%sender, sequence, "command accepted"),
            CommandState::Done => tracing::info!(%sender, sequence, "command done"),
        }
        let _ = self.out.send(CommandStatus {
            sender: sender.clone(),
            sequence,
            state,
        });
    }
}

struct Running {
    sender: HostId,
    sequence: u64,
    abort: watch::Sender<Option<Abort>>,
    task: JoinHandle<()>,
}

struct Control<D: RobotDriver> {
    settings: EdgeSettings,
    ws: Arc<Workspace>,
    driver: Arc<D>,
    node: Node,
    shared: Arc<Shared>,
    board: Arc<Board>,
    hello_publisher: Arc<TypedPublisher<Hello>>,
    ownership: Ownership,
    running: Option<Running>,
    /// Set by a deadman stop: motions are refused until the owner claims again.
    held: Option<String>,
    armed: watch::Sender<bool>,
    events: mpsc::UnboundedSender<Event>,
}

fn tool_of(name: ToolName) -> Tool {
    match name {
        ToolName::Gripper1 => Tool::Gripper1,
        ToolName::Gripper2 => Tool::Gripper2,
        ToolName::Gripper3 => Tool::Gripper3,
    }
}

/// Readies the robot, computes the regions, opens the node and starts every task.
pub async fn start<D: RobotDriver>(
    settings: EdgeSettings,
    driver: Arc<D>,
    zenoh: &ZenohArgs,
) -> Result<EdgeHandle, EdgeError> {
    let tool = tool_of(settings.tool);
    if tool.grasp_offset_in_tool_m().is_none() {
        return Err(EdgeError::Tool(tool.to_string()));
    }
    let (bed, height, resolution) = (
        settings.site.bed,
        settings.pillow_height_m,
        settings.regions_resolution_m,
    );
    let regions = tokio::task::spawn_blocking(move || EdgeRegions::compute(&bed, tool, height, resolution));
    let started = driver.start_up(tool, settings.safety.speed_cap_percent);
    let (regions, report) = tokio::join!(regions, started);
    let regions = regions.map_err(|e| EdgeError::Join(e.to_string()))??;
    let report = report?;
    tracing::info!(
        calibrated = report.calibrated,
        tool = %report.tool,
        joints = ?report.joints.0,
        "robot ready"
    );
    tracing::info!(
        pillow_height_m = height,
        resolution_m = resolution,
        placeable_m2 = regions.grids.placeable.area_m2(),
        accessible_m2 = regions.grids.accessible.area_m2(),
        "regions computed"
    );
    let ws = Workspace::new(
        settings.site.bed,
        tool,
        regions,
        settings.macros.clone(),
        settings.safety,
    )
    .ok_or_else(|| EdgeError::Tool(tool.to_string()))?;
    let hello = Hello {
        protocol_version: PROTOCOL_VERSION,
        robot: settings.robot.clone(),
        arm_model: "niryo-one-v2".to_owned(),
        tool: settings.tool,
        site: settings.site.clone(),
        regions: ws.regions.announcement(),
        limits: EdgeLimits {
            speed_cap_percent: settings.safety.speed_cap_percent,
            watchdog_timeout_ms: u32::try_from(settings.watchdog_timeout.as_millis()).unwrap_or(u32::MAX),
            bed_clearance_m: settings.safety.bed_clearance_m,
        },
        owner: None,
        software_version: env!("CARGO_PKG_VERSION").to_owned(),
    };

    let node = pillow_protocol::node::open(zenoh).await?;
    let robot = settings.robot.clone();
    let metrics = Arc::new(Metrics::default());
    let shared = Arc::new(Shared {
        owner: Mutex::new(None),
        heartbeats: Mutex::new(HashMap::new()),
        arm: Mutex::new(ArmStatus {
            executing: None,
            gripper: GripperState::Unknown,
        }),
        velocity_percent: AtomicU8::new(settings.safety.speed_cap_percent),
        hello: Mutex::new(hello.clone()),
        metrics: Arc::clone(&metrics),
    });
    let status_publisher = node
        .publisher::<CommandStatus>(&robot.edge_status(), false)
        .await?;
    let joints_publisher = node.publisher::<JointState>(&robot.edge_joints(), true).await?;
    let hello_publisher = Arc::new(node.publisher::<Hello>(&robot.edge_hello(), false).await?);
    let commands = node.subscribe::<Command>(&robot.edge_command()).await?;
    let heartbeats = node.subscribe::<Heartbeat>(&robot.edge_heartbeat()).await?;
    let hello_queries = node.queryable::<HelloRequest>(&robot.edge_hello()).await?;
    let host_pattern = Ownership::token_pattern(&robot);
    let hosts = node.watch_liveliness(&host_pattern).await?;

    let (events_tx, mut events_rx) = mpsc::unbounded_channel::<Event>();
    let (status_tx, mut status_rx) = mpsc::unbounded_channel::<CommandStatus>();
    let (armed_tx, armed_rx) = watch::channel(false);
    let board = Arc::new(Board {
        history: Mutex::new(History::default()),
        out: status_tx,
    });
    let mut tasks = Vec::new();

    // Status publisher: statuses leave in the order they were reported.
    tasks.push(tokio::spawn(async move {
        while let Some(status) = status_rx.recv().await {
            if let Err(e) = status_publisher.put(&status).await {
                tracing::warn!("cannot publish a status: {e}");
            }
        }
    }));

    // Commands: stamped on arrival, forwarded; malformed ones counted.
    {
        let (events, metrics, key) = (events_tx.clone(), Arc::clone(&metrics), robot.edge_command());
        tasks.push(tokio::spawn(async move {
            while let Ok(received) = commands.recv().await {
                let arrival = Instant::now();
                match received {
                    Ok(command) => {
                        if events.send(Event::Command { command, arrival }).is_err() {
                            break;
                        }
                    }
                    Err(e) => metrics.bad_message(&key, &e),
                }
            }
        }));
    }

    // Heartbeats: only their time of arrival matters.
    {
        let (shared, key) = (Arc::clone(&shared), robot.edge_heartbeat());
        tasks.push(tokio::spawn(async move {
            while let Ok(received) = heartbeats.recv().await {
                match received {
                    Ok(hb) => shared.heartbeat(hb.sender),
                    Err(e) => shared.metrics.bad_message(&key, &e),
                }
            }
        }));
    }

    // The hello, on request.
    {
        let (shared, key) = (Arc::clone(&shared), robot.edge_hello());
        tasks.push(tokio::spawn(async move {
            while let Ok(query) = hello_queries.recv().await {
                if let Err(e) = &query.request {
                    shared.metrics.bad_message(&key, e);
                    continue;
                }
                let hello = lock(&shared.hello).clone();
                if let Err(e) = query.reply(&hello).await {
                    tracing::debug!("cannot answer a hello query: {e}");
                }
            }
        }));
    }

    // Host liveliness: appearances, disappearances, then the authoritative set.
    {
        let (events, node) = (events_tx.clone(), node.clone());
        tasks.push(tokio::spawn(async move {
            while let Ok(change) = hosts.recv().await {
                let gone = matches!(change, Liveliness::Gone(_));
                let event = match change {
                    Liveliness::Alive(key) => Event::HostAlive(key),
                    Liveliness::Gone(key) => Event::HostGone(key),
                };
                if events.send(event).is_err() {
                    break;
                }
                if gone {
                    match node.alive_now(&host_pattern, Duration::from_millis(500)).await {
                        Ok(keys) => {
                            let _ = events.send(Event::HostTokens(keys));
                        }
                        Err(e) => tracing::warn!("cannot list the live host tokens: {e}"),
                    }
                }
            }
        }));
    }

    // The watchdog: the deadman.
    tasks.push(tokio::spawn(watchdog(
        Arc::clone(&driver),
        Arc::clone(&shared),
        settings.watchdog_timeout,
        armed_rx,
        events_tx.clone(),
    )));

    // Joint state.
    tasks.push(tokio::spawn(publish_joints(
        Arc::clone(&driver),
        Arc::clone(&shared),
        joints_publisher,
        hz_period(settings.joint_state_busy_hz),
        hz_period(settings.joint_state_idle_hz),
    )));

    // Announce.
    hello_publisher.put(&hello).await?;
    let token = node.liveliness_token(&robot.alive(Role::Edge)).await?;
    tracing::info!(robot = %robot, "edge controller announced");

    let mut control = Control {
        settings,
        ws: Arc::new(ws),
        driver,
        node: node.clone(),
        shared,
        board,
        hello_publisher,
        ownership: Ownership::new(&robot),
        running: None,
        held: None,
        armed: armed_tx,
        events: events_tx.clone(),
    };
    let control_task = tokio::spawn(async move {
        while let Some(event) = events_rx.recv().await {
            if let Event::Shutdown(done) = event {
                control.shut_down().await;
                let _ = done.send(());
                break;
            }
            control.handle(event).await;
        }
    });
    Ok(EdgeHandle {
        events: events_tx,
        control: control_task,
        tasks,
        metrics,
        hello,
        node,
        _token: token,
    })
}

fn hz_period(hz: f64) -> Duration {
    if hz.is_finite() && hz > 0.0 {
        Duration::from_secs_f64(1.0 / hz)
    } else {
        Duration::from_millis(100)
    }
}

impl<D: RobotDriver> Control<D> {
    async fn handle(&mut self, event: Event) {
        match event {
            Event::Command { command, arrival } => self.command(command, arrival).await,
            Event::HostAlive(key) => self.ownership.token_alive(&key),
            Event::HostGone(key) => {
                if let Some(lapsed) = self.ownership.token_gone(&key) {
                    self.owner_lapsed(lapsed).await;
                }
            }
            Event::HostTokens(keys) => {
                if let Some(lapsed) = self.ownership.set_live_tokens(keys.iter().map(String::as_str)) {
                    self.owner_lapsed(lapsed).await;
                }
            }
            Event::Deadman { silent_for, stopped } => {
                let owner = self
                    .shared
                    .owner()
                    .map_or_else(|| "the owner".to_owned(), |o| o.to_string());
                let reason = format!(
                    "deadman: no heartbeat from {owner} for {} ms (watchdog {} ms); the arm was stopped and holds until the owner claims it again",
                    silent_for.as_millis(),
                    self.settings.watchdog_timeout.as_millis()
                );
                self.held = Some(reason.clone());
                self.abort_running(reason, stopped);
            }
            Event::Finished { sequence, outcome } => self.finished(sequence, outcome),
            Event::Shutdown(_) => {}
        }
    }

    fn reject(&self, command: &Command, reason: RejectReason) {
        self.board
            .report(&command.sender, command.sequence, CommandState::Rejected(reason));
    }

    async fn command(&mut self, command: Command, arrival: Instant) {
        let verdict = lock(&self.board.history).arrive(&command.sender, command.sequence);
        match verdict {
            Verdict::New => {}
            Verdict::Replay(state) => {
                tracing::debug!(sender = %command.sender, sequence = command.sequence, "repeated sequence: status replayed");
                self.board.send(&command.sender, command.sequence, state);
                return;
            }
            Verdict::Stale { last } => {
                self.board.send(
                    &command.sender,
                    command.sequence,
                    CommandState::Rejected(RejectReason::Invalid(format!(
                        "sequence {} is not above {last}, the last from {}",
                        command.sequence, command.sender
                    ))),
                );
                return;
            }
        }
        if let Err(reason) = check_ttl(command.ttl_ms, arrival.elapsed()) {
            self.reject(&command, reason);
            return;
        }
        match &command.action {
            Action::Stop => self.stop(&command).await,
            Action::Claim => self.claim(&command).await,
            Action::Release => self.release(&command).await,
            _ => {
                if let Err(reason) = self.motion(&command, arrival).await {
                    self.reject(&command, reason);
                }
            }
        }
    }

    async fn stop(&mut self, command: &Command) {
        self.board
            .report(&command.sender, command.sequence, CommandState::Accepted);
        let result = self.driver.stop().await;
        self.abort_running(format!("stopped by {}", command.sender), result.is_ok());
        let state = match result {
            Ok(()) => CommandState::Done,
            Err(e) => CommandState::Failed(format!("the stop could not be written: {e}")),
        };
        self.board.report(&command.sender, command.sequence, state);
    }

    async fn claim(&mut self, command: &Command) {
        let host = &command.sender;
        let mut result = self.ownership.claim(host);
        if matches!(result, Err(RejectReason::NotReady(_))) {
            // The token may not have reached us yet: ask who is alive.
            let pattern = Ownership::token_pattern(&self.settings.robot);
            if let Ok(keys) = self.node.alive_now(&pattern, Duration::from_millis(300)).await {
                if let Some(lapsed) = self.ownership.set_live_tokens(keys.iter().map(String::as_str)) {
                    self.owner_lapsed(lapsed).await;
                }
                result = self.ownership.claim(host);
            }
        }
        match result {
            Ok(newly) => {
                self.board.report(host, command.sequence, CommandState::Accepted);
                if newly {
                    tracing::info!(owner = %host, "the robot is now owned by {host}");
                    self.set_owner(Some(host.clone())).await;
                }
                if let Some(why) = self.held.take() {
                    tracing::info!(owner = %host, "hold lifted by a new claim (was: {why})");
                }
                self.board.report(host, command.sequence, CommandState::Done);
            }
            Err(reason) => self.reject(command, reason),
        }
    }

    async fn release(&mut self, command: &Command) {
        match self.ownership.release(&command.sender) {
            Ok(()) => {
                self.board
                    .report(&command.sender, command.sequence, CommandState::Accepted);
                self.abort_running(format!("{} released the robot", command.sender), false);
                tracing::info!(host = %command.sender, "the robot was released");
                self.set_owner(None).await;
                self.board
                    .report(&command.sender, command.sequence, CommandState::Done);
            }
            Err(reason) => self.reject(command, reason),
        }
    }

    async fn owner_lapsed(&mut self, lapsed: Lapsed) {
        tracing::warn!(host = %lapsed.host, "ownership lapsed: {}", lapsed.why);
        self.abort_running(format!("the owner left: {}", lapsed.why), false);
        self.set_owner(None).await;
    }

    async fn set_owner(&mut self, owner: Option<HostId>) {
        *lock(&self.shared.owner) = owner.clone();
        let hello = {
            let mut hello = lock(&self.shared.hello);
            hello.owner = owner;
            hello.clone()
        };
        if let Err(e) = self.hello_publisher.put(&hello).await {
            tracing::warn!("cannot publish the hello: {e}");
        }
    }

    fn abort_running(&mut self, reason: String, stopped: bool) {
        if let Some(running) = &self.running {
            let _ = running.abort.send(Some(Abort { reason, stopped }));
        }
    }

    /// Accepts and starts a motion, or says why not.
    async fn motion(&mut self, command: &Command, arrival: Instant) -> Result<(), RejectReason> {
        self.ownership.authorize(&command.sender)?;
        if let Some(running) = &self.running {
            return Err(RejectReason::Busy {
                running_sequence: running.sequence,
            });
        }
        if let Some(why) = &self.held {
            return Err(RejectReason::NotReady(why.clone()));
        }
        let watchdog = self.settings.watchdog_timeout;
        match self.shared.owner_heartbeat() {
            Some((_, at)) if at.elapsed() <= watchdog => {}
            _ => {
                return Err(RejectReason::NotReady(format!(
                    "no heartbeat from {} in the last {} ms: send heartbeats before commanding",
                    command.sender,
                    watchdog.as_millis()
                )));
            }
        }
        check_action(&command.action, &self.ws)?;
        let current = self
            .driver
            .joints()
            .await
            .map_err(|e| RejectReason::NotReady(format!("cannot read the arm's joints: {e}")))?;
        let planned = plan(&command.action, current, &self.ws)?;
        let checked = check_plan(&planned, &self.ws)?;
        check_ttl(command.ttl_ms, arrival.elapsed())?;
        tracing::debug!(
            sequence = command.sequence,
            steps = planned.steps.len(),
            samples = checked.samples,
            min_travel_height_m = checked.min_travel_height_m,
            "plan checked in {} µs after arrival",
            arrival.elapsed().as_micros()
        );
        self.board
            .report(&command.sender, command.sequence, CommandState::Accepted);
        self.launch(command, planned, arrival);
        Ok(())
    }

    fn launch(&mut self, command: &Command, planned: crate::macros::Plan, arrival: Instant) {
        let (abort_tx, mut abort_rx) = watch::channel(None);
        let (driver, ws, shared, board, events) = (
            Arc::clone(&self.driver),
            Arc::clone(&self.ws),
            Arc::clone(&self.shared),
            Arc::clone(&self.board),
            self.events.clone(),
        );
        let (sender, sequence) = (command.sender.clone(), command.sequence);
        lock(&self.shared.arm).executing = Some(sequence);
        let _ = self.armed.send(true);
        let task_sender = sender.clone();
        let task = tokio::spawn(async move {
            let mut aborted_reported = false;
            let mut report = |event: ExecEvent| match event {
                ExecEvent::FirstWrite(at) => {
                    let latency = at.saturating_duration_since(arrival);
                    shared.metrics.record_first_write(latency);
                    tracing::debug!(
                        sequence,
                        "first robot write {} µs after arrival",
                        latency.as_micros()
                    );
                }
                ExecEvent::Progress { step, of, what } => {
                    board.report(&task_sender, sequence, CommandState::Progress { step, of, what })
                }
                ExecEvent::Aborted(reason) => {
                    if !std::mem::replace(&mut aborted_reported, true) {
                        board.report(&task_sender, sequence, CommandState::Aborted(reason));
                    }
                }
                ExecEvent::Gripper(state) => lock(&shared.arm).gripper = state,
            };
            let outcome = executor::run_with_recovery(
                driver.as_ref(),
                &planned,
                &ws,
                &shared.velocity_percent,
                &mut abort_rx,
                &mut report,
            )
            .await;
            let _ = events.send(Event::Finished { sequence, outcome });
        });
        self.running = Some(Running {
            sender,
            sequence,
            abort: abort_tx,
            task,
        });
    }

    fn finished(&mut self, sequence: u64, outcome: Outcome) {
        let Some(running) = self.running.take_if(|r| r.sequence == sequence) else {
            return;
        };
        lock(&self.shared.arm).executing = None;
        let _ = self.armed.send(false);
        match outcome {
            Outcome::Done => self.board.report(&running.sender, sequence, CommandState::Done),
            Outcome::Failed(reason) => {
                self.board
                    .report(&running.sender, sequence, CommandState::Failed(reason))
            }
            Outcome::Aborted(_) => {} // reported when the stop was written
        }
    }

    async fn shut_down(&mut self) {
        if let Some(running) = self.running.take() {
            let _ = running.abort.send(Some(Abort {
                reason: "the edge controller is shutting down".to_owned(),
                stopped: false,
            }));
            let _ = tokio::time::timeout(executor::REST_TIMEOUT, running.task).await;
        }
        let _ = self.armed.send(false);
    }
}

/// The deadman: while a command runs, the owner's heartbeats may not stop for longer than
/// `timeout`; when they do, this task writes the stop itself (not waiting for the control
/// loop), then tells the control loop, which aborts the command and holds.
async fn watchdog<D: RobotDriver>(
    driver: Arc<D>,
    shared: Arc<Shared>,
    timeout: Duration,
    mut armed: watch::Receiver<bool>,
    events: mpsc::UnboundedSender<Event>,
) {
    loop {
        while !*armed.borrow_and_update() {
            if armed.changed().await.is_err() {
                return;
            }
        }
        let last = shared.owner_heartbeat().map(|(_, at)| at);
        let now = Instant::now();
        let deadline = last.map_or(now, |at| at + timeout);
        if now >= deadline {
            let stopped = match driver.stop().await {
                Ok(()) => true,
                Err(e) => {
                    tracing::error!("deadman: could not write the stop (register 110): {e:#}");
                    false
                }
            };
            let silent_for = last.map_or(timeout, |at| at.elapsed());
            shared.metrics.record_deadman(silent_for);
            tracing::error!(
                silent_ms = silent_for.as_millis() as u64,
                "deadman: the owner's heartbeats stopped; the arm was stopped"
            );
            if events.send(Event::Deadman { silent_for, stopped }).is_err() {
                return;
            }
            while *armed.borrow_and_update() {
                if armed.changed().await.is_err() {
                    return;
                }
            }
            continue;
        }
        tokio::select! {
            _ = tokio::time::sleep_until(deadline) => {}
            changed = armed.changed() => {
                if changed.is_err() {
                    return;
                }
            }
        }
    }
}

/// Publishes the joints at `busy` intervals while a command runs, `idle` otherwise.
async fn publish_joints<D: RobotDriver>(
    driver: Arc<D>,
    shared: Arc<Shared>,
    publisher: TypedPublisher<JointState>,
    busy: Duration,
    idle: Duration,
) {
    let mut sequence = 0u64;
    let mut previous: Option<Joints> = None;
    let mut failing = false;
    let mut next = Instant::now();
    loop {
        let status = shared.arm();
        next += if status.executing.is_some() { busy } else { idle };
        let now = Instant::now();
        if next < now {
            next = now;
        }
        tokio::time::sleep_until(next).await;
        match driver.joints().await {
            Ok(q) => {
                if failing {
                    tracing::info!("reading the joints again");
                    failing = false;
                }
                let moving = previous.is_some_and(|p| p.max_abs_difference_rad(&q) > 5e-4);
                previous = Some(q);
                sequence += 1;
                let status = shared.arm();
                let state = JointState {
                    sequence,
                    joints_rad: q.0,
                    gripper: status.gripper,
                    moving,
                    executing: status.executing,
                };
                if let Err(e) = publisher.put(&state).await {
                    tracing::debug!("cannot publish the joint state: {e}");
                }
            }
            Err(e) => {
                if !failing {
                    tracing::warn!("cannot read the joints: {e:#}");
                    failing = true;
                }
            }
        }
    }
}
