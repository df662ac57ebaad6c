//! IK measurement: 10,000 random reachable poses (FK of random joints within the limits),
//! solved from two kinds of seed, with success rate, worst pose errors and solve times.
//!
//! Run in release: `cargo run -p niryo-one --release --example ik_bench`. Deterministic: the
//! joints come from a fixed-seed ChaCha8 generator.

use niryo_one::kinematics::{JointLimits, Joints, RESTING, forward, ik_pose};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

const SAMPLES: usize = 10_000;

struct Report {
    successes: usize,
    max_position_error_m: f64,
    max_angle_error_rad: f64,
    times_us: Vec<f64>,
    failures: Vec<String>,
}

fn run(name: &str, targets: &[(Joints, Joints)]) {
    let mut report = Report {
        successes: 0,
        max_position_error_m: 0.0,
        max_angle_error_rad: 0.0,
        times_us: Vec::with_capacity(targets.len()),
        failures: Vec::new(),
    };
    for (truth, seed) in targets {
        let target = forward(truth);
        let start = Instant::now();
        let result = ik_pose(&target, seed);
        report.times_us.push(start.elapsed().as_secs_f64() * 1e6);
        match result {
            Ok(q) => {
                let got = forward(&q);
                let dp = (got.translation.vector - target.translation.vector).norm();
                let da = got.rotation.angle_to(&target.rotation);
                report.max_position_error_m = report.max_position_error_m.max(dp);
                report.max_angle_error_rad = report.max_angle_error_rad.max(da);
                if dp <= 1e-4 && da <= 0.1f64.to_radians() && JointLimits::NIRYO_ONE_V2.contains(&q) {
                    report.successes += 1;
                } else {
                    report.failures.push(format!("{truth:?}: error {dp} m {da} rad"));
                }
            }
            Err(e) => report.failures.push(format!("{truth:?} from {seed:?}: {e}")),
        }
    }
    let mut sorted = report.times_us.clone();
    sorted.sort_by(f64::total_cmp);
    let pct = |p: f64| {
        sorted
            .get(((sorted.len() as f64 - 1.0) * p).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let mean = sorted.iter().sum::<f64>() / sorted.len().max(1) as f64;
    println!("{name}");
    println!(
        "  success {}/{} ({:.2} %)",
        report.successes,
        targets.len(),
        100.0 * report.successes as f64 / targets.len().max(1) as f64
    );
    println!(
        "  max position error {:.3e} m, max angle error {:.3e} rad ({:.3e} deg)",
        report.max_position_error_m,
        report.max_angle_error_rad,
        report.max_angle_error_rad.to_degrees()
    );
    println!(
        "  time per solve: median {:.1} us, mean {:.1} us, p99 {:.1} us, max {:.1} us",
        pct(0.5),
        mean,
        pct(0.99),
        pct(1.0)
    );
    for f in report.failures.iter().take(5) {
        println!("  failure: {f}");
    }
}

fn random_joints(rng: &mut ChaCha8Rng) -> Joints {
    let l = JointLimits::NIRYO_ONE_V2;
    let mut q = [0.0; 6];
    for (i, v) in q.iter_mut().enumerate() {
        *v = rng.gen_range(l.lower_rad[i]..=l.upper_rad[i]);
    }
    Joints(q)
}

fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0001);
    let truths: Vec<Joints> = (0..SAMPLES).map(|_| random_joints(&mut rng)).collect();

    let near: Vec<(Joints, Joints)> = truths
        .iter()
        .map(|q| {
            let mut seed = q.0;
            for v in &mut seed {
                *v += rng.gen_range(-0.1..=0.1);
            }
            (*q, JointLimits::NIRYO_ONE_V2.clamp(&Joints(seed)))
        })
        .collect();
    let resting: Vec<(Joints, Joints)> = truths.iter().map(|q| (*q, RESTING)).collect();
    let random: Vec<(Joints, Joints)> = truths.iter().map(|q| (*q, random_joints(&mut rng))).collect();

    println!("ik_bench: {SAMPLES} poses from random joints within the URDF limits (ChaCha8, fixed seed)");
    run(
        "seed = the true joints ± 0.1 rad (tracking a moving target)",
        &near,
    );
    run("seed = RESTING (cold start)", &resting);
    run("seed = other random joints", &random);
}
