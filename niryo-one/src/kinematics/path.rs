//! Straight joint-space paths, sampled finely enough in tool space that a caller can check a
//! property (bed clearance, staying inside a region) at every sample and trust it in between.

use super::{CHAIN, JOINT_COUNT, Joints, forward_point};
use crate::tool::Tool;
use nalgebra::{Point3, Vector3};

/// A path may not be cut into more samples than this.
pub const MAX_PATH_SAMPLES: usize = 100_000;

/// Why a path could not be sampled.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PathError {
    #[error("the sample spacing must be a positive number of metres, got {0}")]
    InvalidStep(f64),
    #[error("the path's end points or the tool point are not finite")]
    NonFinite,
    #[error("the path would need {0} samples, more than {MAX_PATH_SAMPLES}: use a coarser spacing")]
    TooManySamples(usize),
    #[error("tool {0} has no known grasp point")]
    UnknownGraspPoint(Tool),
}

/// One sample of a joint-space path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Path parameter in [0, 1].
    pub t: f64,
    pub joints: Joints,
    /// The sampled tool point in base_link.
    pub point_in_robot_m: Point3<f64>,
}

/// The joint configuration a fraction `t` of the way from `a` to `b` (straight line in joint
/// space; `t` is clamped to [0, 1]).
pub fn interpolate(a: &Joints, b: &Joints, t: f64) -> Joints {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let mut out = [0.0; JOINT_COUNT];
    for (i, v) in out.iter_mut().enumerate() {
        // (1 - t)·a + t·b is exact at both ends.
        *v = (1.0 - t) * a.0[i] + t * b.0[i];
    }
    Joints(out)
}

/// An upper bound on the distance from joint i's axis to a point fixed in tool_link: the sum of
/// the lengths of every offset between joint i's origin and the point.
fn lever_arm_bounds_m(point_in_tool_m: &Vector3<f64>) -> [f64; JOINT_COUNT] {
    let chain = &*CHAIN;
    let mut bounds = [0.0; JOINT_COUNT];
    let mut beyond = chain.tool.translation.norm() + point_in_tool_m.norm();
    for i in (0..JOINT_COUNT).rev() {
        bounds[i] = beyond;
        beyond += chain.joints[i].translation.norm();
    }
    bounds
}

/// Samples the straight joint-space path from `a` to `b` so that the point `point_in_tool_m`
/// (fixed in tool_link) travels at most `max_step_m` along its path between consecutive samples
/// (a guaranteed bound, not just the chord). The first sample is `a`, the last `b`.
pub fn sample_path(
    a: &Joints,
    b: &Joints,
    point_in_tool_m: &Vector3<f64>,
    max_step_m: f64,
) -> Result<Vec<PathSample>, PathError> {
    if !(max_step_m.is_finite() && max_step_m > 0.0) {
        return Err(PathError::InvalidStep(max_step_m));
    }
    if !(a.is_finite() && b.is_finite() && point_in_tool_m.iter().all(|v| v.is_finite())) {
        return Err(PathError::NonFinite);
    }
    // The point's speed is at most Σ |q̇_i| · (distance from axis i), so this many equal steps
    // keep every step's travel within max_step_m.
    let bounds = lever_arm_bounds_m(point_in_tool_m);
    let travel_bound_m: f64 = (0..JOINT_COUNT)
        .map(|i| (b.0[i] - a.0[i]).abs() * bounds[i])
        .sum();
    let steps_f = (travel_bound_m / max_step_m).ceil().max(1.0);
    if steps_f >= MAX_PATH_SAMPLES as f64 {
        return Err(PathError::TooManySamples(if steps_f < usize::MAX as f64 {
            steps_f as usize + 1
        } else {
            usize::MAX
        }));
    }
    let steps = steps_f as usize;
    let samples = (0..=steps)
        .map(|k| {
            let t = k as f64 / steps as f64;
            let joints = interpolate(a, b, t);
            PathSample {
                t,
                joints,
                point_in_robot_m: forward_point(&joints, point_in_tool_m),
            }
        })
        .collect();
    Ok(samples)
}

/// [`sample_path`] for `tool`'s grasp point.
pub fn sample_tool_path(
    a: &Joints,
    b: &Joints,
    tool: Tool,
    max_step_m: f64,
) -> Result<Vec<PathSample>, PathError> {
    let offset = tool
        .grasp_offset_in_tool_m()
        .ok_or(PathError::UnknownGraspPoint(tool))?;
    sample_path(a, b, &offset, max_step_m)
}

#[cfg(test)]
mod tests {
    use super::super::{RESTING, STRAIGHT_FORWARD};
    use super::*;

    #[test]
    fn interpolate_ends_and_middle() {
        let a = RESTING;
        let b = Joints([1.0, 0.0, 0.0, -1.0, 0.5, 2.0]);
        assert_eq!(interpolate(&a, &b, 0.0), a);
        assert_eq!(interpolate(&a, &b, 1.0), b);
        assert_eq!(interpolate(&a, &b, 7.0), b);
        let m = interpolate(&a, &b, 0.5);
        assert!((m.0[0] - 0.5).abs() < 1e-12 && (m.0[5] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn consecutive_samples_are_within_the_step() {
        let a = RESTING;
        let b = Joints([1.2, -0.9, 0.8, 2.0, -1.0, -2.0]);
        let step = 0.01;
        let samples = sample_tool_path(&a, &b, Tool::Gripper1, step).unwrap();
        assert_eq!(samples.first().unwrap().joints, a);
        assert_eq!(samples.last().unwrap().joints, b);
        // Check the bound on a much finer path too: travel between samples, not just chords.
        let offset = Tool::Gripper1.grasp_offset_in_tool_m().unwrap();
        for pair in samples.windows(2) {
            let fine = 20;
            let mut travel = 0.0;
            let mut last = pair[0].point_in_robot_m;
            for k in 1..=fine {
                let t = pair[0].t + (pair[1].t - pair[0].t) * k as f64 / fine as f64;
                let p = forward_point(&interpolate(&a, &b, t), &offset);
                travel += (p - last).norm();
                last = p;
            }
            assert!(travel <= step + 1e-12, "travel {travel}");
        }
    }

    #[test]
    fn a_still_path_is_two_samples_and_bad_input_is_refused() {
        let s = sample_path(&STRAIGHT_FORWARD, &STRAIGHT_FORWARD, &Vector3::zeros(), 0.01).unwrap();
        assert_eq!(s.len(), 2);
        assert_eq!(
            sample_path(&RESTING, &RESTING, &Vector3::zeros(), 0.0),
            Err(PathError::InvalidStep(0.0))
        );
        let nan = Joints([f64::NAN; 6]);
        assert_eq!(
            sample_path(&nan, &RESTING, &Vector3::zeros(), 0.01),
            Err(PathError::NonFinite)
        );
        assert!(matches!(
            sample_path(&RESTING, &Joints([3.0; 6]), &Vector3::zeros(), 1e-9),
            Err(PathError::TooManySamples(_))
        ));
        assert_eq!(
            sample_tool_path(&RESTING, &RESTING, Tool::Electromagnet1, 0.01),
            Err(PathError::UnknownGraspPoint(Tool::Electromagnet1))
        );
    }
}
