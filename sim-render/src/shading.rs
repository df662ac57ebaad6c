//! Colour: the light, flat Lambert shading, pattern evaluation and the sRGB encoding of the
//! output.
//!
//! Pure functions and two constant tables; no I/O. Shading happens per pixel after visibility is
//! resolved, so only visible surfaces pay for patterns.

use std::sync::OnceLock;

use crate::mesh::{Fabric, Material, Pattern};

/// sRGB colour of pixels that see no surface (a dark room beyond the bed).
pub const BACKGROUND_RGB: [u8; 3] = [38, 38, 40];

/// One directional light plus ambient light.
///
/// A surface with unit normal `n` is lit by `ambient + diffuse * max(0, n · l)`, where `l` is the
/// normalised `direction_to_light` and `n` is flipped toward the camera (two-sided lighting);
/// the result multiplies the surface's albedo and `tint_rgb`. Totals above 1 clip to white.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Direction from the surface toward the light, robot frame (any length; zero means +z).
    pub direction_to_light: [f32; 3],
    pub ambient: f32,
    pub diffuse: f32,
    /// Colour of the light, linear; `[1, 1, 1]` is white.
    pub tint_rgb: [f32; 3],
}

impl Default for Lighting {
    /// A room light above the bed, slightly toward the robot.
    fn default() -> Self {
        Self {
            direction_to_light: [-0.25, 0.15, 1.0],
            ambient: 0.3,
            diffuse: 0.75,
            tint_rgb: [1.0, 0.98, 0.95],
        }
    }
}

impl Lighting {
    /// `direction_to_light` normalised, or +z when it is zero or not finite.
    pub(crate) fn unit_direction(&self) -> [f64; 3] {
        let [x, y, z] = self.direction_to_light.map(f64::from);
        let norm = (x * x + y * y + z * z).sqrt();
        if norm.is_finite() && norm > 0.0 {
            [x / norm, y / norm, z / norm]
        } else {
            [0.0, 0.0, 1.0]
        }
    }

    /// Linear colour multiplier of a face with unit robot-frame normal `normal` (already facing
    /// the camera).
    pub(crate) fn shade_rgb(&self, normal: [f64; 3], light: [f64; 3]) -> [f32; 3] {
        let lambert = (normal[0] * light[0] + normal[1] * light[1] + normal[2] * light[2]).max(0.0) as f32;
        let shade = finite_or_zero(self.ambient) + finite_or_zero(self.diffuse) * lambert;
        self.tint_rgb.map(|t| (finite_or_zero(t) * shade).max(0.0))
    }
}

fn finite_or_zero(value: f32) -> f32 {
    if value.is_finite() { value } else { 0.0 }
}

fn unit_or_x(direction: [f32; 2]) -> [f32; 2] {
    let norm = (direction[0] * direction[0] + direction[1] * direction[1]).sqrt();
    if norm.is_finite() && norm > 0.0 {
        [direction[0] / norm, direction[1] / norm]
    } else {
        [1.0, 0.0]
    }
}

fn clamp_albedo(rgb: [f32; 3]) -> [f32; 3] {
    rgb.map(|c| if c.is_nan() { 0.0 } else { c.clamp(0.0, 1.0) })
}

/// `floor` for values well inside the i32 range, without a libm call on baseline x86-64.
fn fast_floor(value: f32) -> i32 {
    let truncated = value as i32;
    truncated - i32::from(value < truncated as f32)
}

/// A pattern reduced to affine functions of the robot-frame (x, y), ready for per-pixel use.
#[derive(Clone, Copy, Debug)]
enum PreparedPattern {
    Solid,
    /// Band phase (in periods) = `kx * x + ky * y + k0`.
    Stripes {
        kx: f32,
        ky: f32,
        k0: f32,
    },
    /// Square indices `a = floor(a · (x, y, 1))`, `b = floor(b · (x, y, 1))`.
    Checker {
        a: [f32; 3],
        b: [f32; 3],
    },
}

/// A material with validated colours and a prepared pattern. Every pattern has two colours;
/// [`PreparedMaterial::pattern_index_at`] picks one, so the renderer can shade both once per face.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PreparedMaterial {
    /// Linear albedo of colour 0 (the material's albedo) and colour 1 (the pattern's second
    /// colour; equal to colour 0 for solid materials).
    colours: [[f32; 3]; 2],
    pattern: PreparedPattern,
    fabric: Option<PreparedFabric>,
}

