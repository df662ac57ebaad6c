//! How far a naive Pillow Move turns a pillow, by how far it slides on the way: the twin's
//! physics, in-process (no servers).
//!
//! `cargo run --release -p pillow-sim --example turn_fold -- [X Y FROM_DEG TO_DEG]`
//!
//! First, a lone pillow (orange and green, at three places) turned 20-90°: the turn made by a
//! straight slide 0-10 cm towards the robot (`s`), and by a slide out to a via 2-10 cm towards
//! the robot, turning, and straight back (`v`), with the distance left from the target (cm).
//! Then the pillow at X Y (defaults 0.40 -0.03 -8 53: four-pillow seed 121's pillow at R_P's
//! far edge, whose Moves there turned it 1-4° each while a blanket fold lay against its near
//! side) with no fold or one 16 × 6.5 cm dropped over either long side as the scenarios drop
//! them (it slides off and lies flat about 3 cm from the pillow's side, where the turning corners
//! sweep), at
//! three angles: the turn made in place and through a via 4, 8 or 12 cm off.

use pillow_protocol::geometry::{BedPose, half_turn_difference_rad};
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::experiments::{Bench, NumericArgs};
use pillow_sim::params::PhysicsParams;
use std::f64::consts::FRAC_PI_2;

fn main() {
    let args = NumericArgs::from_env("turn_fold [X Y FROM_DEG TO_DEG]");
    let arg = |i: usize, default: f64| args.get(i, default);
    let (x, y) = (arg(0, 0.40), arg(1, -0.03));
    let (from, to) = (arg(2, -8.0).to_radians(), arg(3, 53.0).to_radians());
    let site = Site::paper_default();
    println!("pillow at        turn  s<cm>:<turned°>/<off cm> v<cm>:<turned°>/<off cm> ...");
    for kind in [PillowKind::paper_orange(), PillowKind::paper_green()] {
        for (px, py) in [(0.30, 0.0), (0.40, -0.03), (0.25, 0.15)] {
            for turn_deg in [20.0f64, 40.0, 60.0, 90.0] {
                let mut row = format!("{:6} ({px:.2}, {py:+.2}) {turn_deg:3.0}:", kind.name);
                for slide_m in [0.0, 0.02, 0.04, 0.06, 0.10] {
                    for via in [false, true] {
                        if via && slide_m == 0.0 {
                            continue;
                        }
                        let mut bench =
                            Bench::new(&site, PhysicsParams::default(), BedPose::new(px, py, 0.0), &kind);
                        let start = bench.world.truth()[0].pose;
                        let to = turn_deg.to_radians();
                        let out = BedPose::new(start.x_m - slide_m, start.y_m, to);
                        let stops = if via {
                            vec![out, BedPose::new(start.x_m, start.y_m, to)]
                        } else {
                            vec![out]
                        };
                        let target = stops[stops.len() - 1];
                        let tag = if via { "v" } else { "s" };
                        if bench.naive_move_through(&stops, [0.0, 0.0], 0.015).is_err() {
                            row += &format!(" {tag}{:.0}:failed", slide_m * 100.0);
                            continue;
                        }
                        let end = bench.world.truth()[0].pose;
                        row += &format!(
                            " {tag}{:.0}:{:.0}/{:.1}",
                            slide_m * 100.0,
                            half_turn_difference_rad(start.theta_rad, end.theta_rad).to_degrees(),
                            end.distance_m(&target) * 100.0
                        );
                    }
                }
                println!("{row}");
            }
        }
    }
    println!();
    let kind = PillowKind::paper_green();
    println!("fold                 via_cm  asked_deg  turned_deg  off_target_cm");
    let mut folds: Vec<Option<(f64, f64)>> = vec![None];
    for side in [1.0, -1.0] {
        for skew in [-0.3, 0.0, 0.3] {
            folds.push(Some((side, skew)));
        }
    }
    for fold in folds {
        for via_m in [0.0, 0.04, 0.08, 0.12] {
            let mut bench = Bench::new(&site, PhysicsParams::default(), BedPose::new(x, y, from), &kind);
            if let Some((side, skew)) = fold {
                let (s, c) = from.sin_cos();
                let reach = kind.size.width_m / 2.0 - 0.02;
                let (fx, fy) = (x - s * reach * side, y + c * reach * side);
                bench
                    .world
                    .add_fold(fx, fy, from + side * FRAC_PI_2 + skew, 0.16, 0.065, [30, 40, 110]);
                bench.world.settle(3.0);
            }
            let start = bench.world.truth()[0].pose;
            let target = BedPose::new(start.x_m, start.y_m, to);
            let asked = half_turn_difference_rad(start.theta_rad, to).to_degrees();
            let stops = if via_m > 0.0 {
                vec![BedPose::new(start.x_m - via_m, start.y_m, to), target]
            } else {
                vec![target]
            };
            let label = match fold {
                None => "none".to_owned(),
                Some((side, skew)) => format!("side {side:+.0} skew {skew:+.1}"),
            };
            if let Err(e) = bench.naive_move_through(&stops, [0.0, 0.0], 0.015) {
                println!("{label:20} {:6.0}  the move failed: {e}", via_m * 100.0);
                continue;
            }
            let end = bench.world.truth()[0].pose;
            println!(
                "{label:20} {:6.0}  {asked:9.1}  {:10.1}  {:13.1}",
                via_m * 100.0,
                half_turn_difference_rad(start.theta_rad, end.theta_rad).to_degrees(),
                end.distance_m(&target) * 100.0
            );
        }
    }
}
