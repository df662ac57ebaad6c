//! Frame intake: every encoding decodes to the same pixels, bad frames are clear errors, a
//! capture over real Zenoh from the twin's camera decodes and reprojects, and a lost or
//! corrupted frame is re-requested.

use crate::r2o::{frame_of, grid};
use opencv::core::Vector;
use opencv::prelude::*;
use pillow_protocol::camera::{ColorEncoding, DepthEncoding, Intrinsics, RgbdFrame, depth_codec};
use pillow_protocol::node::{ZenohArgs, open};
use pillow_protocol::sim::{Placement, Scenario, SimReset, SimResetReply};
use pillow_protocol::site::Site;
use pillow_protocol::{RobotId, encode};
use pillow_sim::params::PhysicsParams;
use pillow_sim::world::World;
use std::time::Duration;
use vision_host::frames::{FrameError, capture, decode_frame};
use vision_host::r2o::{CameraPose, reproject};

fn message(rgb: Vec<u8>, colour: ColorEncoding, depth: &[u16], d: DepthEncoding, w: u32, h: u32) -> Vec<u8> {
    encode(&RgbdFrame {
        sequence: 9,
        capture_time_ns: 1,
        intrinsics: Intrinsics::d415_like(w, h),
        depth_scale_m: 0.001,
        color_encoding: colour,
        color: rgb,
        depth_encoding: d,
        depth: match d {
            DepthEncoding::U16Le => depth.iter().flat_map(|v| v.to_le_bytes()).collect(),
            DepthEncoding::DeltaVarint => depth_codec::compress(depth),
        },
    })
    .unwrap()
}

#[test]
fn every_encoding_decodes_and_bad_frames_are_errors() {
    let site = Site::paper_default();
    let world = World::new(&site, PhysicsParams::default());
    let (_, f) = frame_of(&world, &site);
    let (w, h) = (f.width_px, f.height_px);
    let raw = decode_frame(&message(
        f.rgb.clone(),
        ColorEncoding::Rgb8,
        &f.depth_mm,
        DepthEncoding::U16Le,
        w,
        h,
    ))
    .unwrap();
    let packed = decode_frame(&message(
        f.rgb.clone(),
        ColorEncoding::Rgb8,
        &f.depth_mm,
        DepthEncoding::DeltaVarint,
        w,
        h,
    ))
    .unwrap();
    assert_eq!(raw.depth, f.depth_mm);
    assert_eq!(packed, raw);
    // JPEG colour: OpenCV encodes BGR, so hand it BGR; the decoder gives RGB back
    let bgr: Vec<u8> = f.rgb.chunks_exact(3).flat_map(|c| [c[2], c[1], c[0]]).collect();
    let mat = opencv::core::Mat::new_rows_cols_with_data(h as i32, (3 * w) as i32, &bgr).unwrap();
    let mat = mat.reshape(3, h as i32).unwrap();
    let mut jpeg: Vector<u8> = Vector::new();
    opencv::imgcodecs::imencode_def(".jpg", &mat, &mut jpeg).unwrap();
    let j = decode_frame(&message(
        jpeg.to_vec(),
        ColorEncoding::Jpeg,
        &f.depth_mm,
        DepthEncoding::DeltaVarint,
        w,
        h,
    ))
    .unwrap();
    let mean_err = j
        .rgb
        .iter()
        .zip(&raw.rgb)
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .sum::<f64>()
        / raw.rgb.len() as f64;
    assert!(mean_err < 4.0, "JPEG round trip mean error {mean_err}");
    // wrong sizes, a broken JPEG, no depth: each says which
    let e = decode_frame(&message(
        f.rgb[..100].to_vec(),
        ColorEncoding::Rgb8,
        &f.depth_mm,
        DepthEncoding::U16Le,
        w,
        h,
    ))
    .unwrap_err();
    assert!(matches!(e, FrameError::Inconsistent(_)), "{e}");
    let e = decode_frame(&message(
        vec![1, 2, 3],
        ColorEncoding::Jpeg,
        &f.depth_mm,
        DepthEncoding::U16Le,
        w,
        h,
    ))
    .unwrap_err();
    assert!(matches!(e, FrameError::Jpeg(_)), "{e}");
    let zeros = vec![0u16; f.depth_mm.len()];
    let e = decode_frame(&message(
        f.rgb.clone(),
        ColorEncoding::Rgb8,
        &zeros,
        DepthEncoding::U16Le,
        w,
        h,
    ))
    .unwrap_err();
    assert!(e.to_string().contains("every depth pixel is 0"), "{e}");
    assert!(matches!(decode_frame(&[1, 2, 3]), Err(FrameError::Message(_))));
}

