//! The YOLOv4-tiny pillow detector, run by ONNX Runtime (`ort`, `load-dynamic`).
//!
//! The runtime library is found by `--ort-lib`, then `ORT_DYLIB_PATH`, then the set-up's venv
//! (`.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.*`); when none exists
//! the error names the command that installs it — `ort` itself would panic, so it is never
//! asked to look. The model's input size and output layout are read from the model: either
//! the two raw YOLO heads (strides 32 and 16, three anchors each; anchors, masks and classes
//! from the model's metadata, else the original YOLOv4-tiny ones) or the post-processed
//! `boxes` + `confidences` pair common YOLOv4 converters emit. Images are letterboxed to the
//! input size and scaled to 0..1; detections come back in the caller's image pixels after a
//! class-aware NMS. The decoding is pure and tested on constructed tensors.

use std::path::{Path, PathBuf};

/// The paper's confidence threshold.
pub const DEFAULT_CONFIDENCE: f32 = 0.6;
pub const DEFAULT_NMS_IOU: f32 = 0.45;
/// The original YOLOv4-tiny anchors (input pixels) and which ones each head uses.
pub const TINY_ANCHORS: [(f32, f32); 6] = [
    (10.0, 14.0),
    (23.0, 27.0),
    (37.0, 58.0),
    (81.0, 82.0),
    (135.0, 169.0),
    (344.0, 319.0),
];
pub const TINY_MASKS: [[usize; 3]; 2] = [[3, 4, 5], [1, 2, 3]];
pub const TINY_STRIDES: [usize; 2] = [32, 16];
/// YOLOv4's grid sensitivity (`scale_x_y`).
pub const TINY_SCALE_XY: f32 = 1.05;
/// The command that installs the runtime.
pub const INSTALL_HINT: &str = "run `bash scripts/setup.sh` (installs onnxruntime==1.31.1 into .venv), or pass --ort-lib PATH / set ORT_DYLIB_PATH";

#[derive(Debug, thiserror::Error)]
pub enum DetectorError {
    #[error("ONNX Runtime library not found (looked at: {looked}); {INSTALL_HINT}")]
    RuntimeNotFound { looked: String },
    #[error("cannot load ONNX Runtime from {path}: {reason}; {INSTALL_HINT}")]
    RuntimeLoad { path: String, reason: String },
    #[error("cannot load the model {path}: {reason}")]
    Model { path: String, reason: String },
    #[error("the model {path} is not a YOLOv4-tiny detector this host can read: {reason}")]
    Layout { path: String, reason: String },
    #[error("inference failed: {0}")]
    Run(String),
    #[error("image of {got} bytes is not a {width}×{height} RGB8 image")]
    Image { got: usize, width: usize, height: usize },
}

/// Where the ONNX Runtime library is, in the documented order of precedence.
pub fn find_runtime(explicit: Option<&Path>, repo_root: &Path) -> Result<PathBuf, DetectorError> {
    let mut looked = Vec::new();
    if let Some(p) = explicit {
        if p.is_file() {
            return Ok(p.to_path_buf());
        }
        looked.push(format!("--ort-lib {}", p.display()));
    }
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").map(PathBuf::from) {
        if p.is_file() {
            return Ok(p);
        }
        looked.push(format!("ORT_DYLIB_PATH={}", p.display()));
    }
    let lib = repo_root.join(".venv/lib");
    looked.push(format!(
        "{}/python3*/site-packages/onnxruntime/capi/",
        lib.display()
    ));
    if let Ok(entries) = std::fs::read_dir(&lib) {
        let mut found: Vec<PathBuf> = entries
            .flatten()
            .map(|e| e.path().join("site-packages/onnxruntime/capi"))
            .filter_map(|capi| std::fs::read_dir(capi).ok())
            .flat_map(|d| d.flatten().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("libonnxruntime.so"))
            })
            .collect();
        found.sort();
        if let Some(p) = found.pop() {
            return Ok(p);
        }
    }
    Err(DetectorError::RuntimeNotFound {
        looked: looked.join(", "),
    })
}

/// The process's ONNX Runtime environment (one per process).
pub struct Runtime {
    pub library: PathBuf,
    env: ort::environment::Environment,
}

