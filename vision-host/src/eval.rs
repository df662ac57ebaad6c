//! `vision-host eval`: the paper's Tables 1 and 2 on a labelled dataset (docs/eval.md has the
//! JSON schema).
//!
//! Per scene: R2O with the calibrated camera pose (or, for diagnostics only, the pose recorded
//! with the scene), detection, and for each orientation method the estimate on the
//! ground-truth box ("GT crops", Table 1's orientation part) and on the detected box (the full
//! DOE, Table 2). Ground truth boxes are the axis-aligned boxes of the true footprints (as the
//! training labels); pillows less visible than `min_visible` are neither required nor held
//! against a detection that finds them.

use crate::dataset::{read_scene, scene_dirs};
use crate::detector::Detection;
use crate::orientation::{BoxPx, Method, estimate};
use crate::pipeline::{Perception, Timings, box_of};
use crate::r2o::CameraPose;
use crate::yolo_export::gt_box;
use anyhow::Context;
use nalgebra::Isometry3;
use pillow_protocol::geometry::wrap_half_turn_rad;
use serde::Serialize;
use std::path::Path;

pub const SCHEMA: &str = "pillow-eval/1";

/// Which camera pose R2O uses.
#[derive(Debug, Clone, Copy)]
pub enum CameraSource {
    /// The calibration file's pose: what every reported figure uses.
    Calibrated(Isometry3<f64>),
    /// Each scene's recorded pose (the twin's true mount): diagnostics, varied viewpoints.
    Recorded,
}

#[derive(Debug, Clone)]
pub struct EvalOptions {
    pub min_visible: f64,
    pub match_iou: f64,
    pub methods: Vec<Method>,
    pub camera: CameraSource,
    pub limit: Option<usize>,
    pub worst: usize,
}

#[derive(Debug, Clone, Copy, Serialize, Default, PartialEq)]
pub struct Stats {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    pub p95: f64,
    pub n: usize,
}

