//! The D415 twin: turns the world and the arm into meshes and renders RGB-D frames.
//!
//! The camera's *true* mount is the site's nominal mount moved by a small seeded error (a real
//! bracket is never exactly where the drawing says), so calibration has something to find; the
//! truth query reports the true mount. The arm and gripper are drawn with a small magenta
//! marker on the gripper that calibration looks for. No I/O.

use crate::world::World;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use niryo_one::kinematics::{Joints, forward_all, pose_from_xyz_rpy, xyz_rpy_from_pose};
use pillow_protocol::camera::{
    ColorEncoding, DepthEncoding, Intrinsics as WireIntrinsics, RgbdFrame, depth_codec,
};
use pillow_protocol::geometry::Pose3;
use pillow_protocol::site::Site;
use pillow_sim_render::{
    CameraModel, Fabric, Frame, Intrinsics, Lighting, Material, Mesh, Pattern, Renderer, SensorModel,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Object ids of the arm's links and of the calibration marker in rendered id buffers.
pub const ARM_OBJECT_ID: u16 = 800;
pub const MARKER_OBJECT_ID: u16 = 900;
/// The marker's centre in the tool_link frame (on the back of the gripper, facing up when the
/// gripper points down), and its half size.
pub const MARKER_IN_TOOL_M: [f64; 3] = niryo_one::tool::CALIBRATION_MARKER_IN_TOOL_M;
pub const MARKER_HALF_M: f64 = 0.008;

pub fn iso_from_pose3(p: &Pose3) -> Isometry3<f64> {
    pose_from_xyz_rpy(&[p.x_m, p.y_m, p.z_m, p.roll_rad, p.pitch_rad, p.yaw_rad])
}

pub fn pose3_from_iso(iso: &Isometry3<f64>) -> Pose3 {
    let [x_m, y_m, z_m, roll_rad, pitch_rad, yaw_rad] = xyz_rpy_from_pose(iso);
    Pose3 {
        x_m,
        y_m,
        z_m,
        roll_rad,
        pitch_rad,
        yaw_rad,
    }
}

/// The true mount: nominal, moved by up to `max_shift_m` and turned by up to `max_turn_rad`
/// about a random axis, drawn from `seed`. `seed = None` keeps the nominal mount.
pub fn true_mount(site: &Site, seed: Option<u64>, max_shift_m: f64, max_turn_rad: f64) -> Isometry3<f64> {
    let nominal = iso_from_pose3(&site.camera_mount);
    let Some(seed) = seed else { return nominal };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut unit = || {
        Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        )
    };
    let shift = unit() * max_shift_m;
    let axis = unit();
    let turn = UnitQuaternion::from_scaled_axis(axis.normalize() * max_turn_rad * 0.8);
    Isometry3::from_parts(
        Translation3::from(nominal.translation.vector + shift),
        nominal.rotation * turn,
    )
}

fn linear(rgb: [u8; 3]) -> Material {
    Material::from_srgb8(rgb)
}

/// A pillow cell to draw: its pose and half extents.
type CellBox = (Isometry3<f64>, Vector3<f64>);

/// The pillowcases' cloth shading ([`Fabric`]): how far wrinkles and the puffed shape move the
/// seen brightness, and the coarse wavelength of that mottle. The amplitude was chosen so that
/// the paper's strategy on the twin lands in the paper's bands for success and s_mean; its
/// OE-CV then scores PP@10 73.5%, not Table 2's 53% (`docs/twin.md`).
pub const PILLOW_FABRIC_AMPLITUDE: f32 = 0.44;
pub const PILLOW_FABRIC_WAVELENGTH_M: f32 = 0.06;

