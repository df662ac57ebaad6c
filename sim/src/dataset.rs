//! `pillow-sim dataset`: labelled renders for detector training and perception evaluation.
//!
//! Each scene is a fresh bed: 1-4 pillows (the paper's two, or varied colours and sizes with
//! `--varied`), poses anywhere on the bed, clutter, the arm somewhere above the bed, the camera
//! near its mount (jittered with `--viewpoint-jitter`, as the paper captured from various places
//! around the bed). Written per scene: robot-view RGB (PNG), aligned depth (16-bit PNG, mm), and
//! `meta.json` with intrinsics, the camera pose, and per pillow the true pose, footprint and
//! visible fraction. The format is `docs/dataset.md`. Writes only under `--out`.

use crate::camera::{CameraTwin, pose3_from_iso, scene_meshes, true_mount};
use crate::params::PhysicsParams;
use crate::scenario::{Layout, build_world};
use anyhow::Context;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use niryo_one::kinematics::Joints;
use pillow_protocol::camera::Intrinsics;
use pillow_protocol::geometry::{BedPose, PillowSize, Pose3};
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "pillow-dataset/1";

#[derive(Debug, Clone, clap::Args)]
pub struct DatasetArgs {
    /// Folder to write (created; existing scene folders are overwritten).
    #[arg(long)]
    pub out: PathBuf,
    /// Number of scenes.
    #[arg(long, default_value_t = 100)]
    pub scenes: usize,
    /// Seed of scene 0; scene i uses seed + i, so splits from disjoint seed ranges never share scenes.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Clutter level 0-3 (folds and toys); `--clutter-max` draws a level per scene up to it.
    #[arg(long, default_value_t = 1)]
    pub clutter: u8,
    #[arg(long)]
    pub clutter_max: bool,
    /// Pillows of varied colours and sizes instead of the paper's orange and green.
    #[arg(long)]
    pub varied: bool,
    /// Move the camera up to this far (m) and turn it up to 5° × this/0.05 from its mount.
    #[arg(long, default_value_t = 0.0)]
    pub viewpoint_jitter: f64,
    /// The site file.
    #[arg(long, default_value = "deploy/site.toml")]
    pub site: PathBuf,
    /// One fixed camera for every scene: its mount error drawn from this seed, as
    /// `pillow-sim serve --camera-error-seed` does, so that a calibration of the served twin
    /// applies to the whole dataset (test sets judged with the calibrated pose). Without it each
    /// scene draws its own mount error from its seed.
    #[arg(long)]
    pub camera_error_seed: Option<u64>,
    /// The arm parked out of the camera's view (as the placement loop captures), instead of
    /// somewhere above the bed.
    #[arg(long)]
    pub arm_parked: bool,
}

/// The edge controller's park pose (edge-controller `macros::PARK`): forearm up, out of view.
pub const PARK_JOINTS: Joints = Joints([0.0, 0.62, 0.85, 0.0, -0.2, 0.0]);

#[derive(Serialize)]
struct PillowLabel {
    pillow_id: u32,
    kind: String,
    color_rgb: [u8; 3],
    size: PillowSize,
    pose: BedPose,
    top_z_m: f64,
    footprint_in_robot_m: Vec<[f64; 2]>,
    visible_fraction: f64,
    visible_px: usize,
    object_id: u16,
}

#[derive(Serialize)]
struct SceneMeta {
    format: &'static str,
    seed: u64,
    clutter: u8,
    intrinsics: Intrinsics,
    depth_scale_m: f64,
    robot_from_camera: Pose3,
    robot_from_camera_matrix: [[f64; 4]; 4],
    bed_top_z_m: f64,
    joints_rad: [f64; 6],
    pillows: Vec<PillowLabel>,
}

fn varied_kind(rng: &mut ChaCha8Rng, i: usize) -> PillowKind {
    let palette: [[u8; 3]; 8] = [
        [235, 120, 30],
        [70, 170, 60],
        [200, 40, 60],
        [240, 210, 60],
        [120, 80, 180],
        [60, 150, 200],
        [235, 235, 225],
        [150, 100, 60],
    ];
    let base = palette[rng.gen_range(0..palette.len())];
    let jitter = |c: u8, rng: &mut ChaCha8Rng| (c as i32 + rng.gen_range(-20..=20)).clamp(0, 255) as u8;
    let length_m = rng.gen_range(0.16..0.26);
    PillowKind {
        name: format!("varied-{i}"),
        size: PillowSize {
            length_m,
            width_m: (length_m * rng.gen_range(0.55..0.75)).max(0.09),
            height_m: rng.gen_range(0.05..0.09),
        },
        color_rgb: [jitter(base[0], rng), jitter(base[1], rng), jitter(base[2], rng)],
    }
}

