//! `vision-host run`: serves placement tasks for one robot. Tasks arrive as queries on
//! `pillow/<robot>/task` ([`TaskRequest`] → [`TaskReply`]); each is checked at submission
//! (goals inside R_P, not overlapping, a valid ε, bounds > 0, no task already running) and then
//! run by the placement loop, whose progress is published on `vision/progress` and whose
//! estimates on `vision/observation`.

use crate::edge_link::EdgeLink;
use crate::pipeline::{Perceived, Perception};
use crate::placement::{Estimate, TaskObserver, run_task};
use pillow_protocol::edge_to_host::{CommandState, Regions};
use pillow_protocol::geometry::BedPose;
use pillow_protocol::host_to_edge::Action;
use pillow_protocol::node::{Node, TypedPublisher};
use pillow_protocol::operator::{TaskProgress, TaskReply, TaskRequest, TaskState};
use pillow_protocol::vision::{BoxPx, Observation, PillowEstimate};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// The nominal pillow footprint used to check that goals do not overlap.
pub const GOAL_FOOTPRINT_M: (f64, f64) = (0.20, 0.13);
pub const MAX_GOALS: usize = 16;

fn corners(p: &BedPose, (l, w): (f64, f64)) -> [[f64; 2]; 4] {
    let (c, s) = (p.theta_rad.cos(), p.theta_rad.sin());
    let (a, b) = (l / 2.0, w / 2.0);
    [(a, b), (-a, b), (-a, -b), (a, -b)].map(|(x, y)| [p.x_m + c * x - s * y, p.y_m + s * x + c * y])
}

/// Separating-axis test of two oriented rectangles.
pub fn footprints_overlap(p: &BedPose, q: &BedPose, size: (f64, f64)) -> bool {
    let (a, b) = (corners(p, size), corners(q, size));
    for poly in [&a, &b] {
        for k in 0..2 {
            let (e0, e1) = (poly[k], poly[k + 1]);
            let axis = [-(e1[1] - e0[1]), e1[0] - e0[0]];
            let proj = |pts: &[[f64; 2]; 4]| {
                let v: Vec<f64> = pts.iter().map(|c| c[0] * axis[0] + c[1] * axis[1]).collect();
                (
                    v.iter().copied().fold(f64::MAX, f64::min),
                    v.iter().copied().fold(f64::MIN, f64::max),
                )
            };
            let ((amin, amax), (bmin, bmax)) = (proj(&a), proj(&b));
            if amax <= bmin || bmax <= amin {
                return false;
            }
        }
    }
    true
}

/// Why a task cannot be accepted, if it cannot.
pub fn check_task(task: &TaskRequest, regions: &Regions) -> Result<(), String> {
    if task.goals.is_empty() {
        return Err("the task has no goals".into());
    }
    if task.goals.len() > MAX_GOALS {
        return Err(format!("{} goals; at most {MAX_GOALS}", task.goals.len()));
    }
    if !task.tolerance.is_valid() {
        return Err(format!(
            "tolerance {:?} is invalid: the position must be > 0 m and the angle in (0, 90°]",
            task.tolerance
        ));
    }
    if task.max_actions == 0 || task.max_actions_per_pillow == 0 {
        return Err("max_actions and max_actions_per_pillow must be at least 1".into());
    }
    for (i, g) in task.goals.iter().enumerate() {
        if !g.is_finite() {
            return Err(format!("goal {i} is not a finite pose"));
        }
        if !regions.in_placeable(g.x_m, g.y_m) {
            return Err(format!(
                "goal {i} at ({:.3}, {:.3}) m is outside R_P, where a pillow can be placed (see the edge's hello)",
                g.x_m, g.y_m
            ));
        }
    }
    for i in 0..task.goals.len() {
        for j in i + 1..task.goals.len() {
            if footprints_overlap(&task.goals[i], &task.goals[j], GOAL_FOOTPRINT_M) {
                return Err(format!(
                    "goals {i} and {j} overlap (a {:.2} × {:.2} m pillow on each)",
                    GOAL_FOOTPRINT_M.0, GOAL_FOOTPRINT_M.1
                ));
            }
        }
    }
    Ok(())
}

/// Publishes progress and observations; a hook for the Rerun log.
pub struct Publisher {
    pub progress: TypedPublisher<TaskProgress>,
    pub observations: TypedPublisher<Observation>,
    pub task_id: u64,
    pub handle: tokio::runtime::Handle,
    pub extra: Option<Box<dyn TaskObserver>>,
    /// Cleared when the task's final progress goes out, so a task submitted on seeing it is
    /// not refused as busy.
    pub busy: Arc<AtomicU64>,
}

