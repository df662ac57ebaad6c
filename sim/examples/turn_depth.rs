//! How far a naive Pillow Move turns a pillow, by how deep below the pillow's top the
//! fingertips close, and with a toy beside the turning pillow's corner: the twin's physics,
//! in-process (no servers).
//!
//! `cargo run --release -p pillow-sim --example turn_depth -- [X Y FROM_DEG TO_DEG]`
//! (defaults 0.39 0.045 -47 9: four-pillow seed 157's pillow at R_P's far edge, whose Moves
//! there turned it 5-9° each). Prints the turn asked for and the turn made at fingertip depths
//! 0.5-3.5 cm, then at 1.5 cm with a 5 × 4 cm toy where seed 157's host saw one, (0.489,
//! -0.074), 2.5 cm beyond the turning pillow's corners.

use pillow_protocol::geometry::{BedPose, half_turn_difference_rad};
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::experiments::{Bench, NumericArgs};
use pillow_sim::params::PhysicsParams;

fn main() {
    let args = NumericArgs::from_env("turn_depth [X Y FROM_DEG TO_DEG]");
    let arg = |i: usize, default: f64| args.get(i, default);
    let (x, y) = (arg(0, 0.39), arg(1, 0.045));
    let (from, to) = (arg(2, -47.0).to_radians(), arg(3, 9.0).to_radians());
    let site = Site::paper_default();
    println!("depth_m  toy  top_z_m  asked_deg  turned_deg  moved_m");
    let cases = [0.005, 0.010, 0.015, 0.020, 0.025, 0.030, 0.035]
        .map(|d| (d, false))
        .into_iter()
        .chain([(0.015, true)]);
    for (depth, toy) in cases {
        let mut bench = Bench::new(
            &site,
            PhysicsParams::default(),
            BedPose::new(x, y, from),
            &PillowKind::paper_orange(),
        );
        if toy {
            bench
                .world
                .add_toy(0.489, -0.074, 0.0, [0.025, 0.02, 0.012], [200, 60, 60]);
            bench.world.settle(2.0);
        }
        let start = bench.world.truth()[0].clone();
        let target = BedPose::new(start.pose.x_m, start.pose.y_m, to);
        let asked = half_turn_difference_rad(start.pose.theta_rad, to).to_degrees();
        if let Err(e) = bench.naive_move_at_depth(target, [0.0, 0.0], depth) {
            println!("{depth:.3}  {toy}  the move failed: {e}");
            continue;
        }
        let end = bench.world.truth()[0].pose;
        println!(
            "{depth:.3}  {toy}  {:.3}  {asked:.1}  {:.1}  {:.3}",
            start.top_z_m,
            half_turn_difference_rad(start.pose.theta_rad, end.theta_rad).to_degrees(),
            start.pose.distance_m(&end),
        );
    }
}
