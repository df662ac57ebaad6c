//! The detector's runtime path: ONNX Runtime found and loaded, models with YOLOv4-tiny's
//! interfaces built at test time (random weights) loaded and run, bad models refused clearly.
//! Models are generated into temporary directories and never committed.

use std::path::{Path, PathBuf};
use std::process::Command;
use vision_host::detector::{Detector, DetectorError, Layout, Runtime, find_runtime};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// One ONNX Runtime environment per process.
fn runtime() -> &'static Runtime {
    static RT: std::sync::OnceLock<Runtime> = std::sync::OnceLock::new();
    RT.get_or_init(|| {
        let lib =
            find_runtime(None, &repo()).expect("run scripts/setup.sh: the tests need ONNX Runtime in .venv");
        Runtime::load(&lib).unwrap()
    })
}

fn python() -> PathBuf {
    repo().join(".venv/bin/python")
}

fn make_model(dir: &Path, name: &str, size: usize, classes: usize, boxes: bool) -> PathBuf {
    let out = dir.join(name);
    let mut cmd = Command::new(python());
    cmd.arg(repo().join("vision-host/tests/fixtures/make_yolo_like.py"))
        .arg(&out)
        .arg(size.to_string())
        .arg(classes.to_string())
        .arg("7");
    if boxes {
        cmd.arg("--boxes");
    }
    let status = cmd.status().expect("the set-up's venv has python with onnx");
    assert!(status.success());
    out
}