impl Runtime {
    pub fn load(library: &Path) -> Result<Runtime, DetectorError> {
        let err = |reason: String| DetectorError::RuntimeLoad {
            path: library.display().to_string(),
            reason,
        };
        if !library.is_file() {
            return Err(err("no such file".into()));
        }
        let env = ort::init_from(library)
            .map_err(|e| err(e.to_string()))?
            .with_name("vision-host")
            .build()
            .map_err(|e| err(e.to_string()))?;
        Ok(Runtime {
            library: library.to_path_buf(),
            env,
        })
    }

    /// A session for `model` with `threads` intra-op threads.
    pub fn session(&self, model: &Path, threads: usize) -> Result<ort::session::Session, DetectorError> {
        let err = |reason: String| DetectorError::Model {
            path: model.display().to_string(),
            reason,
        };
        if !model.is_file() {
            return Err(err("no such file".into()));
        }
        let builder = ort::session::Session::builder(&self.env).map_err(|e| err(e.to_string()))?;
        let builder = builder
            .with_optimization_level(ort::session::builder::GraphOptimizationLevel::Level3)
            .map_err(|e| err(e.to_string()))?;
        let mut builder = builder
            .with_intra_threads(threads.max(1))
            .map_err(|e| err(e.to_string()))?;
        builder.commit_from_file(model).map_err(|e| err(e.to_string()))
    }
}

/// One detection in the caller's image pixels (centre and size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub class_id: usize,
    pub confidence: f32,
    pub cx_px: f32,
    pub cy_px: f32,
    pub w_px: f32,
    pub h_px: f32,
}

impl Detection {
    pub fn iou(&self, o: &Detection) -> f32 {
        let (ax0, ay0, ax1, ay1) = (
            self.cx_px - self.w_px / 2.0,
            self.cy_px - self.h_px / 2.0,
            self.cx_px + self.w_px / 2.0,
            self.cy_px + self.h_px / 2.0,
        );
        let (bx0, by0, bx1, by1) = (
            o.cx_px - o.w_px / 2.0,
            o.cy_px - o.h_px / 2.0,
            o.cx_px + o.w_px / 2.0,
            o.cy_px + o.h_px / 2.0,
        );
        let iw = (ax1.min(bx1) - ax0.max(bx0)).max(0.0);
        let ih = (ay1.min(by1) - ay0.max(by0)).max(0.0);
        let inter = iw * ih;
        let union = self.w_px * self.h_px + o.w_px * o.h_px - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }
}

/// How an image was fitted into the network input: `input = image * scale + pad`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Letterbox {
    pub scale: f32,
    pub pad_x: f32,
    pub pad_y: f32,
}

impl Letterbox {
    pub fn to_image(&self, d: Detection) -> Detection {
        Detection {
            cx_px: (d.cx_px - self.pad_x) / self.scale,
            cy_px: (d.cy_px - self.pad_y) / self.scale,
            w_px: d.w_px / self.scale,
            h_px: d.h_px / self.scale,
            ..d
        }
    }
}

