//! Pillow-goal assignment: Hungarian (O(n³)) on square random cost matrices from 2 to 200
//! pillows, against the paper's brute force (every permutation, O(n!)) for n = 2, 4, 8 in the
//! same run.
#![allow(clippy::unwrap_used)]

use criterion::{BenchmarkId, Criterion, black_box, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vision_host::assign::{brute_force, hungarian};

/// An n × n matrix of costs uniform in [0, 1), the same for a given n on every run.
fn random_costs(n: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(0xa551_0000 + n as u64);
    (0..n)
        .map(|_| (0..n).map(|_| rng.gen_range(0.0..1.0)).collect())
        .collect()
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("assign n x n");
    g.sample_size(50);
    for n in [2, 4, 8, 16, 50, 100, 200] {
        let cost = random_costs(n);
        g.bench_with_input(BenchmarkId::new("hungarian", n), &cost, |b, cost| {
            b.iter(|| black_box(hungarian(black_box(cost)).unwrap()))
        });
    }
    for n in [2, 4, 8] {
        let cost = random_costs(n);
        // Same optimum, so the comparison is like for like.
        let (h, p) = (hungarian(&cost).unwrap(), brute_force(&cost).unwrap());
        assert!(
            (h.total - p.total).abs() < 1e-9,
            "n = {n}: {} vs {}",
            h.total,
            p.total
        );
        g.bench_with_input(
            BenchmarkId::new("baseline: brute force (paper)", n),
            &cost,
            |b, cost| b.iter(|| black_box(brute_force(black_box(cost)).unwrap())),
        );
    }
    g.finish();
}

criterion_group!(assign, benches);
criterion_main!(assign);
