//! `demo` and `bench`: one task (or N) on the twin, from the twin's reset to the ground truth.
//!
//! One run = a twin reset (the paper's protocol: starts uniform over R_A, goals in R_P) → the
//! task with those goals → its end → the twin's truth scored against the goals with ε. Only
//! this module (and the tests) read the twin's `sim/*` keys; the pipeline never does.
//! Touches the network, and the processes of the [`Stack`] when it started one.

use crate::net;
use crate::report::{self, RunRow};
use crate::score::{self, GoalScore, RunTally, StartRegion, Summary};
use crate::stack::Stack;
use crate::task::{TaskOptions, strategy_name};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use pillow_protocol::edge_to_host::Regions;
use pillow_protocol::geometry::BedPose;
use pillow_protocol::keys::RobotId;
use pillow_protocol::node::{Node, ZenohArgs};
use pillow_protocol::operator::{PillowOutcome, TaskProgress, TaskReply, TaskState};
use pillow_protocol::sim::{Scenario, Truth};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// pillowctl's session with a stack (its own or one it attached to).
pub struct Session {
    pub node: Node,
    pub robot: RobotId,
    pub regions: Regions,
    progress: mpsc::UnboundedReceiver<TaskProgress>,
}

/// Zenoh flags for pillowctl as a loopback peer of a local stack.
pub fn loopback_args(endpoint: &str) -> anyhow::Result<ZenohArgs> {
    let listen = format!("tcp/127.0.0.1:{}", crate::stack::free_port()?);
    Ok(ZenohArgs::loopback_peer(vec![listen], vec![endpoint.to_owned()]))
}

impl Session {
    /// Opens the session and reads the edge's hello (its regions score the starts).
    pub async fn open(args: &ZenohArgs, robot: RobotId, wait: Duration) -> anyhow::Result<Session> {
        let node = pillow_protocol::node::open(args).await?;
        let alive = net::robot_alive(&node, &robot, wait).await?;
        let hello = alive.hello.with_context(|| {
            format!("robot {robot}'s edge is alive but does not answer its hello; its regions are needed")
        })?;
        let progress = net::progress_channel(&node, &robot).await?;
        Ok(Session {
            node,
            robot,
            regions: hello.regions,
            progress,
        })
    }
}

/// Something to check while waiting (the stack's processes), so a crash is reported at once.
pub type Health<'a> = &'a mut dyn FnMut() -> anyhow::Result<()>;

/// How one run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunEnd {
    /// The task reached an end state.
    Ended(TaskProgress),
    /// The host refused the task.
    Rejected(String),
    /// No end state within the run timeout (a stop was sent).
    TimedOut(Option<TaskProgress>),
}

/// One run's record.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub index: usize,
    pub seed: u64,
    pub task_id: u64,
    pub starts: Vec<BedPose>,
    pub goals: Vec<BedPose>,
    pub end: RunEnd,
    pub truth: Option<Truth>,
    pub scores: Vec<GoalScore>,
    pub wall_s: f64,
}

impl RunRecord {
    pub fn last_progress(&self) -> Option<&TaskProgress> {
        match &self.end {
            RunEnd::Ended(p) => Some(p),
            RunEnd::TimedOut(p) => p.as_ref(),
            RunEnd::Rejected(_) => None,
        }
    }

    pub fn actions(&self) -> u32 {
        self.last_progress().map_or(0, |p| p.actions)
    }

    pub fn state(&self) -> String {
        match &self.end {
            RunEnd::Ended(p) => report::state_name(&p.state),
            RunEnd::Rejected(why) => format!("rejected ({why})"),
            RunEnd::TimedOut(_) => "timed out".into(),
        }
    }

    pub fn start_regions(&self, regions: &Regions) -> Vec<StartRegion> {
        self.starts.iter().map(|s| StartRegion::of(s, regions)).collect()
    }

    pub fn tally(&self, regions: &Regions) -> RunTally {
        RunTally {
            ended: matches!(self.end, RunEnd::Ended(_)),
            actions: self.actions(),
            goals: self.scores.clone(),
            starts: self.start_regions(regions),
        }
    }
}

/// The scenario of run `index`.
pub fn scenario(seed: u64, pillows: u8, clutter: u8) -> Scenario {
    Scenario::paper_protocol(seed, pillows, clutter)
}

