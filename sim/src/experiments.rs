//! Experiments that check the twin against the paper (docs/twin.md), run in-process on the arm
//! and world with the paper's naive Pillow Move (grasp the top at a point, slide at constant
//! height while turning joint 6, release). They read the truth to set up and to score, never to
//! decide what happens: the physics does that.
//!
//! - `small-moves`: success of a naive move against the requested change (paper Sec. 5.2:
//!   changes < 1 cm or < 15° succeeded about half the time); success = residual ≤ half the
//!   requested change.
//! - `off-centre`: whether a grasp that far from the true centre still moves the pillow (paper
//!   Sec. 5.1: beyond ~7 cm the grasp fails).

use crate::arm::{Arm, ArmConfig, Origin, Outcome};
use crate::params::PhysicsParams;
use crate::world::{GraspEvent, World};
use nalgebra::Point3;
use niryo_one::kinematics::{Joints, ik_top_down};
use niryo_one::tool::Tool;
use pillow_protocol::geometry::{BedPose, half_turn_difference_rad};
use pillow_protocol::sim::PillowKind;
use pillow_protocol::site::Site;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{FRAC_PI_2, PI};

/// An arm and a world stepped together, without servers.
pub struct Bench {
    pub arm: Arm,
    pub world: World,
    pub events: Vec<GraspEvent>,
}

#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error("no IK solution for ({0:.3}, {1:.3}, {2:.3})")]
    Ik(f64, f64, f64),
    #[error("the arm refused or failed: {0:?}")]
    Arm(Outcome),
}

impl Bench {
    pub fn new(site: &Site, params: PhysicsParams, start: BedPose, kind: &PillowKind) -> Bench {
        let mut world = World::new(site, params);
        world.add_pillow(0, kind, start);
        world.settle(2.0);
        Bench {
            arm: Arm::ready(ArmConfig::default(), Joints::RESTING),
            world,
            events: Vec::new(),
        }
    }

    fn run(&mut self, started: Result<u64, Outcome>) -> Result<(), BenchError> {
        let id = started.map_err(BenchError::Arm)?;
        let dt = self.world.params().dt_s as f64;
        for _ in 0..100_000 {
            let finished = self.arm.step(dt);
            if let Some(e) = self.world.step(&mut self.arm) {
                self.events.push(e);
            }
            if let Some(f) = finished.filter(|f| f.id == id) {
                return match f.outcome {
                    Outcome::Success => Ok(()),
                    other => Err(BenchError::Arm(other)),
                };
            }
        }
        Err(BenchError::Arm(Outcome::Timeout))
    }

    /// A joint move, stepped with the world to its end.
    pub fn go_to(&mut self, q: Joints) -> Result<(), BenchError> {
        let started = self.arm.start_move(Origin::Modbus, q);
        self.run(started)
    }

    /// Joint targets for top-down grasp points `(x, y, z, yaw)`, solved in order from the arm's
    /// joints, all on one wrist branch: the fingers are symmetric, so `yaw` and `yaw + π` grasp
    /// alike; the branch whose whole path keeps joint 6 from jumping is used.
    fn plan(&self, points: &[(f64, f64, f64, f64)]) -> Result<Vec<Joints>, BenchError> {
        let mut last_err = BenchError::Ik(0.0, 0.0, 0.0);
        for flip in [0.0, PI] {
            let mut seed = self.arm.joints();
            let mut out = Vec::with_capacity(points.len());
            let mut ok = true;
            for (k, &(x, y, z, yaw)) in points.iter().enumerate() {
                match ik_top_down(&Point3::new(x, y, z), yaw + flip, Tool::Gripper1, &seed) {
                    Ok(q) if k == 0 || (q.0[5] - seed.0[5]).abs() < 0.6 => {
                        seed = q;
                        out.push(q);
                    }
                    _ => {
                        last_err = BenchError::Ik(x, y, z);
                        ok = false;
                        break;
                    }
                }
            }
            if ok {
                return Ok(out);
            }
        }
        Err(last_err)
    }

    /// Closes or opens the gripper (as the robot's Modbus command does), stepped to its end.
    pub fn gripper(&mut self, close: bool) -> Result<(), BenchError> {
        let started = self.arm.start_gripper(Origin::Modbus, Tool::Gripper1, close, 500);
        self.run(started)
    }

    pub fn pose(&self) -> BedPose {
        self.world
            .truth()
            .first()
            .map_or_else(BedPose::default, |t| t.pose)
    }

    /// The paper's naive Pillow Move: grasp at `grasp_offset_m` (robot frame) from the true
    /// centre, slide by the centre's displacement to `target` while turning by the shorter
    /// orientation change, release, lift, and let the world settle.
    pub fn naive_move(&mut self, target: BedPose, grasp_offset_m: [f64; 2]) -> Result<(), BenchError> {
        self.naive_move_at_depth(target, grasp_offset_m, 0.015)
    }