/// [`Fabric`] reduced to an affine map from robot (x, y) to noise-lattice coordinates.
#[derive(Clone, Copy, Debug)]
struct PreparedFabric {
    /// Lattice coordinates of the coarse octave: `s = a · (x, y, 1)`, `t = b · (x, y, 1)`.
    a: [f32; 3],
    b: [f32; 3],
    amplitude: f32,
    seed: u32,
}

/// The fine octave's lattice is this many times finer than the coarse one.
const FABRIC_FINE_SCALE: f32 = 2.33;
/// Weights of the coarse and fine octaves (their sum is 1, so the noise stays in [-1, 1]).
const FABRIC_WEIGHTS: [f32; 2] = [0.65, 0.35];

impl PreparedFabric {
    fn new(fabric: &Fabric) -> Option<Self> {
        let Fabric {
            amplitude,
            wavelength_m,
            origin_m,
            x_axis,
            seed,
        } = *fabric;
        // an amplitude of 0 is no mottle at all; NaN fails every comparison
        if !(wavelength_m.is_finite() && wavelength_m > 0.0 && amplitude > 0.0 && amplitude <= 1.0) {
            return None;
        }
        let [ux, uy] = unit_or_x(x_axis);
        let axis = |ax: f32, ay: f32| {
            let (kx, ky) = (ax / wavelength_m, ay / wavelength_m);
            [kx, ky, -(kx * origin_m[0] + ky * origin_m[1])]
        };
        let (a, b) = (axis(ux, uy), axis(-uy, ux));
        (a[2].is_finite() && b[2].is_finite()).then_some(Self {
            a,
            b,
            amplitude,
            seed,
        })
    }

    #[inline]
    fn brightness_at(&self, x_m: f32, y_m: f32) -> f32 {
        let s = self.a[0] * x_m + self.a[1] * y_m + self.a[2];
        let t = self.b[0] * x_m + self.b[1] * y_m + self.b[2];
        let coarse = value_noise(self.seed, s, t);
        let fine = value_noise(
            self.seed ^ 0x9e37_79b9,
            s * FABRIC_FINE_SCALE,
            t * FABRIC_FINE_SCALE,
        );
        1.0 + self.amplitude * (FABRIC_WEIGHTS[0] * coarse + FABRIC_WEIGHTS[1] * fine)
    }
}

/// A lattice value in [-1, 1] for integer point `(i, j)` (a 32-bit integer hash).
#[inline]
fn lattice_value(seed: u32, i: i32, j: i32) -> f32 {
    let mut h = seed ^ (i as u32).wrapping_mul(0x8da6_b343) ^ (j as u32).wrapping_mul(0xd816_3841);
    h ^= h >> 16;
    h = h.wrapping_mul(0x7feb_352d);
    h ^= h >> 15;
    h = h.wrapping_mul(0x846c_a68b);
    h ^= h >> 16;
    (h >> 8) as f32 / ((1u32 << 23) as f32) - 1.0
}

/// Smooth value noise in [-1, 1]: lattice values blended with the smoothstep weight.
#[inline]
fn value_noise(seed: u32, s: f32, t: f32) -> f32 {
    let (i, j) = (fast_floor(s), fast_floor(t));
    let (fs, ft) = (s - i as f32, t - j as f32);
    let (ws, wt) = (fs * fs * (3.0 - 2.0 * fs), ft * ft * (3.0 - 2.0 * ft));
    let lerp = |a: f32, b: f32, w: f32| a + (b - a) * w;
    let bottom = lerp(lattice_value(seed, i, j), lattice_value(seed, i + 1, j), ws);
    let top = lerp(
        lattice_value(seed, i, j + 1),
        lattice_value(seed, i + 1, j + 1),
        ws,
    );
    lerp(bottom, top, wt)
}