/// Resets the twin, runs the task on the drawn goals and scores the truth.
#[allow(clippy::too_many_arguments)]
pub async fn run_once(
    s: &mut Session,
    index: usize,
    scenario: Scenario,
    options: &TaskOptions,
    task_id: u64,
    timeout: Duration,
    health: Health<'_>,
    mut each: impl FnMut(&TaskProgress),
) -> anyhow::Result<RunRecord> {
    let started = Instant::now();
    let seed = scenario.seed;
    let (starts, goals) = net::sim_reset(&s.node, &s.robot, scenario, Duration::from_secs(30)).await?;
    // drop progress left from earlier tasks
    while s.progress.try_recv().is_ok() {}
    let request = options.request(task_id, goals.clone());
    // A host that just published a task's end may not have cleared its busy flag yet.
    let busy_until = Instant::now() + Duration::from_secs(15);
    let reply = loop {
        health()?;
        let reply = net::submit(&s.node, &s.robot, &request, Duration::from_secs(20)).await?;
        match &reply {
            TaskReply::Rejected { reason, .. }
                if reason.starts_with("busy") && Instant::now() < busy_until =>
            {
                tokio::time::sleep(Duration::from_millis(250)).await;
            }
            _ => break reply,
        }
    };
    let end = match reply {
        TaskReply::Rejected { reason, .. } => RunEnd::Rejected(reason),
        TaskReply::Accepted { .. } => {
            let deadline = Instant::now() + timeout;
            let mut last: Option<TaskProgress> = None;
            loop {
                health()?;
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    tracing::warn!(
                        "run {index}: task {task_id} did not end within {} s; stopping the arm",
                        timeout.as_secs()
                    );
                    if let Err(e) = net::stop(&s.node, &s.robot, Duration::from_secs(5)).await {
                        tracing::warn!("the stop after the timeout: {e:#}");
                    }
                    // give the host a moment to end the task
                    let _ = net::wait_end(&mut s.progress, task_id, Duration::from_secs(10), |_| {}).await;
                    break RunEnd::TimedOut(last);
                }
                let got = net::wait_end(&mut s.progress, task_id, left.min(Duration::from_secs(1)), |p| {
                    last = Some(p.clone());
                    each(p);
                })
                .await?;
                if let Some(p) = got {
                    break RunEnd::Ended(p);
                }
            }
        }
    };
    let truth = net::sim_truth(&s.node, &s.robot, Duration::from_secs(10)).await?;
    let poses: Vec<BedPose> = truth.pillows.iter().map(|p| p.pose).collect();
    let scores = score::score_goals(&poses, &goals, &options.tolerance);
    Ok(RunRecord {
        index,
        seed,
        task_id,
        starts,
        goals,
        end,
        truth: Some(truth),
        scores,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// A spinner for the stages of starting a stack.
pub fn spinner(message: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    if let Ok(style) = ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}") {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(120));
    bar.set_message(message.to_owned());
    bar
}

/// What the demo shows at its end.
pub fn demo_report(record: &RunRecord, options: &TaskOptions) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "drawn starts: {}\n",
        record
            .starts
            .iter()
            .map(report::pose)
            .collect::<Vec<_>>()
            .join(", ")
    ));
    match &record.end {
        RunEnd::Ended(p) => out.push_str(&report::final_report(p, &record.goals)),
        RunEnd::Rejected(why) => out.push_str(&format!("the task was rejected: {why}\n")),
        RunEnd::TimedOut(p) => {
            out.push_str("the task did not end in time; the arm was stopped\n");
            if let Some(p) = p {
                out.push_str(&report::final_report(p, &record.goals));
            }
        }
    }
    if let Some(t) = &record.truth {
        let poses: Vec<BedPose> = t.pillows.iter().map(|p| p.pose).collect();
        out.push_str(&report::truth_report(
            &record.scores,
            &poses,
            &record.goals,
            &options.tolerance,
        ));
    }
    out
}

/// Follows one task's progress on a bar: pillows placed of the goals, the latest message.
pub fn task_bar(goals: usize) -> ProgressBar {
    let bar = ProgressBar::new(goals as u64);
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {bar:20} {pos}/{len} placed  {msg}")
    {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(120));
    bar
}

pub fn show_progress(bar: &ProgressBar, p: &TaskProgress) {
    let placed = p
        .pillows
        .iter()
        .filter(|x| x.outcome == PillowOutcome::Placed)
        .count();
    // the host may count more pillows than goals (ids that changed after a move)
    bar.set_position((placed as u64).min(bar.length().unwrap_or(u64::MAX)));
    bar.set_message(format!(
        "iteration {} · {} actions · {}",
        p.iteration, p.actions, p.message
    ));
    if p.state != TaskState::Running {
        bar.finish_with_message(format!("{} — {}", report::state_name(&p.state), p.message));
    }
}

// ---- the benchmark's JSON (schema: docs/bench.md) ----

pub const BENCH_SCHEMA: &str = "pillowctl-bench/1";

#[derive(Debug, Clone, Serialize)]
pub struct PoseJson {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_deg: f64,
}

