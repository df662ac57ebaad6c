//! The twin's camera and sim services: over Zenoh, against analytic depth and rendered masks,
//! and deterministic for a seed.

use nalgebra::{Point3, Vector3};
use niryo_one::kinematics::Joints;
use pillow_protocol::camera::{CaptureRequest, ColorEncoding, DepthEncoding, RgbdFrame, RgbdFrameView};
use pillow_protocol::node::{ZenohArgs, open};
use pillow_protocol::sim::{Placement, Scenario, SimReset, SimResetReply, Truth, TruthRequest};
use pillow_protocol::site::Site;
use pillow_protocol::{RobotId, decode, encode};
use pillow_sim::arm::{Arm, ArmConfig, Origin};
use pillow_sim::camera::{CameraTwin, scene_meshes, true_mount};
use pillow_sim::node::{TwinServices, serve};
use pillow_sim::params::PhysicsParams;
use pillow_sim::twin::{Twin, TwinState};
use pillow_sim::world::World;
use std::sync::Arc;
use std::time::Duration;
use tokio::time::timeout;

fn services(seed: u64) -> Arc<TwinServices> {
    let site = Site::paper_default();
    let params = PhysicsParams::default();
    let twin = Twin::new(
        TwinState::new(
            Arm::ready(ArmConfig::default(), Joints::RESTING),
            World::new(&site, params),
            site.clone(),
        ),
        false,
    );
    let camera = CameraTwin::new(true_mount(&site, Some(seed), 0.008, 1f64.to_radians()), 3);
    TwinServices::new(twin, RobotId::new("twin-test").unwrap(), params, camera)
}

fn paper(seed: u64, pillows: u8, clutter: u8) -> SimReset {
    SimReset {
        scenario: Scenario {
            seed,
            pillows,
            kinds: vec![],
            clutter,
            placement: Placement::PaperProtocol,
        },
    }
}

#[test]
fn reset_places_pillows_where_it_says() {
    let s = services(1);
    let SimResetReply::Ready { starts, goals, kinds } = s.reset(&paper(3, 2, 0)) else {
        panic!("reset refused")
    };
    assert_eq!((starts.len(), goals.len(), kinds.len()), (2, 2, 2));
    let truth = s.truth();
    for (t, start) in truth.pillows.iter().zip(&starts) {
        assert!(t.pose.distance_m(start) < 0.004, "{:?} vs {start:?}", t.pose);
        assert!(t.pose.angle_error_rad(start) < 1f64.to_radians());
    }
    let bad = s.reset(&paper(3, 9, 0));
    assert!(
        matches!(bad, SimResetReply::Invalid { ref field, .. } if field == "pillows"),
        "{bad:?}"
    );
}

#[test]
fn flat_bed_depth_matches_the_analytic_depth_within_the_noise_model() {
    let site = Site::paper_default();
    let world = World::new(&site, PhysicsParams::default());
    let mut camera = CameraTwin::new(true_mount(&site, Some(1), 0.008, 1f64.to_radians()), 5);
    let meshes = scene_meshes(&world, &site, &Joints::RESTING, 1.0);
    let ideal = camera.render_ideal(&meshes);
    let noisy = camera.render(&meshes).clone();
    let model = camera.model;
    let sigma_at_08 = camera.sensor.depth_rms_mm_at_0_8m as f64;
    let (w, h) = (ideal.width_px as usize, ideal.height_px as usize);
    let (mut sq, mut expected_sq, mut n) = (0.0, 0.0, 0usize);
    let cam_origin = model.robot_from_camera.translation.vector;
    for v in (0..h).step_by(7) {
        for u in (0..w).step_by(7) {
            let i = v * w + u;
            let (d_ideal, d_noisy) = (ideal.depth_mm[i], noisy.depth_mm[i]);
            if d_ideal == 0 || d_noisy == 0 || ideal.object_id[i] != 0 {
                continue;
            }
            // analytic: the ray through (u, v) meets the plane z = bed top
            let ray_cam = Vector3::new(
                (u as f64 - model.intrinsics.cx_px) / model.intrinsics.fx_px,
                (v as f64 - model.intrinsics.cy_px) / model.intrinsics.fy_px,
                1.0,
            );
            let ray = model.robot_from_camera.rotation * ray_cam;
            let t = (site.bed.top_z_m - cam_origin.z) / ray.z;
            let hit = Point3::from(cam_origin + ray * t);
            if !site.bed.contains(hit.x, hit.y, 0.07) {
                continue; // the blanket's edges and the red frame
            }
            let analytic_mm = t * 1000.0; // z in the camera frame = t (ray_cam.z = 1)
            assert!(
                (d_ideal as f64 - analytic_mm).abs() <= 0.6,
                "ideal {d_ideal} vs {analytic_mm:.2} at ({u},{v})"
            );
            let err = d_noisy as f64 - analytic_mm;
            sq += err * err;
            let sigma = sigma_at_08 * (analytic_mm / 800.0).powi(2);
            expected_sq += sigma * sigma + 1.0 / 12.0; // plus millimetre rounding
            n += 1;
        }
    }
    assert!(n > 2000, "only {n} bed pixels");
    let (rms, expected) = ((sq / n as f64).sqrt(), (expected_sq / n as f64).sqrt());
    assert!(
        (rms / expected - 1.0).abs() < 0.3,
        "depth RMS {rms:.3} mm, model {expected:.3} mm over {n} px"
    );
}

