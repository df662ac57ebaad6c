//! The D415-like sensor model: what turns an ideal render into what the real camera would
//! deliver — depth noise growing with z², holes at depth discontinuities, on dark surfaces and
//! outside the working range, and colour noise.
//!
//! Pure and deterministic: the noise of pixel `i` is a function of `(noise_seed, i)` only (a
//! SplitMix64 hash indexing a table of normal quantiles), so frames are reproducible bit for bit,
//! independent of thread count, and cost a few nanoseconds per pixel instead of a Box-Muller
//! transform per value.

use std::sync::OnceLock;

/// Error model of the depth and colour streams. Non-finite or negative values disable the
/// corresponding effect (see each field).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorModel {
    /// RMS depth error at 0.8 m, in millimetres; the error's σ grows with z²:
    /// `σ(z) = depth_rms_mm_at_0_8m * (z / 0.8 m)²`. ≤ 0: no depth noise.
    pub depth_rms_mm_at_0_8m: f32,
    /// A pixel whose (ideal) depth differs from a 4-neighbour's by more than this gets no
    /// reading, on both sides of the jump (the stereo matcher's shadow at silhouettes).
    /// Neighbours that see nothing (background, outside the image) do not count. ≤ 0: disabled.
    pub discontinuity_mm: f32,
    /// Surfaces whose linear albedo luminance (Rec. 709, of the pattern colour at the pixel) is
    /// below this get no depth (no texture, no IR return). ≤ 0: disabled.
    pub dark_albedo_threshold: f32,
    /// σ of the Gaussian noise added to each colour channel, in 0..255 units. ≤ 0: none.
    pub color_noise_sigma: f32,
    /// Surfaces nearer than this get no depth (the D415's minimum range is about 0.3 m at
    /// 1280 × 720). The colour is still drawn.
    pub min_range_m: f32,
    /// Surfaces farther than this get no depth.
    pub max_range_m: f32,
}

impl SensorModel {
    /// Figures close to a D415 at 1280 × 720 indoors.
    pub fn d415() -> Self {
        Self {
            depth_rms_mm_at_0_8m: 1.0,
            discontinuity_mm: 40.0,
            dark_albedo_threshold: 0.06,
            color_noise_sigma: 2.0,
            min_range_m: 0.3,
            max_range_m: 6.0,
        }
    }

    /// The depth noise σ in metres at camera-frame depth `z_m`.
    pub fn depth_sigma_m(&self, z_m: f32) -> f32 {
        let rms_m = positive_or_zero(self.depth_rms_mm_at_0_8m) * 1e-3;
        rms_m * (z_m / 0.8) * (z_m / 0.8)
    }
}

impl Default for SensorModel {
    fn default() -> Self {
        Self::d415()
    }
}

fn positive_or_zero(value: f32) -> f32 {
    if value.is_finite() && value > 0.0 {
        value
    } else {
        0.0
    }
}

/// A sensor model with every parameter sanitised, and the seed mixed into a key.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PreparedSensor {
    pub seed_key: u64,
    /// σ in metres = `depth_sigma_per_z2 * z²`.
    pub depth_sigma_per_z2: f32,
    /// Discontinuity threshold in metres; infinite when disabled.
    pub discontinuity_m: f32,
    pub dark_luminance: f32,
    pub color_sigma: f32,
    pub min_range_m: f32,
    pub max_range_m: f32,
}

impl PreparedSensor {
    pub(crate) fn new(model: &SensorModel, noise_seed: u64) -> Self {
        let discontinuity_mm = positive_or_zero(model.discontinuity_mm);
        let min_range_m = positive_or_zero(model.min_range_m);
        let max_range_m = if model.max_range_m.is_nan() {
            f32::INFINITY
        } else {
            model.max_range_m
        };
        Self {
            seed_key: mix64(noise_seed ^ 0x5EED_D415_C0FF_EE00),
            depth_sigma_per_z2: positive_or_zero(model.depth_rms_mm_at_0_8m) * 1e-3 / (0.8 * 0.8),
            discontinuity_m: if discontinuity_mm > 0.0 {
                discontinuity_mm * 1e-3
            } else {
                f32::INFINITY
            },
            dark_luminance: positive_or_zero(model.dark_albedo_threshold),
            color_sigma: positive_or_zero(model.color_noise_sigma),
            min_range_m,
            max_range_m,
        }
    }
}