impl PreparedMaterial {
    pub(crate) fn new(material: &Material) -> Self {
        let albedo = clamp_albedo(material.albedo_rgb);
        let color2 = match material.pattern {
            Pattern::Solid => albedo,
            Pattern::Stripes { color2_rgb, .. } | Pattern::Checker { color2_rgb, .. } => {
                clamp_albedo(color2_rgb)
            }
        };
        let pattern = match material.pattern {
            Pattern::Solid => PreparedPattern::Solid,
            Pattern::Stripes {
                period_m,
                direction,
                origin_m,
                ..
            } => {
                if period_m.is_finite() && period_m > 0.0 {
                    let [dx, dy] = unit_or_x(direction);
                    let (kx, ky) = (dx / period_m, dy / period_m);
                    let k0 = -(kx * origin_m[0] + ky * origin_m[1]);
                    if k0.is_finite() {
                        PreparedPattern::Stripes { kx, ky, k0 }
                    } else {
                        PreparedPattern::Solid
                    }
                } else {
                    PreparedPattern::Solid
                }
            }
            Pattern::Checker {
                square_m,
                x_axis,
                origin_m,
                ..
            } => {
                if square_m.is_finite() && square_m > 0.0 {
                    let [ux, uy] = unit_or_x(x_axis);
                    let axis = |ax: f32, ay: f32| {
                        let (kx, ky) = (ax / square_m, ay / square_m);
                        [kx, ky, -(kx * origin_m[0] + ky * origin_m[1])]
                    };
                    let (a, b) = (axis(ux, uy), axis(-uy, ux));
                    if a[2].is_finite() && b[2].is_finite() {
                        PreparedPattern::Checker { a, b }
                    } else {
                        PreparedPattern::Solid
                    }
                } else {
                    PreparedPattern::Solid
                }
            }
        };
        let pattern = if color2 == albedo {
            PreparedPattern::Solid
        } else {
            pattern
        };
        Self {
            colours: [albedo, color2],
            pattern,
            fabric: material.fabric.as_ref().and_then(PreparedFabric::new),
        }
    }

    /// True when the colour does not depend on the position.
    pub(crate) fn is_uniform(&self) -> bool {
        matches!(self.pattern, PreparedPattern::Solid) && self.fabric.is_none()
    }

    /// The cloth shading's multiplier of the seen colour at robot-frame `(x_m, y_m)`: 1 without
    /// [`Fabric`], else in `1 ± amplitude`.
    #[inline]
    pub(crate) fn brightness_at(&self, x_m: f32, y_m: f32) -> f32 {
        self.fabric.map_or(1.0, |f| f.brightness_at(x_m, y_m))
    }

    /// The two linear albedos a pattern alternates between (both equal for a solid material).
    pub(crate) fn colours(&self) -> [[f32; 3]; 2] {
        self.colours
    }

    /// Which of [`PreparedMaterial::colours`] is seen at robot-frame `(x_m, y_m)`: 0 or 1.
    #[inline]
    pub(crate) fn pattern_index_at(&self, x_m: f32, y_m: f32) -> usize {
        match self.pattern {
            PreparedPattern::Solid => 0,
            PreparedPattern::Stripes { kx, ky, k0 } => {
                let phase = kx * x_m + ky * y_m + k0;
                usize::from(phase - fast_floor(phase) as f32 >= 0.5)
            }
            PreparedPattern::Checker { a, b } => {
                let ia = fast_floor(a[0] * x_m + a[1] * y_m + a[2]);
                let ib = fast_floor(b[0] * x_m + b[1] * y_m + b[2]);
                (ia.wrapping_add(ib) & 1) as usize
            }
        }
    }

    /// Linear albedo at robot-frame `(x_m, y_m)`.
    #[cfg(test)]
    fn albedo_at(&self, x_m: f32, y_m: f32) -> [f32; 3] {
        self.colours[self.pattern_index_at(x_m, y_m)]
    }
}

/// Relative luminance (Rec. 709 weights) of a linear colour.
pub(crate) fn luminance(rgb: [f32; 3]) -> f32 {
    0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
}