impl TaskObserver for Publisher {
    fn iteration(
        &mut self,
        iteration: u32,
        frame: &crate::frames::Frame,
        perceived: &Perceived,
        estimates: &[Estimate],
        goals: &[BedPose],
    ) {
        let o = Observation {
            task_id: self.task_id,
            iteration,
            frame_sequence: frame.sequence,
            pillows: estimates
                .iter()
                .zip(perceived.seen.iter().filter(|s| s.fit.is_ok()))
                .map(|(e, s)| PillowEstimate {
                    pillow_id: e.id,
                    pose: e.pose,
                    size: e.size,
                    box_in_overhead: BoxPx {
                        centre_u_px: s.detection.cx_px,
                        centre_v_px: s.detection.cy_px,
                        width_px: s.detection.w_px,
                        height_px: s.detection.h_px,
                    },
                    confidence: e.confidence,
                })
                .collect(),
        };
        let publisher = &self.observations;
        if let Err(e) = self.handle.block_on_put(publisher, &o) {
            tracing::warn!("observation not published: {e}");
        }
        if let Some(x) = self.extra.as_mut() {
            x.iteration(iteration, frame, perceived, estimates, goals);
        }
    }

    fn joints(&mut self, joints: &[f64; 6]) {
        if let Some(x) = self.extra.as_mut() {
            x.joints(joints);
        }
    }

    fn command(&mut self, action: &Action, state: &CommandState) {
        tracing::info!("{}: {state:?}", crate::edge_link::action_name(action));
        if let Some(x) = self.extra.as_mut() {
            x.command(action, state);
        }
    }

    fn progress(&mut self, p: &TaskProgress) {
        if !matches!(p.state, TaskState::Running) {
            self.busy.store(0, Ordering::SeqCst);
        }
        tracing::info!(
            "task {} iteration {} ({} actions): {:?} — {}",
            p.task_id,
            p.iteration,
            p.actions,
            p.state,
            p.message
        );
        if let Err(e) = self.handle.block_on_put(&self.progress, p) {
            tracing::warn!("progress not published: {e}");
        }
        if let Some(x) = self.extra.as_mut() {
            x.progress(p);
        }
    }
}

/// Puts from synchronous observer callbacks that run inside the async task.
trait PutFromSync {
    fn block_on_put<M: pillow_protocol::envelope::Message + Sync>(
        &self,
        publisher: &TypedPublisher<M>,
        message: &M,
    ) -> Result<(), pillow_protocol::node::NodeError>;
}

impl PutFromSync for tokio::runtime::Handle {
    fn block_on_put<M: pillow_protocol::envelope::Message + Sync>(
        &self,
        publisher: &TypedPublisher<M>,
        message: &M,
    ) -> Result<(), pillow_protocol::node::NodeError> {
        tokio::task::block_in_place(|| self.block_on(publisher.put(message)))
    }
}

