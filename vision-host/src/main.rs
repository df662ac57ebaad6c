//! `vision-host`: the perception side as a process (see the library for what each part does).

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};
use pillow_protocol::keys::{HostId, RobotId};
use pillow_protocol::node::ZenohArgs;
use pillow_protocol::site::Site;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use vision_host::detector::{Detector, Runtime, find_runtime};
use vision_host::orientation::Method;
use vision_host::pipeline::{GRID_MARGIN_M, GRID_RESOLUTION_M, Perception, grid_for};

#[derive(Parser)]
#[command(
    name = "vision-host",
    version,
    about = "Perception for pillow placement: R2O, YOLOv4-tiny, orientation, calibration"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum OrientationArg {
    Paper,
    Default,
    Both,
}

#[derive(Args, Clone)]
struct ModelArgs {
    /// The detector (ONNX). The shipped one is models/pillow-yolov4-tiny.onnx.
    #[arg(long, default_value = "models/pillow-yolov4-tiny.onnx")]
    model: PathBuf,
    /// The ONNX Runtime library; else ORT_DYLIB_PATH; else the set-up's .venv.
    #[arg(long)]
    ort_lib: Option<PathBuf>,
    /// Detector threads (one was measured fastest on 2 vCPUs).
    #[arg(long, default_value_t = 1)]
    detector_threads: usize,
    /// Confidence threshold (the paper's 0.6).
    #[arg(long, default_value_t = vision_host::detector::DEFAULT_CONFIDENCE)]
    confidence: f32,
    /// R2O threads.
    #[arg(long, default_value_t = 2)]
    r2o_threads: usize,
    /// The site file (the overhead grid covers its bed).
    #[arg(long, default_value = "deploy/site.toml")]
    site: PathBuf,
}

