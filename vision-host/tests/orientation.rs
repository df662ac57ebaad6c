//! Pillows at known angles in the robot frame come back with the same sign and value through
//! the twin's camera, R2O and the overhead-to-robot mapping (ground-truth boxes; the detector
//! is tested on its own).

use crate::r2o::{frame_of, grid, pose_of};
use pillow_protocol::geometry::{BedPose, half_turn_difference_rad};
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::params::PhysicsParams;
use pillow_sim::world::World;
use vision_host::orientation::{BoxPx, Method, estimate};
use vision_host::r2o::{OverheadGrid, reproject};

/// The axis-aligned overhead box around a pillow's footprint.
pub fn truth_box(g: &OverheadGrid, pose: &BedPose, kind: &PillowKind) -> BoxPx {
    let (s, c) = pose.theta_rad.sin_cos();
    let (hl, hw) = (kind.size.length_m / 2.0, kind.size.width_m / 2.0);
    let pts: Vec<[f64; 2]> = [(-hl, -hw), (hl, -hw), (hl, hw), (-hl, hw)]
        .iter()
        .map(|(a, b)| g.pixel_from_robot(pose.x_m + c * a - s * b, pose.y_m + s * a + c * b))
        .collect();
    let (u0, u1) = (
        pts.iter().map(|p| p[0]).fold(f64::MAX, f64::min),
        pts.iter().map(|p| p[0]).fold(f64::MIN, f64::max),
    );
    let (v0, v1) = (
        pts.iter().map(|p| p[1]).fold(f64::MAX, f64::min),
        pts.iter().map(|p| p[1]).fold(f64::MIN, f64::max),
    );
    BoxPx {
        cx: (u0 + u1) / 2.0 + 0.5,
        cy: (v0 + v1) / 2.0 + 0.5,
        w: u1 - u0 + 1.0,
        h: v1 - v0 + 1.0,
    }
}

#[test]
fn known_angles_come_back_with_their_sign_and_value() {
    let site = Site::paper_default();
    let kind = PillowKind::paper_orange();
    for deg in [-70.0f64, -35.0, -10.0, 0.0, 20.0, 50.0, 80.0] {
        let pose = BedPose::new(0.32, -0.02, deg.to_radians());
        let mut world = World::new(&site, PhysicsParams::default());
        world.add_pillow(0, &kind, pose);
        world.settle(2.0);
        let truth = world.truth()[0].pose;
        let (camera, f) = frame_of(&world, &site);
        let g = grid(&site);
        let o = reproject(&pose_of(&camera), &g, &f.rgb, &f.depth_mm, 0.001, 2).unwrap();
        let b = truth_box(&g, &truth, &kind);
        let fit = estimate(Method::Default, &o, &b).unwrap();
        let err = half_turn_difference_rad(truth.theta_rad, fit.theta_rad).to_degrees();
        assert!(
            err.abs() < 3.0,
            "default at {deg}°: got {:.1}° ({err:.1}° off)",
            fit.theta_rad.to_degrees()
        );
        let d = (fit.x_m - truth.x_m).hypot(fit.y_m - truth.y_m);
        assert!(d < 0.01, "default at {deg}°: centre {d:.4} m off");
        assert!(
            (fit.length_m - 0.20).abs() < 0.02 && (fit.width_m - 0.13).abs() < 0.02,
            "{fit:?}"
        );
        assert!((fit.height_m - 0.065).abs() < 0.01, "{fit:?}");
        // the paper's method on the same box: same sign for clearly tilted pillows
        let paper = estimate(Method::Paper, &o, &b).unwrap();
        let perr = half_turn_difference_rad(truth.theta_rad, paper.theta_rad).to_degrees();
        assert!(
            perr.abs() < 20.0,
            "paper at {deg}°: got {:.1}°",
            paper.theta_rad.to_degrees()
        );
    }
}

#[test]
fn creased_cases_leave_the_default_estimate_within_three_degrees() {
    // The twin's pillowcases are mottled by creases, a fresh mottle per bed and per pinch
    // (`pillow_sim::camera::PILLOW_FABRIC_AMPLITUDE`): the default estimate compares colours at
    // one brightness and keeps the whole pillow; the paper's OE-CV masks the darker creases out.
    let site = Site::paper_default();
    let g = grid(&site);
    let mut paper_off = 0;
    for (i, kind) in [PillowKind::paper_orange(), PillowKind::paper_green()]
        .iter()
        .cycle()
        .take(16)
        .enumerate()
    {
        let deg = -80.0 + 10.3 * i as f64;
        let pose = BedPose::new(
            0.29 + 0.012 * (i % 4) as f64,
            -0.06 + 0.03 * (i % 5) as f64,
            deg.to_radians(),
        );
        let mut world = World::new(&site, PhysicsParams::default());
        world.set_appearance_seed(1000 + i as u64);
        world.add_pillow(0, kind, pose);
        world.settle(2.0);
        let truth = world.truth()[0].pose;
        let (camera, f) = frame_of(&world, &site);
        let o = reproject(&pose_of(&camera), &g, &f.rgb, &f.depth_mm, 0.001, 2).unwrap();
        let b = truth_box(&g, &truth, kind);
        let fit = estimate(Method::Default, &o, &b).unwrap();
        let err = half_turn_difference_rad(truth.theta_rad, fit.theta_rad).to_degrees();
        assert!(err.abs() < 3.0, "default, case {i} at {deg:.0}°: {err:.1}° off");
        let d = (fit.x_m - truth.x_m).hypot(fit.y_m - truth.y_m);
        assert!(d < 0.01, "default, case {i}: centre {d:.4} m off");
        let paper = estimate(Method::Paper, &o, &b).unwrap();
        let perr = half_turn_difference_rad(truth.theta_rad, paper.theta_rad).to_degrees();
        paper_off += usize::from(perr.abs() > 10.0);
    }
    assert!(
        paper_off >= 2,
        "the paper's OE-CV was within 10° on {} of 16 creased cases: is the cloth shading on?",
        16 - paper_off
    );
}
