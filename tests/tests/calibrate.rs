//! `vision-host calibrate` against the twin and the edge controller, as processes: the
//! recovered camera pose is within 5 mm and 0.5° of the twin's true (perturbed) mount, and a
//! checkerboard on the bed lies on the bed top through it.

use pillow_protocol::site::Site;
use pillow_sim::camera::true_mount;
use std::process::Command;
use system_tests::{Stack, bin};

#[test]
fn calibrate_over_zenoh_recovers_the_true_mount() {
    let dir = std::env::temp_dir().join(format!("pillow-systest-calibrate-{}", std::process::id()));
    let stack = Stack::start_with("cal-1", 5, &["--checkerboard"], &dir).unwrap();
    let out = dir.join("calibration.toml");
    let vh = bin("vision-host", "vision-host").unwrap();
    let run = Command::new(vh)
        .args([
            "calibrate",
            "--robot",
            "cal-1",
            "--out",
            out.to_str().unwrap(),
            "--connect",
            &stack.zenoh_endpoint,
            "--wait-s",
            "30",
            "--checkerboard",
        ])
        .current_dir(system_tests::workspace_root())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&run.stdout).to_string() + &String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{text}\n{}", stack.logs());
    let found = vision_host::calibration::load(&out).unwrap();
    let site = Site::load(&system_tests::workspace_root().join("deploy/site.toml")).unwrap();
    let truth = true_mount(&site, Some(5), 0.008, 1f64.to_radians());
    let dt = (found.translation.vector - truth.translation.vector).norm();
    let da = found.rotation.angle_to(&truth.rotation).to_degrees();
    eprintln!("calibration over Zenoh: {dt:.4} m, {da:.3}° from the truth\n{text}");
    assert!(dt <= 0.005, "translation {dt:.4} m from the truth");
    assert!(da <= 0.5, "rotation {da:.3}° from the truth");
    // the checkerboard on the bed lies on the bed top through the new calibration
    let line = text
        .lines()
        .find(|l| l.starts_with("bed-plane check:"))
        .unwrap_or_default();
    let mean_mm: f64 = line
        .split_whitespace()
        .nth(5)
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN);
    assert!(mean_mm < 3.0, "bed-plane check: {line}");
    drop(stack);
    std::fs::remove_dir_all(&dir).ok();
}