/// Letterboxes an RGB8 image into a 1 × 3 × `in_h` × `in_w` tensor in 0..1 (grey 0.5 padding),
/// bilinear.
pub fn letterbox(
    rgb: &[u8],
    width: usize,
    height: usize,
    in_w: usize,
    in_h: usize,
) -> Result<(Vec<f32>, Letterbox), DetectorError> {
    if rgb.len() != 3 * width * height || width == 0 || height == 0 {
        return Err(DetectorError::Image {
            got: rgb.len(),
            width,
            height,
        });
    }
    let scale = (in_w as f32 / width as f32).min(in_h as f32 / height as f32);
    let (nw, nh) = (
        (width as f32 * scale).round() as usize,
        (height as f32 * scale).round() as usize,
    );
    let (px, py) = ((in_w - nw.min(in_w)) / 2, (in_h - nh.min(in_h)) / 2);
    let plane = in_w * in_h;
    let mut out = vec![0.5f32; 3 * plane];
    for y in 0..nh.min(in_h) {
        let sy = ((y as f32 + 0.5) / scale - 0.5).clamp(0.0, (height - 1) as f32);
        let (y0, fy) = (sy.floor() as usize, sy - sy.floor());
        let y1 = (y0 + 1).min(height - 1);
        for x in 0..nw.min(in_w) {
            let sx = ((x as f32 + 0.5) / scale - 0.5).clamp(0.0, (width - 1) as f32);
            let (x0, fx) = (sx.floor() as usize, sx - sx.floor());
            let x1 = (x0 + 1).min(width - 1);
            for c in 0..3 {
                let p = |xx: usize, yy: usize| rgb[3 * (yy * width + xx) + c] as f32;
                let v = (p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx) * (1.0 - fy)
                    + (p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx) * fy;
                out[c * plane + (y + py) * in_w + x + px] = v / 255.0;
            }
        }
    }
    Ok((
        out,
        Letterbox {
            scale,
            pad_x: px as f32,
            pad_y: py as f32,
        },
    ))
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Decodes one raw YOLO head `[1, 3 × (5 + classes), grid_h, grid_w]` (logits), keeping boxes
/// whose objectness × class probability reaches `threshold`. Boxes are in input pixels.
pub fn decode_head(
    head: &[f32],
    shape: &[usize],
    anchors: &[(f32, f32); 3],
    stride: f32,
    scale_xy: f32,
    threshold: f32,
) -> Vec<Detection> {
    let [_, channels, gh, gw] = match shape {
        [a, b, c, d] => [*a, *b, *c, *d],
        _ => return Vec::new(),
    };
    if channels % 3 != 0 || channels / 3 < 6 || head.len() < channels * gh * gw {
        return Vec::new();
    }
    let per = channels / 3;
    let classes = per - 5;
    let plane = gh * gw;
    let at = |ch: usize, y: usize, x: usize| head[ch * plane + y * gw + x];
    let mut out = Vec::new();
    for (a, &(aw, ah)) in anchors.iter().enumerate() {
        let base = a * per;
        for y in 0..gh {
            for x in 0..gw {
                let obj = sigmoid(at(base + 4, y, x));
                if obj < threshold {
                    continue;
                }
                let (mut best, mut best_p) = (0, 0.0f32);
                for c in 0..classes {
                    let p = sigmoid(at(base + 5 + c, y, x));
                    if p > best_p {
                        best = c;
                        best_p = p;
                    }
                }
                let confidence = obj * best_p;
                if confidence < threshold {
                    continue;
                }
                let sx = sigmoid(at(base, y, x)) * scale_xy - 0.5 * (scale_xy - 1.0);
                let sy = sigmoid(at(base + 1, y, x)) * scale_xy - 0.5 * (scale_xy - 1.0);
                out.push(Detection {
                    class_id: best,
                    confidence,
                    cx_px: (x as f32 + sx) * stride,
                    cy_px: (y as f32 + sy) * stride,
                    w_px: at(base + 2, y, x).clamp(-10.0, 10.0).exp() * aw,
                    h_px: at(base + 3, y, x).clamp(-10.0, 10.0).exp() * ah,
                });
            }
        }
    }
    out
}

/// Decodes the post-processed layout: `boxes [1, N, 1, 4]` as normalised x1, y1, x2, y2 and
/// `confidences [1, N, classes]`. Boxes come back in input pixels.
pub fn decode_boxes_confidences(
    boxes: &[f32],
    confidences: &[f32],
    n: usize,
    classes: usize,
    in_w: f32,
    in_h: f32,
    threshold: f32,
) -> Vec<Detection> {
    let mut out = Vec::new();
    if classes == 0 || boxes.len() < 4 * n || confidences.len() < classes * n {
        return out;
    }
    for i in 0..n {
        let row = &confidences[i * classes..(i + 1) * classes];
        let Some((c, &p)) = row.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
            continue;
        };
        if p < threshold {
            continue;
        }
        let b = &boxes[4 * i..4 * i + 4];
        let (x1, y1, x2, y2) = (b[0] * in_w, b[1] * in_h, b[2] * in_w, b[3] * in_h);
        out.push(Detection {
            class_id: c,
            confidence: p,
            cx_px: (x1 + x2) / 2.0,
            cy_px: (y1 + y2) / 2.0,
            w_px: (x2 - x1).abs(),
            h_px: (y2 - y1).abs(),
        });
    }
    out
}

/// Class-aware non-maximum suppression: within a class, a box overlapping a more confident one
/// by more than `iou` is dropped. Highest confidence first.
pub fn nms(mut detections: Vec<Detection>, iou: f32) -> Vec<Detection> {
    detections.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    let mut kept: Vec<Detection> = Vec::new();
    for d in detections {
        if kept.iter().all(|k| k.class_id != d.class_id || k.iou(&d) <= iou) {
            kept.push(d);
        }
    }
    kept
}