#[test]
fn truth_agrees_with_the_rendered_masks() {
    let s = services(2);
    let SimResetReply::Ready { .. } = s.reset(&paper(11, 2, 0)) else {
        panic!()
    };
    let site = Site::paper_default();
    let truth = s.truth();
    let mut camera = CameraTwin::new(true_mount(&site, Some(2), 0.008, 1f64.to_radians()), 3);
    let meshes = s
        .twin
        .with(|st| scene_meshes(&st.world, &st.site, &Joints::RESTING, 1.0));
    for t in &truth.pillows {
        let id = (t.pillow_id + 1) as u16;
        // the pillow's own mask (no occluders), so the comparison is of geometry, not visibility
        let alone: Vec<_> = meshes.iter().filter(|m| m.object_id == id).cloned().collect();
        let frame = camera.render_ideal(&alone);
        let (w, h) = (frame.width_px as usize, frame.height_px as usize);
        // the top surface of the pillow, back-projected into the robot frame
        let mut pts = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                if frame.object_id[i] == id && frame.depth_mm[i] > 0 {
                    let p = camera
                        .model
                        .back_project(u as f64, v as f64, frame.depth_mm[i] as f64 / 1000.0);
                    if p.z > t.top_z_m - 0.004 {
                        // each pixel sees a patch of the (flat) top whose area grows with depth³
                        let w = (frame.depth_mm[i] as f64 / 1000.0).powi(3);
                        pts.push((p, w));
                    }
                }
            }
        }
        assert!(pts.len() > 500, "pillow {id}: {} top pixels", pts.len());
        let n: f64 = pts.iter().map(|(_, w)| w).sum();
        let cx = pts.iter().map(|(p, w)| p.x * w).sum::<f64>() / n;
        let cy = pts.iter().map(|(p, w)| p.y * w).sum::<f64>() / n;
        let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
        for (p, w) in &pts {
            let (dx, dy) = (p.x - cx, p.y - cy);
            sxx += w * dx * dx;
            syy += w * dy * dy;
            sxy += w * dx * dy;
        }
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        let d = (cx - t.pose.x_m).hypot(cy - t.pose.y_m);
        let a = pillow_protocol::geometry::half_turn_difference_rad(angle, t.pose.theta_rad).abs();
        assert!(d < 0.01, "pillow {id}: mask centre {d:.4} m from the truth");
        assert!(
            a < 3f64.to_radians(),
            "pillow {id}: mask axis {:.2}° from the truth",
            a.to_degrees()
        );
    }
}

#[test]
fn same_seed_and_commands_give_the_same_truth() {
    let run = || {
        let s = services(4);
        let _ = s.reset(&paper(21, 2, 2));
        // drive the arm through the bed and back, with the same commands
        for q in [
            Joints([0.0, -0.6, 0.3, 0.0, -1.2, 0.0]),
            Joints([0.4, -0.9, 0.5, 0.0, -1.0, 0.0]),
            Joints::RESTING,
        ] {
            let id = s.twin.with(|st| st.arm.start_move(Origin::Modbus, q)).unwrap();
            s.twin.advance(8.0);
            s.twin.discard(id);
        }
        encode(&s.truth()).unwrap()
    };
    assert_eq!(run(), run());
}

