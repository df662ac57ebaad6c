//! The Rerun live view of a task (`--rerun spawn | connect URL | save FILE | off`). Per
//! iteration: the robot-view RGB and depth, the R2O colour and height, detections with their
//! confidences, orientation lines, estimated and goal poses with pillow ids (in 3D on the bed
//! and on the overhead image), R_A and R_P, the arm from the joint stream, and every command's
//! lifecycle as a text log. Entity paths:
//!
//! - `camera/rgb`, `camera/depth` — the frame as captured
//! - `overhead/rgb`, `overhead/height_mm`, `overhead/detections`, `overhead/orientation`
//! - `world/bed`, `world/regions/{accessible,placeable}`, `world/pillows`, `world/goals`, `world/arm`
//! - `log/commands`, `log/progress`

use crate::frames::Frame;
use crate::pipeline::Perceived;
use crate::placement::{Estimate, TaskObserver};
use pillow_protocol::edge_to_host::{CommandState, Hello};
use pillow_protocol::geometry::BedPose;
use pillow_protocol::host_to_edge::Action;
use pillow_protocol::operator::TaskProgress;
use rerun::RecordingStream;

/// Where the log goes.
#[derive(Debug, Clone, PartialEq)]
pub enum Sink {
    Off,
    Spawn,
    Connect(String),
    Save(std::path::PathBuf),
}

impl std::str::FromStr for Sink {
    type Err = String;
    fn from_str(s: &str) -> Result<Sink, String> {
        match s
            .split_once(' ')
            .or_else(|| s.split_once('='))
            .or_else(|| s.split_once(':').filter(|(k, _)| *k == "save" || *k == "connect"))
        {
            Some(("connect", url)) => Ok(Sink::Connect(url.trim().to_owned())),
            Some(("save", path)) => Ok(Sink::Save(path.trim().into())),
            _ => match s {
                "off" => Ok(Sink::Off),
                "spawn" => Ok(Sink::Spawn),
                "connect" => Ok(Sink::Connect("rerun+http://127.0.0.1:9876/proxy".into())),
                other => Err(format!(
                    "--rerun {other:?}: use off, spawn, connect[=URL] or save=FILE.rrd"
                )),
            },
        }
    }
}

/// Opens the recording (None for `off`).
pub fn open(sink: &Sink) -> anyhow::Result<Option<RecordingStream>> {
    let b = rerun::RecordingStreamBuilder::new("pillow-placement");
    Ok(match sink {
        Sink::Off => None,
        Sink::Spawn => Some(b.spawn()?),
        Sink::Connect(url) => Some(b.connect_grpc_opts(url.clone())?),
        Sink::Save(path) => Some(b.save(path)?),
    })
}

fn rect_strip(p: &BedPose, l: f64, w: f64, z: f64) -> Vec<[f32; 3]> {
    let (c, s) = (p.theta_rad.cos(), p.theta_rad.sin());
    let (a, b) = (l / 2.0, w / 2.0);
    [(a, b), (-a, b), (-a, -b), (a, -b), (a, b)]
        .iter()
        .map(|(x, y)| {
            [
                (p.x_m + c * x - s * y) as f32,
                (p.y_m + s * x + c * y) as f32,
                z as f32,
            ]
        })
        .collect()
}

/// Logs one task's view; clones share the recording.
pub struct Viewer {
    rec: RecordingStream,
    bed_top_z_m: f64,
}

impl Viewer {
    /// The static scene: bed outline and the regions from the edge's hello.
    pub fn new(rec: RecordingStream, hello: &Hello) -> Viewer {
        let z = hello.site.bed.top_z_m;
        let bed: Vec<[f32; 3]> = hello
            .site
            .bed
            .corners_in_robot()
            .iter()
            .chain(hello.site.bed.corners_in_robot().first())
            .map(|c| [c.x_m as f32, c.y_m as f32, z as f32])
            .collect();
        let strips = |polys: &[pillow_protocol::geometry::PolygonInRobot]| -> Vec<Vec<[f32; 3]>> {
            polys
                .iter()
                .map(|p| {
                    let mut v: Vec<[f32; 3]> = p
                        .vertices_m
                        .iter()
                        .map(|c| [c[0] as f32, c[1] as f32, z as f32])
                        .collect();
                    if let Some(first) = v.first().copied() {
                        v.push(first);
                    }
                    v
                })
                .collect()
        };
        let log = |r: rerun::RecordingStreamResult<()>| {
            if let Err(e) = r {
                tracing::warn!("rerun: {e}");
            }
        };
        log(rec.log_static(
            "world/bed",
            &rerun::LineStrips3D::new([bed]).with_colors([[200, 40, 40]]),
        ));
        log(rec.log_static(
            "world/regions/accessible",
            &rerun::LineStrips3D::new(strips(&hello.regions.accessible)).with_colors([[240, 200, 60]]),
        ));
        log(rec.log_static(
            "world/regions/placeable",
            &rerun::LineStrips3D::new(strips(&hello.regions.placeable)).with_colors([[60, 200, 90]]),
        ));
        Viewer { rec, bed_top_z_m: z }
    }

