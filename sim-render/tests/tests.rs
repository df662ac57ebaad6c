//! Integration tests of the renderer through its public API: geometry against analytic values,
//! the sensor model's statistics and dropouts, determinism, the pixel conventions the perception
//! side relies on, and degenerate input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::{Isometry3, Point3, Vector3};
use pillow_sim_render::reference_scene::{self, BED_ID, BED_TOP_Z_M, PILLOW_IDS};
use pillow_sim_render::{
    BACKGROUND_RGB, CameraModel, Fabric, Frame, Intrinsics, Lighting, Material, Mesh, Pattern, Renderer,
    SensorModel, linear_to_srgb8, render, render_ideal,
};

const BED_X_M: [f64; 2] = [0.12, 0.62];
const BED_Y_M: [f64; 2] = [-0.375, 0.375];

fn camera() -> CameraModel {
    reference_scene::shoulder_camera()
}

fn bright() -> Material {
    Material::from_srgb8([210, 210, 205])
}

fn plain_bed(material: Material) -> Mesh {
    Mesh {
        material,
        ..reference_scene::bed()
    }
}

/// Depth (camera-frame z) and robot-frame point where the ray of pixel (u, v) meets the plane
/// z = `plane_z_m`, computed independently of the renderer.
fn ray_hits_plane(camera: &CameraModel, u: f64, v: f64, plane_z_m: f64) -> Option<(f64, Point3<f64>)> {
    let k = &camera.intrinsics;
    let direction_in_camera = Vector3::new((u - k.cx_px) / k.fx_px, (v - k.cy_px) / k.fy_px, 1.0);
    let direction_in_robot = camera.robot_from_camera.rotation * direction_in_camera;
    let eye = camera.eye_in_robot();
    let s = (plane_z_m - eye.z) / direction_in_robot.z;
    // With the ray's camera z component equal to 1, the parameter s is the depth.
    (s.is_finite() && s > 0.0).then(|| (s, eye + direction_in_robot * s))
}

fn on_bed_top(point: &Point3<f64>, margin_m: f64) -> bool {
    point.x > BED_X_M[0] + margin_m
        && point.x < BED_X_M[1] - margin_m
        && point.y > BED_Y_M[0] + margin_m
        && point.y < BED_Y_M[1] - margin_m
}

fn pixels(frame: &Frame) -> impl Iterator<Item = (u32, u32, usize)> + '_ {
    (0..frame.height_px)
        .flat_map(move |v| (0..frame.width_px).map(move |u| (u, v, (v * frame.width_px + u) as usize)))
}

#[test]
fn ideal_depth_of_the_bed_plane_matches_the_analytic_depth() {
    let camera = camera();
    let frame = render_ideal(&[plain_bed(bright())], &camera, &Lighting::default());
    let (mut checked, mut worst_mm) = (0, 0.0f64);
    for (u, v, i) in pixels(&frame) {
        let Some((depth_m, point)) = ray_hits_plane(&camera, f64::from(u), f64::from(v), BED_TOP_Z_M) else {
            continue;
        };
        if !on_bed_top(&point, 0.003) {
            continue;
        }
        assert_eq!(frame.object_id[i], BED_ID, "pixel ({u}, {v})");
        let error_mm = (f64::from(frame.depth_mm[i]) - depth_m * 1000.0).abs();
        worst_mm = worst_mm.max(error_mm);
        checked += 1;
    }
    // Only the millimetre rounding separates the buffer from the analytic depth.
    assert!(worst_mm <= 0.5 + 1e-3, "worst error {worst_mm} mm");
    assert!(checked > 300_000, "{checked} pixels checked");
}

