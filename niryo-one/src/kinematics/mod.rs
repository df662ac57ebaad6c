//! The Niryo One's kinematic model: the hardware-V2 URDF chain, joint limits, forward kinematics,
//! the robot's roll/pitch/yaw convention, inverse kinematics and joint-space paths.
//!
//! It exists so that the edge controller (which plans and checks motions) and the twin (which
//! serves `GET_POSE` and draws the arm) compute the same poses from the same joints. Pure
//! functions of their inputs: no I/O, no state. Frames follow the URDF: `base_link` is the robot
//! frame (x forward, z up), `tool_link` is the flange frame whose x axis points out of the hand.
//! Joint numbers in errors and messages are 1-based, as the robot counts them.

mod ik;
mod path;

pub use ik::{
    ANGLE_TOLERANCE_RAD, IkError, POSITION_TOLERANCE_M, ik_grasp, ik_pose, ik_side, ik_top_down,
    side_rotation, tool_pose_for_grasp, top_down_rotation,
};
pub use path::{PathError, PathSample, interpolate, sample_path, sample_tool_path};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;
use std::sync::LazyLock;

/// Number of joints of the arm.
pub const JOINT_COUNT: usize = 6;

/// A joint configuration, radians, joints 1 (base) to 6 (hand roll).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joints(pub [f64; JOINT_COUNT]);

/// The robot's "resting" pose (arm folded on itself).
pub const RESTING: Joints = Joints([0.0, 0.640187, -1.397485, 0.0, 0.0, 0.0]);
/// The "straight forward" pose: all joints at zero, upper arm up, forearm forward.
pub const STRAIGHT_FORWARD: Joints = Joints([0.0; JOINT_COUNT]);

impl Joints {
    /// The robot's "resting" pose.
    pub const RESTING: Joints = RESTING;
    /// All joints at zero.
    pub const STRAIGHT_FORWARD: Joints = STRAIGHT_FORWARD;

    /// True when every joint value is a finite number.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|q| q.is_finite())
    }

    /// Euclidean distance in joint space, radians.
    pub fn distance_rad(&self, other: &Joints) -> f64 {
        self.0
            .iter()
            .zip(other.0.iter())
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt()
    }

    /// Largest single-joint difference, radians.
    pub fn max_abs_difference_rad(&self, other: &Joints) -> f64 {
        self.0
            .iter()
            .zip(other.0.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }
}

/// A joint value outside its limits (joint is 1-based).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("joint {joint} = {value_rad} rad is outside [{lower_rad}, {upper_rad}]")]
pub struct LimitViolation {
    pub joint: usize,
    pub value_rad: f64,
    pub lower_rad: f64,
    pub upper_rad: f64,
}

/// Position, velocity and acceleration limits of the six joints (index 0 = joint 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointLimits {
    pub lower_rad: [f64; JOINT_COUNT],
    pub upper_rad: [f64; JOINT_COUNT],
    pub max_velocity_rad_s: [f64; JOINT_COUNT],
    pub max_acceleration_rad_s2: [f64; JOINT_COUNT],
}

impl JointLimits {
    /// The hardware-V2 URDF limits (`niryo-one.md` §2). Joint 2's lower limit is the URDF's
    /// -1.5708 rad, not the -1.91986 rad the robot's own validator still accepts. (The
    /// values are the URDF's own roundings, hence the clippy allowance.)
    #[allow(clippy::approx_constant)]
    pub const NIRYO_ONE_V2: JointLimits = JointLimits {
        lower_rad: [-3.05433, -1.57080, -1.397485, -3.05433, -1.74533, -2.57436],
        upper_rad: [3.05433, 0.640187, 1.570796, 3.05433, 1.91986, 2.57436],
        max_velocity_rad_s: [2.2, 2.0, 2.0, 2.0, 2.5, 3.14],
        max_acceleration_rad_s2: [1.5, 1.5, 1.4, 1.3, 1.8, 2.6],
    };

    /// The first joint outside its position limits, if any (NaN counts as outside).
    pub fn check(&self, q: &Joints) -> Result<(), LimitViolation> {
        for i in 0..JOINT_COUNT {
            let (v, lo, hi) = (q.0[i], self.lower_rad[i], self.upper_rad[i]);
            if !(lo..=hi).contains(&v) {
                return Err(LimitViolation {
                    joint: i + 1,
                    value_rad: v,
                    lower_rad: lo,
                    upper_rad: hi,
                });
            }
        }
        Ok(())
    }

    /// True when every joint lies within its position limits.
    pub fn contains(&self, q: &Joints) -> bool {
        self.check(q).is_ok()
    }

