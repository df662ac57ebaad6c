//! The twin's camera budget: one 1280 × 720 RGB-D render of the reference scene (bed, two
//! six-cell pillows, arm, toys) must take ≤ 15 ms. Measures the full sensor model, the ideal
//! render, the same on one thread, the one-shot `render` (fresh buffers), and a baseline that
//! only fills the three output buffers, then prints the ratios to the baseline.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use pillow_sim_render::reference_scene::{self, ReferenceScene};
use pillow_sim_render::{BACKGROUND_RGB, Frame, Renderer, render};

fn full(renderer: &mut Renderer, scene: &ReferenceScene, frame: &mut Frame, seed: u64) {
    renderer.render_into(
        &scene.meshes,
        &scene.camera,
        &scene.lighting,
        &scene.sensor,
        seed,
        frame,
    );
}

fn ideal(renderer: &mut Renderer, scene: &ReferenceScene, frame: &mut Frame) {
    renderer.render_ideal_into(&scene.meshes, &scene.camera, &scene.lighting, frame);
}

/// What any renderer must at least do: write every output byte once.
fn fill_buffers(frame: &mut Frame) {
    for px in frame.rgb.chunks_exact_mut(3) {
        px.copy_from_slice(&BACKGROUND_RGB);
    }
    frame.depth_mm.fill(0);
    frame.object_id.fill(0);
}

/// Median and minimum wall time of `runs` calls of `f`, after a few warm-up calls. The minimum
/// shows the cost without interference from other processes on a shared machine.
fn times(runs: usize, mut f: impl FnMut()) -> (Duration, Duration) {
    for _ in 0..5 {
        f();
    }
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    times.sort();
    (times[runs / 2], times[0])
}

fn main() {
    let scene = reference_scene::bedroom();
    let triangles: usize = scene.meshes.iter().map(|m| m.triangle_count()).sum();
    let mut renderer = Renderer::new();
    let mut single = Renderer::with_threads(1);
    let mut frame = Frame::empty();
    full(&mut renderer, &scene, &mut frame, 0);
    println!(
        "scene: {} meshes, {triangles} triangles, {} x {} px, {} threads",
        scene.meshes.len(),
        frame.width_px,
        frame.height_px,
        renderer.threads()
    );

    let mut criterion = Criterion::default().configure_from_args();
    let mut seed = 0u64;
    criterion.bench_function("render_1280x720_sensor", |b| {
        b.iter(|| {
            seed += 1;
            full(&mut renderer, &scene, &mut frame, seed);
            black_box(&frame);
        })
    });
    criterion.bench_function("render_1280x720_ideal", |b| {
        b.iter(|| {
            ideal(&mut renderer, &scene, &mut frame);
            black_box(&frame);
        })
    });
    criterion.bench_function("render_1280x720_sensor_1_thread", |b| {
        b.iter(|| {
            full(&mut single, &scene, &mut frame, 1);
            black_box(&frame);
        })
    });
    criterion.bench_function("render_1280x720_sensor_fresh_buffers", |b| {
        b.iter(|| {
            black_box(render(
                &scene.meshes,
                &scene.camera,
                &scene.lighting,
                &scene.sensor,
                1,
            ))
        })
    });
    criterion.bench_function("baseline_fill_output_buffers", |b| {
        b.iter(|| {
            fill_buffers(&mut frame);
            black_box(&frame);
        })
    });
    criterion.final_summary();

    // The same, measured back to back in one loop, for the ratio table.
    let runs = 60;
    let (baseline, baseline_min) = times(runs, || fill_buffers(black_box(&mut frame)));
    let rows = [
        (
            "render (sensor model)",
            times(runs, || full(&mut renderer, &scene, &mut frame, 3)),
        ),
        (
            "render_ideal",
            times(runs, || ideal(&mut renderer, &scene, &mut frame)),
        ),
        (
            "render, 1 thread",
            times(runs, || full(&mut single, &scene, &mut frame, 3)),
        ),
        (
            "render(), fresh buffers",
            times(runs, || {
                black_box(render(
                    &scene.meshes,
                    &scene.camera,
                    &scene.lighting,
                    &scene.sensor,
                    3,
                ));
            }),
        ),
    ];
    println!(
        "\n{runs} runs each; baseline (fill the three output buffers): median {baseline:.2?}, min {baseline_min:.2?}"
    );
    println!(
        "{:<26} {:>9} {:>9} {:>10}  budget",
        "", "median", "min", "median/baseline"
    );
    for (name, (median, min)) in rows {
        let ratio = median.as_secs_f64() / baseline.as_secs_f64();
        let budget = if median <= Duration::from_millis(15) {
            "within 15 ms"
        } else {
            "OVER 15 ms"
        };
        println!("{name:<26} {median:>9.2?} {min:>9.2?} {ratio:>9.1} x  {budget}");
    }
}