#[test]
fn noisy_depth_of_the_bed_plane_has_the_model_sigma() {
    let camera = camera();
    let sensor = SensorModel::d415();
    let frame = render(&[plain_bed(bright())], &camera, &Lighting::default(), &sensor, 11);
    let (mut near_0_8, mut sum_sq_near_mm2) = (0usize, 0.0f64);
    let (mut all, mut sum_sq_normalised) = (0usize, 0.0f64);
    for (u, v, i) in pixels(&frame) {
        let Some((depth_m, point)) = ray_hits_plane(&camera, f64::from(u), f64::from(v), BED_TOP_Z_M) else {
            continue;
        };
        if !on_bed_top(&point, 0.01) {
            continue;
        }
        assert_ne!(
            frame.depth_mm[i], 0,
            "a flat bright plane in range has no dropouts ({u}, {v})"
        );
        let error_mm = f64::from(frame.depth_mm[i]) - depth_m * 1000.0;
        if (0.78..0.82).contains(&depth_m) {
            near_0_8 += 1;
            sum_sq_near_mm2 += error_mm * error_mm;
        }
        let sigma_mm = f64::from(sensor.depth_sigma_m(depth_m as f32)) * 1000.0;
        all += 1;
        sum_sq_normalised += (error_mm / sigma_mm).powi(2);
    }
    let rms_mm = (sum_sq_near_mm2 / near_0_8 as f64).sqrt();
    let expected_mm = f64::from(sensor.depth_sigma_m(0.8)) * 1000.0;
    assert!(near_0_8 > 10_000, "{near_0_8} pixels near 0.8 m");
    assert!(
        (rms_mm / expected_mm - 1.0).abs() < 0.3,
        "RMS {rms_mm} mm vs σ {expected_mm} mm at 0.8 m"
    );
    let rms_normalised = (sum_sq_normalised / all as f64).sqrt();
    assert!(
        (rms_normalised - 1.0).abs() < 0.3,
        "RMS of error / σ(z) = {rms_normalised}"
    );
}

#[test]
fn a_box_in_front_of_the_bed_occludes_it() {
    let camera = camera();
    let lighting = Lighting::default();
    let block_id = 7;
    let half_m = Vector3::new(0.04, 0.04, 0.05);
    let centre = Point3::new(0.40, 0.0, BED_TOP_Z_M + half_m.z);
    let block = Mesh::oriented_box(
        &Isometry3::translation(centre.x, centre.y, centre.z),
        half_m,
        bright(),
        block_id,
    );
    let bed_alone = render_ideal(&[plain_bed(bright())], &camera, &lighting);
    // Draw order must not matter: the box comes first, the bed second.
    let frame = render_ideal(&[block.clone(), plain_bed(bright())], &camera, &lighting);
    let top_centre = Point3::new(centre.x, centre.y, centre.z + half_m.z);
    let [u, v] = camera.project(&top_centre).unwrap();
    let (u, v) = (u.round() as u32, v.round() as u32);
    assert_eq!(frame.object_id_at(u, v), Some(block_id));
    // The bed point hidden behind the top centre, along the same ray, is farther.
    let (bed_depth_m, _) = ray_hits_plane(&camera, f64::from(u), f64::from(v), BED_TOP_Z_M).unwrap();
    let box_depth_mm = f64::from(frame.depth_mm_at(u, v).unwrap());
    assert!(box_depth_mm < bed_depth_m * 1000.0 - 50.0);
    assert_eq!(bed_alone.object_id_at(u, v), Some(BED_ID));
    let block_pixels = frame.object_pixel_count(block_id);
    assert!(block_pixels > 5_000, "{block_pixels}");
    assert_eq!(
        frame.object_pixel_count(BED_ID) + block_pixels,
        bed_alone.object_pixel_count(BED_ID)
    );
}

