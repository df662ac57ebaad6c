//! The public entry points: a [`Frame`] and the [`Renderer`] that fills it in two passes over
//! row bands — rasterise visibility ([`crate::raster`]), then resolve each pixel's colour, depth,
//! object id and sensor effects.
//!
//! No I/O; the only side effects are on the caller's frame and the renderer's scratch buffers.
//! Output is identical whatever the thread count.

use std::num::NonZero;

use crate::camera::CameraModel;
use crate::mesh::Mesh;
use crate::parallel::for_each_band;
use crate::raster::{BAND_ROWS, Face, Geometry};
use crate::sensor::{NORMAL_BITS, NORMAL_MASK, PreparedSensor, SensorModel, normal_table, pixel_bits};
use crate::shading::{BACKGROUND_RGB, Lighting, PreparedMaterial};

/// One rendered RGB-D frame. All buffers are row-major (`v * width_px + u`) and have
/// `width_px * height_px` pixels; an invalid camera gives a 0 × 0 frame.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Frame {
    /// sRGB, interleaved R, G, B: `3 * width_px * height_px` bytes.
    pub rgb: Vec<u8>,
    /// Aligned depth: camera-frame z in millimetres, rounded; 0 = no reading.
    pub depth_mm: Vec<u16>,
    /// [`Mesh::object_id`] of the surface seen; 0 = background.
    pub object_id: Vec<u16>,
    pub width_px: u32,
    pub height_px: u32,
}

impl Frame {
    /// A 0 × 0 frame.
    pub fn empty() -> Self {
        Self::default()
    }

    /// `width_px * height_px`.
    pub fn pixel_count(&self) -> usize {
        self.width_px as usize * self.height_px as usize
    }

    /// Buffer index of pixel `(u_px, v_px)`, or `None` outside the image.
    pub fn pixel_index(&self, u_px: u32, v_px: u32) -> Option<usize> {
        (u_px < self.width_px && v_px < self.height_px)
            .then(|| v_px as usize * self.width_px as usize + u_px as usize)
    }

    /// Colour at a pixel.
    pub fn rgb_at(&self, u_px: u32, v_px: u32) -> Option<[u8; 3]> {
        let i = self.pixel_index(u_px, v_px)?;
        let rgb = self.rgb.get(3 * i..3 * i + 3)?;
        Some([rgb[0], rgb[1], rgb[2]])
    }

    /// Depth at a pixel, in millimetres (0 = no reading).
    pub fn depth_mm_at(&self, u_px: u32, v_px: u32) -> Option<u16> {
        self.depth_mm.get(self.pixel_index(u_px, v_px)?).copied()
    }

    /// Object id at a pixel (0 = background).
    pub fn object_id_at(&self, u_px: u32, v_px: u32) -> Option<u16> {
        self.object_id.get(self.pixel_index(u_px, v_px)?).copied()
    }

    /// How many pixels see `object_id` (its visible area, for visible fractions).
    pub fn object_pixel_count(&self, object_id: u16) -> usize {
        self.object_id.iter().filter(|&&id| id == object_id).count()
    }

    fn resize(&mut self, width_px: u32, height_px: u32) {
        self.width_px = width_px;
        self.height_px = height_px;
        let pixels = self.pixel_count();
        resize_zeroed(&mut self.rgb, 3 * pixels, 0);
        resize_zeroed(&mut self.depth_mm, pixels, 0);
        resize_zeroed(&mut self.object_id, pixels, 0);
    }
}

/// Resizes a buffer that is about to be overwritten. A buffer that must grow is replaced by a
/// fresh zeroed allocation (`calloc`: the OS hands out zero pages, faulted in lazily by whichever
/// band thread writes them first) instead of being zero-filled serially here; on this VM the
/// page faults of a fresh 1280 × 720 frame cost milliseconds.
fn resize_zeroed<T: Copy>(buffer: &mut Vec<T>, len: usize, zero: T) {
    if buffer.capacity() < len {
        *buffer = vec![zero; len];
    } else {
        buffer.resize(len, zero);
    }
}

/// Renders frames, keeping its scratch buffers (about 8 bytes per pixel plus the prepared scene)
/// between calls so repeated frames do not reallocate.
#[derive(Debug)]
pub struct Renderer {
    threads: usize,
    geometry: Geometry,
    /// `1/z` of the nearest surface per pixel, 0 where none.
    inverse_depth: Vec<f32>,
    /// Index into `geometry.faces` per pixel, meaningful where `inverse_depth > 0`.
    face_of_pixel: Vec<u32>,
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

impl Renderer {
    /// A renderer using every available core (at most 8).
    pub fn new() -> Self {
        let threads = std::thread::available_parallelism()
            .map_or(1, NonZero::get)
            .min(8);
        Self::with_threads(threads)
    }

