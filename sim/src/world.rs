//! The physics world: bed, deformable pillows, toys, blanket folds and the gripper (rapier3d).
//!
//! A pillow is a filling of rigid cells joined by soft constraints, under a pillowcase body
//! that can shift and turn over the filling by a bounded slack before it drags it. The gripper
//! is a kinematic body that follows the arm's grasp point; when its fingers close, whatever
//! fabric lies between them is pinched (a stiff joint to that pillow's case), and the pinch
//! slips when the force or torque it carries exceeds what the gathered fabric holds. Nothing
//! here reads a goal or decides an outcome: what moves is what the contacts and joints move.
//! No I/O.

use crate::arm::Arm;
use crate::params::PhysicsParams;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use niryo_one::kinematics::forward;
use pillow_protocol::geometry::{BedPose, wrap_half_turn_rad};
use pillow_protocol::sim::{PillowKind, TruePillow};
use pillow_protocol::site::Site;
use rapier3d::prelude::*;

const G_BED: Group = Group::GROUP_1;
const G_FINGERS: Group = Group::GROUP_2;
const G_TOYS: Group = Group::GROUP_3;
const G_FOLDS: Group = Group::GROUP_4;
/// Pillow k is in group 9 + k (k < 16).
fn pillow_group(k: usize) -> Group {
    Group::from_bits_truncate(1 << (8 + k.min(15)))
}
fn all_pillows() -> Group {
    Group::from_bits_truncate(0xffff << 8)
}

/// How far drawn pillow cells reach into their neighbours (hides the seams between cells).
const PILLOW_DRAW_OVERLAP_M: f32 = 0.006;

/// A box to draw: the renderer's view of the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawBox {
    pub pose_in_robot: Isometry3<f64>,
    pub half_extents_m: [f64; 3],
    pub color_rgb: [u8; 3],
    /// 0 bed, 1..=99 pillows (id + 1), 100.. toys, 200.. folds.
    pub object_id: u16,
}

struct Pillow {
    id: u32,
    kind: PillowKind,
    cells: Vec<RigidBodyHandle>,
    cell_half_m: Vector,
    case: RigidBodyHandle,
    /// How many times the gripper has pinched this pillow's case: each pinch pulls the case
    /// and creases it afresh, so its look changes (see [`World::pillow_creases`]).
    creases: u32,
}

struct Toy {
    body: RigidBodyHandle,
    half_m: Vector,
    color_rgb: [u8; 3],
}

struct Fold {
    slabs: Vec<RigidBodyHandle>,
    half_m: Vector,
    color_rgb: [u8; 3],
}

/// A live pinch: the gripper holds a pillow's case.
#[derive(Debug, Clone, Copy)]
struct Pinch {
    pillow_index: usize,
    joint: ImpulseJointHandle,
}

/// What happened to the grasp during a step (for logs and the twin's own tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspEvent {
    Pinched { pillow_id: u32 },
    ClosedOnNothing,
    Slipped { pillow_id: u32 },
    Released { pillow_id: u32 },
}

pub struct World {
    params: PhysicsParams,
    phys: PhysicsWorld,
    bed_top_z_m: f64,
    bed_half_m: [f64; 2],
    bed_pose: Isometry3<f64>,
    pillows: Vec<Pillow>,
    toys: Vec<Toy>,
    folds: Vec<Fold>,
    gripper: RigidBodyHandle,
    pinch: Option<Pinch>,
    previous_opening: f64,
    time_s: f64,
    /// Chooses how this bed's cloth looks (the pillowcases' wrinkles, see
    /// [`crate::camera::scene_meshes`]); the scenario seed when built from one.
    appearance_seed: u64,
}