#[test]
fn a_tall_thin_box_leaves_no_depth_at_its_silhouette() {
    let camera = camera();
    let lighting = Lighting::default();
    let pole = Mesh::oriented_box(
        &Isometry3::translation(0.40, -0.05, BED_TOP_Z_M + 0.15),
        Vector3::new(0.01, 0.01, 0.15),
        bright(),
        8,
    );
    let scene = [plain_bed(bright()), pole];
    let ideal = render_ideal(&scene, &camera, &lighting);
    let noisy = render(&scene, &camera, &lighting, &SensorModel::d415(), 3);
    let (width, height) = (ideal.width_px as usize, ideal.height_px as usize);
    let depth = |frame: &Frame, i: usize| i32::from(frame.depth_mm[i]);
    let mut jumps = 0;
    for i in 0..width * height {
        let (u, v) = (i % width, i / width);
        let mut neighbours = Vec::new();
        if u + 1 < width {
            neighbours.push(i + 1);
        }
        if v + 1 < height {
            neighbours.push(i + width);
        }
        for j in neighbours {
            let (a, b) = (depth(&ideal, i), depth(&ideal, j));
            if a != 0 && b != 0 && (a - b).abs() > 45 {
                assert_eq!(
                    (depth(&noisy, i), depth(&noisy, j)),
                    (0, 0),
                    "both sides of the jump at {i}/{j}"
                );
                jumps += 1;
            }
        }
        // Away from jumps, a bright in-range surface always has a reading.
        let smooth = [
            i.checked_sub(1),
            Some(i + 1),
            i.checked_sub(width),
            Some(i + width),
        ]
        .into_iter()
        .flatten()
        .filter(|&j| j < width * height && (j % width).abs_diff(u) <= 1)
        .all(|j| depth(&ideal, j) == 0 || (depth(&ideal, j) - depth(&ideal, i)).abs() < 35);
        if depth(&ideal, i) != 0 && smooth {
            assert_ne!(depth(&noisy, i), 0, "pixel ({u}, {v}) lost its reading");
        }
    }
    assert!(jumps > 200, "{jumps} silhouette pixel pairs");
}

#[test]
fn dark_surfaces_give_no_depth() {
    let camera = camera();
    let lighting = Lighting::default();
    let toy_id = 9;
    let toy = Mesh::oriented_box(
        &Isometry3::translation(0.35, 0.05, BED_TOP_Z_M + 0.03),
        Vector3::new(0.04, 0.04, 0.03),
        bright(),
        toy_id,
    );
    let scene = [plain_bed(Material::solid([0.03, 0.03, 0.03])), toy];
    let ideal = render_ideal(&scene, &camera, &lighting);
    let noisy = render(&scene, &camera, &lighting, &SensorModel::d415(), 4);
    let (mut dark_pixels, mut toy_readings) = (0, 0);
    for i in 0..noisy.pixel_count() {
        match noisy.object_id[i] {
            BED_ID => {
                assert_eq!(noisy.depth_mm[i], 0);
                assert_ne!(ideal.depth_mm[i], 0);
                dark_pixels += 1;
            }
            id if id == toy_id => toy_readings += usize::from(noisy.depth_mm[i] != 0),
            _ => {}
        }
    }
    assert!(
        dark_pixels > 100_000 && toy_readings > 1_000,
        "{dark_pixels} {toy_readings}"
    );
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let scene = reference_scene::bedroom();
    let draw = |threads: usize, seed: u64| {
        let mut frame = Frame::empty();
        Renderer::with_threads(threads).render_into(
            &scene.meshes,
            &scene.camera,
            &scene.lighting,
            &scene.sensor,
            seed,
            &mut frame,
        );
        frame
    };
    let first = draw(2, 5);
    assert_eq!(first, draw(2, 5));
    assert_eq!(first, draw(1, 5), "the thread count does not change the frame");
    assert_eq!(first, draw(3, 5));
    let other = draw(2, 6);
    assert_ne!(first.depth_mm, other.depth_mm);
    assert_ne!(first.rgb, other.rgb);
    assert_eq!(first.object_id, other.object_id, "ids are geometry, not noise");
    let ideal = render_ideal(&scene.meshes, &scene.camera, &scene.lighting);
    assert_eq!(ideal, render_ideal(&scene.meshes, &scene.camera, &scene.lighting));
}