    /// A renderer using `threads` threads, the caller's included (0 is taken as 1).
    pub fn with_threads(threads: usize) -> Self {
        Self {
            threads: threads.max(1),
            geometry: Geometry::default(),
            inverse_depth: Vec::new(),
            face_of_pixel: Vec::new(),
        }
    }

    /// Threads this renderer uses.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Renders into `frame` (reusing its buffers) with the full sensor model; the noise is a
    /// function of `noise_seed` and the pixel only. An invalid camera gives a 0 × 0 frame.
    pub fn render_into(
        &mut self,
        meshes: &[Mesh],
        camera: &CameraModel,
        lighting: &Lighting,
        sensor: &SensorModel,
        noise_seed: u64,
        frame: &mut Frame,
    ) {
        self.render_with(
            meshes,
            camera,
            lighting,
            Some(PreparedSensor::new(sensor, noise_seed)),
            frame,
        );
    }

    /// Renders into `frame` without noise or dropout: depth is the exact surface depth, rounded
    /// to the millimetre, wherever a surface is seen (0 only for background, or beyond 65.535 m).
    pub fn render_ideal_into(
        &mut self,
        meshes: &[Mesh],
        camera: &CameraModel,
        lighting: &Lighting,
        frame: &mut Frame,
    ) {
        self.render_with(meshes, camera, lighting, None, frame);
    }

    fn render_with(
        &mut self,
        meshes: &[Mesh],
        camera: &CameraModel,
        lighting: &Lighting,
        sensor: Option<PreparedSensor>,
        frame: &mut Frame,
    ) {
        if camera.validate().is_err() {
            frame.resize(0, 0);
            return;
        }
        let k = &camera.intrinsics;
        let (width, height) = (k.width_px as usize, k.height_px as usize);
        frame.resize(k.width_px, k.height_px);
        resize_zeroed(&mut self.inverse_depth, width * height, 0.0);
        resize_zeroed(&mut self.face_of_pixel, width * height, 0);
        self.geometry.build(meshes, camera, lighting);

        let band_pixels = BAND_ROWS * width;
        let geometry = &self.geometry;
        let raster_bands: Vec<_> = self
            .inverse_depth
            .chunks_mut(band_pixels)
            .zip(self.face_of_pixel.chunks_mut(band_pixels))
            .enumerate()
            .collect();
        for_each_band(
            raster_bands,
            self.threads,
            |(band, (inverse_depth, face_of_pixel))| {
                geometry.rasterize_band(band, width, inverse_depth, face_of_pixel);
            },
        );

        let resolver = Resolver::new(camera, geometry, &self.inverse_depth, &self.face_of_pixel, sensor);
        let output_bands: Vec<_> = frame
            .rgb
            .chunks_mut(3 * band_pixels)
            .zip(frame.depth_mm.chunks_mut(band_pixels))
            .zip(frame.object_id.chunks_mut(band_pixels))
            .enumerate()
            .map(|(band, ((rgb, depth_mm), object_id))| OutputBand {
                row0: band * BAND_ROWS,
                rgb,
                depth_mm,
                object_id,
            })
            .collect();
        for_each_band(output_bands, self.threads, |band| resolver.resolve_band(band));
    }
}

/// Renders one frame with the full sensor model. See [`Renderer::render_into`]; use a
/// [`Renderer`] to reuse buffers across frames.
pub fn render(
    meshes: &[Mesh],
    camera: &CameraModel,
    lighting: &Lighting,
    sensor: &SensorModel,
    noise_seed: u64,
) -> Frame {
    let mut frame = Frame::empty();
    Renderer::new().render_into(meshes, camera, lighting, sensor, noise_seed, &mut frame);
    frame
}

/// Renders one frame without any noise or dropout (exact depth). See
/// [`Renderer::render_ideal_into`].
pub fn render_ideal(meshes: &[Mesh], camera: &CameraModel, lighting: &Lighting) -> Frame {
    let mut frame = Frame::empty();
    Renderer::new().render_ideal_into(meshes, camera, lighting, &mut frame);
    frame
}

/// One band of output rows.
struct OutputBand<'a> {
    row0: usize,
    rgb: &'a mut [u8],
    depth_mm: &'a mut [u16],
    object_id: &'a mut [u16],
}

