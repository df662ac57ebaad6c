//! The digital twin's RGB-D camera: a pure-Rust triangle rasterizer with a z-buffer.
//!
//! With no hardware, the twin still has to show the vision host what an Intel RealSense D415
//! mounted over the robot's shoulder would see. This crate turns a list of triangle meshes (the
//! bed, the pillows, the arm, clutter) into one camera frame:
//!
//! - **colour**: RGB8, sRGB-encoded as a camera delivers it, row-major, `width * height * 3` bytes;
//! - **aligned depth**: `u16` millimetres, 0 = no reading;
//! - **object ids**: `u16` per pixel, the [`Mesh::object_id`] of the visible surface, 0 = background,
//!   so the twin can compute ground-truth masks and visible fractions.
//!
//! It does no I/O, holds no global state besides two constant lookup tables, and uses no GPU: a
//! frame is a pure function of its inputs and of the noise seed.
//!
//! # Conventions (the perception side must use exactly these)
//!
//! - **Robot frame** F_R: x forward from the robot, y to its left, z up, metres. Mesh vertices,
//!   light directions and pattern coordinates are given in this frame.
//! - **Camera frame**: the OpenCV optical frame: x right in the image, y down, z forward along the
//!   optical axis. [`CameraModel::robot_from_camera`] maps camera coordinates to robot
//!   coordinates: `point_in_robot = robot_from_camera * point_in_camera`.
//! - **Pixels**: `u` is the column (0 at the left), `v` the row (0 at the top). Integer pixel
//!   coordinates are pixel *centres* (the OpenCV convention: the centre of a 1280 × 720 image is
//!   (639.5, 359.5)). Pixel `(u, v)` samples exactly the ray through `(u, v)`; there is no
//!   half-pixel offset anywhere. Buffers are row-major: index `v * width + u`; colour is
//!   interleaved R, G, B.
//! - **Projection**: a camera-frame point `(x, y, z)`, `z > 0`, lands at
//!   `u = fx * x / z + cx`, `v = fy * y / z + cy` ([`CameraModel::project`]).
//! - **Depth** is the camera-frame `z` of the surface seen at the pixel centre (the distance along
//!   the optical axis, *not* the Euclidean range), like a RealSense "aligned depth" image, rounded
//!   to the nearest millimetre. 0 means no reading (background, sensor dropout, out of range).
//! - **Back-projection**: `point_in_camera = ((u - cx) * d / fx, (v - cy) * d / fy, d)` with
//!   `d = depth_mm / 1000`, then `point_in_robot = robot_from_camera * point_in_camera`
//!   ([`CameraModel::back_project`]). With [`render_ideal`] this lands on the true surface point
//!   to within the millimetre rounding.
//!
//! # Rendering model
//!
//! Flat-shaded Lambert (triangle normal, two-sided: the normal is flipped toward the camera) plus
//! ambient, times the material's albedo or pattern colour (patterns are evaluated in the robot
//! x-y plane, see [`Pattern`]), times the light's tint, then sRGB-encoded; a material with
//! [`Fabric`] then has its encoded colour scaled by its cloth mottle. Pixels that see no
//! triangle are [`BACKGROUND_RGB`] with depth 0 and id 0. Depth is perspective-correct: the
//! z-buffer interpolates `1/z`, which is exactly affine in pixel coordinates for a planar triangle,
//! so the ideal depth of a plane matches the analytic value to well under 0.01 mm before rounding.
//! Triangles crossing the near plane ([`NEAR_CLIP_M`]) are clipped, not dropped; coverage uses
//! exact fixed-point edge functions with a top-left rule, so meshes are drawn without cracks or
//! double-covered pixels. There is no anti-aliasing.
//!
//! [`render`] then applies the D415-like [`SensorModel`] (depth noise growing with z², dropout at
//! depth discontinuities, on dark surfaces and outside the working range, colour noise),
//! deterministically for a given seed; [`render_ideal`] skips it.
//!
//! # Performance
//!
//! Work is split into bands of 16 rows spread over the available cores (at most 8) with scoped
//! threads; results do not depend on the thread count. For a stream of frames keep one
//! [`Renderer`] and one [`Frame`] and call [`Renderer::render_into`]: it reuses about 15 bytes per
//! pixel of buffers. The one-shot [`render`] allocates them afresh every call, which on a VM can
//! cost more than the rendering itself. `cargo bench -p pillow-sim-render` measures the
//! reference scene ([`reference_scene::bedroom`]) against the 15 ms budget of the twin's camera.
//!
//! # Example
//!
//! ```
//! use nalgebra::{Isometry3, Point3, Vector3};
//! use pillow_sim_render::{render, CameraModel, Intrinsics, Lighting, Material, Mesh, SensorModel};
//!
//! let bed = Mesh::oriented_box(
//!     &Isometry3::translation(0.37, 0.0, -0.12),
//!     Vector3::new(0.25, 0.375, 0.10),
//!     Material::from_srgb8([200, 190, 170]),
//!     1,
//! );
//! let camera = CameraModel::look_at(
//!     Point3::new(-0.12, 0.16, 0.62),
//!     Point3::new(0.40, 0.0, -0.02),
//!     Vector3::z(),
//!     Intrinsics::d415_1280x720(),
//! )?;
//! let frame = render(&[bed], &camera, &Lighting::default(), &SensorModel::d415(), 7);
//! assert_eq!(frame.depth_mm.len(), 1280 * 720);
//! # Ok::<(), pillow_sim_render::CameraError>(())
//! ```
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

mod camera;
mod mesh;
mod parallel;
mod raster;
pub mod reference_scene;
mod render;
mod sensor;
mod shading;

pub use camera::{CameraError, CameraModel, Intrinsics, MAX_IMAGE_SIDE_PX};
pub use mesh::{Fabric, Material, Mesh, Pattern};
pub use raster::NEAR_CLIP_M;
pub use render::{Frame, Renderer, render, render_ideal};
pub use sensor::SensorModel;
pub use shading::{BACKGROUND_RGB, Lighting, linear_to_srgb8, srgb8_to_linear};