#[test]
fn back_projecting_a_pixel_lands_on_the_true_point() {
    let camera = camera();
    let marker_id = 12;
    let marker_half_m = 0.006;
    let marker_centre = Point3::new(0.47, -0.09, BED_TOP_Z_M + marker_half_m);
    let marker = Mesh::oriented_box(
        &Isometry3::translation(marker_centre.x, marker_centre.y, marker_centre.z),
        Vector3::repeat(marker_half_m),
        bright(),
        marker_id,
    );
    let frame = render_ideal(&[plain_bed(bright()), marker], &camera, &Lighting::default());
    // Every bed pixel back-projects onto the bed top, where its ray meets it.
    let mut checked = 0;
    for v in (0..frame.height_px).step_by(7) {
        for u in (0..frame.width_px).step_by(7) {
            if frame.object_id_at(u, v) != Some(BED_ID) {
                continue;
            }
            let depth_m = f64::from(frame.depth_mm_at(u, v).unwrap()) / 1000.0;
            let point = camera.back_project(f64::from(u), f64::from(v), depth_m);
            let (_, truth) = ray_hits_plane(&camera, f64::from(u), f64::from(v), BED_TOP_Z_M).unwrap();
            if !on_bed_top(&truth, 0.002) {
                continue;
            }
            assert!((point - truth).norm() < 1e-3, "({u}, {v}): {point} vs {truth}");
            assert!((point.z - BED_TOP_Z_M).abs() < 1e-3);
            checked += 1;
        }
    }
    assert!(checked > 5_000, "{checked}");
    // A known point appears where `project` says, and back-projects onto itself.
    let top_centre = marker_centre + Vector3::z() * marker_half_m;
    let [u, v] = camera.project(&top_centre).unwrap();
    let (u_px, v_px) = (u.round() as u32, v.round() as u32);
    assert_eq!(frame.object_id_at(u_px, v_px), Some(marker_id));
    let depth_m = f64::from(frame.depth_mm_at(u_px, v_px).unwrap()) / 1000.0;
    let seen = camera.back_project(f64::from(u_px), f64::from(v_px), depth_m);
    let (_, truth) = ray_hits_plane(&camera, f64::from(u_px), f64::from(v_px), top_centre.z).unwrap();
    assert!((seen - truth).norm() < 1e-3, "{seen} vs {truth}");
    // Half a pixel from the point at this range is under a millimetre.
    assert!((seen - top_centre).norm() < 1.5e-3, "{seen} vs {top_centre}");
}

#[test]
fn triangles_crossing_the_near_plane_are_clipped_not_dropped() {
    // A 40 m floor made of two triangles, centred under a camera 0.5 m above it looking ahead
    // and down: every vertex is far outside the view, two of them behind the camera.
    let camera = CameraModel::look_at(
        Point3::new(0.0, 0.0, 0.5),
        Point3::new(1.0, 0.0, 0.2),
        Vector3::z(),
        Intrinsics {
            width_px: 320,
            height_px: 240,
            fx_px: 230.0,
            fy_px: 230.0,
            cx_px: 159.5,
            cy_px: 119.5,
        },
    )
    .unwrap();
    let floor = Mesh {
        vertices_in_robot: vec![
            [-20.0, -20.0, 0.0],
            [20.0, -20.0, 0.0],
            [20.0, 20.0, 0.0],
            [-20.0, 20.0, 0.0],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        material: bright(),
        object_id: 5,
        cull_back_faces: true,
    };
    let frame = render_ideal(&[floor], &camera, &Lighting::default());
    let (mut floor_pixels, mut sky_pixels) = (0, 0);
    for (u, v, i) in pixels(&frame) {
        match ray_hits_plane(&camera, f64::from(u), f64::from(v), 0.0) {
            Some((depth_m, point)) if point.x.abs() < 19.0 && point.y.abs() < 19.0 => {
                assert_eq!(frame.object_id[i], 5, "({u}, {v})");
                assert!(
                    (f64::from(frame.depth_mm[i]) - depth_m * 1000.0).abs() <= 0.5 + 1e-2,
                    "({u}, {v})"
                );
                floor_pixels += 1;
            }
            Some(_) => {}
            None => {
                assert_eq!(frame.object_id[i], 0);
                sky_pixels += 1;
            }
        }
    }
    assert!(
        floor_pixels > 30_000 && sky_pixels > 5_000,
        "{floor_pixels} {sky_pixels}"
    );
}

#[test]
fn a_finely_tessellated_surface_has_no_cracks() {
    // The bed top as an irregular 37 × 53 grid of triangles (open surface, wound upward).
    let (nx, ny) = (37u32, 53u32);
    let coordinate = |i: u32, n: u32, range: [f64; 2]| {
        let t = f64::from(i) / f64::from(n);
        let wobble = if i == 0 || i == n {
            0.0
        } else {
            0.3 * (f64::from(i) * 2.1).sin() / f64::from(n)
        };
        range[0] + (range[1] - range[0]) * (t + wobble)
    };
    let mut vertices_in_robot = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            let (x, y) = (coordinate(i, nx, BED_X_M), coordinate(j, ny, BED_Y_M));
            vertices_in_robot.push([x as f32, y as f32, BED_TOP_Z_M as f32]);
        }
    }
    let mut triangles = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let a = j * (nx + 1) + i;
            let (b, c, d) = (a + 1, a + nx + 2, a + nx + 1);
            // Alternate the diagonal so edges run in every direction.
            if (i + j) % 2 == 0 {
                triangles.extend([[a, b, c], [a, c, d]]);
            } else {
                triangles.extend([[a, b, d], [b, c, d]]);
            }
        }
    }
    let grid = Mesh {
        vertices_in_robot,
        triangles,
        material: bright(),
        object_id: BED_ID,
        cull_back_faces: true,
    };
    let camera = camera();
    let frame = render_ideal(&[grid], &camera, &Lighting::default());
    let mut inside = 0;
    for (u, v, i) in pixels(&frame) {
        if let Some((_, point)) = ray_hits_plane(&camera, f64::from(u), f64::from(v), BED_TOP_Z_M)
            && on_bed_top(&point, 0.003)
        {
            assert_eq!(frame.object_id[i], BED_ID, "crack at ({u}, {v})");
            inside += 1;
        }
    }
    assert!(inside > 300_000);
}