/// A pillow's cloth: its frame is the mean of its cells' centres and the first cell's x axis,
/// so the mottle rides with the pillow while it slides; it is drawn from the bed's appearance
/// seed, the pillow and how many times its case has been pinched (a pinch creases it anew).
fn pillow_material(cells: &[CellBox], colour: [u8; 3], object_id: u16, world: &World) -> Material {
    let material = linear(colour);
    let Some((first, _)) = cells.first() else {
        return material;
    };
    let n = cells.len() as f64;
    let centre = cells
        .iter()
        .fold(Vector3::zeros(), |sum, (pose, _)| sum + pose.translation.vector)
        / n;
    let axis = first.rotation * Vector3::x();
    material.with_fabric(Fabric {
        amplitude: PILLOW_FABRIC_AMPLITUDE,
        wavelength_m: PILLOW_FABRIC_WAVELENGTH_M,
        origin_m: [centre.x as f32, centre.y as f32],
        x_axis: [axis.x as f32, axis.y as f32],
        seed: ((world.appearance_seed().wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 32) as u32)
            ^ u32::from(object_id).wrapping_mul(0x85eb_ca6b)
            ^ world.pillow_creases(object_id).wrapping_mul(0xc2b2_ae35),
    })
}

/// Everything the camera sees, as meshes.
pub fn scene_meshes(world: &World, site: &Site, joints: &Joints, gripper_opening: f64) -> Vec<Mesh> {
    let mut meshes = Vec::new();
    let mut pillows: BTreeMap<u16, (Vec<CellBox>, [u8; 3])> = BTreeMap::new();
    for b in world.draw_boxes() {
        let half = Vector3::from(b.half_extents_m);
        match b.object_id {
            0 => {
                // the red base, and the striped blanket over most of it, flush with the top
                let base = b.pose_in_robot * Translation3::new(0.0, 0.0, -0.002);
                meshes.push(Mesh::oriented_box(&base, half, linear(b.color_rgb), 0));
                let (bw, bl) = (half.x - 0.025, half.y - 0.06);
                let blanket = b.pose_in_robot * Translation3::new(-0.015, 0.0, half.z - 0.002);
                let dir = b.pose_in_robot.rotation * Vector3::y();
                let material = linear([28, 38, 105]).with_pattern(Pattern::Stripes {
                    color2_rgb: Material::from_srgb8([228, 228, 232]).albedo_rgb,
                    period_m: 0.06,
                    direction: [dir.x as f32, dir.y as f32],
                    origin_m: [site.bed.centre_x_m as f32, site.bed.centre_y_m as f32],
                });
                meshes.push(Mesh::oriented_box(
                    &blanket,
                    Vector3::new(bw, bl, 0.002),
                    material,
                    0,
                ));
            }
            1..=99 => pillows
                .entry(b.object_id)
                .or_insert_with(|| (Vec::new(), b.color_rgb))
                .0
                .push((b.pose_in_robot, half)),
            id => meshes.push(Mesh::rounded_box(
                &b.pose_in_robot,
                half,
                0.002,
                1,
                linear(b.color_rgb),
                id,
            )),
        }
    }
    for (id, (cells, colour)) in pillows {
        let material = pillow_material(&cells, colour, id, world);
        meshes.push(Mesh::pillow(&cells, 0.012, material, id));
    }
    meshes.extend(arm_meshes(joints, gripper_opening));
    meshes
}

/// The arm as cylinders between link origins, the gripper as a body and two fingers, and the
/// calibration marker.
pub fn arm_meshes(joints: &Joints, gripper_opening: f64) -> Vec<Mesh> {
    let frames = forward_all(joints);
    let grey = linear([190, 190, 195]);
    let mut out = Vec::new();
    let mut previous = Point3::new(0.0, 0.0, 0.0);
    out.push(Mesh::cylinder(
        Point3::new(0.0, 0.0, -0.02),
        Point3::new(0.0, 0.0, 0.1),
        0.06,
        16,
        grey,
        ARM_OBJECT_ID,
    ));
    for f in frames.iter() {
        let p = Point3::from(f.translation.vector);
        out.push(Mesh::cylinder(previous, p, 0.028, 12, grey, ARM_OBJECT_ID));
        previous = p;
    }
    let Some(tool) = frames.last() else { return out };
    let dark = linear([40, 40, 45]);
    out.push(Mesh::oriented_box(
        &(tool * Translation3::new(0.03, 0.0, 0.0)),
        Vector3::new(0.03, 0.025, 0.02),
        dark,
        ARM_OBJECT_ID,
    ));
    let spread = 0.004 + 0.011 * gripper_opening.clamp(0.0, 1.0);
    for side in [-1.0, 1.0] {
        let finger = tool * Translation3::new(0.075, side * spread, -0.0075);
        out.push(Mesh::oriented_box(
            &finger,
            Vector3::new(0.015, 0.003, 0.008),
            dark,
            ARM_OBJECT_ID,
        ));
    }
    let marker = tool * Translation3::new(MARKER_IN_TOOL_M[0], MARKER_IN_TOOL_M[1], MARKER_IN_TOOL_M[2]);
    out.push(Mesh::oriented_box(
        &marker,
        Vector3::repeat(MARKER_HALF_M),
        linear([255, 0, 255]),
        MARKER_OBJECT_ID,
    ));
    out
}