/// Everything the per-pixel pass reads.
struct Resolver<'a> {
    width: usize,
    inverse_depth: &'a [f32],
    face_of_pixel: &'a [u32],
    faces: &'a [Face],
    materials: &'a [PreparedMaterial],
    normals: &'a [f32; 1 << NORMAL_BITS],
    sensor: Option<PreparedSensor>,
    /// Back-projection to robot (x, y) for patterns: `x' = (u - cx) / fx`, `y' = (v - cy) / fy`,
    /// `(x, y)_robot = z · (R[0..2] · (x', y', 1)) + t[0..2]`.
    inv_fx: f32,
    inv_fy: f32,
    cx: f32,
    cy: f32,
    rotation_xy: [[f32; 3]; 2],
    translation_xy: [f32; 2],
}

/// One row's inputs: `1/z` of the row and of its vertical neighbours (the row itself where there
/// is none, which never looks like a jump), and the face indices.
struct RowInput<'a> {
    v: usize,
    w: &'a [f32],
    w_up: &'a [f32],
    w_down: &'a [f32],
    faces: &'a [u32],
}

/// One row's outputs.
struct RowOutput<'a> {
    rgb: &'a mut [u8],
    depth_mm: &'a mut [u16],
    object_id: &'a mut [u16],
}

/// Rounds a depth to whole millimetres; 0 when it does not fit a reading.
#[inline]
fn depth_to_mm(z_m: f32) -> u16 {
    let mm = z_m * 1000.0 + 0.5;
    if (1.0..65_535.5).contains(&mm) {
        mm as u16
    } else {
        0
    }
}

impl<'a> Resolver<'a> {
    fn new(
        camera: &CameraModel,
        geometry: &'a Geometry,
        inverse_depth: &'a [f32],
        face_of_pixel: &'a [u32],
        sensor: Option<PreparedSensor>,
    ) -> Self {
        let k = &camera.intrinsics;
        let r = camera
            .robot_from_camera
            .rotation
            .to_rotation_matrix()
            .into_inner();
        let t = camera.robot_from_camera.translation.vector;
        Self {
            width: k.width_px as usize,
            inverse_depth,
            face_of_pixel,
            faces: &geometry.faces,
            materials: &geometry.materials,
            normals: normal_table(),
            sensor,
            inv_fx: (1.0 / k.fx_px) as f32,
            inv_fy: (1.0 / k.fy_px) as f32,
            cx: k.cx_px as f32,
            cy: k.cy_px as f32,
            rotation_xy: [
                [r[(0, 0)] as f32, r[(0, 1)] as f32, r[(0, 2)] as f32],
                [r[(1, 0)] as f32, r[(1, 1)] as f32, r[(1, 2)] as f32],
            ],
            translation_xy: [t.x as f32, t.y as f32],
        }
    }

    fn resolve_band(&self, band: OutputBand<'_>) {
        let width = self.width;
        let rows = band.depth_mm.len() / width.max(1);
        for r in 0..rows {
            let v = band.row0 + r;
            let start = v * width;
            let (Some(w), Some(faces)) = (
                self.inverse_depth.get(start..start + width),
                self.face_of_pixel.get(start..start + width),
            ) else {
                return;
            };
            let w_up = start
                .checked_sub(width)
                .and_then(|up| self.inverse_depth.get(up..start))
                .unwrap_or(w);
            let w_down = self
                .inverse_depth
                .get(start + width..start + 2 * width)
                .unwrap_or(w);
            let local = r * width;
            let (Some(rgb), Some(depth_mm), Some(object_id)) = (
                band.rgb.get_mut(3 * local..3 * (local + width)),
                band.depth_mm.get_mut(local..local + width),
                band.object_id.get_mut(local..local + width),
            ) else {
                return;
            };
            let input = RowInput {
                v,
                w,
                w_up,
                w_down,
                faces,
            };
            let output = RowOutput {
                rgb,
                depth_mm,
                object_id,
            };
            match &self.sensor {
                None => self.resolve_row::<false>(&input, output, None),
                Some(sensor) => self.resolve_row::<true>(&input, output, Some(sensor)),
            }
        }
    }