#[test]
fn patterns_follow_robot_x_y() {
    let camera = camera();
    let (white, black) = ([0.8f32; 3], [0.02f32; 3]);
    let square_m = 0.05;
    let board = Material::solid(white).with_pattern(Pattern::Checker {
        color2_rgb: black,
        square_m: square_m as f32,
        x_axis: [1.0, 0.0],
        origin_m: [BED_X_M[0] as f32, BED_Y_M[0] as f32],
    });
    let lighting = Lighting {
        direction_to_light: [0.0, 0.0, 1.0],
        ambient: 0.0,
        diffuse: 1.0,
        tint_rgb: [1.0; 3],
    };
    let frame = render_ideal(&[plain_bed(board)], &camera, &lighting);
    let mut checked = 0;
    for i in 0..10 {
        for j in 0..15 {
            let centre = Point3::new(
                BED_X_M[0] + (f64::from(i) + 0.5) * square_m,
                BED_Y_M[0] + (f64::from(j) + 0.5) * square_m,
                BED_TOP_Z_M,
            );
            let [u, v] = camera.project(&centre).unwrap();
            let Some(rgb) = frame.rgb_at(u.round() as u32, v.round() as u32) else {
                continue; // outside the image
            };
            checked += 1;
            let expected = if (i + j) % 2 == 0 { white } else { black }.map(linear_to_srgb8);
            // The top faces the light squarely: shade 1, so the output is the sRGB albedo (within
            // the encoding table's quantisation).
            let close = rgb
                .iter()
                .zip(expected)
                .all(|(&got, want)| got.abs_diff(want) <= 1);
            assert!(close, "square ({i}, {j}): {rgb:?} vs {expected:?}");
        }
    }
    assert!(checked > 100, "{checked} squares in view");
}

/// The bed's colour at robot point `(x, y)` on its top, from the nearest pixel.
fn bed_rgb_at(frame: &Frame, camera: &CameraModel, x_m: f64, y_m: f64) -> Option<[u8; 3]> {
    let [u, v] = camera.project(&Point3::new(x_m, y_m, BED_TOP_Z_M))?;
    frame.rgb_at(u.round() as u32, v.round() as u32)
}