    /// `q` with every joint clamped into its position limits (NaN becomes the lower limit).
    pub fn clamp(&self, q: &Joints) -> Joints {
        let mut out = q.0;
        for (i, v) in out.iter_mut().enumerate() {
            *v = if v.is_nan() {
                self.lower_rad[i]
            } else {
                v.clamp(self.lower_rad[i], self.upper_rad[i])
            };
        }
        Joints(out)
    }
}

impl Default for JointLimits {
    fn default() -> Self {
        JointLimits::NIRYO_ONE_V2
    }
}

/// A URDF `<origin>`: translation then fixed-axis rotation R = Rz(yaw)·Ry(pitch)·Rx(roll).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UrdfOrigin {
    pub xyz_m: [f64; 3],
    pub rpy_rad: [f64; 3],
}

/// The origins of joints 1..6 in their parent link (hardware V2 URDF, `niryo-one.md` §2). Every
/// joint is revolute about its own z axis.
pub const JOINT_ORIGINS: [UrdfOrigin; JOINT_COUNT] = [
    UrdfOrigin {
        xyz_m: [0.0, 0.0, 0.103],
        rpy_rad: [0.0, 0.0, 0.0],
    },
    UrdfOrigin {
        xyz_m: [0.0, 0.0, 0.080],
        rpy_rad: [FRAC_PI_2, -FRAC_PI_2, 0.0],
    },
    UrdfOrigin {
        xyz_m: [0.210, 0.0, 0.0],
        rpy_rad: [0.0, 0.0, -FRAC_PI_2],
    },
    UrdfOrigin {
        xyz_m: [0.0415, 0.030, 0.0],
        rpy_rad: [0.0, FRAC_PI_2, 0.0],
    },
    UrdfOrigin {
        xyz_m: [0.0, 0.0, 0.180],
        rpy_rad: [0.0, -FRAC_PI_2, 0.0],
    },
    UrdfOrigin {
        xyz_m: [0.0164, -0.0055, 0.0],
        rpy_rad: [0.0, FRAC_PI_2, 0.0],
    },
];

/// The fixed joint from hand_link to tool_link.
pub const TOOL_ORIGIN: UrdfOrigin = UrdfOrigin {
    xyz_m: [0.0, 0.0, 0.0073],
    rpy_rad: [-FRAC_PI_2, -FRAC_PI_2, 0.0],
};

/// The frames [`forward_all`] returns, in chain order.
pub const LINK_NAMES: [&str; 7] = [
    "shoulder_link",
    "arm_link",
    "elbow_link",
    "forearm_link",
    "wrist_link",
    "hand_link",
    "tool_link",
];

/// A rigid frame as a rotation matrix and a translation (faster to chain than quaternions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    pub(crate) rotation: Matrix3<f64>,
    pub(crate) translation: Vector3<f64>,
}