/// SplitMix64's finaliser: a fast, well-mixed 64-bit hash.
#[inline]
pub(crate) fn mix64(mut x: u64) -> u64 {
    x ^= x >> 30;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 27;
    x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// 64 random bits for one pixel: SplitMix64's output for state `seed_key + pixel · γ`.
#[inline]
pub(crate) fn pixel_bits(seed_key: u64, pixel_index: usize) -> u64 {
    mix64(seed_key.wrapping_add((pixel_index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

/// Bits of randomness consumed per normal sample; one 64-bit hash gives five samples.
pub(crate) const NORMAL_BITS: u32 = 12;
const NORMAL_TABLE_LEN: usize = 1 << NORMAL_BITS;
pub(crate) const NORMAL_MASK: u64 = NORMAL_TABLE_LEN as u64 - 1;

/// Standard-normal quantiles at `(i + 0.5) / 4096`, rescaled to exactly unit variance: indexing
/// it with 12 uniform bits draws an (excellently) Gaussian sample truncated at about ±3.7σ.
pub(crate) fn normal_table() -> &'static [f32; NORMAL_TABLE_LEN] {
    static TABLE: OnceLock<[f32; NORMAL_TABLE_LEN]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let quantiles: [f64; NORMAL_TABLE_LEN] =
            std::array::from_fn(|i| inverse_normal_cdf((i as f64 + 0.5) / NORMAL_TABLE_LEN as f64));
        let variance = quantiles.iter().map(|q| q * q).sum::<f64>() / NORMAL_TABLE_LEN as f64;
        let scale = 1.0 / variance.sqrt();
        quantiles.map(|q| (q * scale) as f32)
    })
}

/// Acklam's rational approximation of the standard normal quantile (relative error < 1.2e-9),
/// for `p` in (0, 1).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.024_25;
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < P_LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantile_function_matches_known_values() {
        assert!(inverse_normal_cdf(0.5).abs() < 1e-12);
        assert!((inverse_normal_cdf(0.975) - 1.959_963_985).abs() < 1e-7);
        assert!((inverse_normal_cdf(0.001) + 3.090_232_306).abs() < 1e-7);
    }

    #[test]
    fn hashed_samples_are_standard_normal() {
        let table = normal_table();
        let key = mix64(42);
        let count = 200_000;
        let (mut sum, mut sum_sq, mut beyond_2_sigma) = (0.0f64, 0.0f64, 0usize);
        for pixel in 0..count {
            let bits = pixel_bits(key, pixel);
            for lane in 0..5 {
                let x = f64::from(table[((bits >> (lane * NORMAL_BITS)) & NORMAL_MASK) as usize]);
                sum += x;
                sum_sq += x * x;
                beyond_2_sigma += usize::from(x.abs() > 2.0);
            }
        }
        let n = (count * 5) as f64;
        let mean = sum / n;
        let variance = sum_sq / n - mean * mean;
        assert!(mean.abs() < 0.005, "{mean}");
        assert!((variance - 1.0).abs() < 0.01, "{variance}");
        // P(|x| > 2) = 4.55 % for a normal distribution.
        let fraction = beyond_2_sigma as f64 / n;
        assert!((fraction - 0.0455).abs() < 0.002, "{fraction}");
    }

    #[test]
    fn sigma_grows_with_the_square_of_depth() {
        let model = SensorModel::d415();
        assert!((model.depth_sigma_m(0.8) - 1e-3).abs() < 1e-9);
        assert!((model.depth_sigma_m(1.6) - 4e-3).abs() < 1e-8);
        let prepared = PreparedSensor::new(&model, 1);
        assert!((prepared.depth_sigma_per_z2 * 0.64 - 1e-3).abs() < 1e-9);
    }
}