/// Serves tasks until the node closes. `extra` builds an additional observer per task.
pub async fn serve(
    node: Arc<Node>,
    mut link: EdgeLink,
    perception: Perception,
    mut extra: impl FnMut() -> Option<Box<dyn TaskObserver>> + Send + 'static,
) -> anyhow::Result<()> {
    let robot = link.robot.clone();
    let regions = link.hello.regions.clone();
    let queries = node.queryable::<TaskRequest>(&robot.task()).await?;
    let progress = node
        .publisher::<TaskProgress>(&robot.vision_progress(), false)
        .await?;
    let observations = node
        .publisher::<Observation>(&robot.vision_observation(), true)
        .await?;
    let running = Arc::new(AtomicU64::new(0)); // the running task's id + 1, 0 when idle
    let (tx, mut rx) = tokio::sync::mpsc::channel::<TaskRequest>(1);
    let perception = Arc::new(Mutex::new(perception));
    let busy = Arc::clone(&running);
    let runner = tokio::spawn(async move {
        let mut progress = Some(progress);
        let mut observations = Some(observations);
        while let Some(task) = rx.recv().await {
            let (Some(p), Some(o)) = (progress.take(), observations.take()) else {
                break;
            };
            let mut publisher = Publisher {
                progress: p,
                observations: o,
                task_id: task.task_id,
                handle: tokio::runtime::Handle::current(),
                extra: extra(),
                busy: Arc::clone(&busy),
            };
            match run_task(&mut link, Arc::clone(&perception), &task, &mut publisher).await {
                Ok(end) => tracing::info!("task {} ended: {:?}", task.task_id, end.state),
                Err(e) => {
                    tracing::error!("task {} failed: {e}", task.task_id);
                    let p = TaskProgress {
                        robot: link.robot.clone(),
                        task_id: task.task_id,
                        state: TaskState::Failed(e.to_string()),
                        iteration: 0,
                        actions: 0,
                        pillows: Vec::new(),
                        message: e.to_string(),
                    };
                    publisher.progress(&p);
                }
            }
            progress = Some(publisher.progress);
            observations = Some(publisher.observations);
            busy.store(0, Ordering::SeqCst);
        }
        link.release().await;
    });
    tracing::info!("serving tasks on {}", robot.task());
    loop {
        let query = match queries.recv().await {
            Ok(q) => q,
            Err(e) => {
                tracing::info!("task queries closed: {e}");
                break;
            }
        };
        let reply = match &query.request {
            Err(e) => TaskReply::Rejected {
                task_id: 0,
                reason: format!("the request does not decode as a task: {e}"),
            },
            Ok(task) => {
                let now = running.load(Ordering::SeqCst);
                if now != 0 {
                    TaskReply::Rejected {
                        task_id: task.task_id,
                        reason: format!("busy with task {}; stop it first (pillowctl stop)", now - 1),
                    }
                } else if let Err(reason) = check_task(task, &regions) {
                    TaskReply::Rejected {
                        task_id: task.task_id,
                        reason,
                    }
                } else {
                    running.store(task.task_id + 1, Ordering::SeqCst);
                    match tx.try_send((*task).clone()) {
                        Ok(()) => TaskReply::Accepted {
                            task_id: task.task_id,
                        },
                        Err(_) => {
                            running.store(0, Ordering::SeqCst);
                            TaskReply::Rejected {
                                task_id: task.task_id,
                                reason: "the placement loop is not running".into(),
                            }
                        }
                    }
                }
            }
        };
        if let Err(e) = query.reply(&reply).await {
            tracing::warn!("task reply not sent: {e}");
        }
    }
    drop(tx);
    let _ = runner.await;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use pillow_protocol::geometry::{PolygonInRobot, Tolerance};
    use pillow_protocol::operator::Strategy;

    fn regions() -> Regions {
        let rect = |x1: f64| PolygonInRobot {
            vertices_m: vec![[0.15, -0.3], [x1, -0.3], [x1, 0.3], [0.15, 0.3]],
        };
        Regions {
            pillow_height_m: 0.065,
            resolution_m: 0.01,
            accessible: vec![rect(0.55)],
            placeable: vec![rect(0.42)],
        }
    }

    fn task(goals: Vec<BedPose>) -> TaskRequest {
        TaskRequest {
            task_id: 1,
            goals,
            tolerance: Tolerance::default(),
            strategy: Strategy::Default,
            max_actions_per_pillow: 8,
            max_actions: 40,
        }
    }

    #[test]
    fn bad_tasks_are_refused_with_the_reason_and_good_ones_accepted() {
        let r = regions();
        let apart = vec![BedPose::new(0.30, -0.15, 0.0), BedPose::new(0.30, 0.15, 0.0)];
        assert_eq!(check_task(&task(apart.clone()), &r), Ok(()));
        // side by side 10 cm apart: the 13 cm wide pillows would overlap
        let close = vec![BedPose::new(0.30, -0.05, 0.0), BedPose::new(0.30, 0.05, 0.0)];
        let why = check_task(&task(close), &r).unwrap_err();
        assert!(why.contains("goals 0 and 1 overlap"), "{why}");
        let outside = vec![BedPose::new(0.30, -0.15, 0.0), BedPose::new(0.50, 0.15, 0.0)];
        let why = check_task(&task(outside), &r).unwrap_err();
        assert!(why.contains("goal 1") && why.contains("outside R_P"), "{why}");
        assert!(check_task(&task(vec![]), &r).unwrap_err().contains("no goals"));
        let nan = vec![BedPose::new(f64::NAN, 0.0, 0.0)];
        assert!(
            check_task(&task(nan), &r)
                .unwrap_err()
                .contains("not a finite pose")
        );
        let mut loose = task(apart.clone());
        loose.tolerance.position_m = 0.0;
        assert!(check_task(&loose, &r).unwrap_err().contains("tolerance"));
        let mut none = task(apart);
        none.max_actions = 0;
        assert!(check_task(&none, &r).unwrap_err().contains("at least 1"));
    }
}