impl Frame {
    pub(crate) fn identity() -> Frame {
        Frame {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    pub(crate) fn from_origin(o: &UrdfOrigin) -> Frame {
        let [roll, pitch, yaw] = o.rpy_rad;
        Frame {
            rotation: *rotation_from_rpy(roll, pitch, yaw).matrix(),
            translation: Vector3::new(o.xyz_m[0], o.xyz_m[1], o.xyz_m[2]),
        }
    }

    pub(crate) fn from_isometry(iso: &Isometry3<f64>) -> Frame {
        Frame {
            rotation: *iso.rotation.to_rotation_matrix().matrix(),
            translation: iso.translation.vector,
        }
    }

    pub(crate) fn to_isometry(self) -> Isometry3<f64> {
        let rotation = Rotation3::from_matrix_unchecked(self.rotation);
        Isometry3::from_parts(
            Translation3::from(self.translation),
            UnitQuaternion::from_rotation_matrix(&rotation),
        )
    }

    /// `self · other`.
    pub(crate) fn compose(&self, other: &Frame) -> Frame {
        Frame {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }

    /// `self · Rz(angle)`: a revolute joint about the frame's own z axis.
    pub(crate) fn rotate_z(&self, angle_rad: f64) -> Frame {
        let (s, c) = angle_rad.sin_cos();
        let m = &self.rotation;
        let c0 = m.column(0) * c + m.column(1) * s;
        let c1 = m.column(1) * c - m.column(0) * s;
        Frame {
            rotation: Matrix3::from_columns(&[c0, c1, m.column(2).into_owned()]),
            translation: self.translation,
        }
    }

    pub(crate) fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.translation + self.rotation * p
    }
}

/// The chain's fixed transforms, computed once.
pub(crate) struct Chain {
    pub(crate) joints: [Frame; JOINT_COUNT],
    pub(crate) tool: Frame,
}

pub(crate) static CHAIN: LazyLock<Chain> = LazyLock::new(|| Chain {
    joints: JOINT_ORIGINS.map(|o| Frame::from_origin(&o)),
    tool: Frame::from_origin(&TOOL_ORIGIN),
});

/// Every link frame in base_link: index i < 6 is the child link of joint i+1 (its z axis is
/// joint i+1's axis), index 6 is tool_link.
pub(crate) fn link_frames(q: &[f64; JOINT_COUNT]) -> [Frame; 7] {
    let chain = &*CHAIN;
    let mut frames = [Frame::identity(); 7];
    let mut current = Frame::identity();
    for i in 0..JOINT_COUNT {
        current = current.compose(&chain.joints[i]).rotate_z(q[i]);
        frames[i] = current;
    }
    frames[6] = current.compose(&chain.tool);
    frames
}

pub(crate) fn tool_frame(q: &[f64; JOINT_COUNT]) -> Frame {
    let chain = &*CHAIN;
    let mut current = Frame::identity();
    for (origin, angle) in chain.joints.iter().zip(q.iter()) {
        current = current.compose(origin).rotate_z(*angle);
    }
    current.compose(&chain.tool)
}

/// Forward kinematics: the tool_link pose in base_link.
pub fn forward(q: &Joints) -> Isometry3<f64> {
    tool_frame(&q.0).to_isometry()
}

/// Every link frame in base_link, in the order of [`LINK_NAMES`] (shoulder_link ... tool_link).
pub fn forward_all(q: &Joints) -> [Isometry3<f64>; 7] {
    link_frames(&q.0).map(Frame::to_isometry)
}

/// Where a point fixed in tool_link (e.g. a grasp point) is in base_link.
pub fn forward_point(q: &Joints, point_in_tool_m: &Vector3<f64>) -> Point3<f64> {
    Point3::from(tool_frame(&q.0).transform_point(point_in_tool_m))
}

/// The rotation R = Rz(yaw)·Ry(pitch)·Rx(roll) (URDF and the robot's MOVE_POSE / GET_POSE).
pub fn rotation_from_rpy(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// Below this, `cos(pitch)` counts as zero (pitch = ±π/2) and yaw is reported as 0.
const GIMBAL_LOCK_EPS: f64 = 1e-9;

/// The robot's (roll, pitch, yaw) of a rotation: the inverse of [`rotation_from_rpy`], as ROS
/// `tf.transformations.euler_from_matrix(M, 'sxyz')` computes it (pitch in [-π/2, π/2], roll
/// and yaw in (-π, π]). At pitch = ±π/2 only roll ± yaw is defined: yaw is then reported 0 and
/// roll carries the rotation, as ROS does.
pub fn rpy_from_rotation(rotation: &Rotation3<f64>) -> [f64; 3] {
    let m = rotation.matrix();
    let cos_pitch = (m[(0, 0)] * m[(0, 0)] + m[(1, 0)] * m[(1, 0)]).sqrt();
    if cos_pitch > GIMBAL_LOCK_EPS {
        [
            m[(2, 1)].atan2(m[(2, 2)]),
            (-m[(2, 0)]).atan2(cos_pitch),
            m[(1, 0)].atan2(m[(0, 0)]),
        ]
    } else {
        [(-m[(1, 2)]).atan2(m[(1, 1)]), (-m[(2, 0)]).atan2(cos_pitch), 0.0]
    }
}

/// A pose as the robot writes it: `[x, y, z, roll, pitch, yaw]` (m, rad).
pub fn xyz_rpy_from_pose(pose: &Isometry3<f64>) -> [f64; 6] {
    let t = pose.translation.vector;
    let [roll, pitch, yaw] = rpy_from_rotation(&pose.rotation.to_rotation_matrix());
    [t.x, t.y, t.z, roll, pitch, yaw]
}

/// The pose `[x, y, z, roll, pitch, yaw]` (m, rad) as an isometry.
pub fn pose_from_xyz_rpy(xyz_rpy: &[f64; 6]) -> Isometry3<f64> {
    let [x, y, z, roll, pitch, yaw] = *xyz_rpy;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&rotation_from_rpy(roll, pitch, yaw)),
    )
}

/// `angle` wrapped into (-π, π].
pub(crate) fn wrap_to_pi(angle_rad: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let mut a = angle_rad % TAU;
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn assert_pose(q: [f64; 6], xyz: [f64; 3], rpy: [f64; 3]) {
        let pose = forward(&Joints(q));
        let got = xyz_rpy_from_pose(&pose);
        for i in 0..3 {
            assert!((got[i] - xyz[i]).abs() < 1e-4, "{q:?}: xyz {got:?} vs {xyz:?}");
            assert!(
                (got[i + 3] - rpy[i]).abs() < 1e-4,
                "{q:?}: rpy {got:?} vs {rpy:?}"
            );
        }
    }

    #[test]
    fn forward_matches_the_check_values() {
        assert_pose([0.0; 6], [0.2452, 0.0, 0.4175], [0.0, 0.0, 0.0]);
        assert_pose(RESTING.0, [0.069574, 0.0, 0.200778], [0.0, 0.757298, 0.0]);
        assert_pose(
            [0.0, 0.0, PI / 2.0, 0.0, 0.0, 0.0],
            [-0.0245, 0.0, 0.6382],
            [0.0, -PI / 2.0, 0.0],
        );
        assert_pose(
            [0.0, -PI / 2.0, PI / 2.0, 0.0, 0.0, 0.0],
            [0.4552, 0.0, 0.2075],
            [0.0, 0.0, 0.0],
        );
    }

    #[test]
    fn forward_all_ends_with_forward_and_joint_axes_are_z() {
        let q = Joints([0.3, -0.4, 0.5, 1.0, -0.7, 2.0]);
        let frames = forward_all(&q);
        let tool = forward(&q);
        assert!((frames[6].translation.vector - tool.translation.vector).norm() < 1e-12);
        assert!(frames[6].rotation.angle_to(&tool.rotation) < 1e-12);
        // Joint 1 turns about the base's z axis, at the height of its origin.
        assert!((frames[0].translation.vector - Vector3::new(0.0, 0.0, 0.103)).norm() < 1e-12);
        assert!((frames[0].rotation * Vector3::z() - Vector3::z()).norm() < 1e-12);
        assert_eq!(LINK_NAMES.len(), frames.len());
    }

    #[test]
    fn tool_x_axis_points_down_for_a_top_down_pitch() {
        let r = rotation_from_rpy(0.0, PI / 2.0, 0.0);
        assert!((r * Vector3::x() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn rpy_round_trips_away_from_gimbal_lock() {
        for &(r, p, y) in &[
            (0.1, 0.2, 0.3),
            (-2.0, 1.2, 3.0),
            (3.0, -1.5, -3.0),
            (0.0, 0.0, 0.0),
        ] {
            let got = rpy_from_rotation(&rotation_from_rpy(r, p, y));
            assert!((got[0] - r).abs() < 1e-9 && (got[1] - p).abs() < 1e-9 && (got[2] - y).abs() < 1e-9);
        }
    }

    #[test]
    fn rpy_at_gimbal_lock_reports_zero_yaw_and_the_same_rotation() {
        let rot = rotation_from_rpy(0.4, PI / 2.0, 0.7);
        let rpy = rpy_from_rotation(&rot);
        assert_eq!(rpy[2], 0.0);
        assert!((rpy[1] - PI / 2.0).abs() < 1e-9);
        let back = rotation_from_rpy(rpy[0], rpy[1], rpy[2]);
        assert!(back.angle_to(&rot) < 1e-9);
    }

    #[test]
    fn pose_round_trip() {
        let v = [0.2, -0.1, 0.3, 0.5, -0.4, 2.5];
        let got = xyz_rpy_from_pose(&pose_from_xyz_rpy(&v));
        for i in 0..6 {
            assert!((got[i] - v[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn limits_check_clamp_and_named_poses() {
        let l = JointLimits::NIRYO_ONE_V2;
        assert!(l.contains(&RESTING));
        assert!(l.contains(&STRAIGHT_FORWARD));
        assert!((l.lower_rad[1] + std::f64::consts::FRAC_PI_2).abs() < 1e-5);
        let err = l.check(&Joints([0.0, -1.6, 0.0, 0.0, 0.0, 0.0])).unwrap_err();
        assert_eq!(err.joint, 2);
        assert!(l.check(&Joints([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])).is_err());
        let c = l.clamp(&Joints([9.0, -9.0, f64::NAN, 0.0, 0.0, 0.0]));
        assert!(l.contains(&c));
        assert_eq!(c.0[0], l.upper_rad[0]);
        for i in 0..JOINT_COUNT {
            assert!(l.max_velocity_rad_s[i] > 0.0 && l.max_acceleration_rad_s2[i] > 0.0);
        }
    }

    #[test]
    fn wrap_to_pi_stays_in_range() {
        for a in [-10.0, -PI, -1.0, 0.0, PI, 7.0, 100.0] {
            let w = wrap_to_pi(a);
            assert!(w > -PI - 1e-12 && w <= PI + 1e-12);
            assert!(
                ((a - w) / std::f64::consts::TAU).fract().abs() < 1e-9
                    || ((a - w) / std::f64::consts::TAU).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