    /// Colour, depth and id of one row; `NOISY` selects the sensor model at compile time so the
    /// ideal path carries none of its work.
    #[inline(always)]
    fn resolve_row<const NOISY: bool>(
        &self,
        input: &RowInput<'_>,
        output: RowOutput<'_>,
        sensor: Option<&PreparedSensor>,
    ) {
        let width = self.width;
        let background = BACKGROUND_RGB.map(f32::from);
        let row_start = input.v * width;
        let y_prime = (input.v as f32 - self.cy) * self.inv_fy;
        let row_x = self.rotation_xy[0][1] * y_prime + self.rotation_xy[0][2];
        let row_y = self.rotation_xy[1][1] * y_prime + self.rotation_xy[1][2];
        let (seed_key, sigma_per_z2, discontinuity_m, dark, color_sigma, min_m, max_m) = match sensor {
            Some(s) => (
                s.seed_key,
                s.depth_sigma_per_z2,
                s.discontinuity_m,
                s.dark_luminance,
                s.color_sigma,
                s.min_range_m,
                s.max_range_m,
            ),
            None => (0, 0.0, f32::INFINITY, 0.0, 0.0, 0.0, f32::INFINITY),
        };
        let pixels = output
            .rgb
            .chunks_exact_mut(3)
            .zip(output.depth_mm.iter_mut())
            .zip(output.object_id.iter_mut());
        for (u, ((rgb, depth_out), id_out)) in pixels.enumerate().take(width) {
            let w = input.w[u];
            let bits = if NOISY {
                pixel_bits(seed_key, row_start + u)
            } else {
                0
            };
            let face = if w > 0.0 {
                self.faces.get(input.faces[u] as usize)
            } else {
                None
            };
            let (colour, depth_mm, id) = match face {
                None => (background, 0, 0),
                Some(face) => {
                    let z_m = 1.0 / w;
                    let (pattern, brightness) = if face.uniform {
                        (0, 1.0)
                    } else {
                        let x_prime = (u as f32 - self.cx) * self.inv_fx;
                        let x_m = z_m * (self.rotation_xy[0][0] * x_prime + row_x) + self.translation_xy[0];
                        let y_m = z_m * (self.rotation_xy[1][0] * x_prime + row_y) + self.translation_xy[1];
                        self.materials.get(face.material as usize).map_or((0, 1.0), |m| {
                            (m.pattern_index_at(x_m, y_m), m.brightness_at(x_m, y_m))
                        })
                    };
                    let pattern = pattern & 1;
                    let depth_mm = if NOISY {
                        let jump = |neighbour: f32| {
                            neighbour > 0.0 && (w - neighbour).abs() > discontinuity_m * w * neighbour
                        };
                        let at_discontinuity = jump(input.w[u.saturating_sub(1)])
                            | jump(input.w[(u + 1).min(width - 1)])
                            | jump(input.w_up[u])
                            | jump(input.w_down[u]);
                        let in_range = z_m >= min_m && z_m <= max_m;
                        if at_discontinuity || !in_range || face.luminance[pattern] < dark {
                            0
                        } else {
                            let noise = self.normals[(bits & NORMAL_MASK) as usize];
                            depth_to_mm(z_m + sigma_per_z2 * z_m * z_m * noise)
                        }
                    } else {
                        depth_to_mm(z_m)
                    };
                    (
                        face.colour_srgb[pattern].map(|c| c * brightness),
                        depth_mm,
                        face.object_id,
                    )
                }
            };
            *depth_out = depth_mm;
            *id_out = id;
            for (lane, (out, c)) in rgb.iter_mut().zip(colour).enumerate() {
                let noise = if NOISY {
                    let shift = NORMAL_BITS * (lane as u32 + 1);
                    color_sigma * self.normals[((bits >> shift) & NORMAL_MASK) as usize]
                } else {
                    0.0
                };
                // `as u8` saturates, clamping to 0..=255.
                *out = (c + noise + 0.5) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference_scene;
    use nalgebra::Vector3;

    #[test]
    fn the_unrounded_z_buffer_matches_the_analytic_plane_depth() {
        let camera = reference_scene::shoulder_camera();
        let mut renderer = Renderer::with_threads(2);
        let mut frame = Frame::empty();
        renderer.render_ideal_into(
            &[reference_scene::bed()],
            &camera,
            &Lighting::default(),
            &mut frame,
        );
        let k = camera.intrinsics;
        let eye = camera.eye_in_robot();
        let (mut checked, mut worst_m) = (0, 0.0f64);
        for v in 0..k.height_px {
            for u in 0..k.width_px {
                let i = (v * k.width_px + u) as usize;
                if frame.object_id[i] != reference_scene::BED_ID {
                    continue;
                }
                let ray_in_camera = Vector3::new(
                    (f64::from(u) - k.cx_px) / k.fx_px,
                    (f64::from(v) - k.cy_px) / k.fy_px,
                    1.0,
                );
                let ray_in_robot = camera.robot_from_camera.rotation * ray_in_camera;
                let depth_m = (reference_scene::BED_TOP_Z_M - eye.z) / ray_in_robot.z;
                let point = eye + ray_in_robot * depth_m;
                if !(0.125..0.615).contains(&point.x) || !(-0.37..0.37).contains(&point.y) {
                    continue;
                }
                let rendered_m = 1.0 / f64::from(renderer.inverse_depth[i]);
                worst_m = worst_m.max((rendered_m - depth_m).abs());
                checked += 1;
            }
        }
        assert!(checked > 300_000);
        assert!(worst_m < 1e-5, "worst z-buffer error {} mm", worst_m * 1e3);
    }
}
