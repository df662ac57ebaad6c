//! The dataset reader and the YOLO export, on scenes written by the twin's own writer.

use pillow_protocol::site::Site;
use pillow_sim::dataset::{DatasetArgs, write_scene};
use vision_host::dataset::{read_scene, scene_dirs};
use vision_host::r2o::OverheadGrid;
use vision_host::yolo_export::{export, label_lines};

#[test]
fn twin_scenes_read_back_and_export_to_yolo_labels() {
    let site = Site::paper_default();
    let root = std::env::temp_dir().join(format!("vh-dataset-{}", std::process::id()));
    let args = DatasetArgs {
        out: root.clone(),
        scenes: 2,
        seed: 40,
        clutter: 1,
        clutter_max: false,
        varied: false,
        viewpoint_jitter: 0.0,
        camera_error_seed: None,
        arm_parked: false,
        site: "deploy/site.toml".into(),
    };
    for seed in [40u64, 41] {
        write_scene(
            &root.join("scenes").join(format!("{seed:08}")),
            &site,
            seed,
            1,
            &args,
        )
        .unwrap();
    }
    let dirs = scene_dirs(&root).unwrap();
    assert_eq!(dirs.len(), 2);
    let scene = read_scene(&dirs[0]).unwrap();
    assert_eq!(scene.rgb.len(), 1280 * 720 * 3);
    assert_eq!(scene.depth.len(), 1280 * 720);
    assert!(scene.depth.iter().filter(|d| **d > 0).count() > 200_000);
    assert!(!scene.pillows.is_empty());
    let corners: Vec<[f64; 2]> = site
        .bed
        .corners_in_robot()
        .iter()
        .map(|c| [c.x_m, c.y_m])
        .collect();
    let grid = OverheadGrid::covering(&corners, 0.02, 0.002, site.bed.top_z_m);
    let lines = label_lines(&scene, &grid, 0.0);
    assert_eq!(lines.len(), scene.pillows.len());
    for (line, p) in lines.iter().zip(&scene.pillows) {
        let v: Vec<f64> = line.split(' ').skip(1).map(|t| t.parse().unwrap()).collect();
        // the box centre is the pillow's centre seen from above
        let [u, vv] = grid.pixel_from_robot(p.pose.x_m, p.pose.y_m);
        assert!(
            (v[0] * grid.width_px as f64 - (u + 0.5)).abs() < 2.0,
            "{line} vs u {u}"
        );
        assert!(
            (v[1] * grid.height_px as f64 - (vv + 0.5)).abs() < 2.0,
            "{line} vs v {vv}"
        );
        assert!(v[2] > 0.0 && v[2] <= 1.0 && v[3] > 0.0 && v[3] <= 1.0);
    }
    let out = root.join("yolo");
    let n = export(&root, &out, &grid, 0.25).unwrap();
    assert!(n >= 1);
    assert!(out.join("images/00000040.png").is_file() && out.join("labels/00000041.txt").is_file());
    // a broken scene is an error naming the file
    std::fs::write(dirs[1].join("meta.json"), "{").unwrap();
    let e = read_scene(&dirs[1]).unwrap_err().to_string();
    assert!(e.contains("meta.json"), "{e}");
    std::fs::remove_dir_all(&root).ok();
}