#[test]
fn fabric_mottles_the_colour_within_its_amplitude_and_rides_with_its_frame() {
    let camera = camera();
    let lighting = Lighting {
        direction_to_light: [0.0, 0.0, 1.0],
        ambient: 0.0,
        diffuse: 1.0,
        tint_rgb: [1.0; 3],
    };
    let plain = Material::from_srgb8([120, 100, 80]);
    let fabric = |amplitude: f32, wavelength_m: f32, origin_m: [f32; 2]| Fabric {
        amplitude,
        wavelength_m,
        origin_m,
        x_axis: [0.6, 0.8],
        seed: 7,
    };
    let flat = render_ideal(&[plain_bed(plain)], &camera, &lighting);
    let at = [0.3f32, 0.0];
    let cloth = render_ideal(
        &[plain_bed(plain.with_fabric(fabric(0.5, 0.06, at)))],
        &camera,
        &lighting,
    );
    // the same cloth laid 5 cm further along +x and +y, its frame with it
    let moved = render_ideal(
        &[plain_bed(plain.with_fabric(fabric(
            0.5,
            0.06,
            [at[0] + 0.05, at[1] + 0.05],
        )))],
        &camera,
        &lighting,
    );
    let (mut ratios, mut same, mut points) = (Vec::new(), 0, 0);
    for i in 0..40 {
        for j in 0..60 {
            let (x, y) = (0.16 + 0.009 * f64::from(i), -0.3 + 0.009 * f64::from(j));
            let (Some(f), Some(c), Some(m)) = (
                bed_rgb_at(&flat, &camera, x, y),
                bed_rgb_at(&cloth, &camera, x, y),
                bed_rgb_at(&moved, &camera, x + 0.05, y + 0.05),
            ) else {
                continue;
            };
            assert_eq!(f, [120, 100, 80], "the plain bed at ({x}, {y})");
            let ratio = f64::from(c[0]) / f64::from(f[0]);
            assert!(
                (0.49..=1.51).contains(&ratio),
                "brightness × {ratio} at ({x}, {y})"
            );
            for k in 1..3 {
                let r = f64::from(c[k]) / f64::from(f[k]);
                assert!((r - ratio).abs() < 0.03, "the hue changed at ({x}, {y}): {c:?}");
            }
            ratios.push(ratio);
            points += 1;
            same += usize::from(c.iter().zip(m).all(|(a, b)| a.abs_diff(b) <= 3));
        }
    }
    assert!(points > 1500, "{points} points in view");
    let (lo, hi) = ratios
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), r| (lo.min(*r), hi.max(*r)));
    assert!(lo < 0.85 && hi > 1.15, "too little mottle: × {lo:.2} … {hi:.2}");
    assert!(
        same * 100 >= points * 97,
        "{same} of {points} points moved with the frame"
    );
    // degenerate fabrics render as the plain material
    for bad in [
        fabric(1.5, 0.06, at),
        fabric(0.5, 0.0, at),
        fabric(f32::NAN, 0.06, at),
    ] {
        let frame = render_ideal(&[plain_bed(plain.with_fabric(bad))], &camera, &lighting);
        assert_eq!(frame.rgb, flat.rgb, "{bad:?}");
    }
}

#[test]
fn surfaces_nearer_than_the_minimum_range_have_colour_but_no_depth() {
    let camera = camera();
    let eye = camera.eye_in_robot();
    let toward_bed = (Point3::new(0.40, 0.0, BED_TOP_Z_M) - eye).normalize();
    let near_centre = eye + toward_bed * 0.2;
    let near = Mesh::oriented_box(
        &Isometry3::translation(near_centre.x, near_centre.y, near_centre.z),
        Vector3::repeat(0.01),
        bright(),
        13,
    );
    let scene = [plain_bed(bright()), near];
    let noisy = render(&scene, &camera, &Lighting::default(), &SensorModel::d415(), 1);
    let ideal = render_ideal(&scene, &camera, &Lighting::default());
    let centre = (639, 359);
    assert_eq!(noisy.object_id_at(centre.0, centre.1), Some(13));
    assert_eq!(noisy.depth_mm_at(centre.0, centre.1), Some(0));
    let ideal_mm = ideal.depth_mm_at(centre.0, centre.1).unwrap();
    assert!((180..200).contains(&ideal_mm), "{ideal_mm}");
    assert_ne!(noisy.rgb_at(centre.0, centre.1), Some(BACKGROUND_RGB));
}

