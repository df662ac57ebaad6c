//! The twin on Zenoh: the D415 twin's capture queryable (and an opt-in stream), and the
//! twin-only keys `sim/reset` and `sim/truth`, plus liveliness tokens for the camera and the sim.
//!
//! The pipeline never queries `sim/*`; only benchmarks and tests do.

use crate::camera::{CameraTwin, pose3_from_iso, scene_meshes};
use crate::params::PhysicsParams;
use crate::scenario::{Layout, build_world, plan, regions_cached};
use crate::twin::Twin;
use niryo_one::regions::Regions;
use pillow_protocol::camera::{CaptureRequest, DepthEncoding, RgbdFrame};
use pillow_protocol::keys::{RobotId, Role};
use pillow_protocol::node::{Node, NodeError};
use pillow_protocol::sim::{SimReset, SimResetReply, Truth, TruthRequest};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Everything the twin's services share.
pub struct TwinServices {
    pub twin: Arc<Twin>,
    pub robot: RobotId,
    pub params: PhysicsParams,
    camera: Mutex<CameraTwin>,
    regions: Mutex<HashMap<u64, Regions>>,
    started: Instant,
    /// A checkerboard lying on the bed, drawn in every capture (`--checkerboard`).
    pub checkerboard: Option<crate::camera::Checkerboard>,
}

impl TwinServices {
    pub fn new(
        twin: Arc<Twin>,
        robot: RobotId,
        params: PhysicsParams,
        camera: CameraTwin,
    ) -> Arc<TwinServices> {
        Arc::new(Self::build(twin, robot, params, camera, None))
    }

    /// The same services with a checkerboard lying on the bed.
    pub fn with_checkerboard(
        twin: Arc<Twin>,
        robot: RobotId,
        params: PhysicsParams,
        camera: CameraTwin,
        board: crate::camera::Checkerboard,
    ) -> Arc<TwinServices> {
        Arc::new(Self::build(twin, robot, params, camera, Some(board)))
    }

    fn build(
        twin: Arc<Twin>,
        robot: RobotId,
        params: PhysicsParams,
        camera: CameraTwin,
        checkerboard: Option<crate::camera::Checkerboard>,
    ) -> TwinServices {
        TwinServices {
            twin,
            robot,
            params,
            camera: Mutex::new(camera),
            regions: Mutex::new(HashMap::new()),
            started: Instant::now(),
            checkerboard,
        }
    }

    fn camera(&self) -> std::sync::MutexGuard<'_, CameraTwin> {
        self.camera.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Renders a frame of the world as it is now (after the request arrived).
    pub fn capture(&self, depth_encoding: DepthEncoding) -> RgbdFrame {
        let mut meshes = self
            .twin
            .with(|s| scene_meshes(&s.world, &s.site, &s.arm.joints(), s.arm.gripper_opening()));
        if let Some(board) = &self.checkerboard {
            let top = self.twin.with(|s| s.site.bed.top_z_m);
            meshes.push(board.mesh(top));
        }
        let mut camera = self.camera();
        camera.render(&meshes);
        let now_ns = self.started.elapsed().as_nanos() as u64;
        camera.to_message(now_ns, depth_encoding)
    }

    /// Re-lays the bed for a scenario; the arm stays where it is.
    pub fn reset(&self, request: &SimReset) -> SimResetReply {
        let site = self.twin.with(|s| s.site.clone());
        let mut cache = self.regions.lock().unwrap_or_else(|p| p.into_inner());
        let mut regions = regions_cached(&site, &mut cache);
        let layout: Layout = match plan(&request.scenario, &site, &mut regions) {
            Ok(l) => l,
            Err(e) => {
                return SimResetReply::Invalid {
                    field: e.field,
                    reason: e.reason,
                };
            }
        };
        let world = build_world(
            &site,
            self.params,
            &layout,
            request.scenario.clutter,
            request.scenario.seed,
        );
        self.twin.with(|s| s.world = world);
        let mut camera = self.camera();
        camera.vary_lighting(request.scenario.seed);
        camera.reseed_noise(request.scenario.seed);
        drop(camera);
        SimResetReply::Ready {
            starts: layout.starts,
            goals: layout.goals,
            kinds: layout.kinds,
        }
    }