/// A printed checkerboard lying on the bed (for cross-checking the bed plane in calibration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Checkerboard {
    /// Corner of the first square in the robot frame, on the bed top.
    pub origin_m: [f64; 2],
    pub yaw_rad: f64,
    pub squares: [u32; 2],
    pub square_m: f64,
}

impl Checkerboard {
    /// A 7 × 5 board of 3 cm squares centred on the bed.
    pub fn centred(site: &Site) -> Checkerboard {
        let (squares, square_m) = ([7u32, 5u32], 0.03);
        let (hx, hy) = (
            squares[0] as f64 * square_m / 2.0,
            squares[1] as f64 * square_m / 2.0,
        );
        let (s, c) = site.bed.yaw_rad.sin_cos();
        Checkerboard {
            origin_m: [
                site.bed.centre_x_m - c * hx + s * hy,
                site.bed.centre_y_m - s * hx - c * hy,
            ],
            yaw_rad: site.bed.yaw_rad,
            squares,
            square_m,
        }
    }

    /// The centre of square `(i, j)` in the robot frame.
    pub fn square_centre(&self, i: u32, j: u32) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let (a, b) = ((i as f64 + 0.5) * self.square_m, (j as f64 + 0.5) * self.square_m);
        [self.origin_m[0] + c * a - s * b, self.origin_m[1] + s * a + c * b]
    }

    /// The board as a thin mesh on the bed top (white squares at even i + j).
    pub fn mesh(&self, bed_top_z_m: f64) -> Mesh {
        let (w, h) = (
            self.squares[0] as f64 * self.square_m,
            self.squares[1] as f64 * self.square_m,
        );
        let (s, c) = self.yaw_rad.sin_cos();
        let centre = [
            self.origin_m[0] + c * w / 2.0 - s * h / 2.0,
            self.origin_m[1] + s * w / 2.0 + c * h / 2.0,
        ];
        let pose = Isometry3::from_parts(
            Translation3::new(centre[0], centre[1], bed_top_z_m + 0.0005),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_rad),
        );
        let material = linear([235, 235, 235]).with_pattern(Pattern::Checker {
            color2_rgb: Material::from_srgb8([15, 15, 15]).albedo_rgb,
            square_m: self.square_m as f32,
            x_axis: [c as f32, s as f32],
            origin_m: [self.origin_m[0] as f32, self.origin_m[1] as f32],
        });
        Mesh::oriented_box(
            &pose,
            Vector3::new(w / 2.0, h / 2.0, 0.0005),
            material,
            CHECKERBOARD_OBJECT_ID,
        )
    }
}

pub const CHECKERBOARD_OBJECT_ID: u16 = 950;

/// The marker centre in the robot frame for the arm at `joints`.
pub fn marker_in_robot(joints: &Joints) -> Point3<f64> {
    niryo_one::tool::calibration_marker_in_robot(joints)
}