#[test]
fn degenerate_input_never_panics() {
    let camera = camera();
    let lighting = Lighting::default();
    let sensor = SensorModel::d415();
    // Empty scene: all background.
    let empty = render_ideal(&[], &camera, &lighting);
    assert_eq!(empty.pixel_count(), 1280 * 720);
    assert!(empty.depth_mm.iter().all(|&d| d == 0) && empty.object_id.iter().all(|&id| id == 0));
    assert!(empty.rgb.chunks(3).all(|px| px == BACKGROUND_RGB));
    // Zero-sized or otherwise invalid cameras: an empty frame.
    for intrinsics in [
        Intrinsics {
            width_px: 0,
            ..camera.intrinsics
        },
        Intrinsics {
            height_px: 0,
            ..camera.intrinsics
        },
        Intrinsics {
            fx_px: f64::NAN,
            ..camera.intrinsics
        },
        Intrinsics {
            fy_px: -1.0,
            ..camera.intrinsics
        },
    ] {
        let broken = CameraModel { intrinsics, ..camera };
        let frame = render(&[plain_bed(bright())], &broken, &lighting, &sensor, 0);
        assert_eq!(frame, Frame::empty());
    }
    // Garbage meshes next to a good one: the good one still renders.
    let nan = f32::NAN;
    let garbage = Mesh {
        vertices_in_robot: vec![
            [nan, 0.0, 0.0],
            [0.3, 0.0, 0.0],
            [0.3, 0.1, 0.0],
            [0.3, 0.1, 0.0],
            [1e30, -1e30, 1e30],
            [f32::INFINITY, 0.0, 0.0],
        ],
        triangles: vec![
            [0, 1, 2],
            [1, 2, 3],
            [1, 1, 1],
            [2, 3, 99],
            [4, 1, 2],
            [5, 4, 1],
            [u32::MAX, 0, 1],
        ],
        material: Material::solid([nan, -3.0, 1e9]),
        object_id: 66,
        cull_back_faces: false,
    };
    let weird_light = Lighting {
        direction_to_light: [0.0; 3],
        ambient: nan,
        diffuse: f32::INFINITY,
        tint_rgb: [nan; 3],
    };
    let weird_sensor = SensorModel {
        depth_rms_mm_at_0_8m: nan,
        discontinuity_mm: -1.0,
        dark_albedo_threshold: nan,
        color_noise_sigma: f32::INFINITY,
        min_range_m: nan,
        max_range_m: nan,
    };
    let scene = [garbage, plain_bed(bright()), Mesh::empty(bright(), 3)];
    let frame = render(&scene, &camera, &weird_light, &weird_sensor, 0);
    assert!(frame.object_pixel_count(BED_ID) > 300_000);
    let frame = render(&scene, &camera, &lighting, &sensor, 0);
    assert!(frame.object_pixel_count(BED_ID) > 300_000);
    // A camera inside a box sees its inside faces only when they are not culled.
    let around = |cull| Mesh {
        cull_back_faces: cull,
        ..Mesh::oriented_box(&camera.robot_from_camera, Vector3::repeat(0.5), bright(), 4)
    };
    assert_eq!(
        render_ideal(&[around(true)], &camera, &lighting).object_pixel_count(4),
        0
    );
    assert_eq!(
        render_ideal(&[around(false)], &camera, &lighting).object_pixel_count(4),
        1280 * 720
    );
}

#[test]
fn the_reference_scene_shows_every_kind_of_object() {
    let scene = reference_scene::bedroom();
    let triangles: usize = scene.meshes.iter().map(Mesh::triangle_count).sum();
    assert!((1_000..10_000).contains(&triangles), "{triangles}");
    let frame = render(&scene.meshes, &scene.camera, &scene.lighting, &scene.sensor, 1);
    for id in [
        BED_ID,
        PILLOW_IDS[0],
        PILLOW_IDS[1],
        reference_scene::TOY_ID_FIRST,
        reference_scene::ARM_ID_FIRST + 2,
    ] {
        assert!(
            frame.object_pixel_count(id) > 200,
            "object {id}: {} px",
            frame.object_pixel_count(id)
        );
    }
    let valid = frame.depth_mm.iter().filter(|&&d| d != 0).count();
    assert!(valid > frame.pixel_count() / 3, "{valid} valid depth pixels");
}