#[test]
fn a_reset_scenario_sees_the_same_frames_whatever_was_rendered_before() {
    // run S of a bench set replays alone: the sensor noise restarts with the scenario's seed
    let first_frame = |frames_before: usize| {
        let s = services(4);
        for _ in 0..frames_before {
            let _ = s.capture(DepthEncoding::U16Le);
        }
        let _ = s.reset(&paper(21, 2, 2));
        s.capture(DepthEncoding::U16Le)
    };
    let (alone, after) = (first_frame(0), first_frame(3));
    assert_eq!(
        after.sequence,
        alone.sequence + 3,
        "sequence numbers keep counting up"
    );
    assert!(alone.depth == after.depth && alone.color == after.color);
    // and the noise is drawn afresh per frame: the next frame differs
    let s = services(4);
    let _ = s.reset(&paper(21, 2, 2));
    let (a, b) = (s.capture(DepthEncoding::U16Le), s.capture(DepthEncoding::U16Le));
    assert!(a.depth != b.depth);
}

#[test]
fn a_checkerboard_on_the_bed_renders_its_squares_in_place() {
    use pillow_sim::camera::Checkerboard;
    let site = Site::paper_default();
    let world = World::new(&site, PhysicsParams::default());
    let board = Checkerboard::centred(&site);
    let mut camera = CameraTwin::new(true_mount(&site, Some(1), 0.008, 1f64.to_radians()), 5);
    let mut meshes = scene_meshes(&world, &site, &Joints([-1.4, 0.5, -1.25, 0.0, 0.0, 0.0]), 1.0);
    meshes.push(board.mesh(site.bed.top_z_m));
    let frame = camera.render_ideal(&meshes);
    let w = frame.width_px as usize;
    let (mut checked, mut right) = (0, 0);
    for i in 0..board.squares[0] {
        for j in 0..board.squares[1] {
            let [x, y] = board.square_centre(i, j);
            let Some([u, v]) = camera.model.project(&Point3::new(x, y, site.bed.top_z_m)) else {
                continue;
            };
            let k = 3 * (v.round() as usize * w + u.round() as usize);
            let grey = frame.rgb[k] as u32 + frame.rgb[k + 1] as u32 + frame.rgb[k + 2] as u32;
            let white = (i + j) % 2 == 0;
            checked += 1;
            if (grey > 300) == white {
                right += 1;
            }
        }
    }
    assert_eq!(checked, 35);
    assert_eq!(right, 35, "{right} of 35 squares have the expected shade");
}

#[tokio::test(flavor = "multi_thread")]
async fn capture_reset_and_truth_over_zenoh() {
    let port = pillow_protocol::node::free_loopback_port().unwrap();
    let ep = format!("tcp/127.0.0.1:{port}");
    let server = open(&ZenohArgs::loopback_peer(vec![ep.clone()], vec![]))
        .await
        .unwrap();
    let client = open(&ZenohArgs::loopback_peer(vec![], vec![ep])).await.unwrap();
    let s = services(5);
    let robot = s.robot.clone();
    tokio::spawn(serve(server, s, 0.0));
    tokio::time::sleep(Duration::from_millis(500)).await;
    let t = Duration::from_secs(20);
    let reply: SimResetReply = timeout(
        t,
        client.query(&robot.sim_reset(), &paper(8, 1, 1), Duration::from_secs(15)),
    )
    .await
    .unwrap()
    .unwrap();
    assert!(matches!(reply, SimResetReply::Ready { .. }), "{reply:?}");
    let truth: Truth = timeout(
        t,
        client.query(&robot.sim_truth(), &TruthRequest {}, Duration::from_secs(5)),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(truth.pillows.len(), 1);
    let req = CaptureRequest {
        request_id: 1,
        color_encoding: ColorEncoding::Rgb8,
        depth_encoding: DepthEncoding::DeltaVarint,
    };
    let replies = timeout(
        t,
        client.query_bytes(&robot.camera_capture(), &req, Duration::from_secs(10)),
    )
    .await
    .unwrap()
    .unwrap();
    let bytes = replies.first().expect("a frame");
    let view: RgbdFrameView<'_> = decode(bytes).unwrap();
    view.validate().unwrap();
    assert_eq!((view.intrinsics.width_px, view.intrinsics.height_px), (1280, 720));
    let depth = view.depth_units().unwrap();
    let valid = depth.iter().filter(|d| **d > 0).count();
    assert!(valid > 1280 * 720 / 5, "only {valid} valid depth pixels");
    let owned: RgbdFrame = decode(bytes).unwrap();
    assert_eq!(owned.color.len(), 1280 * 720 * 3);
}