#[test]
fn the_runtime_loads_and_runs_yolo_shaped_models() {
    let rt = runtime();
    let dir = std::env::temp_dir().join(format!("vh-detector-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // raw heads, 416 × 416, 3 classes (a standard full-width export has this interface)
    let model = make_model(&dir, "heads.onnx", 416, 3, false);
    let mut d = Detector::load(rt, &model, 1).unwrap();
    assert_eq!((d.input_w, d.input_h), (416, 416));
    assert_eq!(d.classes, vec!["c0", "c1", "c2"]);
    let Layout::Heads { heads, .. } = &d.layout else {
        panic!("{:?}", d.layout)
    };
    assert_eq!(heads.iter().map(|h| h.1).collect::<Vec<_>>(), vec![32.0, 16.0]);
    assert_eq!(heads[0].2, [(81.0, 82.0), (135.0, 169.0), (344.0, 319.0)]);
    let img = vec![128u8; 3 * 395 * 270];
    d.confidence = 0.0; // random weights: keep everything to exercise decoding and NMS
    let found = d.detect(&img, 395, 270).unwrap();
    assert!(!found.is_empty());
    d.confidence = 0.6;
    let _ = d.detect(&img, 395, 270).unwrap();
    // another input size and the post-processed layout
    let model = make_model(&dir, "boxes.onnx", 320, 1, true);
    let mut d = Detector::load(rt, &model, 2).unwrap();
    assert!(matches!(d.layout, Layout::BoxesConfidences { .. }));
    assert_eq!((d.input_w, d.classes.len()), (320, 1));
    d.confidence = 0.0;
    assert!(!d.detect(&img, 395, 270).unwrap().is_empty());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_models_and_missing_runtimes_are_clear_errors() {
    let rt = runtime();
    // the runtime's own test model loads but is not a detector
    let sigmoid = rt
        .library
        .parent()
        .unwrap()
        .parent()
        .unwrap()
        .join("datasets/sigmoid.onnx");
    let e = Detector::load(rt, &sigmoid, 1).err().unwrap().to_string();
    assert!(e.contains("expected [1, 3, H, W]"), "{e}");
    // a corrupt file
    let dir = std::env::temp_dir().join(format!("vh-corrupt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let corrupt = dir.join("corrupt.onnx");
    std::fs::write(&corrupt, b"this is not an onnx model").unwrap();
    let e = Detector::load(rt, &corrupt, 1).err().unwrap().to_string();
    assert!(e.contains("corrupt.onnx"), "{e}");
    let e = Detector::load(rt, &dir.join("missing.onnx"), 1)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no such file"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
    // no runtime anywhere: the error names the command that installs it
    let e = find_runtime(
        Some(Path::new("/nonexistent/libonnxruntime.so")),
        Path::new("/nonexistent-repo"),
    );
    if std::env::var_os("ORT_DYLIB_PATH").is_none() {
        let e = e.unwrap_err().to_string();
        assert!(e.contains("scripts/setup.sh"), "{e}");
    }
}

/// A temporary directory removed when dropped, so a failing test leaves no 24 MB model behind.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Scratch {
        let dir = std::env::temp_dir().join(format!("vh-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        std::fs::remove_dir_all(&self.0).ok();
    }
}

/// A standard full-width YOLOv4-tiny graph at 416 × 416 with random weights and no metadata.
fn make_full_model(dir: &Path, name: &str, classes: usize, seed: u64) -> PathBuf {
    let out = dir.join(name);
    let status = Command::new(python())
        .arg(repo().join("vision-host/tests/fixtures/make_full_yolov4_tiny.py"))
        .arg(&out)
        .arg(classes.to_string())
        .arg(seed.to_string())
        .status()
        .expect("the set-up's venv has python with onnx");
    assert!(status.success());
    out
}

/// A deterministic RGB8 test pattern.
fn pattern(width: usize, height: usize) -> Vec<u8> {
    (0..height)
        .flat_map(|y| {
            (0..width).flat_map(move |x| (0..3).map(move |c| ((7 * x + 3 * y + 80 * c) % 256) as u8))
        })
        .collect()
}

#[test]
fn a_full_width_yolov4_tiny_loads_with_the_original_anchors_and_runs() {
    let rt = runtime();
    let dir = Scratch::new("full-yolov4-tiny");
    let model = make_full_model(&dir.0, "yolov4-tiny-80.onnx", 80, 0);
    let mut d = Detector::load(rt, &model, 1).unwrap();
    assert_eq!((d.input_w, d.input_h), (416, 416));
    // no metadata: names fall back
    assert_eq!(d.classes.len(), 80);
    assert_eq!(d.classes.first().map(String::as_str), Some("class0"));
    assert_eq!(d.classes.last().map(String::as_str), Some("class79"));
    let Layout::Heads { heads, scale_xy } = &d.layout else {
        panic!("{:?}", d.layout)
    };
    assert_eq!(
        (heads[0].0.as_str(), heads[1].0.as_str()),
        ("output_0", "output_1")
    );
    assert_eq!(heads.iter().map(|h| h.1).collect::<Vec<_>>(), vec![32.0, 16.0]);
    assert_eq!(heads[0].2, [(81.0, 82.0), (135.0, 169.0), (344.0, 319.0)]);
    assert_eq!(heads[1].2, [(23.0, 27.0), (37.0, 58.0), (81.0, 82.0)]);
    assert_eq!(*scale_xy, 1.05);
    let (w, h) = (395, 270);
    let img = pattern(w, h);
    // random weights: no counts, but every box decoded (threshold 0) is a finite, valid one
    for confidence in [0.0, 0.6] {
        d.confidence = confidence;
        let found = d.detect(&img, w, h).unwrap();
        // at threshold 0 every box passes, whatever the weights: the checks below are not vacuous
        assert!(confidence > 0.0 || !found.is_empty());
        for b in &found {
            assert!(
                [b.cx_px, b.cy_px, b.w_px, b.h_px].iter().all(|v| v.is_finite())
                    && b.w_px >= 0.0
                    && b.h_px >= 0.0
                    && (confidence..=1.0).contains(&b.confidence)
                    && b.class_id < 80,
                "{b:?}"
            );
        }
    }
}

#[test]
fn corrupt_and_mismatched_models_are_errors_naming_the_file() {
    let rt = runtime();
    let dir = Scratch::new("bad-models");
    let expect_model_error = |path: &Path, what: &str| {
        let e = Detector::load(rt, path, 1).err().unwrap();
        assert!(matches!(e, DetectorError::Model { .. }), "{e:?}");
        let e = e.to_string();
        let name = path.display().to_string();
        assert!(
            e.contains("cannot load the model") && e.contains(&name),
            "{what}: {e}"
        );
        assert!(e.contains("Protobuf parsing failed"), "{what}: {e}");
    };
    // random bytes (xorshift, fixed seed)
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 56) as u8
        })
        .collect();
    let random = dir.0.join("random-bytes.onnx");
    std::fs::write(&random, &noise).unwrap();
    expect_model_error(&random, "random bytes");
    // truncated copies of a real full-width model
    let full = make_full_model(&dir.0, "full.onnx", 1, 3);
    let bytes = std::fs::read(&full).unwrap();
    for keep in [bytes.len() / 2, 4096] {
        let truncated = dir.0.join(format!("truncated-{keep}.onnx"));
        std::fs::write(&truncated, &bytes[..keep]).unwrap();
        expect_model_error(&truncated, "truncated");
    }
    // the untruncated one is a one-class detector, named by the single-class fallback
    let d = Detector::load(rt, &full, 1).unwrap();
    assert_eq!(d.classes, vec!["pillow"]);
    // valid ONNX models that take an image but are not YOLOv4-tiny detectors
    let status = Command::new(python())
        .arg(repo().join("vision-host/tests/fixtures/make_mismatched.py"))
        .arg(&dir.0)
        .status()
        .expect("the set-up's venv has python with onnx");
    assert!(status.success());
    for (name, why) in [
        ("one_head.onnx", "expected two YOLO heads"),
        ("flat.onnx", "expected two YOLO heads"),
        ("bad_channels.onnx", "expected two YOLO heads"),
        ("dynamic_input.onnx", "with a fixed size"),
    ] {
        let path = dir.0.join(name);
        let e = Detector::load(rt, &path, 1).err().unwrap();
        assert!(matches!(e, DetectorError::Layout { .. }), "{name}: {e:?}");
        let e = e.to_string();
        assert!(
            e.contains(&path.display().to_string())
                && e.contains("not a YOLOv4-tiny detector")
                && e.contains(why),
            "{name}: {e}"
        );
    }
}

fn read_png_rgb(path: &Path) -> (Vec<u8>, usize, usize) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    (buf, info.width as usize, info.height as usize)
}

/// The shipped detector (models/pillow-yolov4-tiny.onnx) on committed R2O images of held-out
/// test scenes (clutter, 2-4 pillows): every labelled pillow found with IoU ≥ 0.75 at the
/// paper's 0.6 threshold, nothing else reported.
#[test]
fn the_shipped_model_finds_the_pillows_in_the_fixture_images() {
    let model = repo().join("models/pillow-yolov4-tiny.onnx");
    let mut d = Detector::load(runtime(), &model, 1).unwrap();
    assert_eq!(d.classes, vec!["pillow".to_string()]);
    assert_eq!((d.input_w, d.input_h), (224, 160));
    assert!(matches!(&d.layout, Layout::Heads { heads, .. } if heads.len() == 2));
    let dir = repo().join("vision-host/tests/fixtures/r2o");
    let mut images: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    images.sort();
    assert_eq!(images.len(), 3);
    let mut found = 0;
    for path in images {
        let (rgb, w, h) = read_png_rgb(&path);
        let labels = std::fs::read_to_string(path.with_extension("txt")).unwrap();
        let truth: Vec<vision_host::detector::Detection> = labels
            .lines()
            .map(|l| {
                let v: Vec<f32> = l.split_whitespace().skip(1).map(|t| t.parse().unwrap()).collect();
                vision_host::detector::Detection {
                    class_id: 0,
                    confidence: 1.0,
                    cx_px: v[0] * w as f32,
                    cy_px: v[1] * h as f32,
                    w_px: v[2] * w as f32,
                    h_px: v[3] * h as f32,
                }
            })
            .collect();
        let dets = d.detect(&rgb, w, h).unwrap();
        for t in &truth {
            let best = dets.iter().map(|x| x.iou(t)).fold(0.0f32, f32::max);
            assert!(
                best >= 0.75,
                "{}: a pillow found with IoU {best:.2} only: {dets:?}",
                path.display()
            );
            found += 1;
        }
        assert_eq!(
            dets.len(),
            truth.len(),
            "{}: {dets:?} for {truth:?}",
            path.display()
        );
        assert!(dets.iter().all(|x| x.confidence >= 0.6));
    }
    assert_eq!(found, 10);
}
