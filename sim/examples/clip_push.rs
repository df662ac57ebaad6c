//! How far a sliding pillow carries a pillow that lies in its way, by how much of it lies in
//! the way: the twin's physics, in-process (no servers). One pillow is slid straight towards
//! the robot with the paper's naive Pillow Move; a second lies across its path at each offset
//! from the path's centre line in turn. Prints where the second one ends.
//!
//! `cargo run --release -p pillow-sim --example clip_push -- [MOVER_DEG OTHER_DEG FROM_X TO_X]`
//! (defaults 90 0 0.41 0.18: the mover's long side leading, the other's end towards the path;
//! the other lies at x 0.23). The placement look-ahead's push model (`vision-host`'s
//! `placement::pushed`) is checked against these figures.

use pillow_protocol::geometry::BedPose;
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use pillow_sim::experiments::{Bench, NumericArgs};
use pillow_sim::params::PhysicsParams;

fn main() {
    let args = NumericArgs::from_env("clip_push [MOVER_DEG OTHER_DEG FROM_X TO_X]");
    let arg = |i: usize, default: f64| args.get(i, default);
    let (mover_rad, other_rad) = (arg(0, 90.0).to_radians(), arg(1, 0.0).to_radians());
    let (from_x, to_x) = (arg(2, 0.41), arg(3, 0.18));
    let site = Site::paper_default();
    println!("offset_m  other_from (x, y, deg)  other_to (x, y, deg)  carried_m");
    for offset in [0.0, 0.06, 0.10, 0.12, 0.13, 0.14, 0.15, 0.16, 0.17] {
        let mut bench = Bench::new(
            &site,
            PhysicsParams::default(),
            BedPose::new(from_x, 0.0, mover_rad),
            &PillowKind::paper_orange(),
        );
        bench.world.add_pillow(
            1,
            &PillowKind::paper_green(),
            BedPose::new(0.23, offset, other_rad),
        );
        bench.world.settle(2.0);
        let before = bench.world.truth()[1].pose;
        if let Err(e) = bench.naive_move(BedPose::new(to_x, 0.0, mover_rad), [0.0, 0.0]) {
            println!("{offset:.2}  the move failed: {e}");
            continue;
        }
        let after = bench.world.truth()[1].pose;
        println!(
            "{offset:.2}  ({:.3}, {:.3}, {:.0})  ({:.3}, {:.3}, {:.0})  {:.3}",
            before.x_m,
            before.y_m,
            before.theta_rad.to_degrees(),
            after.x_m,
            after.y_m,
            after.theta_rad.to_degrees(),
            before.x_m - after.x_m,
        );
    }
}
