//! Training data for the detector: the twin's dataset turned into R2O images with YOLO (Darknet)
//! labels, so training sees exactly what inference sees. Writes only under the output folder.

use crate::dataset::{PillowLabel, Scene, read_scene, scene_dirs};
use crate::orientation::BoxPx;
use crate::r2o::{CameraPose, OverheadGrid, reproject};
use anyhow::Context;
use std::path::Path;

/// A pillow's ground-truth box in the overhead image: the axis-aligned box of its footprint,
/// clipped to the image, in pixel-edge coordinates (pixel i spans [i, i + 1]) like the
/// detector's boxes. None when nothing of it lies on the image.
pub fn gt_box(p: &PillowLabel, grid: &OverheadGrid) -> Option<BoxPx> {
    let (w, h) = (grid.width_px as f64, grid.height_px as f64);
    let px: Vec<[f64; 2]> = p
        .footprint_in_robot_m
        .iter()
        .map(|c| grid.pixel_from_robot(c[0], c[1]))
        .collect();
    let u0 = px.iter().map(|q| q[0]).fold(f64::MAX, f64::min).max(-0.5) + 0.5;
    let u1 = px.iter().map(|q| q[0]).fold(f64::MIN, f64::max).min(w - 0.5) + 0.5;
    let v0 = px.iter().map(|q| q[1]).fold(f64::MAX, f64::min).max(-0.5) + 0.5;
    let v1 = px.iter().map(|q| q[1]).fold(f64::MIN, f64::max).min(h - 0.5) + 0.5;
    (u1 > u0 && v1 > v0).then(|| BoxPx {
        cx: (u0 + u1) / 2.0,
        cy: (v0 + v1) / 2.0,
        w: u1 - u0,
        h: v1 - v0,
    })
}

/// One label line: class 0 (`pillow`), centre and size normalised to the image.
pub fn label_lines(scene: &Scene, grid: &OverheadGrid, min_visible: f64) -> Vec<String> {
    let (w, h) = (grid.width_px as f64, grid.height_px as f64);
    scene
        .pillows
        .iter()
        .filter(|p| p.visible_fraction >= min_visible)
        .filter_map(|p| gt_box(p, grid))
        .map(|b| format!("0 {:.6} {:.6} {:.6} {:.6}", b.cx / w, b.cy / h, b.w / w, b.h / h))
        .collect()
}

/// Writes `out/images/<seed>.png`, `out/labels/<seed>.txt` and `out/classes.txt`.
pub fn export(dataset: &Path, out: &Path, grid: &OverheadGrid, min_visible: f64) -> anyhow::Result<usize> {
    let dirs = scene_dirs(dataset)?;
    anyhow::ensure!(
        !dirs.is_empty(),
        "no scenes under {}/scenes: write some with `pillow-sim dataset`",
        dataset.display()
    );
    std::fs::create_dir_all(out.join("images"))
        .with_context(|| format!("creating {}/images", out.display()))?;
    std::fs::create_dir_all(out.join("labels"))?;
    std::fs::write(out.join("classes.txt"), "pillow\n")?;
    let bar = indicatif::ProgressBar::new(dirs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} scenes ({eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut labels = 0;
    for dir in &dirs {
        let scene = read_scene(dir)?;
        let i = &scene.intrinsics;
        let cam = CameraPose {
            fx_px: i.fx_px,
            fy_px: i.fy_px,
            cx_px: i.cx_px,
            cy_px: i.cy_px,
            width_px: i.width_px as usize,
            height_px: i.height_px as usize,
            robot_from_camera: scene.recorded_robot_from_camera,
        };
        let grid = OverheadGrid {
            bed_top_z_m: scene.bed_top_z_m,
            ..*grid
        };
        let overhead = reproject(&cam, &grid, &scene.rgb, &scene.depth, scene.depth_scale_m, 2)
            .with_context(|| format!("R2O of {}", dir.display()))?;
        let name = format!("{:08}", scene.seed);
        let path = out.join("images").join(format!("{name}.png"));
        let file = std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut enc = png::Encoder::new(
            std::io::BufWriter::new(file),
            grid.width_px as u32,
            grid.height_px as u32,
        );
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.write_header()?.write_image_data(&overhead.rgb)?;
        let lines = label_lines(&scene, &grid, min_visible);
        labels += lines.len();
        std::fs::write(
            out.join("labels").join(format!("{name}.txt")),
            lines.join("\n") + if lines.is_empty() { "" } else { "\n" },
        )?;
        bar.inc(1);
    }
    bar.finish();
    Ok(labels)
}