impl From<&BedPose> for PoseJson {
    fn from(p: &BedPose) -> Self {
        PoseJson {
            x_m: p.x_m,
            y_m: p.y_m,
            theta_deg: p.theta_rad.to_degrees(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchConfigJson {
    pub robot: String,
    pub runs: usize,
    pub seed: u64,
    pub strategy: &'static str,
    pub pillows: u8,
    pub clutter: u8,
    pub epsilon_cm: f64,
    pub epsilon_deg: f64,
    pub max_actions: u16,
    pub max_actions_per_pillow: u16,
    pub run_timeout_s: u64,
    /// false: pillowctl started its own stack; true: it attached with --connect.
    pub attached: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct StartJson {
    #[serde(flatten)]
    pub pose: PoseJson,
    /// "R_P", "R_A" (outside R_P) or "outside R_A".
    pub region: &'static str,
}

#[derive(Debug, Clone, Serialize)]
pub struct TruthJson {
    pub pillow_id: u32,
    pub kind: String,
    #[serde(flatten)]
    pub pose: PoseJson,
}

#[derive(Debug, Clone, Serialize)]
pub struct ScoreJson {
    pub goal_index: usize,
    pub pillow_id: Option<u32>,
    pub position_error_m: Option<f64>,
    pub angle_error_deg: Option<f64>,
    pub position_correct: bool,
    pub orientation_correct: bool,
    pub placed: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct HostPillowJson {
    pub pillow_id: u32,
    pub goal_index: Option<u16>,
    pub outcome: &'static str,
    pub actions: u16,
}

#[derive(Debug, Clone, Serialize)]
pub struct RunJson {
    pub index: usize,
    pub seed: u64,
    pub task_id: u64,
    /// The task reached an end state (finished, stopped or failed).
    pub ended: bool,
    /// "finished", "stopped (…)", "failed (…)", "rejected (…)" or "timed out".
    pub state: String,
    pub message: String,
    pub iterations: u32,
    pub actions: u32,
    pub min_actions: u32,
    pub succeeded: bool,
    pub wall_s: f64,
    pub starts: Vec<StartJson>,
    pub goals: Vec<PoseJson>,
    pub truth: Vec<TruthJson>,
    pub scores: Vec<ScoreJson>,
    pub host_report: Vec<HostPillowJson>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchJson {
    pub schema: &'static str,
    pub config: BenchConfigJson,
    pub summary: Summary,
    pub wall_s: f64,
    pub runs: Vec<RunJson>,
}

pub fn run_json(r: &RunRecord, regions: &Regions) -> RunJson {
    let truth = r.truth.as_ref().map_or(&[][..], |t| &t.pillows[..]);
    let regions_of = r.start_regions(regions);
    let last = r.last_progress();
    RunJson {
        index: r.index,
        seed: r.seed,
        task_id: r.task_id,
        ended: matches!(r.end, RunEnd::Ended(_)),
        state: r.state(),
        message: last.map_or_else(String::new, |p| p.message.clone()),
        iterations: last.map_or(0, |p| p.iteration),
        actions: r.actions(),
        min_actions: regions_of.iter().filter_map(|s| s.min_actions()).sum(),
        succeeded: score::run_succeeded(&r.scores),
        wall_s: r.wall_s,
        starts: r
            .starts
            .iter()
            .zip(&regions_of)
            .map(|(p, s)| StartJson {
                pose: p.into(),
                region: s.name(),
            })
            .collect(),
        goals: r.goals.iter().map(PoseJson::from).collect(),
        truth: truth
            .iter()
            .map(|t| TruthJson {
                pillow_id: t.pillow_id,
                kind: t.kind.clone(),
                pose: (&t.pose).into(),
            })
            .collect(),
        scores: r
            .scores
            .iter()
            .map(|s| ScoreJson {
                goal_index: s.goal_index,
                pillow_id: s.pillow.and_then(|p| truth.get(p)).map(|t| t.pillow_id),
                position_error_m: s.position_error_m,
                angle_error_deg: s.angle_error_rad.map(f64::to_degrees),
                position_correct: s.position_correct,
                orientation_correct: s.orientation_correct,
                placed: s.placed(),
            })
            .collect(),
        host_report: last.map_or_else(Vec::new, |p| {
            p.pillows
                .iter()
                .map(|x| HostPillowJson {
                    pillow_id: x.pillow_id,
                    goal_index: x.goal_index,
                    outcome: report::outcome_name(x.outcome),
                    actions: x.actions,
                })
                .collect()
        }),
    }
}

pub fn run_row(r: &RunRecord, regions: &Regions) -> RunRow {
    let starts = r.start_regions(regions);
    RunRow {
        index: r.index,
        seed: r.seed,
        state: r.state(),
        actions: r.actions(),
        min_actions: starts.iter().filter_map(|s| s.min_actions()).sum(),
        placed: r.scores.iter().filter(|s| s.placed()).count(),
        pillows: r.scores.len(),
        starts,
        worst_position_cm: r
            .scores
            .iter()
            .filter_map(|s| s.position_error_m)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
            .map(|v| v * 100.0),
        worst_angle_deg: r
            .scores
            .iter()
            .filter_map(|s| s.angle_error_rad)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
            .map(f64::to_degrees),
        succeeded: score::run_succeeded(&r.scores),
        wall_s: r.wall_s,
    }
}

/// The flags' values back from metres and radians, without the conversion's last-digit noise.
fn round9(v: f64) -> f64 {
    (v * 1e9).round() / 1e9
}

/// The bench's options.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    pub runs: usize,
    pub seed: u64,
    pub pillows: u8,
    pub clutter: u8,
    pub task: TaskOptions,
    pub run_timeout: Duration,
    pub json: Option<PathBuf>,
}

/// Runs the experiment on a session; `stack` (when pillowctl started one) is checked while
/// waiting. Prints the per-run table and the summary; writes the JSON when asked.
pub async fn bench(
    s: &mut Session,
    opts: &BenchOptions,
    mut stack: Option<&mut Stack>,
) -> anyhow::Result<(Summary, BenchJson)> {
    let started = Instant::now();
    let bar = ProgressBar::new(opts.runs as u64);
    if let Ok(style) = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} run {pos}/{len} (eta {eta})  {msg}",
    ) {
        bar.set_style(style);
    }
    bar.enable_steady_tick(Duration::from_millis(200));
    let base_task_id = crate::task::wall_clock_ms();
    let mut records = Vec::with_capacity(opts.runs);
    let mut succeeded = 0usize;
    for index in 0..opts.runs {
        let seed = opts.seed.wrapping_add(index as u64);
        let mut health = || match stack.as_deref_mut() {
            Some(st) => st.check(),
            None => Ok(()),
        };
        let run_bar = bar.clone();
        let record = run_once(
            s,
            index,
            scenario(seed, opts.pillows, opts.clutter),
            &opts.task,
            base_task_id + index as u64,
            opts.run_timeout,
            &mut health,
            |p| {
                run_bar.set_message(format!(
                    "it {} · {} actions · {}",
                    p.iteration, p.actions, p.message
                ))
            },
        )
        .await
        .with_context(|| format!("run {index} (seed {seed})"))?;
        succeeded += usize::from(score::run_succeeded(&record.scores));
        bar.inc(1);
        bar.set_message(format!("{succeeded}/{} succeeded", index + 1));
        tracing::info!(
            "run {index} (seed {seed}): {}, {} actions, {} of {} placed",
            record.state(),
            record.actions(),
            record.scores.iter().filter(|x| x.placed()).count(),
            record.scores.len()
        );
        records.push(record);
    }
    bar.finish_and_clear();
    let tallies: Vec<RunTally> = records.iter().map(|r| r.tally(&s.regions)).collect();
    let summary = score::summarize(&tallies);
    let rows: Vec<RunRow> = records.iter().map(|r| run_row(r, &s.regions)).collect();
    let wall_s = started.elapsed().as_secs_f64();
    print!("{}", report::run_table(&rows));
    println!();
    print!("{}", report::summary_text(&summary, &opts.task.tolerance));
    println!(
        "strategy {}, {} pillows, clutter {}: {} runs in {:.1} s wall ({:.1} s per run)",
        strategy_name(opts.task.strategy),
        opts.pillows,
        opts.clutter,
        opts.runs,
        wall_s,
        wall_s / opts.runs.max(1) as f64
    );
    let json = BenchJson {
        schema: BENCH_SCHEMA,
        config: BenchConfigJson {
            robot: s.robot.to_string(),
            runs: opts.runs,
            seed: opts.seed,
            strategy: strategy_name(opts.task.strategy),
            pillows: opts.pillows,
            clutter: opts.clutter,
            epsilon_cm: round9(opts.task.tolerance.position_m * 100.0),
            epsilon_deg: round9(opts.task.tolerance.angle_rad.to_degrees()),
            max_actions: opts.task.max_actions,
            max_actions_per_pillow: opts.task.max_actions_per_pillow,
            run_timeout_s: opts.run_timeout.as_secs(),
            attached: stack.is_none(),
        },
        summary: summary.clone(),
        wall_s,
        runs: records.iter().map(|r| run_json(r, &s.regions)).collect(),
    };
    if let Some(path) = &opts.json {
        let text = serde_json::to_string_pretty(&json)?;
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok((summary, json))
}