/// The camera twin: its true pose, lighting, sensor model and scratch buffers.
pub struct CameraTwin {
    pub model: CameraModel,
    pub lighting: Lighting,
    pub sensor: SensorModel,
    renderer: Renderer,
    frame: Frame,
    sequence: u64,
    noise_seed: u64,
    /// The scenario's noise stream: its seed and the sequence number it started after.
    scenario_noise: (u64, u64),
}

impl CameraTwin {
    pub fn new(robot_from_camera: Isometry3<f64>, noise_seed: u64) -> CameraTwin {
        CameraTwin {
            model: CameraModel {
                intrinsics: Intrinsics::d415_1280x720(),
                robot_from_camera,
            },
            lighting: Lighting::default(),
            // A D415's projector still reads dark-blue fabric (linear luminance ~0.03): only
            // near-black surfaces lose their depth.
            sensor: SensorModel {
                dark_albedo_threshold: 0.015,
                ..SensorModel::default()
            },
            renderer: Renderer::new(),
            frame: Frame::empty(),
            sequence: 0,
            noise_seed,
            scenario_noise: (0, 0),
        }
    }

    /// Varies the light a little per scenario (rooms differ, and so do times of day).
    pub fn vary_lighting(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x11_6417);
        let base = Lighting::default();
        self.lighting = Lighting {
            direction_to_light: [
                base.direction_to_light[0] + rng.gen_range(-0.3..0.3),
                base.direction_to_light[1] + rng.gen_range(-0.3..0.3),
                base.direction_to_light[2],
            ],
            ambient: base.ambient * rng.gen_range(0.8..1.2),
            diffuse: base.diffuse * rng.gen_range(0.85..1.15),
            tint_rgb: [rng.gen_range(0.95..1.05), 1.0, rng.gen_range(0.92..1.05)],
        };
    }

    pub fn wire_intrinsics(&self) -> WireIntrinsics {
        let i = &self.model.intrinsics;
        WireIntrinsics {
            width_px: i.width_px,
            height_px: i.height_px,
            fx_px: i.fx_px,
            fy_px: i.fy_px,
            cx_px: i.cx_px,
            cy_px: i.cy_px,
        }
    }

    /// Starts the sensor noise of scenario `seed` afresh: its k-th frame gets the same noise
    /// whatever was rendered before, so one run replayed alone (`--runs 1 --seed S`) sees what
    /// it saw as run S of a longer set. Frame sequence numbers keep counting up.
    pub fn reseed_noise(&mut self, seed: u64) {
        self.scenario_noise = (seed.wrapping_mul(0xD1B5_4A32_D192_ED03), self.sequence);
    }

    /// Renders `meshes` with the sensor model; each frame gets its own noise.
    pub fn render(&mut self, meshes: &[Mesh]) -> &Frame {
        self.sequence += 1;
        let (scenario, since) = self.scenario_noise;
        let seed = (self.noise_seed ^ scenario)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(self.sequence - since);
        self.renderer.render_into(
            meshes,
            &self.model,
            &self.lighting,
            &self.sensor,
            seed,
            &mut self.frame,
        );
        &self.frame
    }

    /// Renders without noise (ground-truth masks).
    pub fn render_ideal(&mut self, meshes: &[Mesh]) -> Frame {
        let mut frame = Frame::empty();
        self.renderer
            .render_ideal_into(meshes, &self.model, &self.lighting, &mut frame);
        frame
    }

    pub fn sequence(&self) -> u64 {
        self.sequence
    }

    /// The last rendered frame as a protocol message.
    pub fn to_message(&self, capture_time_ns: u64, depth_encoding: DepthEncoding) -> RgbdFrame {
        let depth = match depth_encoding {
            DepthEncoding::U16Le => self.frame.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect(),
            DepthEncoding::DeltaVarint => depth_codec::compress(&self.frame.depth_mm),
        };
        RgbdFrame {
            sequence: self.sequence,
            capture_time_ns,
            intrinsics: self.wire_intrinsics(),
            depth_scale_m: 0.001,
            color_encoding: ColorEncoding::Rgb8,
            color: self.frame.rgb.clone(),
            depth_encoding,
            depth,
        }
    }
}