impl Stats {
    pub fn of(values: &[f64]) -> Stats {
        if values.is_empty() {
            return Stats::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let p95 = v[((v.len() as f64 * 0.95).ceil() as usize).clamp(1, v.len()) - 1];
        Stats {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            min: v[0],
            max: v[v.len() - 1],
            p95,
            n: v.len(),
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct DetectionReport {
    pub confidence_threshold: f32,
    pub match_iou: f64,
    pub iou: Stats,
    pub bbd_cm: Stats,
    pub precision: f64,
    pub recall: f64,
    pub true_positives: usize,
    pub false_positives: usize,
    pub false_negatives: usize,
}

/// Orientation and position errors of one method on one set of boxes.
#[derive(Debug, Clone, Serialize)]
pub struct Orientation {
    pub n: usize,
    /// Estimates the method could not make (counted as wrong in the PP figures).
    pub failures: usize,
    pub pp10: f64,
    pub pp20: f64,
    pub pp30: f64,
    pub angle_error_deg: Stats,
    pub angle_rms_deg: f64,
    pub position_error_cm: Stats,
    /// |estimated − true| length and width (where the method estimates a size), cm.
    pub length_error_cm: Stats,
    pub width_error_cm: Stats,
}

#[derive(Debug, Clone, Serialize)]
pub struct MethodReport {
    pub method: &'static str,
    pub gt_crops: Orientation,
    pub doe: Orientation,
}

#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub schema: &'static str,
    pub dataset: String,
    pub scenes: usize,
    pub labelled_pillows: usize,
    pub camera: &'static str,
    pub model: String,
    pub detection: DetectionReport,
    pub methods: Vec<MethodReport>,
    pub median_ms: StageMs,
    /// The worst GT-crop estimates per method (`--worst N`).
    pub worst: Vec<WorstCase>,
}

#[derive(Debug, Clone, Serialize)]
pub struct WorstCase {
    pub method: &'static str,
    pub scene_seed: u64,
    pub pillow_id: u32,
    pub angle_error_deg: f64,
    pub position_error_cm: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct StageMs {
    pub r2o: f64,
    pub detect: f64,
    pub orient: f64,
}

pub fn method_name(m: Method) -> &'static str {
    match m {
        Method::Paper => "paper",
        Method::Default => "default",
    }
}

fn iou(a: &BoxPx, b: &BoxPx) -> f64 {
    let iw = ((a.cx + a.w / 2.0).min(b.cx + b.w / 2.0) - (a.cx - a.w / 2.0).max(b.cx - b.w / 2.0)).max(0.0);
    let ih = ((a.cy + a.h / 2.0).min(b.cy + b.h / 2.0) - (a.cy - a.h / 2.0).max(b.cy - b.h / 2.0)).max(0.0);
    let inter = iw * ih;
    let union = a.w * a.h + b.w * b.h - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Greedy one-to-one matching by IoU (highest first), pairs at or above `min_iou`.
pub fn match_boxes(dets: &[BoxPx], gts: &[BoxPx], min_iou: f64) -> Vec<(usize, usize, f64)> {
    let mut pairs: Vec<(usize, usize, f64)> = Vec::new();
    for (i, d) in dets.iter().enumerate() {
        for (j, g) in gts.iter().enumerate() {
            let v = iou(d, g);
            if v >= min_iou {
                pairs.push((i, j, v));
            }
        }
    }
    pairs.sort_by(|a, b| b.2.total_cmp(&a.2));
    let (mut used_d, mut used_g) = (vec![false; dets.len()], vec![false; gts.len()]);
    let mut out = Vec::new();
    for (i, j, v) in pairs {
        if !used_d[i] && !used_g[j] {
            used_d[i] = true;
            used_g[j] = true;
            out.push((i, j, v));
        }
    }
    out
}

#[derive(Default)]
struct Errors {
    angle_deg: Vec<f64>,
    position_cm: Vec<f64>,
    failures: usize,
    length_cm: Vec<f64>,
    width_cm: Vec<f64>,
    /// (angle error °, position error cm, scene seed, pillow id) of every estimate
    cases: Vec<(f64, f64, u64, u32)>,
}

impl Errors {
    fn summary(&self) -> Orientation {
        let n = self.angle_deg.len() + self.failures;
        let pp = |limit: f64| {
            if n == 0 {
                0.0
            } else {
                self.angle_deg.iter().filter(|a| **a < limit).count() as f64 / n as f64
            }
        };
        let rms = if self.angle_deg.is_empty() {
            0.0
        } else {
            (self.angle_deg.iter().map(|a| a * a).sum::<f64>() / self.angle_deg.len() as f64).sqrt()
        };
        Orientation {
            n,
            failures: self.failures,
            pp10: pp(10.0),
            pp20: pp(20.0),
            pp30: pp(30.0),
            angle_error_deg: Stats::of(&self.angle_deg),
            angle_rms_deg: rms,
            position_error_cm: Stats::of(&self.position_cm),
            length_error_cm: Stats::of(&self.length_cm),
            width_error_cm: Stats::of(&self.width_cm),
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the evaluation over `dataset`'s scenes.
pub fn evaluate(
    perception: &mut Perception,
    dataset: &Path,
    model: &Path,
    opts: &EvalOptions,
) -> anyhow::Result<Report> {
    let mut dirs = scene_dirs(dataset)?;
    anyhow::ensure!(
        !dirs.is_empty(),
        "no scenes under {}/scenes: write a test set with `pillow-sim dataset`",
        dataset.display()
    );
    if let Some(n) = opts.limit {
        dirs.truncate(n);
    }
    let grid = perception.grid;
    let res_cm = grid.resolution_m * 100.0;
    let bar = indicatif::ProgressBar::new(dirs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} scenes ({eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let (mut ious, mut bbds) = (Vec::new(), Vec::new());
    let (mut tp, mut fp, mut fn_) = (0usize, 0usize, 0usize);
    let mut crops: Vec<Errors> = opts.methods.iter().map(|_| Errors::default()).collect();
    let mut doe: Vec<Errors> = opts.methods.iter().map(|_| Errors::default()).collect();
    let mut labelled = 0;
    let (mut t_r2o, mut t_det, mut t_orient) = (Vec::new(), Vec::new(), Vec::new());
    for dir in &dirs {
        let scene = read_scene(dir).with_context(|| format!("reading {}", dir.display()))?;
        let i = &scene.intrinsics;
        let cam = CameraPose {
            fx_px: i.fx_px,
            fy_px: i.fy_px,
            cx_px: i.cx_px,
            cy_px: i.cy_px,
            width_px: i.width_px as usize,
            height_px: i.height_px as usize,
            robot_from_camera: match opts.camera {
                CameraSource::Calibrated(pose) => pose,
                CameraSource::Recorded => scene.recorded_robot_from_camera,
            },
        };
        let perceived = perception
            .perceive_with(&cam, &scene.rgb, &scene.depth, scene.depth_scale_m)
            .with_context(|| format!("perceiving {}", dir.display()))?;
        let Timings {
            r2o_ms,
            detect_ms,
            orient_ms,
        } = perceived.timings;
        t_r2o.push(r2o_ms);
        t_det.push(detect_ms);
        t_orient.push(orient_ms);
        let o = &perceived.overhead;
        // required pillows and ignored (barely visible) ones
        let mut required = Vec::new();
        let mut ignored = Vec::new();
        for p in &scene.pillows {
            if let Some(b) = gt_box(p, &grid) {
                if p.visible_fraction >= opts.min_visible {
                    required.push((p, b));
                } else {
                    ignored.push(b);
                }
            }
        }
        labelled += required.len();
        let dets: Vec<Detection> = perceived.seen.iter().map(|s| s.detection).collect();
        let det_boxes: Vec<BoxPx> = dets.iter().map(box_of).collect();
        let gt_boxes: Vec<BoxPx> = required.iter().map(|(_, b)| *b).collect();
        let matched = match_boxes(&det_boxes, &gt_boxes, opts.match_iou);
        tp += matched.len();
        fn_ += gt_boxes.len() - matched.len();
        for (k, d) in det_boxes.iter().enumerate() {
            if matched.iter().any(|m| m.0 == k) {
                continue;
            }
            if !ignored.iter().any(|g| iou(d, g) >= opts.match_iou) {
                fp += 1;
            }
        }
        let angle_err = |theta: f64, truth: f64| wrap_half_turn_rad(theta - truth).abs().to_degrees();
        for (mi, &method) in opts.methods.iter().enumerate() {
            for (p, b) in &required {
                match estimate(method, o, b) {
                    Ok(f) => {
                        let (a, d) = (
                            angle_err(f.theta_rad, p.pose.theta_rad),
                            100.0 * (f.x_m - p.pose.x_m).hypot(f.y_m - p.pose.y_m),
                        );
                        crops[mi].angle_deg.push(a);
                        crops[mi].position_cm.push(d);
                        crops[mi]
                            .length_cm
                            .push(100.0 * (f.length_m - p.size.length_m).abs());
                        crops[mi]
                            .width_cm
                            .push(100.0 * (f.width_m - p.size.width_m).abs());
                        crops[mi].cases.push((a, d, scene.seed, p.pillow_id));
                    }
                    Err(_) => crops[mi].failures += 1,
                }
            }
            for &(k, j, _) in &matched {
                let p = required[j].0;
                match estimate(method, o, &det_boxes[k]) {
                    Ok(f) => {
                        doe[mi].angle_deg.push(angle_err(f.theta_rad, p.pose.theta_rad));
                        doe[mi]
                            .position_cm
                            .push(100.0 * (f.x_m - p.pose.x_m).hypot(f.y_m - p.pose.y_m));
                    }
                    Err(_) => doe[mi].failures += 1,
                }
            }
        }
        for &(k, j, v) in &matched {
            ious.push(v);
            let (d, g) = (&det_boxes[k], &gt_boxes[j]);
            bbds.push((d.cx - g.cx).hypot(d.cy - g.cy) * res_cm);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(Report {
        schema: SCHEMA,
        dataset: dataset.display().to_string(),
        scenes: dirs.len(),
        labelled_pillows: labelled,
        camera: match opts.camera {
            CameraSource::Calibrated(_) => "calibrated",
            CameraSource::Recorded => "recorded",
        },
        model: model.display().to_string(),
        detection: DetectionReport {
            confidence_threshold: perception.detector.confidence,
            match_iou: opts.match_iou,
            iou: Stats::of(&ious),
            bbd_cm: Stats::of(&bbds),
            precision: tp as f64 / (tp + fp).max(1) as f64,
            recall: tp as f64 / (tp + fn_).max(1) as f64,
            true_positives: tp,
            false_positives: fp,
            false_negatives: fn_,
        },
        methods: opts
            .methods
            .iter()
            .enumerate()
            .map(|(mi, m)| MethodReport {
                method: method_name(*m),
                gt_crops: crops[mi].summary(),
                doe: doe[mi].summary(),
            })
            .collect(),
        worst: opts
            .methods
            .iter()
            .enumerate()
            .flat_map(|(mi, m)| {
                let mut c = crops[mi].cases.clone();
                c.sort_by(|a, b| b.0.total_cmp(&a.0));
                c.truncate(opts.worst);
                c.into_iter().map(move |(a, d, seed, id)| WorstCase {
                    method: method_name(*m),
                    scene_seed: seed,
                    pillow_id: id,
                    angle_error_deg: a,
                    position_error_cm: d,
                })
            })
            .collect(),
        median_ms: StageMs {
            r2o: median(&mut t_r2o),
            detect: median(&mut t_det),
            orient: median(&mut t_orient),
        },
    })
}

/// The report as the paper's tables, for the terminal.
pub fn table(r: &Report) -> String {
    let d = &r.detection;
    let mut s = format!(
        "{} scenes, {} labelled pillows, camera pose: {}\n\
         detection @ {:.2}: IoU mean {:.1}% (min {:.1}%, max {:.1}%), BBD mean {:.2} cm (min {:.2}, max {:.2}), \
         precision {:.2}%, recall {:.2}% ({} TP, {} FP, {} FN)\n",
        r.scenes,
        r.labelled_pillows,
        r.camera,
        d.confidence_threshold,
        100.0 * d.iou.mean,
        100.0 * d.iou.min,
        100.0 * d.iou.max,
        d.bbd_cm.mean,
        d.bbd_cm.min,
        d.bbd_cm.max,
        100.0 * d.precision,
        100.0 * d.recall,
        d.true_positives,
        d.false_positives,
        d.false_negatives
    );
    for m in &r.methods {
        for (what, o) in [("GT crops", &m.gt_crops), ("full DOE", &m.doe)] {
            s += &format!(
                "{:<8} {:<8}: PP@10 {:.1}%  PP@20 {:.1}%  PP@30 {:.1}%  angle RMS {:.2}° p95 {:.2}°  position mean {:.2} cm p95 {:.2} cm  size error mean {:.2}/{:.2} cm  (n {}, {} failed)\n",
                m.method,
                what,
                100.0 * o.pp10,
                100.0 * o.pp20,
                100.0 * o.pp30,
                o.angle_rms_deg,
                o.angle_error_deg.p95,
                o.position_error_cm.mean,
                o.position_error_cm.p95,
                o.length_error_cm.mean,
                o.width_error_cm.mean,
                o.n,
                o.failures
            );
        }
    }
    for w in &r.worst {
        s += &format!(
            "worst {:<8} scene {} pillow {}: {:.1}° {:.2} cm\n",
            w.method, w.scene_seed, w.pillow_id, w.angle_error_deg, w.position_error_cm
        );
    }
    s += &format!(
        "median per frame: R2O {:.2} ms, detection {:.2} ms, orientation {:.2} ms\n",
        r.median_ms.r2o, r.median_ms.detect, r.median_ms.orient
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_and_matching() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.mean, s.min, s.max, s.n), (2.5, 1.0, 4.0, 4));
        assert_eq!(s.p95, 4.0);
        let b = |cx: f64| BoxPx {
            cx,
            cy: 10.0,
            w: 10.0,
            h: 10.0,
        };
        // the closer detection wins the pillow; the other is left over
        let m = match_boxes(&[b(12.0), b(10.5)], &[b(10.0)], 0.5);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].0, 1);
        assert!(match_boxes(&[b(40.0)], &[b(10.0)], 0.5).is_empty());
    }
}