/// The sRGB transfer function: linear 0..1 to encoded 0..1.
fn srgb_encode(linear: f64) -> f64 {
    if linear <= 0.003_130_8 {
        12.92 * linear
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

/// An sRGB-encoded 8-bit value to linear 0..1.
pub fn srgb8_to_linear(value: u8) -> f32 {
    let encoded = f64::from(value) / 255.0;
    let linear = if encoded <= 0.040_45 {
        encoded / 12.92
    } else {
        ((encoded + 0.055) / 1.055).powf(2.4)
    };
    linear as f32
}

/// A linear 0..1 value (clamped) to sRGB-encoded 8 bits, rounded.
pub fn linear_to_srgb8(linear: f32) -> u8 {
    let clamped = if linear.is_nan() {
        0.0
    } else {
        f64::from(linear.clamp(0.0, 1.0))
    };
    (srgb_encode(clamped) * 255.0).round() as u8
}

/// Entries of the linear → sRGB table; linear steps of 1/8191 keep dark tones within about one
/// 8-bit level of the exact encoding.
pub(crate) const SRGB_TABLE_LEN: usize = 8192;

/// Linear 0..1 (quantised to `SRGB_TABLE_LEN` steps) → sRGB in 0..255 units, unrounded, so
/// sensor noise can be added before rounding.
pub(crate) fn srgb_table() -> &'static [f32; SRGB_TABLE_LEN] {
    static TABLE: OnceLock<[f32; SRGB_TABLE_LEN]> = OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|i| (srgb_encode(i as f64 / (SRGB_TABLE_LEN - 1) as f64) * 255.0) as f32)
    })
}

/// Index into [`srgb_table`] for a linear value (clamps; NaN maps to 0).
#[inline]
pub(crate) fn srgb_index(linear: f32) -> usize {
    let scaled = linear * (SRGB_TABLE_LEN - 1) as f32 + 0.5;
    (scaled as usize).min(SRGB_TABLE_LEN - 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_and_table_matches() {
        for value in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(value)), value);
        }
        let table = srgb_table();
        for value in [0u8, 1, 5, 20, 64, 128, 200, 255] {
            let from_table = table[srgb_index(srgb8_to_linear(value))];
            assert!(
                (from_table - f32::from(value)).abs() < 1.0,
                "{value}: {from_table}"
            );
        }
    }

    #[test]
    fn stripes_and_checker_alternate() {
        let white = [1.0; 3];
        let black = [0.0; 3];
        let stripes = PreparedMaterial::new(&Material::solid(white).with_pattern(Pattern::Stripes {
            color2_rgb: black,
            period_m: 0.1,
            direction: [2.0, 0.0],
            origin_m: [0.02, 0.0],
        }));
        assert_eq!(stripes.albedo_at(0.04, 5.0), white);
        assert_eq!(stripes.albedo_at(0.09, -3.0), black);
        assert_eq!(stripes.albedo_at(-0.01, 0.0), black);
        let checker = PreparedMaterial::new(&Material::solid(white).with_pattern(Pattern::Checker {
            color2_rgb: black,
            square_m: 0.03,
            x_axis: [0.0, 0.0],
            origin_m: [0.1, 0.2],
        }));
        assert_eq!(checker.albedo_at(0.11, 0.21), white);
        assert_eq!(checker.albedo_at(0.14, 0.21), black);
        assert_eq!(checker.albedo_at(0.14, 0.24), white);
        assert_eq!(checker.albedo_at(0.09, 0.21), black);
        let degenerate = PreparedMaterial::new(&Material::solid([f32::NAN, 2.0, 0.5]).with_pattern(
            Pattern::Stripes {
                color2_rgb: black,
                period_m: 0.0,
                direction: [1.0, 0.0],
                origin_m: [0.0; 2],
            },
        ));
        assert!(degenerate.is_uniform());
        assert_eq!(degenerate.colours()[0], [0.0, 1.0, 0.5]);
    }

    #[test]
    fn lambert_is_ambient_plus_diffuse() {
        let lighting = Lighting {
            direction_to_light: [0.0, 0.0, 3.0],
            ambient: 0.2,
            diffuse: 0.5,
            tint_rgb: [1.0; 3],
        };
        let light = lighting.unit_direction();
        assert_eq!(lighting.shade_rgb([0.0, 0.0, 1.0], light), [0.7; 3]);
        assert_eq!(lighting.shade_rgb([1.0, 0.0, 0.0], light), [0.2; 3]);
        assert_eq!(lighting.shade_rgb([0.0, 0.0, -1.0], light), [0.2; 3]);
    }
}