fn random_layout(rng: &mut ChaCha8Rng, site: &Site, varied: bool) -> Layout {
    let n = rng.gen_range(1..=4usize);
    let kinds: Vec<PillowKind> = (0..n)
        .map(|i| {
            if varied {
                varied_kind(rng, i)
            } else if i % 2 == 0 {
                PillowKind::paper_orange()
            } else {
                PillowKind::paper_green()
            }
        })
        .collect();
    let bed = &site.bed;
    let mut starts: Vec<BedPose> = Vec::new();
    let mut placed = Vec::new();
    for kind in &kinds {
        for _ in 0..500 {
            let (bx, by) = (
                rng.gen_range(-bed.width_m / 2.0..bed.width_m / 2.0),
                rng.gen_range(-bed.length_m / 2.0..bed.length_m / 2.0),
            );
            let (s, c) = bed.yaw_rad.sin_cos();
            let pose = BedPose::new(
                bed.centre_x_m + c * bx - s * by,
                bed.centre_y_m + s * bx + c * by,
                rng.gen_range(-FRAC_PI_2..FRAC_PI_2),
            );
            let candidate = Layout {
                starts: starts.iter().copied().chain([pose]).collect(),
                goals: starts.iter().copied().chain([pose]).collect(),
                kinds: placed.iter().cloned().chain([kind.clone()]).collect(),
            };
            let scenario = pillow_protocol::sim::Scenario {
                seed: 0,
                pillows: candidate.starts.len() as u8,
                kinds: candidate.kinds.clone(),
                clutter: 0,
                placement: pillow_protocol::sim::Placement::Explicit {
                    starts: candidate.starts.clone(),
                    goals: candidate.goals.clone(),
                },
            };
            if crate::scenario::plan(&scenario, site, &mut |_| {
                Err(crate::scenario::ScenarioError {
                    field: String::new(),
                    reason: String::new(),
                })
            })
            .is_ok()
            {
                starts.push(pose);
                placed.push(kind.clone());
                break;
            }
        }
    }
    Layout {
        goals: starts.clone(),
        starts,
        kinds: placed,
    }
}

fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> anyhow::Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(color);
    encoder.set_depth(depth);
    encoder.set_compression(png::Compression::Fast);
    let mut writer = encoder.write_header()?;
    writer
        .write_image_data(data)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Writes one scene into `dir` and returns its number of pillows.
