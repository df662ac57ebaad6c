//! Geometry on the bed plane and in the robot frame, with units and frames in every name.
//!
//! The robot base frame F_R is the global frame: x forward from the robot, z up, the bed surface
//! parallel to x-y. A pillow is symmetric under a half turn, so its orientation lives in
//! [-π/2, π/2] and angle errors are taken modulo π. This module is pure math: no I/O.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};

/// Wraps an angle into [-π/2, π/2] (a pillow's long axis is the same line after a half turn).
pub fn wrap_half_turn_rad(angle_rad: f64) -> f64 {
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    let mut a = angle_rad.rem_euclid(PI); // [0, π)
    if a > FRAC_PI_2 {
        a -= PI;
    }
    a
}

/// Wraps an angle into (-π, π].
pub fn wrap_full_turn_rad(angle_rad: f64) -> f64 {
    if !angle_rad.is_finite() {
        return angle_rad;
    }
    let a = angle_rad.rem_euclid(2.0 * PI); // [0, 2π)
    if a > PI { a - 2.0 * PI } else { a }
}

/// Signed orientation change from `from_rad` to `to_rad`, modulo π, in [-π/2, π/2].
pub fn half_turn_difference_rad(from_rad: f64, to_rad: f64) -> f64 {
    wrap_half_turn_rad(to_rad - from_rad)
}

/// A point on the bed plane in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct PointInRobot2 {
    pub x_m: f64,
    pub y_m: f64,
}

/// A point in the robot frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct PointInRobot3 {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
}

/// A pose on the bed plane in the robot frame: the pillow's centre and the angle of its long
/// edge about +z, always in [-π/2, π/2].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct BedPose {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl BedPose {
    /// A pose with its angle wrapped to [-π/2, π/2].
    pub fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            theta_rad: wrap_half_turn_rad(theta_rad),
        }
    }

    pub fn position(&self) -> PointInRobot2 {
        PointInRobot2 {
            x_m: self.x_m,
            y_m: self.y_m,
        }
    }

    /// Planar distance between the two centres.
    pub fn distance_m(&self, other: &BedPose) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }

    /// Absolute orientation difference modulo π, in [0, π/2].
    pub fn angle_error_rad(&self, other: &BedPose) -> f64 {
        half_turn_difference_rad(self.theta_rad, other.theta_rad).abs()
    }

    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_finite()
    }
}

/// A rigid pose in the robot frame: translation and roll/pitch/yaw (fixed axes,
/// R = Rz(yaw)·Ry(pitch)·Rx(roll), the convention of the Niryo One and of URDF).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Pose3 {
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
}

impl Pose3 {
    pub fn is_finite(&self) -> bool {
        [
            self.x_m,
            self.y_m,
            self.z_m,
            self.roll_rad,
            self.pitch_rad,
            self.yaw_rad,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// A pillow's extent: long edge, short edge and height above the bed, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PillowSize {
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

impl PillowSize {
    pub fn is_valid(&self) -> bool {
        [self.length_m, self.width_m, self.height_m]
            .iter()
            .all(|v| v.is_finite() && *v > 0.0)
            && self.length_m >= self.width_m
    }
}

/// A closed polygon on the bed plane in the robot frame (vertices in order, last ≠ first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct PolygonInRobot {
    pub vertices_m: Vec<[f64; 2]>,
}

impl PolygonInRobot {
    /// Even-odd rule point-in-polygon test.
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        let v = &self.vertices_m;
        let n = v.len();
        if n < 3 {
            return false;
        }
        let mut inside = false;
        let mut j = n - 1;
        for i in 0..n {
            let ([xi, yi], [xj, yj]) = (v[i], v[j]);
            if (yi > y_m) != (yj > y_m) && x_m < (xj - xi) * (y_m - yi) / (yj - yi) + xi {
                inside = !inside;
            }
            j = i;
        }
        inside
    }

    /// Signed-area magnitude (shoelace), m².
    pub fn area_m2(&self) -> f64 {
        let v = &self.vertices_m;
        let n = v.len();
        if n < 3 {
            return 0.0;
        }
        let mut twice = 0.0;
        for i in 0..n {
            let [x0, y0] = v[i];
            let [x1, y1] = v[(i + 1) % n];
            twice += x0 * y1 - x1 * y0;
        }
        twice.abs() / 2.0
    }
}

/// The placement tolerance ε = (position, angle) of the paper (3.7 cm, 15° by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerance {
    pub position_m: f64,
    pub angle_rad: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Self {
            position_m: 0.037,
            angle_rad: 15f64.to_radians(),
        }
    }
}

impl Tolerance {
    /// True when `actual` is within this tolerance of `goal`.
    pub fn accepts(&self, actual: &BedPose, goal: &BedPose) -> bool {
        actual.distance_m(goal) <= self.position_m && actual.angle_error_rad(goal) <= self.angle_rad
    }

    pub fn is_valid(&self) -> bool {
        self.position_m.is_finite()
            && self.position_m > 0.0
            && self.angle_rad.is_finite()
            && self.angle_rad > 0.0
            && self.angle_rad <= FRAC_PI_2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn half_turn_wrap_examples() {
        assert!((wrap_half_turn_rad(PI) - 0.0).abs() < 1e-12);
        assert!((wrap_half_turn_rad(0.75 * PI) + 0.25 * PI).abs() < 1e-12);
        assert!((wrap_half_turn_rad(-0.75 * PI) - 0.25 * PI).abs() < 1e-12);
        assert!((wrap_half_turn_rad(FRAC_PI_2) - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn angle_error_is_modulo_pi() {
        let a = BedPose::new(0.0, 0.0, 80f64.to_radians());
        let b = BedPose::new(0.0, 0.0, -80f64.to_radians());
        assert!((a.angle_error_rad(&b).to_degrees() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn polygon_contains_and_area() {
        let square = PolygonInRobot {
            vertices_m: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        };
        assert!(square.contains(0.5, 0.5));
        assert!(!square.contains(1.5, 0.5));
        assert!((square.area_m2() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn tolerance_accepts_boundary() {
        let t = Tolerance::default();
        let goal = BedPose::new(0.3, 0.0, 0.0);
        assert!(t.accepts(&BedPose::new(0.33, 0.0, 0.2), &goal));
        assert!(!t.accepts(&BedPose::new(0.34, 0.0, 0.0), &goal));
        assert!(!t.accepts(&BedPose::new(0.3, 0.0, 0.3), &goal));
    }

    proptest! {
        #[test]
        fn wrap_lands_in_range(a in -100.0f64..100.0) {
            let w = wrap_half_turn_rad(a);
            prop_assert!((-FRAC_PI_2..=FRAC_PI_2).contains(&w));
            // same line: differs by a multiple of π
            let k = ((a - w) / PI).round();
            prop_assert!((a - w - k * PI).abs() < 1e-9);
        }

        #[test]
        fn full_wrap_lands_in_range(a in -100.0f64..100.0) {
            let w = wrap_full_turn_rad(a);
            prop_assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
        }
    }
}