#[tokio::test(flavor = "multi_thread")]
async fn a_capture_from_the_twin_over_zenoh_decodes_and_reprojects() {
    use pillow_sim::arm::{Arm, ArmConfig};
    use pillow_sim::camera::{CameraTwin, true_mount};
    use pillow_sim::node::{TwinServices, serve};
    use pillow_sim::twin::{Twin, TwinState};
    let port = pillow_protocol::node::free_loopback_port().unwrap();
    let ep = format!("tcp/127.0.0.1:{port}");
    let server = open(&ZenohArgs::loopback_peer(vec![ep.clone()], vec![]))
        .await
        .unwrap();
    let client = open(&ZenohArgs::loopback_peer(vec![], vec![ep])).await.unwrap();
    let site = Site::paper_default();
    let twin = Twin::new(
        TwinState::new(
            Arm::ready(
                ArmConfig::default(),
                niryo_one::kinematics::Joints([-1.4, 0.5, -1.25, 0.0, 0.0, 0.0]),
            ),
            World::new(&site, PhysicsParams::default()),
            site.clone(),
        ),
        false,
    );
    let camera = CameraTwin::new(true_mount(&site, Some(3), 0.008, 1f64.to_radians()), 2);
    let truth_pose = camera.model.robot_from_camera;
    let robot = RobotId::new("vh-frames").unwrap();
    let services = TwinServices::new(twin, robot.clone(), PhysicsParams::default(), camera);
    tokio::spawn(serve(server, services, 0.0));
    tokio::time::sleep(Duration::from_millis(500)).await;
    let reset = SimReset {
        scenario: Scenario {
            seed: 2,
            pillows: 2,
            kinds: vec![],
            clutter: 0,
            placement: Placement::PaperProtocol,
        },
    };
    let r: SimResetReply = client
        .query(&robot.sim_reset(), &reset, Duration::from_secs(15))
        .await
        .unwrap();
    assert!(matches!(r, SimResetReply::Ready { .. }));
    let f = tokio::time::timeout(
        Duration::from_secs(30),
        capture(&client, &robot, Duration::from_secs(10), 3),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!((f.width_px, f.height_px), (1280, 720));
    let cam = CameraPose {
        fx_px: f.fx_px,
        fy_px: f.fy_px,
        cx_px: f.cx_px,
        cy_px: f.cy_px,
        width_px: f.width_px,
        height_px: f.height_px,
        robot_from_camera: truth_pose,
    };
    let o = reproject(&cam, &grid(&site), &f.rgb, &f.depth, f.depth_scale_m, 2).unwrap();
    assert!(o.coverage() > 0.6, "overhead coverage {}", o.coverage());
    // nobody serving another robot: re-requested, then a clear error
    let other = RobotId::new("nobody-here").unwrap();
    let e = capture(&client, &other, Duration::from_millis(200), 2)
        .await
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("pillow/nobody-here/camera/capture") && e.contains("2 requests"),
        "{e}"
    );

    // A lost frame is re-requested. A relay in front of the twin's camera (a fault the twin
    // cannot produce on demand) drops the first request unanswered and corrupts its answer to
    // the second; the third gets the twin's frame through. The capture returns it.
    let flaky = RobotId::new("vh-flaky").unwrap();
    let relay = client
        .session()
        .declare_queryable(flaky.camera_capture())
        .await
        .unwrap();
    let request = pillow_protocol::camera::CaptureRequest {
        request_id: 0,
        color_encoding: ColorEncoding::Rgb8,
        depth_encoding: DepthEncoding::DeltaVarint,
    };
    let mut good = client
        .query_bytes(&robot.camera_capture(), &request, Duration::from_secs(10))
        .await
        .unwrap();
    let good = good.pop().unwrap();
    let expected = decode_frame(&good).unwrap();
    let key = flaky.camera_capture();
    let seen = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let counter = std::sync::Arc::clone(&seen);
    tokio::spawn(async move {
        while let Ok(query) = relay.recv_async().await {
            let n = counter.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            match n {
                0 => drop(query),
                1 => {
                    let mut bad = good.clone();
                    let mid = bad.len() / 2;
                    bad[mid] ^= 0xff;
                    query.reply(key.clone(), bad).await.unwrap();
                }
                _ => query.reply(key.clone(), good.clone()).await.unwrap(),
            }
        }
    });
    let again = capture(&client, &flaky, Duration::from_millis(500), 3)
        .await
        .unwrap();
    assert_eq!(
        seen.load(std::sync::atomic::Ordering::SeqCst),
        3,
        "two lost, the third served"
    );
    assert_eq!((again.width_px, again.height_px), (f.width_px, f.height_px));
    assert!(again.rgb == expected.rgb, "the relayed frame, unchanged");
}