/// One raw head: its output name, stride (input pixels per cell) and three anchors.
pub type Head = (String, f32, [(f32, f32); 3]);

/// What the model's outputs look like.
#[derive(Debug, Clone, PartialEq)]
pub enum Layout {
    /// Two raw heads: output names with their stride, and each head's three anchors.
    Heads { heads: Vec<Head>, scale_xy: f32 },
    /// Post-processed `boxes` and `confidences`.
    BoxesConfidences { boxes: String, confidences: String },
}

/// A loaded YOLOv4-tiny (any input size, any class count).
pub struct Detector {
    session: ort::session::Session,
    pub input_name: String,
    pub input_w: usize,
    pub input_h: usize,
    pub classes: Vec<String>,
    pub layout: Layout,
    pub confidence: f32,
    pub nms_iou: f32,
}

fn parse_floats(s: &str) -> Option<Vec<f32>> {
    s.split([',', ' ', ';'])
        .filter(|t| !t.trim().is_empty())
        .map(|t| t.trim().parse().ok())
        .collect()
}

impl Detector {
    /// Loads `model`, reading its input size and output layout (and anchors, masks, strides and
    /// class names from its metadata when present).
    pub fn load(runtime: &Runtime, model: &Path, threads: usize) -> Result<Detector, DetectorError> {
        let session = runtime.session(model, threads)?;
        let bad = |reason: String| DetectorError::Layout {
            path: model.display().to_string(),
            reason,
        };
        let input = session
            .inputs()
            .first()
            .ok_or_else(|| bad("it has no input".into()))?;
        let shape: Vec<i64> = input
            .dtype()
            .tensor_shape()
            .map(|s| s.to_vec())
            .unwrap_or_default();
        let [_, c, h, w] = shape[..] else {
            return Err(bad(format!(
                "input {} has shape {shape:?}, expected [1, 3, H, W]",
                input.name()
            )));
        };
        if c != 3 || h <= 0 || w <= 0 {
            return Err(bad(format!(
                "input {} has shape {shape:?}, expected [1, 3, H, W] with a fixed size",
                input.name()
            )));
        }
        let (input_w, input_h) = (w as usize, h as usize);
        let (meta_anchors, meta_masks, meta_scale_xy, meta_classes) = {
            let meta = session.metadata().ok();
            let custom = |k: &str| meta.as_ref().and_then(|m| m.custom(k));
            (
                custom("anchors"),
                custom("masks"),
                custom("scale_xy"),
                custom("classes"),
            )
        };
        let outputs: Vec<(String, Vec<i64>)> = session
            .outputs()
            .iter()
            .map(|o| {
                (
                    o.name().to_owned(),
                    o.dtype().tensor_shape().map(|s| s.to_vec()).unwrap_or_default(),
                )
            })
            .collect();
        let named = |n: &str| outputs.iter().find(|(name, _)| name == n);
        let (layout, class_count) = if let (Some(b), Some(cf)) = (named("boxes"), named("confidences")) {
            let classes = cf.1.last().copied().unwrap_or(0).max(0) as usize;
            let _ = b;
            (
                Layout::BoxesConfidences {
                    boxes: "boxes".into(),
                    confidences: "confidences".into(),
                },
                classes,
            )
        } else {
            // raw heads: [1, 3 (5 + C), H / s, W / s]; the stride follows from the grid
            let anchors = meta_anchors
                .and_then(|a| parse_floats(&a))
                .filter(|v| v.len() >= 12)
                .map_or(TINY_ANCHORS.to_vec(), |v| {
                    v.chunks(2).map(|c| (c[0], c[1])).collect()
                });
            let masks: Vec<Vec<usize>> = meta_masks
                .map(|m| {
                    m.split(';')
                        .map(|g| g.split(',').filter_map(|t| t.trim().parse().ok()).collect())
                        .collect()
                })
                .unwrap_or_else(|| TINY_MASKS.iter().map(|m| m.to_vec()).collect());
            let scale_xy = meta_scale_xy
                .and_then(|s| s.trim().parse().ok())
                .unwrap_or(TINY_SCALE_XY);
            let mut heads = Vec::new();
            let mut per = 0;
            for (name, shape) in &outputs {
                let [_, ch, gh, _gw] = shape[..] else { continue };
                if ch <= 0 || gh <= 0 || ch % 3 != 0 {
                    continue;
                }
                per = (ch / 3) as usize;
                let stride = input_h as f32 / gh as f32;
                heads.push((name.clone(), stride));
            }
            heads.sort_by(|a, b| b.1.total_cmp(&a.1)); // coarse (stride 32) first, as the masks
            if heads.len() != 2 || per < 6 {
                return Err(bad(format!(
                    "outputs {outputs:?}: expected two YOLO heads [1, 3×(5+C), H/32, W/32] and [.., H/16, W/16], or `boxes` + `confidences`"
                )));
            }
            let mut out = Vec::new();
            for (k, (name, stride)) in heads.into_iter().enumerate() {
                let mask = masks.get(k).cloned().unwrap_or_default();
                let pick = |i: usize| {
                    mask.get(i)
                        .and_then(|m| anchors.get(*m))
                        .copied()
                        .unwrap_or((0.0, 0.0))
                };
                out.push((name, stride, [pick(0), pick(1), pick(2)]));
            }
            (Layout::Heads { heads: out, scale_xy }, per - 5)
        };
        let classes = meta_classes
            .map(|c| {
                c.split(',')
                    .map(|s| s.trim().to_owned())
                    .filter(|s| !s.is_empty())
                    .collect::<Vec<_>>()
            })
            .filter(|c| c.len() == class_count)
            .unwrap_or_else(|| {
                (0..class_count)
                    .map(|i| {
                        if class_count == 1 {
                            "pillow".into()
                        } else {
                            format!("class{i}")
                        }
                    })
                    .collect()
            });
        Ok(Detector {
            input_name: input.name().to_owned(),
            session,
            input_w,
            input_h,
            classes,
            layout,
            confidence: DEFAULT_CONFIDENCE,
            nms_iou: DEFAULT_NMS_IOU,
        })
    }