    fn ok(r: rerun::RecordingStreamResult<()>) {
        if let Err(e) = r {
            tracing::warn!("rerun: {e}");
        }
    }
}

impl TaskObserver for Viewer {
    fn iteration(
        &mut self,
        iteration: u32,
        frame: &Frame,
        perceived: &Perceived,
        estimates: &[Estimate],
        goals: &[BedPose],
    ) {
        let rec = &self.rec;
        rec.set_time_sequence("iteration", iteration as i64);
        let (w, h) = (frame.width_px as u32, frame.height_px as u32);
        Self::ok(rec.log("camera/rgb", &rerun::Image::from_rgb24(frame.rgb.clone(), [w, h])));
        let depth: Vec<u8> = frame.depth.iter().flat_map(|d| d.to_le_bytes()).collect();
        Self::ok(rec.log(
            "camera/depth",
            &rerun::DepthImage::from_gray16(depth, [w, h]).with_meter((1.0 / frame.depth_scale_m) as f32),
        ));
        let o = &perceived.overhead;
        let (ow, oh) = (o.grid.width_px as u32, o.grid.height_px as u32);
        Self::ok(rec.log("overhead/rgb", &rerun::Image::from_rgb24(o.rgb.clone(), [ow, oh])));
        let height: Vec<u8> = o
            .height_m
            .iter()
            .map(|v| {
                if v.is_finite() {
                    (v.max(0.0) * 1000.0).round() as u16
                } else {
                    0
                }
            })
            .flat_map(|v| v.to_le_bytes())
            .collect();
        Self::ok(rec.log(
            "overhead/height_mm",
            &rerun::DepthImage::from_gray16(height, [ow, oh]).with_meter(1000.0),
        ));
        let d: Vec<_> = perceived.seen.iter().map(|s| s.detection).collect();
        Self::ok(
            rec.log(
                "overhead/detections",
                &rerun::Boxes2D::from_centers_and_sizes(
                    d.iter().map(|d| (d.cx_px, d.cy_px)),
                    d.iter().map(|d| (d.w_px, d.h_px)),
                )
                .with_labels(d.iter().map(|d| format!("{:.2}", d.confidence))),
            ),
        );
        let lines: Vec<Vec<[f32; 2]>> = estimates
            .iter()
            .map(|e| {
                let [u, v] = o.grid.pixel_from_robot(e.pose.x_m, e.pose.y_m);
                let half = e.size.length_m / 2.0;
                let [u1, v1] = o.grid.pixel_from_robot(
                    e.pose.x_m + half * e.pose.theta_rad.cos(),
                    e.pose.y_m + half * e.pose.theta_rad.sin(),
                );
                let (du, dv) = (u1 - u, v1 - v);
                vec![
                    [(u - du) as f32, (v - dv) as f32],
                    [(u + du) as f32, (v + dv) as f32],
                ]
            })
            .collect();
        Self::ok(rec.log(
            "overhead/orientation",
            &rerun::LineStrips2D::new(lines).with_labels(estimates.iter().map(|e| format!("#{}", e.id))),
        ));
        let z = self.bed_top_z_m;
        Self::ok(
            rec.log(
                "world/pillows",
                &rerun::LineStrips3D::new(
                    estimates
                        .iter()
                        .map(|e| rect_strip(&e.pose, e.size.length_m, e.size.width_m, z + e.size.height_m)),
                )
                .with_labels(
                    estimates
                        .iter()
                        .map(|e| format!("#{} ({:.2})", e.id, e.confidence)),
                )
                .with_colors([[80, 160, 255]]),
            ),
        );
        Self::ok(
            rec.log(
                "world/goals",
                &rerun::LineStrips3D::new(goals.iter().map(|g| rect_strip(g, 0.20, 0.13, z)))
                    .with_labels((0..goals.len()).map(|i| format!("goal {i}")))
                    .with_colors([[60, 220, 90]]),
            ),
        );
    }

    fn joints(&mut self, joints: &[f64; 6]) {
        let frames = niryo_one::kinematics::forward_all(&niryo_one::kinematics::Joints(*joints));
        let pts: Vec<[f32; 3]> = std::iter::once([0.0f32, 0.0, 0.0])
            .chain(frames.iter().map(|f| {
                let t = f.translation.vector;
                [t.x as f32, t.y as f32, t.z as f32]
            }))
            .collect();
        Self::ok(self.rec.log(
            "world/arm",
            &rerun::LineStrips3D::new([pts]).with_colors([[180, 180, 190]]),
        ));
    }

    fn command(&mut self, action: &Action, state: &CommandState) {
        let what = crate::edge_link::action_name(action);
        Self::ok(
            self.rec
                .log("log/commands", &rerun::TextLog::new(format!("{what}: {state:?}"))),
        );
    }

    fn progress(&mut self, p: &TaskProgress) {
        Self::ok(self.rec.log(
            "log/progress",
            &rerun::TextLog::new(format!(
                "task {} iteration {} actions {}: {:?} — {}",
                p.task_id, p.iteration, p.actions, p.state, p.message
            )),
        ));
        if !matches!(p.state, pillow_protocol::operator::TaskState::Running) {
            let _ = self.rec.flush_blocking();
        }
    }
}