pub fn write_scene(
    dir: &Path,
    site: &Site,
    seed: u64,
    clutter: u8,
    args: &DatasetArgs,
) -> anyhow::Result<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let layout = random_layout(&mut rng, site, args.varied);
    let world = build_world(site, PhysicsParams::default(), &layout, clutter, seed);
    // the arm: somewhere above the bed or parked, as in a real session
    let random_joints = Joints([
        rng.gen_range(-1.2..1.2),
        rng.gen_range(-0.6..0.5),
        rng.gen_range(-1.2..0.4),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.5..-0.3),
        0.0,
    ]);
    let joints = if args.arm_parked {
        PARK_JOINTS
    } else {
        random_joints
    };
    let mut mount = true_mount(
        site,
        Some(args.camera_error_seed.unwrap_or(seed)),
        0.008,
        1f64.to_radians(),
    );
    if args.viewpoint_jitter > 0.0 {
        let j = args.viewpoint_jitter;
        let shift = Vector3::new(rng.gen_range(-j..j), rng.gen_range(-j..j), rng.gen_range(-j..j));
        let turn = UnitQuaternion::from_euler_angles(
            rng.gen_range(-1.0..1.0) * 5f64.to_radians() * j / 0.05,
            rng.gen_range(-1.0..1.0) * 5f64.to_radians() * j / 0.05,
            rng.gen_range(-1.0..1.0) * 5f64.to_radians() * j / 0.05,
        );
        mount = Translation3::from(shift) * mount * turn;
    }
    let mut camera = CameraTwin::new(mount, seed);
    camera.vary_lighting(seed);
    let meshes = scene_meshes(&world, site, &joints, 1.0);
    let intrinsics = camera.wire_intrinsics();
    let frame = camera.render(&meshes).clone();
    let truth = world.truth();
    let mut pillows = Vec::new();
    for (t, kind) in truth.iter().zip(&layout.kinds) {
        let id = (t.pillow_id + 1) as u16;
        let alone: Vec<_> = meshes.iter().filter(|m| m.object_id == id).cloned().collect();
        let full = camera
            .render_ideal(&alone)
            .object_id
            .iter()
            .filter(|o| **o == id)
            .count();
        let visible = frame.object_id.iter().filter(|o| **o == id).count();
        let (s, c) = t.pose.theta_rad.sin_cos();
        let (hl, hw) = (kind.size.length_m / 2.0, kind.size.width_m / 2.0);
        let footprint = [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
            .iter()
            .map(|(a, b)| [t.pose.x_m + c * a - s * b, t.pose.y_m + s * a + c * b])
            .collect();
        pillows.push(PillowLabel {
            pillow_id: t.pillow_id,
            kind: kind.name.clone(),
            color_rgb: kind.color_rgb,
            size: kind.size,
            pose: t.pose,
            top_z_m: t.top_z_m,
            footprint_in_robot_m: footprint,
            visible_fraction: if full > 0 {
                visible as f64 / full as f64
            } else {
                0.0
            },
            visible_px: visible,
            object_id: id,
        });
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let (w, h) = (frame.width_px, frame.height_px);
    write_png(
        &dir.join("rgb.png"),
        w,
        h,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &frame.rgb,
    )?;
    let depth_be: Vec<u8> = frame.depth_mm.iter().flat_map(|d| d.to_be_bytes()).collect();
    write_png(
        &dir.join("depth.png"),
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &depth_be,
    )?;
    let m = mount.to_homogeneous();
    let mut matrix = [[0.0; 4]; 4];
    for (r, row) in matrix.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    let meta = SceneMeta {
        format: FORMAT,
        seed,
        clutter,
        intrinsics,
        depth_scale_m: 0.001,
        robot_from_camera: pose3_from_iso(&mount),
        robot_from_camera_matrix: matrix,
        bed_top_z_m: site.bed.top_z_m,
        joints_rad: joints.0,
        pillows,
    };
    let text = serde_json::to_string_pretty(&meta)?;
    std::fs::write(dir.join("meta.json"), text)
        .with_context(|| format!("writing {}/meta.json", dir.display()))?;
    Ok(layout.kinds.len())
}

pub fn write_dataset(args: &DatasetArgs) -> anyhow::Result<()> {
    if args.clutter > 3 {
        anyhow::bail!(
            "--clutter {} is out of range: use 0 (none) to 3 (heavy)",
            args.clutter
        );
    }
    let site =
        Site::load(&args.site).with_context(|| format!("loading the site file {}", args.site.display()))?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let bar = indicatif::ProgressBar::new(args.scenes as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} scenes ({eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ 0xDA7A);
    let mut pillows = 0;
    for i in 0..args.scenes {
        let seed = args.seed + i as u64;
        let clutter = if args.clutter_max {
            rng.gen_range(0..=args.clutter)
        } else {
            args.clutter
        };
        let dir = args.out.join("scenes").join(format!("{seed:08}"));
        pillows += write_scene(&dir, &site, seed, clutter, args)?;
        bar.inc(1);
    }
    bar.finish();
    let index = serde_json::json!({
        "format": FORMAT,
        "scenes": args.scenes,
        "first_seed": args.seed,
        "clutter": args.clutter,
        "clutter_max": args.clutter_max,
        "varied": args.varied,
        "viewpoint_jitter_m": args.viewpoint_jitter,
        "camera_error_seed": args.camera_error_seed,
        "arm_parked": args.arm_parked,
        "pillows": pillows,
    });
    std::fs::write(
        args.out.join("dataset.json"),
        serde_json::to_string_pretty(&index)?,
    )?;
    tracing::info!(
        "wrote {} scenes ({pillows} pillows) to {}",
        args.scenes,
        args.out.display()
    );
    Ok(())
}