#[derive(Subcommand)]
enum Command {
    /// Turn a twin dataset (docs/dataset.md) into R2O images with YOLO labels for training.
    YoloDataset {
        /// The dataset folder written by `pillow-sim dataset`.
        #[arg(long)]
        dataset: PathBuf,
        /// Where to write images/, labels/ and classes.txt.
        #[arg(long)]
        out: PathBuf,
        /// The site file (the overhead grid covers its bed).
        #[arg(long, default_value = "deploy/site.toml")]
        site: PathBuf,
        /// Overhead resolution, metres per pixel.
        #[arg(long, default_value_t = GRID_RESOLUTION_M)]
        resolution_m: f64,
        /// Margin around the bed, metres.
        #[arg(long, default_value_t = GRID_MARGIN_M)]
        margin_m: f64,
        /// Pillows less visible than this are not labelled.
        #[arg(long, default_value_t = 0.25)]
        min_visible: f64,
    },
    /// The paper's Tables 1 and 2 on a labelled dataset (JSON schema: docs/eval.md).
    Eval {
        #[arg(long)]
        dataset: PathBuf,
        /// Orientation method(s) to evaluate.
        #[arg(long, value_enum, default_value_t = OrientationArg::Both)]
        orientation: OrientationArg,
        /// Write the report here as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// The calibration file (`vision-host calibrate`) giving the camera pose.
        #[arg(long, conflicts_with = "recorded_camera")]
        calibration: Option<PathBuf>,
        /// Use each scene's recorded camera pose instead (diagnostics on varied viewpoints;
        /// reported figures use --calibration).
        #[arg(long)]
        recorded_camera: bool,
        /// Pillows less visible than this are not required (nor held against a detection):
        /// the paper's clutter leaves at least about half of each pillow visible.
        #[arg(long, default_value_t = 0.5)]
        min_visible: f64,
        /// Evaluate only the first N scenes.
        #[arg(long)]
        limit: Option<usize>,
        /// List the N worst ground-truth-crop orientation estimates per method.
        #[arg(long, default_value_t = 0)]
        worst: usize,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Calibrate the camera: the edge's point move shows the gripper's marker at N points, PnP
    /// gives robot_from_camera (needs the edge controller and the camera node, or the twin).
    Calibrate {
        #[arg(long, default_value = "niryo-1")]
        robot: String,
        /// This host's id (commands are signed with it; one owner per robot).
        #[arg(long, default_value = "vision-host")]
        host_id: String,
        /// Where to write the calibration.
        #[arg(long, default_value = "deploy/calibration.toml")]
        out: PathBuf,
        /// Largest accepted reprojection RMS, pixels.
        #[arg(long, default_value_t = 2.0)]
        max_rms_px: f64,
        #[arg(long, default_value_t = 40)]
        speed_percent: u8,
        /// How long to wait for the edge's hello, seconds.
        #[arg(long, default_value_t = 10)]
        wait_s: u64,
        /// Cross-check the bed plane with a checkerboard lying on the bed (7 × 5 squares of
        /// 3 cm unless --board-squares / --board-square-m say otherwise).
        #[arg(long)]
        checkerboard: bool,
        #[arg(long, num_args = 2, default_values_t = vec![7i32, 5])]
        board_squares: Vec<i32>,
        #[arg(long, default_value_t = 0.03)]
        board_square_m: f64,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// Serve placement tasks for one robot: claim it, then run each task submitted on
    /// pillow/<robot>/task (e.g. by `pillowctl task submit`) to its end.
    Run {
        #[arg(long, default_value = "niryo-1")]
        robot: String,
        /// This host's id (commands are signed with it; one owner per robot).
        #[arg(long, default_value = "vision-host")]
        host_id: String,
        /// The camera calibration (`vision-host calibrate`).
        #[arg(long, default_value = "deploy/calibration.toml")]
        calibration: PathBuf,
        /// How long to wait for the edge's hello, seconds.
        #[arg(long, default_value_t = 30)]
        wait_s: u64,
        /// The Rerun live view: off, spawn (start a viewer), connect[=URL] or save=FILE.rrd.
        #[arg(long, default_value = "off")]
        rerun: vision_host::viewer::Sink,
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// Detector latency (median of --runs) for each model × thread count, on an overhead image
    /// of the site's grid size.
    BenchDetector {
        /// Models to time (repeatable).
        #[arg(long = "model", required = true)]
        models: Vec<PathBuf>,
        /// Intra-op thread counts to try (repeatable).
        #[arg(long = "threads", default_values_t = vec![1usize, 2])]
        threads: Vec<usize>,
        #[arg(long, default_value_t = 100)]
        runs: usize,
        #[arg(long)]
        ort_lib: Option<PathBuf>,
        #[arg(long, default_value = "deploy/site.toml")]
        site: PathBuf,
    },
    /// Time the perception chain per stage on a dataset's frames (median ms), against the
    /// single-threaded reference R2O in the same run.
    Bench {
        #[arg(long)]
        dataset: PathBuf,
        #[arg(long, default_value_t = 50)]
        frames: usize,
        #[arg(long, value_enum, default_value_t = OrientationArg::Default)]
        orientation: OrientationArg,
        #[command(flatten)]
        model: ModelArgs,
    },
}

fn repo_root() -> PathBuf {
    std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."))
}

fn load_site(path: &Path) -> anyhow::Result<Site> {
    Site::load(path).map_err(|e| anyhow::anyhow!("loading the site file {}: {e}", path.display()))
}

fn perception(m: &ModelArgs, method: Method, pose: nalgebra::Isometry3<f64>) -> anyhow::Result<Perception> {
    let site = load_site(&m.site)?;
    let lib = find_runtime(m.ort_lib.as_deref(), &repo_root())?;
    let runtime = Box::leak(Box::new(Runtime::load(&lib)?));
    let mut detector = Detector::load(runtime, &m.model, m.detector_threads).with_context(|| {
        format!(
            "the detector {} (train one with `make train`, or pass --model)",
            m.model.display()
        )
    })?;
    anyhow::ensure!(
        m.confidence.is_finite() && (0.0..=1.0).contains(&m.confidence),
        "--confidence {} must lie in 0..1",
        m.confidence
    );
    detector.confidence = m.confidence;
    Ok(Perception {
        grid: grid_for(&site, GRID_MARGIN_M, GRID_RESOLUTION_M),
        robot_from_camera: pose,
        detector,
        method,
        r2o_threads: m.r2o_threads.max(1),
    })
}

fn methods(o: OrientationArg) -> Vec<Method> {
    match o {
        OrientationArg::Paper => vec![Method::Paper],
        OrientationArg::Default => vec![Method::Default],
        OrientationArg::Both => vec![Method::Paper, Method::Default],
    }
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        // colours only on a terminal: log files and journald get plain text
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match Cli::parse().command {
        Command::YoloDataset {
            dataset,
            out,
            site,
            resolution_m,
            margin_m,
            min_visible,
        } => {
            anyhow::ensure!(
                resolution_m.is_finite() && (0.0005..=0.05).contains(&resolution_m),
                "--resolution-m {resolution_m} is out of range: use 0.0005 to 0.05 m per pixel"
            );
            let site = load_site(&site)?;
            let grid = grid_for(&site, margin_m, resolution_m);
            let labels = vision_host::yolo_export::export(&dataset, &out, &grid, min_visible)?;
            tracing::info!(
                "wrote {labels} labels ({}×{} px images) to {}",
                grid.width_px,
                grid.height_px,
                out.display()
            );
        }
        Command::Eval {
            dataset,
            orientation,
            json,
            calibration,
            recorded_camera,
            min_visible,
            limit,
            worst,
            model,
        } => {
            use vision_host::eval::{CameraSource, EvalOptions, evaluate, table};
            let camera = match (calibration, recorded_camera) {
                (Some(path), _) => CameraSource::Calibrated(
                    vision_host::calibration::load(&path)
                        .with_context(|| "run `vision-host calibrate` to write one".to_string())?,
                ),
                (None, true) => CameraSource::Recorded,
                (None, false) => anyhow::bail!(
                    "give --calibration FILE (from `vision-host calibrate`), or --recorded-camera for diagnostics"
                ),
            };
            let pose = match camera {
                CameraSource::Calibrated(p) => p,
                CameraSource::Recorded => nalgebra::Isometry3::identity(),
            };
            let mut p = perception(&model, Method::Default, pose)?;
            let opts = EvalOptions {
                min_visible,
                match_iou: 0.5,
                methods: methods(orientation),
                camera,
                limit,
                worst,
            };
            let report = evaluate(&mut p, &dataset, &model.model, &opts)?;
            print!("{}", table(&report));
            if let Some(path) = json {
                std::fs::write(&path, serde_json::to_string_pretty(&report)?)
                    .with_context(|| format!("writing {}", path.display()))?;
                tracing::info!("wrote {}", path.display());
            }
        }
        Command::Calibrate {
            robot,
            host_id,
            out,
            max_rms_px,
            speed_percent,
            wait_s,
            checkerboard,
            board_squares,
            board_square_m,
            zenoh,
        } => {
            let robot = RobotId::new(robot)?;
            let host = HostId::new(host_id)?;
            let rt = tokio::runtime::Runtime::new()?;
            rt.block_on(async move {
                let node = Arc::new(pillow_protocol::node::open(&zenoh).await?);
                let mut link = vision_host::edge_link::EdgeLink::connect(
                    Arc::clone(&node),
                    robot,
                    host,
                    Duration::from_secs(wait_s),
                )
                .await?;
                let points = vision_host::calibrate::default_points();
                let outcome =
                    vision_host::calibrate::calibrate(&mut link, &points, max_rms_px, speed_percent).await;
                let board = if checkerboard && let Ok((c, _)) = &outcome {
                    let frame =
                        vision_host::frames::capture(&node, &link.robot, Duration::from_secs(3), 3).await?;
                    let top = link.hello.site.bed.top_z_m;
                    let inner = (board_squares[0] - 1, board_squares[1] - 1);
                    Some(vision_host::calibrate::bed_plane_check(
                        &frame,
                        &c.robot_from_camera,
                        top,
                        inner,
                        board_square_m,
                    ))
                } else {
                    None
                };
                link.release().await;
                let (c, _) = outcome?;
                vision_host::calibration::save(&out, &c)?;
                match board {
                    Some(Ok(b)) => println!(
                        "bed-plane check: {} checkerboard corners {:.1} mm (mean) / {:.1} mm (max) from the bed top, spacing off by {:.2} mm",
                        b.corners,
                        b.mean_abs_z_m * 1e3,
                        b.max_abs_z_m * 1e3,
                        b.spacing_error_m * 1e3
                    ),
                    Some(Err(e)) => println!("bed-plane check not made: {e}"),
                    None => {}
                }
                println!(
                    "calibrated from {} of {} points: RMS {:.2} px, max {:.2} px; wrote {}",
                    c.inliers,
                    c.points,
                    c.rms_px,
                    c.max_px,
                    out.display()
                );
                anyhow::Ok(())
            })?;
        }
        Command::Run {
            robot,
            host_id,
            calibration,
            wait_s,
            rerun,
            model,
            zenoh,
        } => {
            let robot = RobotId::new(robot)?;
            let host = HostId::new(host_id)?;
            let pose = vision_host::calibration::load(&calibration).with_context(|| {
                "calibrate first: `vision-host calibrate --out FILE`, then pass --calibration FILE"
                    .to_string()
            })?;
            // the orientation method is set per task from its strategy (placement::run_task)
            let perception = perception(&model, Method::Default, pose)?;
            let rt = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
            rt.block_on(async move {
                let node = Arc::new(pillow_protocol::node::open(&zenoh).await?);
                let link = vision_host::edge_link::EdgeLink::connect(
                    Arc::clone(&node),
                    robot,
                    host,
                    Duration::from_secs(wait_s),
                )
                .await?;
                tracing::info!("claimed {}; waiting for tasks", link.robot);
                let recording = vision_host::viewer::open(&rerun)?;
                let hello = link.hello.clone();
                let extra = move || {
                    recording.clone().map(|rec| {
                        Box::new(vision_host::viewer::Viewer::new(rec, &hello))
                            as Box<dyn vision_host::placement::TaskObserver>
                    })
                };
                let serving = vision_host::serve::serve(Arc::clone(&node), link, perception, extra);
                tokio::select! {
                    r = serving => r,
                    _ = tokio::signal::ctrl_c() => {
                        tracing::info!("interrupted: releasing the robot");
                        Ok(())
                    }
                }
            })?;
        }
        Command::BenchDetector {
            models,
            threads,
            runs,
            ort_lib,
            site,
        } => {
            let grid = grid_for(&load_site(&site)?, GRID_MARGIN_M, GRID_RESOLUTION_M);
            let lib = find_runtime(ort_lib.as_deref(), &repo_root())?;
            let runtime = Runtime::load(&lib)?;
            let (w, h) = (grid.width_px, grid.height_px);
            // a deterministic textured image of the overhead's size
            let rgb: Vec<u8> = (0..3 * w * h).map(|i| ((i * 7919) % 251) as u8).collect();
            for m in &models {
                for &t in &threads {
                    let mut d = Detector::load(&runtime, m, t)?;
                    for _ in 0..5 {
                        d.detect(&rgb, w, h)?;
                    }
                    let mut ms: Vec<f64> = (0..runs.max(1))
                        .map(|_| {
                            let t0 = std::time::Instant::now();
                            d.detect(&rgb, w, h).map(|_| t0.elapsed().as_secs_f64() * 1e3)
                        })
                        .collect::<Result<_, _>>()?;
                    println!(
                        "{} ({}×{} input), {t} thread(s): median {:.2} ms over {} runs (includes letterbox and decoding)",
                        m.display(),
                        d.input_w,
                        d.input_h,
                        median(&mut ms),
                        ms.len()
                    );
                }
            }
        }
        Command::Bench {
            dataset,
            frames,
            orientation,
            model,
        } => bench(&dataset, frames, orientation, &model)?,
    }
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// Per-stage timing on recorded scenes: decoding a wire frame (raw RGB + delta-varint depth,
/// what the capture query returns), R2O, detection, orientation; and the reference
/// single-threaded R2O in the same run as the baseline.
fn bench(dataset: &Path, frames: usize, orientation: OrientationArg, m: &ModelArgs) -> anyhow::Result<()> {
    use pillow_protocol::camera::{ColorEncoding, DepthEncoding, RgbdFrame};
    use std::time::Instant;
    let method = methods(orientation)[0];
    let dirs = vision_host::dataset::scene_dirs(dataset)?;
    anyhow::ensure!(!dirs.is_empty(), "no scenes under {}", dataset.display());
    let mut p = perception(m, method, nalgebra::Isometry3::identity())?;
    let (mut dec, mut r2o, mut det, mut ori, mut total, mut reference) = (
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    );
    let mut pillows = 0usize;
    for (k, dir) in dirs.iter().cycle().take(frames + 3).enumerate() {
        let s = vision_host::dataset::read_scene(dir)?;
        let i = &s.intrinsics;
        let wire = RgbdFrame {
            sequence: k as u64,
            capture_time_ns: 0,
            intrinsics: pillow_protocol::camera::Intrinsics {
                width_px: i.width_px,
                height_px: i.height_px,
                fx_px: i.fx_px,
                fy_px: i.fy_px,
                cx_px: i.cx_px,
                cy_px: i.cy_px,
            },
            depth_scale_m: s.depth_scale_m as f32,
            color_encoding: ColorEncoding::Rgb8,
            color: s.rgb.clone(),
            depth_encoding: DepthEncoding::DeltaVarint,
            depth: pillow_protocol::camera::depth_codec::compress(&s.depth),
        };
        let bytes = pillow_protocol::envelope::encode(&wire)?;
        let t = Instant::now();
        let frame = vision_host::frames::decode_frame(&bytes)?;
        let dec_ms = t.elapsed().as_secs_f64() * 1e3;
        p.robot_from_camera = s.recorded_robot_from_camera;
        let out = p.perceive(&frame)?;
        let cam = p.camera_for(&frame);
        let t = Instant::now();
        let _ = vision_host::r2o::reproject_reference(
            &cam,
            &p.grid,
            &frame.rgb,
            &frame.depth,
            frame.depth_scale_m,
        )?;
        let ref_ms = t.elapsed().as_secs_f64() * 1e3;
        if k < 3 {
            continue; // warm-up
        }
        pillows += out.seen.len();
        let tm = out.timings;
        dec.push(dec_ms);
        r2o.push(tm.r2o_ms);
        det.push(tm.detect_ms);
        ori.push(tm.orient_ms);
        total.push(dec_ms + tm.r2o_ms + tm.detect_ms + tm.orient_ms);
        reference.push(dec_ms + ref_ms + tm.detect_ms + tm.orient_ms);
    }
    let n = total.len();
    let (t_med, r_med) = (median(&mut total), median(&mut reference));
    println!(
        "{n} frames ({:.1} pillows per frame), medians: decode {:.2} ms, R2O {:.2} ms, detection {:.2} ms, orientation {:.2} ms; whole chain {:.2} ms (with the reference single-threaded R2O {:.2} ms, {:.2}×)",
        pillows as f64 / n.max(1) as f64,
        median(&mut dec),
        median(&mut r2o),
        median(&mut det),
        median(&mut ori),
        t_med,
        r_med,
        r_med / t_med.max(1e-9)
    );
    Ok(())
}
