//! Task options: ε in cm and degrees into the request; bad values name the flag.

use pillow_protocol::geometry::BedPose;
use pillow_protocol::operator::Strategy;
use pillowctl::task::{RawTaskOptions, sequence_now};

#[test]
fn defaults_are_the_papers_epsilon() {
    let o = RawTaskOptions::default().validate().unwrap();
    assert!((o.tolerance.position_m - 0.037).abs() < 1e-12);
    assert!((o.tolerance.angle_rad - 15f64.to_radians()).abs() < 1e-12);
    let r = o.request(7, vec![BedPose::new(0.3, 0.0, 0.0)]);
    assert_eq!((r.task_id, r.max_actions, r.max_actions_per_pillow), (7, 40, 8));
    assert_eq!(r.strategy, Strategy::Default);
    assert!(r.tolerance.is_valid());
}

#[test]
fn bad_values_name_the_flag() {
    let base = RawTaskOptions::default();
    for (raw, flag) in [
        (
            RawTaskOptions {
                epsilon_cm: 0.0,
                ..base
            },
            "--epsilon-cm",
        ),
        (
            RawTaskOptions {
                epsilon_cm: f64::NAN,
                ..base
            },
            "--epsilon-cm",
        ),
        (
            RawTaskOptions {
                epsilon_deg: 91.0,
                ..base
            },
            "--epsilon-deg",
        ),
        (
            RawTaskOptions {
                max_actions: 0,
                ..base
            },
            "--max-actions",
        ),
        (
            RawTaskOptions {
                max_actions_per_pillow: 0,
                ..base
            },
            "--max-actions-per-pillow",
        ),
    ] {
        let e = raw.validate().unwrap_err();
        assert!(e.contains(flag), "{e}");
    }
}

#[test]
fn sequence_numbers_increase_across_calls() {
    let a = sequence_now();
    std::thread::sleep(std::time::Duration::from_millis(2));
    let b = sequence_now();
    assert!(b > a && a > 1_600_000_000_000_000, "{a} {b}");
}