    pub fn truth(&self) -> Truth {
        let robot_from_camera = pose3_from_iso(&self.camera().model.robot_from_camera);
        self.twin.with(|s| Truth {
            sim_time_s: s.sim_time_s,
            pillows: s.world.truth(),
            robot_from_camera,
            joints_rad: s.arm.joints().0,
        })
    }
}

/// Serves the twin's keys on `node` until the node closes. `stream_hz` > 0 also publishes
/// frames on `camera/rgbd` at that rate.
pub async fn serve(node: Node, services: Arc<TwinServices>, stream_hz: f64) -> Result<(), NodeError> {
    let robot = services.robot.clone();
    let _camera_alive = node.liveliness_token(&robot.alive(Role::Camera)).await?;
    let _sim_alive = node.liveliness_token(&robot.alive(Role::Sim)).await?;
    let capture = node.queryable::<CaptureRequest>(&robot.camera_capture()).await?;
    let reset = node.queryable::<SimReset>(&robot.sim_reset()).await?;
    let truth = node.queryable::<TruthRequest>(&robot.sim_truth()).await?;

    let s = Arc::clone(&services);
    let capture_task = tokio::spawn(async move {
        while let Ok(q) = capture.recv().await {
            let encoding = match &q.request {
                Ok(r) => r.depth_encoding,
                Err(e) => {
                    tracing::warn!("malformed capture request ignored: {e}");
                    continue;
                }
            };
            let s = Arc::clone(&s);
            let frame = tokio::task::spawn_blocking(move || s.capture(encoding)).await;
            match frame {
                Ok(f) => {
                    if let Err(e) = q.reply(&f).await {
                        tracing::warn!("capture reply failed: {e}");
                    }
                }
                Err(e) => tracing::error!("render task failed: {e}"),
            }
        }
    });
    let s = Arc::clone(&services);
    let reset_task = tokio::spawn(async move {
        while let Ok(q) = reset.recv().await {
            let reply = match &q.request {
                Ok(r) => {
                    let (s, r) = (Arc::clone(&s), r.clone());
                    match tokio::task::spawn_blocking(move || s.reset(&r)).await {
                        Ok(reply) => reply,
                        Err(e) => SimResetReply::Invalid {
                            field: "scenario".into(),
                            reason: format!("reset failed: {e}"),
                        },
                    }
                }
                Err(e) => SimResetReply::Invalid {
                    field: "message".into(),
                    reason: e.to_string(),
                },
            };
            if let SimResetReply::Invalid { field, reason } = &reply {
                tracing::warn!("invalid scenario: {field}: {reason}");
            }
            if let Err(e) = q.reply(&reply).await {
                tracing::warn!("reset reply failed: {e}");
            }
        }
    });
    let s = Arc::clone(&services);
    let truth_task = tokio::spawn(async move {
        while let Ok(q) = truth.recv().await {
            if q.request.is_err() {
                continue;
            }
            if let Err(e) = q.reply(&s.truth()).await {
                tracing::warn!("truth reply failed: {e}");
            }
        }
    });
    if stream_hz > 0.0 {
        let publisher = node.publisher::<RgbdFrame>(&robot.camera_rgbd(), true).await?;
        let period = Duration::from_secs_f64(1.0 / stream_hz);
        let s = Arc::clone(&services);
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(period);
            loop {
                tick.tick().await;
                let s2 = Arc::clone(&s);
                let Ok(frame) =
                    tokio::task::spawn_blocking(move || s2.capture(DepthEncoding::DeltaVarint)).await
                else {
                    continue;
                };
                if let Err(e) = publisher.put(&frame).await {
                    tracing::debug!("frame dropped: {e}");
                }
            }
        });
    }
    let _ = tokio::join!(capture_task, reset_task, truth_task);
    Ok(())
}
