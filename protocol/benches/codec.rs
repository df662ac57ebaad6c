//! Envelope encode + decode of a command (target ≤ 1 µs) and of a raw 1280 × 720 RGB-D frame,
//! 4.6 MB (target ≤ 2 ms), owned and borrowed. Baseline in the same run: a plain `memcpy` of
//! the frame's bytes, the least any encoder must do. Figures go to docs/benchmarks.md.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use pillow_protocol::camera::*;
use pillow_protocol::geometry::*;
use pillow_protocol::host_to_edge::*;
use pillow_protocol::*;

fn command() -> Command {
    Command {
        sender: HostId::new("vision-host-1").unwrap(),
        sequence: 12345,
        ttl_ms: 2000,
        action: Action::PillowMove(PillowMove {
            pillow: PillowRef {
                id: 1,
                pose: BedPose::new(0.31, -0.12, 0.4),
                size: PillowSize {
                    length_m: 0.2,
                    width_m: 0.13,
                    height_m: 0.065,
                },
            },
            target: BedPose::new(0.25, 0.05, -0.3),
            grasp_offset_m: [0.0, 0.0],
            via: None,
            speed_percent: 60,
        }),
    }
}

fn frame() -> RgbdFrame {
    let (w, h) = (1280u32, 720u32);
    let n = (w * h) as usize;
    RgbdFrame {
        sequence: 1,
        capture_time_ns: 0,
        intrinsics: Intrinsics::d415_like(w, h),
        depth_scale_m: 0.001,
        color_encoding: ColorEncoding::Rgb8,
        color: (0..3 * n).map(|i| (i * 7 % 251) as u8).collect(),
        depth_encoding: DepthEncoding::U16Le,
        depth: (0..n)
            .flat_map(|i| (600 + (i % 400) as u16).to_le_bytes())
            .collect(),
    }
}

fn benches(c: &mut Criterion) {
    let cmd = command();
    c.bench_function("command encode+decode", |b| {
        b.iter(|| {
            let bytes = encode(black_box(&cmd)).unwrap();
            let back: Command = decode(&bytes).unwrap();
            black_box(back)
        })
    });

    let f = frame();
    let total = f.color.len() + f.depth.len();
    assert!(total > 4_600_000);
    let mut g = c.benchmark_group("rgbd frame 1280x720 raw (4.6 MB)");
    g.sample_size(30);
    g.bench_function("baseline: memcpy of the image bytes", |b| {
        b.iter(|| {
            let mut v = Vec::with_capacity(total);
            v.extend_from_slice(&f.color);
            v.extend_from_slice(&f.depth);
            black_box(v)
        })
    });
    g.bench_function("encode+decode (borrowed view)", |b| {
        b.iter(|| {
            let bytes = encode(black_box(&f)).unwrap();
            let view: RgbdFrameView<'_> = decode(&bytes).unwrap();
            black_box(view.color.len() + view.depth.len())
        })
    });
    g.bench_function("encode+decode (owned)", |b| {
        b.iter(|| {
            let bytes = encode(black_box(&f)).unwrap();
            let back: RgbdFrame = decode(&bytes).unwrap();
            black_box(back)
        })
    });
    g.finish();
}

criterion_group!(codec, benches);
criterion_main!(codec);
