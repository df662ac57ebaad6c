//! The detector's runtime path: ONNX Runtime found and loaded, models with YOLOv4-tiny's
//! interfaces built at test time (random weights) loaded and run, bad models refused clearly.

use std::path::{Path, PathBuf};
use std::process::Command;
use vision_host::detector::{Detector, Layout, Runtime, find_runtime};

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