    /// Detects in an RGB8 image; boxes in that image's pixels, after NMS.
    pub fn detect(
        &mut self,
        rgb: &[u8],
        width: usize,
        height: usize,
    ) -> Result<Vec<Detection>, DetectorError> {
        let (tensor, lb) = letterbox(rgb, width, height, self.input_w, self.input_h)?;
        let shape = [1usize, 3, self.input_h, self.input_w];
        let input = ort::value::TensorRef::from_array_view((shape, tensor.as_slice()))
            .map_err(|e| DetectorError::Run(e.to_string()))?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => input])
            .map_err(|e| DetectorError::Run(e.to_string()))?;
        let extract = |name: &str| -> Result<(Vec<usize>, Vec<f32>), DetectorError> {
            let value = outputs
                .get(name)
                .ok_or_else(|| DetectorError::Run(format!("no output {name}")))?;
            let (shape, data) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| DetectorError::Run(e.to_string()))?;
            Ok((
                shape.iter().map(|d| (*d).max(0) as usize).collect(),
                data.to_vec(),
            ))
        };
        let mut found = Vec::new();
        match &self.layout {
            Layout::Heads { heads, scale_xy } => {
                for (name, stride, anchors) in heads {
                    let (shape, data) = extract(name)?;
                    found.extend(decode_head(
                        &data,
                        &shape,
                        anchors,
                        *stride,
                        *scale_xy,
                        self.confidence,
                    ));
                }
            }
            Layout::BoxesConfidences { boxes, confidences } => {
                let (bs, b) = extract(boxes)?;
                let (cs, c) = extract(confidences)?;
                let n = bs.get(1).copied().unwrap_or(0);
                let classes = cs.last().copied().unwrap_or(0);
                found = decode_boxes_confidences(
                    &b,
                    &c,
                    n,
                    classes,
                    self.input_w as f32,
                    self.input_h as f32,
                    self.confidence,
                );
            }
        }
        Ok(nms(found, self.nms_iou)
            .into_iter()
            .map(|d| lb.to_image(d))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn logit(p: f32) -> f32 {
        (p / (1.0 - p)).ln()
    }

    #[test]
    fn a_constructed_head_decodes_to_its_box() {
        // 13 × 13 grid, stride 32, 1 class: one confident cell at (x 4, y 7), anchor 1
        let (gh, gw, per) = (13, 13, 6);
        let mut head = vec![-10.0f32; 3 * per * gh * gw];
        let plane = gh * gw;
        let set = |head: &mut Vec<f32>, ch: usize, v: f32| head[ch * plane + 7 * gw + 4] = v;
        let base = per; // anchor 1
        set(&mut head, base, logit(0.5)); // tx → centre of the cell (with scale_xy 1.05: 0.5)
        set(&mut head, base + 1, logit(0.5));
        set(&mut head, base + 2, (2.0f32).ln()); // tw: twice the anchor
        set(&mut head, base + 3, 0.0);
        set(&mut head, base + 4, logit(0.9));
        set(&mut head, base + 5, logit(0.95));
        let anchors = [(81.0, 82.0), (135.0, 169.0), (344.0, 319.0)];
        let d = decode_head(&head, &[1, 18, 13, 13], &anchors, 32.0, 1.05, 0.6);
        assert_eq!(d.len(), 1, "{d:?}");
        let d = d[0];
        assert!((d.cx_px - 4.5 * 32.0).abs() < 1e-3 && (d.cy_px - 7.5 * 32.0).abs() < 1e-3);
        assert!((d.w_px - 270.0).abs() < 1e-2 && (d.h_px - 169.0).abs() < 1e-2);
        assert!((d.confidence - 0.9 * 0.95).abs() < 1e-4);
        // below the threshold nothing comes back
        assert!(decode_head(&head, &[1, 18, 13, 13], &anchors, 32.0, 1.05, 0.9).is_empty());
        // malformed shapes are no detections, not a panic
        assert!(decode_head(&head, &[1, 17, 13, 13], &anchors, 32.0, 1.05, 0.6).is_empty());
        assert!(decode_head(&head[..10], &[1, 18, 13, 13], &anchors, 32.0, 1.05, 0.6).is_empty());
    }

    #[test]
    fn boxes_confidences_layout_decodes() {
        let boxes = [0.1, 0.2, 0.3, 0.6, 0.5, 0.5, 0.6, 0.6];
        let conf = [0.9, 0.1, 0.3, 0.2];
        let d = decode_boxes_confidences(&boxes, &conf, 2, 2, 416.0, 416.0, 0.6);
        assert_eq!(d.len(), 1);
        assert!((d[0].cx_px - 0.2 * 416.0).abs() < 1e-3 && (d[0].h_px - 0.4 * 416.0).abs() < 1e-3);
    }

    #[test]
    fn nms_is_class_aware() {
        let a = Detection {
            class_id: 0,
            confidence: 0.9,
            cx_px: 100.0,
            cy_px: 100.0,
            w_px: 50.0,
            h_px: 50.0,
        };
        let b = Detection {
            confidence: 0.8,
            cx_px: 105.0,
            ..a
        };
        let c = Detection {
            class_id: 1,
            confidence: 0.7,
            ..b
        };
        let far = Detection {
            confidence: 0.65,
            cx_px: 300.0,
            ..a
        };
        let kept = nms(vec![b, far, a, c], 0.45);
        assert_eq!(kept, vec![a, c, far]);
    }

    #[test]
    fn letterbox_maps_back() {
        let rgb = vec![200u8; 3 * 400 * 200];
        let (t, lb) = letterbox(&rgb, 400, 200, 416, 416).unwrap();
        assert_eq!(t.len(), 3 * 416 * 416);
        assert!((lb.scale - 1.04).abs() < 1e-6 && lb.pad_x == 0.0 && lb.pad_y == 104.0);
        assert!((t[416 * 208 + 208] - 200.0 / 255.0).abs() < 1e-5);
        assert!((t[0] - 0.5).abs() < 1e-6); // padding
        let d = Detection {
            class_id: 0,
            confidence: 1.0,
            cx_px: 208.0,
            cy_px: 208.0,
            w_px: 104.0,
            h_px: 52.0,
        };
        let back = lb.to_image(d);
        assert!(
            (back.cx_px - 200.0).abs() < 1e-3
                && (back.cy_px - 100.0).abs() < 1e-3
                && (back.w_px - 100.0).abs() < 1e-3
        );
        assert!(letterbox(&rgb[..10], 400, 200, 416, 416).is_err());
    }
}