fn v3(v: Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn pose_from_iso(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        v3(iso.translation.vector),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

fn iso_from_pose(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    )
}

impl World {
    /// Which of the twin's looks this bed has (see the field's doc); 0 for a bare world.
    pub fn appearance_seed(&self) -> u64 {
        self.appearance_seed
    }

    pub fn set_appearance_seed(&mut self, seed: u64) {
        self.appearance_seed = seed;
    }

    /// How many times the gripper has pinched the case of the pillow drawn with `object_id`
    /// (pillow id + 1, as in [`DrawBox`]); 0 for other ids.
    pub fn pillow_creases(&self, object_id: u16) -> u32 {
        self.pillows
            .iter()
            .find(|p| p.id + 1 == u32::from(object_id))
            .map_or(0, |p| p.creases)
    }

    /// A world holding only the bed of `site`.
    pub fn new(site: &Site, params: PhysicsParams) -> World {
        let mut phys = PhysicsWorld {
            gravity: Vector::new(0.0, 0.0, -9.81),
            ..Default::default()
        };
        phys.integration_parameters.dt = params.dt_s;
        phys.integration_parameters.num_solver_iterations = params.solver_iterations;
        let bed = &site.bed;
        let thickness = 0.10;
        let bed_pose = Isometry3::from_parts(
            Translation3::new(bed.centre_x_m, bed.centre_y_m, bed.top_z_m - thickness / 2.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), bed.yaw_rad),
        );
        let everything = Group::all();
        phys.insert(
            RigidBodyBuilder::fixed().pose(pose_from_iso(&bed_pose)),
            ColliderBuilder::cuboid(
                (bed.width_m / 2.0) as f32,
                (bed.length_m / 2.0) as f32,
                (thickness / 2.0) as f32,
            )
            .friction(params.bed_friction)
            .collision_groups(InteractionGroups::new(
                G_BED,
                everything,
                InteractionTestMode::And,
            )),
        );
        let (gripper, _) = phys.insert(
            RigidBodyBuilder::kinematic_position_based().translation(Vector::new(0.0, 0.0, 0.5)),
            ColliderBuilder::cuboid(0.01, 0.012, 0.02).collision_groups(InteractionGroups::new(
                G_FINGERS,
                G_TOYS | G_FOLDS,
                InteractionTestMode::And,
            )),
        );
        World {
            params,
            phys,
            bed_top_z_m: bed.top_z_m,
            bed_half_m: [bed.width_m / 2.0, bed.length_m / 2.0],
            bed_pose,
            pillows: Vec::new(),
            toys: Vec::new(),
            folds: Vec::new(),
            gripper,
            pinch: None,
            previous_opening: 1.0,
            time_s: 0.0,
            appearance_seed: 0,
        }
    }

    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    pub fn bed_top_z_m(&self) -> f64 {
        self.bed_top_z_m
    }
    pub fn is_pinching(&self) -> bool {
        self.pinch.is_some()
    }

    /// Puts a pillow of `kind` resting on the bed at `pose`.
    pub fn add_pillow(&mut self, id: u32, kind: &PillowKind, pose: BedPose) {
        let p = self.params;
        let k = self.pillows.len();
        let (nx, ny) = (p.cells_along_length.max(1), p.cells_along_width.max(1));
        let (len, wid, hgt) = (
            kind.size.length_m as f32,
            kind.size.width_m as f32,
            kind.size.height_m as f32,
        );
        let cl = (len - (nx as f32 - 1.0) * p.cell_gap_m) / nx as f32;
        let cw = (wid - (ny as f32 - 1.0) * p.cell_gap_m) / ny as f32;
        let half = Vector::new(cl / 2.0, cw / 2.0, hgt / 2.0);
        let rot = Rotation::from_rotation_z(pose.theta_rad as f32);
        let centre = Vector::new(pose.x_m as f32, pose.y_m as f32, self.bed_top_z_m as f32);
        let cell_mass = p.pillow_mass_kg / (nx * ny) as f32;
        let groups = InteractionGroups::new(
            pillow_group(k),
            (Group::all() - G_FINGERS - pillow_group(k)) | (all_pillows() - pillow_group(k)),
            InteractionTestMode::And,
        );
        let local = |i: usize, j: usize| {
            Vector::new(
                -len / 2.0 + cl / 2.0 + i as f32 * (cl + p.cell_gap_m),
                -wid / 2.0 + cw / 2.0 + j as f32 * (cw + p.cell_gap_m),
                hgt / 2.0 + 0.0005,
            )
        };
        let mut cells = Vec::with_capacity(nx * ny);
        for i in 0..nx {
            for j in 0..ny {
                let (body, _) = self.phys.insert(
                    RigidBodyBuilder::dynamic()
                        .pose(Pose::from_parts(centre + rot * local(i, j), rot))
                        .linear_damping(0.5)
                        .angular_damping(0.5),
                    ColliderBuilder::cuboid(half.x, half.y, half.z)
                        .mass(cell_mass)
                        .friction(p.pillow_friction)
                        .collision_groups(groups),
                );
                cells.push(body);
            }
        }
        let softness = SpringCoefficients::new(p.cell_joint_hz, p.cell_joint_damping);
        for i in 0..nx {
            for j in 0..ny {
                let a = cells[i * ny + j];
                let mut link = |b: RigidBodyHandle, delta: Vector| {
                    let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
                        .local_anchor1(delta / 2.0)
                        .local_anchor2(-delta / 2.0)
                        .softness(softness)
                        .contacts_enabled(false);
                    self.phys.insert_impulse_joint(a, b, joint);
                };
                if i + 1 < nx {
                    link(cells[(i + 1) * ny + j], local(i + 1, j) - local(i, j));
                }
                if j + 1 < ny {
                    link(cells[i * ny + j + 1], local(i, j + 1) - local(i, j));
                }
            }
        }
        // The pillowcase: no collider of its own; it rides on the middle cells within its slack.
        let case_inertia = p.case_mass_kg * (len * len + wid * wid) / 12.0;
        let case_local = Vector::new(0.0, 0.0, hgt + 0.0005);
        let (case, _) = self.phys.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(centre + rot * case_local, rot))
                .gravity_scale(0.0)
                .linear_damping(2.0)
                .angular_damping(2.0)
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    p.case_mass_kg,
                    Vector::splat(case_inertia),
                )),
            ColliderBuilder::ball(0.001)
                .mass(0.0)
                .sensor(true)
                .collision_groups(InteractionGroups::none()),
        );
        let middle = nx / 2;
        let share = 1.0 / ny as f32;
        for j in 0..ny {
            let cell = cells[middle * ny + j];
            let anchor_in_cell = case_local - local(middle, j);
            let joint =
                GenericJointBuilder::new(JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y)
                    .local_anchor1(anchor_in_cell)
                    .local_anchor2(Vector::ZERO)
                    .limits(JointAxis::LinX, [-p.case_slack_m, p.case_slack_m])
                    .limits(JointAxis::LinY, [-p.case_slack_m, p.case_slack_m])
                    .limits(JointAxis::AngZ, [-p.case_slack_rad, p.case_slack_rad])
                    .motor_model(JointAxis::LinX, MotorModel::ForceBased)
                    .motor_model(JointAxis::LinY, MotorModel::ForceBased)
                    .motor_model(JointAxis::AngZ, MotorModel::ForceBased)
                    .motor_velocity(JointAxis::LinX, 0.0, 1e3)
                    .motor_velocity(JointAxis::LinY, 0.0, 1e3)
                    .motor_velocity(JointAxis::AngZ, 0.0, 1e3)
                    .motor_max_force(JointAxis::LinX, p.case_friction_n * share)
                    .motor_max_force(JointAxis::LinY, p.case_friction_n * share)
                    .motor_max_force(JointAxis::AngZ, p.case_friction_n * share * len / 4.0)
                    .contacts_enabled(false);
            self.phys.insert_impulse_joint(cell, case, joint);
        }
        self.pillows.push(Pillow {
            id,
            kind: kind.clone(),
            cells,
            cell_half_m: half,
            case,
            creases: 0,
        });
    }

    /// A small rigid toy (box) dropped at `x, y` on the bed.
    pub fn add_toy(
        &mut self,
        x_m: f64,
        y_m: f64,
        yaw_rad: f64,
        half_extents_m: [f64; 3],
        color_rgb: [u8; 3],
    ) {
        let half = Vector::new(
            half_extents_m[0] as f32,
            half_extents_m[1] as f32,
            half_extents_m[2] as f32,
        );
        let z = self.bed_top_z_m as f32 + half.z + 0.12;
        let (body, _) = self.phys.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(
                    Vector::new(x_m as f32, y_m as f32, z),
                    Rotation::from_rotation_z(yaw_rad as f32),
                ))
                .linear_damping(0.3)
                .angular_damping(0.3),
            ColliderBuilder::cuboid(half.x, half.y, half.z)
                .density(self.params.toy_density)
                .friction(self.params.toy_friction)
                .collision_groups(InteractionGroups::new(
                    G_TOYS,
                    Group::all(),
                    InteractionTestMode::And,
                )),
        );
        self.toys.push(Toy {
            body,
            half_m: half,
            color_rgb,
        });
    }

    /// A fold of blanket: three thin slabs in a chain from `(x, y)` along `yaw`, dropped so
    /// it drapes over whatever lies below.
    pub fn add_fold(
        &mut self,
        x_m: f64,
        y_m: f64,
        yaw_rad: f64,
        length_m: f64,
        width_m: f64,
        color_rgb: [u8; 3],
    ) {
        let n = 3;
        let half = Vector::new(
            (length_m / (2.0 * n as f64)) as f32,
            (width_m / 2.0) as f32,
            0.004,
        );
        let rot = Rotation::from_rotation_z(yaw_rad as f32);
        let dir = rot * Vector::X;
        let start = Vector::new(x_m as f32, y_m as f32, self.bed_top_z_m as f32 + 0.11);
        let mut slabs: Vec<RigidBodyHandle> = Vec::new();
        for i in 0..n {
            let c = start + dir * (half.x * (2 * i + 1) as f32);
            let (body, _) = self.phys.insert(
                RigidBodyBuilder::dynamic()
                    .pose(Pose::from_parts(c, rot))
                    .linear_damping(1.0)
                    .angular_damping(1.0),
                ColliderBuilder::cuboid(half.x, half.y, half.z)
                    .mass(self.params.fold_mass_kg)
                    .friction(0.7)
                    .collision_groups(InteractionGroups::new(
                        G_FOLDS,
                        Group::all() - G_FOLDS,
                        InteractionTestMode::And,
                    )),
            );
            if let Some(&prev) = slabs.last() {
                let joint = SphericalJointBuilder::new()
                    .local_anchor1(Vector::new(half.x, 0.0, 0.0))
                    .local_anchor2(Vector::new(-half.x, 0.0, 0.0));
                self.phys.insert_impulse_joint(prev, body, joint);
            }
            slabs.push(body);
        }
        self.folds.push(Fold {
            slabs,
            half_m: half,
            color_rgb,
        });
    }

    /// Steps the world with the arm still until everything is at rest, at most `max_s`.
    pub fn settle(&mut self, max_s: f64) {
        let steps = (max_s / self.params.dt_s as f64).ceil() as usize;
        for i in 0..steps {
            self.phys.step();
            self.time_s += self.params.dt_s as f64;
            if i > 10 && self.is_at_rest() {
                break;
            }
        }
    }

    /// True when no dynamic body moves faster than the rest speed.
    pub fn is_at_rest(&self) -> bool {
        let v = self.params.rest_speed_m_s;
        self.phys
            .rigid_bodies()
            .filter(|(_, b)| b.is_dynamic())
            .all(|(_, b)| b.is_sleeping() || (b.linvel().length() < v && b.angvel().length() < 20.0 * v))
    }

    /// The grasp point and tool frame of the gripper at the arm's joints.
    fn grasp_pose(arm: &Arm) -> Isometry3<f64> {
        let tool = forward(&arm.joints());
        let offset = arm.tool().grasp_offset_in_tool_m().unwrap_or_else(Vector3::zeros);
        tool * Translation3::from(offset)
    }

    /// Advances one physics step with the arm as it is now (the caller steps the arm).
    pub fn step(&mut self, arm: &mut Arm) -> Option<GraspEvent> {
        let grasp = World::grasp_pose(arm);
        if let Some(body) = self.phys.bodies.get_mut(self.gripper) {
            body.set_next_kinematic_position(pose_from_iso(&grasp));
        }
        let opening = arm.gripper_opening();
        let threshold = self.params.pinch_opening;
        let mut event = None;
        let holds_gripper = arm.tool().is_gripper();
        if self.pinch.is_none() && holds_gripper && self.previous_opening >= threshold && opening < threshold
        {
            event = Some(self.try_pinch(&grasp, arm, opening));
        } else if let Some(pinch) = self.pinch
            && opening > threshold
            && opening > self.previous_opening
        {
            self.phys.remove_impulse_joint(pinch.joint);
            self.pinch = None;
            event = Some(GraspEvent::Released {
                pillow_id: self.pillows.get(pinch.pillow_index).map_or(0, |p| p.id),
            });
        }
        self.previous_opening = opening;
        self.phys.step();
        self.time_s += self.params.dt_s as f64;
        if let Some(pinch) = self.pinch {
            // the fabric is lost once it has slid out of the fingers
            let slipped = match self.phys.impulse_joints.get(pinch.joint) {
                Some(j) => {
                    let (b1, b2) = (self.phys.bodies.get(j.body1()), self.phys.bodies.get(j.body2()));
                    match (b1, b2) {
                        (Some(b1), Some(b2)) => {
                            let a1 = b1.position() * j.data.local_frame1.translation;
                            let a2 = b2.position() * j.data.local_frame2.translation;
                            (a1 - a2).length() > self.params.pinch_pull_out_m
                        }
                        _ => true,
                    }
                }
                None => true,
            };
            if slipped {
                self.phys.remove_impulse_joint(pinch.joint);
                self.pinch = None;
                event = Some(GraspEvent::Slipped {
                    pillow_id: self.pillows.get(pinch.pillow_index).map_or(0, |p| p.id),
                });
            }
        }
        event
    }

    /// The fingers have just closed past the fabric threshold: pinch what lies between them.
    fn try_pinch(&mut self, grasp: &Isometry3<f64>, arm: &mut Arm, opening: f64) -> GraspEvent {
        let r = self.params.pinch_reach_m as f64;
        let approach = grasp.rotation * Vector3::x(); // tool x: out of the hand
        let closing = grasp.rotation * Vector3::y();
        let top_down = approach.z < -0.7;
        // The fabric the fingers gather: a grid across the closing direction and along the
        // surface (top-down) or the vertical (side grasp), just beyond the fingertips.
        let across = if top_down {
            (grasp.rotation * Vector3::z()).normalize()
        } else {
            Vector3::z()
        };
        let tip = grasp.translation.vector + approach * 0.004;
        let mut hits = vec![0usize; self.pillows.len()];
        // the point between the fingertips must itself be in a pillow: fingers that close
        // beside the pillow gather nothing, however close its edge
        let mut under_tips = None;
        // (a ball as wide as the gaps between cells: the pillowcase covers those)
        let tips = rapier3d::parry::shape::Ball::new(self.params.cell_gap_m);
        let tips_pose = Pose::from_translation(v3(tip));
        for (_, collider) in self
            .phys
            .intersect_shape(tips_pose, &tips, QueryFilter::only_dynamic())
        {
            if let Some(body) = collider.parent() {
                under_tips = under_tips.or(self.pillows.iter().position(|pl| pl.cells.contains(&body)));
            }
        }
        let Some(under_tips) = under_tips else {
            return GraspEvent::ClosedOnNothing;
        };
        let samples = [-1.0, 0.0, 1.0];
        for a in samples {
            for b in samples {
                let p = tip + closing * (a * r) + across * (b * r * if top_down { 1.0 } else { 0.5 });
                let point = v3(p);
                for (_, collider) in self.phys.intersect_point(point, QueryFilter::only_dynamic()) {
                    let Some(body) = collider.parent() else { continue };
                    if let Some(k) = self.pillows.iter().position(|pl| pl.cells.contains(&body)) {
                        hits[k] += 1;
                    }
                }
            }
        }
        let (k, count) = (under_tips, hits.get(under_tips).copied().unwrap_or(0));
        if count < 3 {
            return GraspEvent::ClosedOnNothing;
        }
        let share = count as f32 / 9.0;
        tracing::trace!(
            pillow = self.pillows[under_tips].id,
            fabric_points = count,
            tip_z_m = tip.z,
            "pinch: the fingertips gather {count} of 9 fabric points"
        );
        let case = self.pillows[k].case;
        let Some(case_pose) = self.phys.bodies.get(case).map(|b| iso_from_pose(b.position())) else {
            return GraspEvent::ClosedOnNothing;
        };
        let anchor_in_case =
            case_pose.inverse_transform_point(&nalgebra::Point3::from(grasp.translation.vector));
        let rel_rot = case_pose.rotation.inverse() * grasp.rotation;
        let frame1 = Pose::from_parts(Vector::ZERO, Rotation::IDENTITY);
        let q = rel_rot.quaternion();
        let frame2 = Pose::from_parts(
            v3(anchor_in_case.coords),
            Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
        );
        // A friction grip, not a weld: position motors on all six axes whose force and torque
        // are capped at what the gathered fabric holds. Overloaded, the fabric slides in the
        // fingers instead of the constraint storing the load; pulled out far enough, it is lost.
        let (max_force, max_torque) = (
            self.params.pinch_max_force_n * share,
            self.params.pinch_max_torque_nm * share,
        );
        let mut joint = GenericJointBuilder::new(JointAxesMask::empty())
            .local_frame1(frame1)
            .local_frame2(frame2)
            .contacts_enabled(false);
        for axis in [JointAxis::LinX, JointAxis::LinY, JointAxis::LinZ] {
            joint = joint
                .motor_model(axis, MotorModel::ForceBased)
                .motor_position(
                    axis,
                    0.0,
                    self.params.pinch_stiffness_n_m,
                    self.params.pinch_damping_n_s_m,
                )
                .motor_max_force(axis, max_force);
        }
        for axis in [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ] {
            joint = joint
                .motor_model(axis, MotorModel::ForceBased)
                .motor_position(
                    axis,
                    0.0,
                    self.params.pinch_stiffness_nm_rad,
                    self.params.pinch_damping_nm_s_rad,
                )
                .motor_max_force(axis, max_torque);
        }
        let handle = self.phys.insert_impulse_joint(self.gripper, case, joint);
        self.pinch = Some(Pinch {
            pillow_index: k,
            joint: handle,
        });
        self.pillows[k].creases = self.pillows[k].creases.wrapping_add(1);
        arm.block_gripper_at(opening);
        GraspEvent::Pinched {
            pillow_id: self.pillows[k].id,
        }
    }

    /// The true pillow poses from the physics state: the centre of the filling and the angle
    /// of its long axis (from the first row of cells to the last).
    pub fn truth(&self) -> Vec<TruePillow> {
        let ny = self.params.cells_along_width.max(1);
        self.pillows
            .iter()
            .map(|p| {
                let pos: Vec<Vector> = p
                    .cells
                    .iter()
                    .filter_map(|c| self.phys.bodies.get(*c).map(|b| b.translation()))
                    .collect();
                let n = pos.len().max(1) as f32;
                let centre = pos.iter().copied().fold(Vector::ZERO, |a, b| a + b) / n;
                let first = pos.iter().take(ny).copied().fold(Vector::ZERO, |a, b| a + b);
                let last = pos
                    .iter()
                    .rev()
                    .take(ny)
                    .copied()
                    .fold(Vector::ZERO, |a, b| a + b);
                let axis = last - first;
                let top = pos.iter().map(|v| v.z).fold(f32::MIN, f32::max) + p.cell_half_m.z;
                TruePillow {
                    pillow_id: p.id,
                    kind: p.kind.name.clone(),
                    pose: BedPose::new(
                        centre.x as f64,
                        centre.y as f64,
                        wrap_half_turn_rad((axis.y as f64).atan2(axis.x as f64)),
                    ),
                    top_z_m: top as f64,
                }
            })
            .collect()
    }

    /// Everything to draw, as boxes in the robot frame.
    pub fn draw_boxes(&self) -> Vec<DrawBox> {
        let mut out = vec![DrawBox {
            pose_in_robot: self.bed_pose,
            half_extents_m: [self.bed_half_m[0], self.bed_half_m[1], 0.05],
            color_rgb: [150, 30, 35],
            object_id: 0,
        }];
        let boxed = |body: RigidBodyHandle, half: Vector, color: [u8; 3], id: u16| {
            self.phys.bodies.get(body).map(|b| DrawBox {
                pose_in_robot: iso_from_pose(b.position()),
                half_extents_m: [half.x as f64, half.y as f64, half.z as f64],
                color_rgb: color,
                object_id: id,
            })
        };
        // Pillow cells are drawn grown towards their neighbours (never outwards), so the
        // filling reads as one cushion with its true footprint rather than separate blocks.
        let (nx, ny) = (
            self.params.cells_along_length.max(1),
            self.params.cells_along_width.max(1),
        );
        let grow = (self.params.cell_gap_m / 2.0 + PILLOW_DRAW_OVERLAP_M) as f64;
        for p in &self.pillows {
            for (k, c) in p.cells.iter().enumerate() {
                let (i, j) = (k / ny, k % ny);
                let lo = [if i > 0 { grow } else { 0.0 }, if j > 0 { grow } else { 0.0 }];
                let hi = [
                    if i + 1 < nx { grow } else { 0.0 },
                    if j + 1 < ny { grow } else { 0.0 },
                ];
                let Some(b) = self.phys.bodies.get(*c) else {
                    continue;
                };
                let shift = Translation3::new((hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0, 0.0);
                out.push(DrawBox {
                    pose_in_robot: iso_from_pose(b.position()) * shift,
                    half_extents_m: [
                        p.cell_half_m.x as f64 + (lo[0] + hi[0]) / 2.0,
                        p.cell_half_m.y as f64 + (lo[1] + hi[1]) / 2.0,
                        p.cell_half_m.z as f64,
                    ],
                    color_rgb: p.kind.color_rgb,
                    object_id: (p.id + 1).min(99) as u16,
                });
            }
        }
        for (i, t) in self.toys.iter().enumerate() {
            out.extend(boxed(t.body, t.half_m, t.color_rgb, 100 + i as u16));
        }
        for (i, f) in self.folds.iter().enumerate() {
            for s in &f.slabs {
                out.extend(boxed(*s, f.half_m, f.color_rgb, 200 + i as u16));
            }
        }
        out
    }

    /// Pillows whose fastest cell moves faster than `speed_m_s`: (id, speed m/s, height of
    /// that cell above the bed m). For diagnostics (a pillow thrown by a contact).
    pub fn fast_pillows(&self, speed_m_s: f32) -> Vec<(u32, f32, f32)> {
        let mut out = Vec::new();
        for pl in &self.pillows {
            let fastest = pl
                .cells
                .iter()
                .filter_map(|c| self.phys.bodies.get(*c))
                .map(|b| (b.linvel().length(), b.translation().z))
                .fold((0.0f32, 0.0f32), |a, b| if b.0 > a.0 { b } else { a });
            if fastest.0 > speed_m_s {
                out.push((pl.id, fastest.0, fastest.1 - self.bed_top_z_m as f32));
            }
        }
        out
    }

    /// Diagnostics for a live pinch: the pinched pillow's true pose and, for each other thing
    /// its filling touches (the bed `bed`, a pillow `p<id>`, a toy `t<k>`, a fold `f<k>`), the
    /// contacts' summed impulse over the last step (N·s). `None` without a pinch.
    pub fn pinch_contacts(&self) -> Option<(TruePillow, Vec<(String, f32)>)> {
        let pinch = self.pinch?;
        let truth = self.truth().into_iter().nth(pinch.pillow_index)?;
        let pillow = self.pillows.get(pinch.pillow_index)?;
        let owner = |body: RigidBodyHandle| -> String {
            if let Some(p) = self.pillows.iter().find(|p| p.cells.contains(&body)) {
                return format!("p{}", p.id);
            }
            if let Some(k) = self.toys.iter().position(|t| t.body == body) {
                return format!("t{k}");
            }
            if let Some(k) = self.folds.iter().position(|f| f.slabs.contains(&body)) {
                return format!("f{k}");
            }
            "bed".to_owned()
        };
        let mut out: Vec<(String, f32)> = Vec::new();
        for cell in &pillow.cells {
            let Some(b) = self.phys.bodies.get(*cell) else {
                continue;
            };
            for c in b.colliders() {
                for pair in self.phys.contact_pairs_with(*c) {
                    if !pair.has_any_active_contact() {
                        continue;
                    }
                    let other = if pair.collider1 == *c {
                        pair.collider2
                    } else {
                        pair.collider1
                    };
                    let Some(body) = self.phys.colliders.get(other).and_then(|o| o.parent()) else {
                        continue;
                    };
                    if pillow.cells.contains(&body) {
                        continue;
                    }
                    let name = owner(body);
                    let impulse = pair.total_impulse().length();
                    match out.iter_mut().find(|(n, _)| *n == name) {
                        Some(e) => e.1 += impulse,
                        None => out.push((name, impulse)),
                    }
                }
            }
        }
        Some((truth, out))
    }

    /// The gripper is holding this pillow.
    pub fn pinched_pillow(&self) -> Option<u32> {
        self.pinch
            .and_then(|p| self.pillows.get(p.pillow_index).map(|pl| pl.id))
    }
}