    /// [`Bench::naive_move`] with the fingertips `depth_m` below the pillow's true top.
    pub fn naive_move_at_depth(
        &mut self,
        target: BedPose,
        grasp_offset_m: [f64; 2],
        depth_m: f64,
    ) -> Result<(), BenchError> {
        self.naive_move_through(&[target], grasp_offset_m, depth_m)
    }

    /// [`Bench::naive_move_at_depth`] through `stops` in order (the last is the target), each
    /// leg straight in 8 steps, turning by the shorter angle to that stop's.
    pub fn naive_move_through(
        &mut self,
        stops: &[BedPose],
        grasp_offset_m: [f64; 2],
        depth_m: f64,
    ) -> Result<(), BenchError> {
        let (from, top) = match self.world.truth().first() {
            Some(t) => (t.pose, t.top_z_m),
            None => return Ok(()),
        };
        let (gx, gy) = (from.x_m + grasp_offset_m[0], from.y_m + grasp_offset_m[1]);
        let grasp_z = top - depth_m;
        let yaw0 = from.theta_rad + FRAC_PI_2;
        let steps = 8;
        let mut points = vec![(gx, gy, grasp_z + 0.05, yaw0), (gx, gy, grasp_z, yaw0)];
        let (mut at, mut yaw) = (from, yaw0);
        for stop in stops {
            let turn = half_turn_difference_rad(at.theta_rad, stop.theta_rad);
            for k in 1..=steps {
                let t = k as f64 / steps as f64;
                points.push((
                    gx + at.x_m - from.x_m + t * (stop.x_m - at.x_m),
                    gy + at.y_m - from.y_m + t * (stop.y_m - at.y_m),
                    grasp_z,
                    yaw + t * turn,
                ));
            }
            (at, yaw) = (BedPose::new(stop.x_m, stop.y_m, at.theta_rad + turn), yaw + turn);
        }
        let (x, y) = (gx + at.x_m - from.x_m, gy + at.y_m - from.y_m);
        points.push((x, y, grasp_z + 0.06, yaw));
        let path = self.plan(&points)?;
        let Some((lift, slide)) = path.split_last() else {
            return Ok(());
        };
        let (approach, slide) = slide.split_at(2);
        for q in approach {
            self.go_to(*q)?;
        }
        self.gripper(true)?;
        for q in slide {
            self.go_to(*q)?;
        }
        self.gripper(false)?;
        self.go_to(*lift)?;
        self.world.settle(3.0);
        Ok(())
    }
}

/// The examples' numeric arguments: the `i`th, or `default` where it is not given. Exits with
/// `usage` (the example's name and arguments) when one is not a number.
pub struct NumericArgs(Vec<f64>);

impl NumericArgs {
    pub fn from_env(usage: &str) -> NumericArgs {
        match std::env::args().skip(1).map(|a| a.parse::<f64>()).collect() {
            Ok(args) => NumericArgs(args),
            Err(e) => {
                eprintln!("usage: {usage} (numbers): {e}");
                std::process::exit(2);
            }
        }
    }

    pub fn get(&self, i: usize, default: f64) -> f64 {
        self.0.get(i).copied().unwrap_or(default)
    }
}

/// One row of a success curve.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CurveRow {
    pub requested: f64,
    pub unit: &'static str,
    pub trials: usize,
    pub successes: usize,
    pub mean_residual: f64,
}

impl CurveRow {
    pub fn rate(&self) -> f64 {
        if self.trials == 0 {
            0.0
        } else {
            self.successes as f64 / self.trials as f64
        }
    }
}

fn random_start(rng: &mut ChaCha8Rng) -> BedPose {
    BedPose::new(
        rng.gen_range(0.24..0.32),
        rng.gen_range(-0.12..0.12),
        rng.gen_range(-FRAC_PI_2..FRAC_PI_2),
    )
}

/// Naive moves of small requested changes, each after a coarse move that left the fabric in a
/// realistic state (the paper's fine step follows a coarse one).
pub fn small_moves(site: &Site, params: PhysicsParams, trials: usize, seed: u64) -> Vec<CurveRow> {
    let mut rows = Vec::new();
    let kind = PillowKind::paper_orange();
    let position_cm = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0];
    let angle_deg = [2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 45.0];
    let cases = position_cm
        .iter()
        .map(|d| (*d, "cm"))
        .chain(angle_deg.iter().map(|a| (*a, "deg")));
    for (c, (requested, unit)) in cases.enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(1000 * c as u64));
        let mut row = CurveRow {
            requested,
            unit,
            trials: 0,
            successes: 0,
            mean_residual: 0.0,
        };
        for _ in 0..trials {
            let coarse_goal = random_start(&mut rng);
            let dir = rng.gen_range(0.0..2.0 * PI);
            let (r, a) = (rng.gen_range(0.06..0.12), rng.gen_range(-0.8..0.8));
            let start = BedPose::new(
                coarse_goal.x_m - r * dir.cos(),
                coarse_goal.y_m - r * dir.sin(),
                coarse_goal.theta_rad - a,
            );
            let mut bench = Bench::new(site, params, start, &kind);
            if bench.naive_move(coarse_goal, [0.0, 0.0]).is_err() {
                continue;
            }
            let here = bench.pose();
            let target = if unit == "cm" {
                let dir = rng.gen_range(0.0..2.0 * PI);
                let d = requested / 100.0;
                BedPose::new(here.x_m + d * dir.cos(), here.y_m + d * dir.sin(), here.theta_rad)
            } else {
                let sign = if rng.r#gen::<bool>() { 1.0 } else { -1.0 };
                BedPose::new(here.x_m, here.y_m, here.theta_rad + sign * requested.to_radians())
            };
            if bench.naive_move(target, [0.0, 0.0]).is_err() {
                continue;
            }
            let end = bench.pose();
            let residual = if unit == "cm" {
                100.0 * end.distance_m(&target)
            } else {
                end.angle_error_rad(&target).to_degrees()
            };
            row.trials += 1;
            row.mean_residual += residual;
            if residual <= requested / 2.0 {
                row.successes += 1;
            }
        }
        if row.trials > 0 {
            row.mean_residual /= row.trials as f64;
        }
        rows.push(row);
    }
    rows
}

/// A 10 cm naive move grasping `offset` cm from the true centre, in a random direction: a
/// success moves the centre at least 5 cm towards the target.
pub fn off_centre(site: &Site, params: PhysicsParams, trials: usize, seed: u64) -> Vec<CurveRow> {
    let kind = PillowKind::paper_orange();
    let mut rows = Vec::new();
    for (c, offset_cm) in [0.0, 2.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0].iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(77 * c as u64));
        let mut row = CurveRow {
            requested: *offset_cm,
            unit: "cm off-centre",
            trials: 0,
            successes: 0,
            mean_residual: 0.0,
        };
        for _ in 0..trials {
            let start = random_start(&mut rng);
            let mut bench = Bench::new(site, params, start, &kind);
            let dir = rng.gen_range(0.0..2.0 * PI);
            let target = BedPose::new(
                start.x_m + 0.1 * dir.cos(),
                start.y_m + 0.1 * dir.sin(),
                start.theta_rad,
            );
            let g = rng.gen_range(0.0..2.0 * PI);
            let offset = [offset_cm / 100.0 * g.cos(), offset_cm / 100.0 * g.sin()];
            if bench.naive_move(target, offset).is_err() {
                continue;
            }
            let end = bench.pose();
            let progress = start.distance_m(&target) - end.distance_m(&target);
            row.trials += 1;
            row.mean_residual += 100.0 * end.distance_m(&target);
            if progress >= 0.05 {
                row.successes += 1;
            }
        }
        if row.trials > 0 {
            row.mean_residual /= row.trials as f64;
        }
        rows.push(row);
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_pillow_reports_what_its_filling_touches() {
        let site = Site::paper_default();
        let kind = PillowKind::paper_green();
        let mut bench = Bench::new(
            &site,
            PhysicsParams::default(),
            BedPose::new(0.30, 0.0, 0.0),
            &kind,
        );
        assert!(bench.world.pinch_contacts().is_none(), "nothing held");
        // a fold dropped over one long side, as the scenarios drop them: it slides off and
        // lies beside the pillow
        let reach = kind.size.width_m / 2.0 - 0.02;
        bench
            .world
            .add_fold(0.30, reach, FRAC_PI_2, 0.16, 0.065, [30, 40, 110]);
        bench.world.settle(3.0);
        let t = bench.world.truth()[0].clone();
        let (x, y, yaw, z) = (
            t.pose.x_m,
            t.pose.y_m,
            t.pose.theta_rad + FRAC_PI_2,
            t.top_z_m - 0.015,
        );
        let path = bench
            .plan(&[
                (x, y, z + 0.05, yaw),
                (x, y, z, yaw),
                (x, y, z, yaw + 0.5),
                (x, y, z, yaw + 1.0),
            ])
            .unwrap();
        for q in &path[..2] {
            bench.go_to(*q).unwrap();
        }
        bench.gripper(true).unwrap();
        let (held, touching) = bench.world.pinch_contacts().expect("the pillow is held");
        assert_eq!(held.pillow_id, 0);
        assert!(held.pose.distance_m(&t.pose) < 0.01, "{held:?}");
        let names: Vec<&str> = touching.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["bed"], "the fold lies clear of it: {touching:?}");
        // turned in place, its corners sweep into the fold
        bench.go_to(path[2]).unwrap();
        bench.go_to(path[3]).unwrap();
        let (held, touching) = bench.world.pinch_contacts().expect("still held");
        let names: Vec<&str> = touching.iter().map(|(n, _)| n.as_str()).collect();
        assert!(
            names.contains(&"bed") && names.contains(&"f0"),
            "{held:?} {touching:?}"
        );
        assert!(
            !names.contains(&"p0"),
            "its own cells are not counted: {touching:?}"
        );
        assert!(
            touching.iter().all(|(_, i)| i.is_finite() && *i >= 0.0),
            "{touching:?}"
        );
        bench.gripper(false).unwrap();
        assert!(bench.world.pinch_contacts().is_none(), "released");
    }
}
