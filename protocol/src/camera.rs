//! Camera → host: RGB-D frames and the capture query.
//!
//! A frame carries its own intrinsics and depth scale so a consumer needs nothing else to
//! back-project it. Colour is raw RGB8 or JPEG; depth is raw little-endian u16 or the lossless
//! delta-varint form of [`depth_codec`]. Byte fields are `serde_bytes`, and [`RgbdFrameView`]
//! decodes the same bytes without copying the images.

use crate::envelope::{MAX_FRAME_BYTES, Message, MessageKind};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics of the colour image (depth is aligned to it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
}

impl Intrinsics {
    /// D415-like colour intrinsics: about 69° × 42° field of view, principal point centred.
    pub fn d415_like(width_px: u32, height_px: u32) -> Intrinsics {
        let fx = (width_px as f64 / 2.0) / (69.4f64.to_radians() / 2.0).tan();
        let fy = (height_px as f64 / 2.0) / (42.5f64.to_radians() / 2.0).tan();
        Intrinsics {
            width_px,
            height_px,
            fx_px: fx,
            fy_px: fy,
            cx_px: (width_px as f64 - 1.0) / 2.0,
            cy_px: (height_px as f64 - 1.0) / 2.0,
        }
    }

    pub fn pixel_count(&self) -> usize {
        self.width_px as usize * self.height_px as usize
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ColorEncoding {
    Rgb8,
    Jpeg,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DepthEncoding {
    /// Row-major u16, little endian, `depth_scale_m` metres per unit; 0 = no reading.
    U16Le,
    /// [`depth_codec`]: lossless, zig-zag deltas as LEB128 varints.
    DeltaVarint,
}

/// An owned RGB-D frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RgbdFrame {
    pub sequence: u64,
    /// Sender's monotonic clock at exposure, ns; only comparable with the same sender's frames.
    pub capture_time_ns: u64,
    pub intrinsics: Intrinsics,
    /// Metres per depth unit (0.001 for millimetres).
    pub depth_scale_m: f32,
    pub color_encoding: ColorEncoding,
    #[serde(with = "serde_bytes")]
    pub color: Vec<u8>,
    pub depth_encoding: DepthEncoding,
    #[serde(with = "serde_bytes")]
    pub depth: Vec<u8>,
}

impl Message for RgbdFrame {
    const KIND: MessageKind = MessageKind::RgbdFrame;
    const MAX_BYTES: usize = MAX_FRAME_BYTES;
}

/// The same wire layout as [`RgbdFrame`], borrowing the image bytes from the received buffer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RgbdFrameView<'a> {
    pub sequence: u64,
    pub capture_time_ns: u64,
    pub intrinsics: Intrinsics,
    pub depth_scale_m: f32,
    pub color_encoding: ColorEncoding,
    #[serde(borrow, with = "serde_bytes")]
    pub color: &'a [u8],
    pub depth_encoding: DepthEncoding,
    #[serde(borrow, with = "serde_bytes")]
    pub depth: &'a [u8],
}

impl Message for RgbdFrameView<'_> {
    const KIND: MessageKind = MessageKind::RgbdFrame;
    const MAX_BYTES: usize = MAX_FRAME_BYTES;
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    #[error("frame size {width_px}×{height_px} is invalid (expected 1..=4096 per side)")]
    BadSize { width_px: u32, height_px: u32 },
    #[error("raw RGB8 colour has {actual} bytes, a {width_px}×{height_px} image needs {expected}")]
    ColorLength {
        width_px: u32,
        height_px: u32,
        expected: usize,
        actual: usize,
    },
    #[error("raw depth has {actual} bytes, a {width_px}×{height_px} image needs {expected}")]
    DepthLength {
        width_px: u32,
        height_px: u32,
        expected: usize,
        actual: usize,
    },
    #[error("depth scale {0} m/unit is not a positive finite number")]
    DepthScale(f32),
    #[error("intrinsics are not finite and positive")]
    Intrinsics,
    #[error("compressed depth: {0}")]
    DepthCodec(#[from] depth_codec::DepthCodecError),
}

impl RgbdFrameView<'_> {
    /// Checks sizes and numbers against the header fields (JPEG content is checked on decode).
    pub fn validate(&self) -> Result<(), FrameError> {
        let i = &self.intrinsics;
        if i.width_px == 0 || i.height_px == 0 || i.width_px > 4096 || i.height_px > 4096 {
            return Err(FrameError::BadSize {
                width_px: i.width_px,
                height_px: i.height_px,
            });
        }
        if ![i.fx_px, i.fy_px, i.cx_px, i.cy_px].iter().all(|v| v.is_finite())
            || i.fx_px <= 0.0
            || i.fy_px <= 0.0
        {
            return Err(FrameError::Intrinsics);
        }
        if !(self.depth_scale_m.is_finite() && self.depth_scale_m > 0.0) {
            return Err(FrameError::DepthScale(self.depth_scale_m));
        }
        let n = i.pixel_count();
        if self.color_encoding == ColorEncoding::Rgb8 && self.color.len() != 3 * n {
            return Err(FrameError::ColorLength {
                width_px: i.width_px,
                height_px: i.height_px,
                expected: 3 * n,
                actual: self.color.len(),
            });
        }
        if self.depth_encoding == DepthEncoding::U16Le && self.depth.len() != 2 * n {
            return Err(FrameError::DepthLength {
                width_px: i.width_px,
                height_px: i.height_px,
                expected: 2 * n,
                actual: self.depth.len(),
            });
        }
        Ok(())
    }

    /// The depth image as row-major u16 units, whatever its encoding.
    pub fn depth_units(&self) -> Result<Vec<u16>, FrameError> {
        self.validate()?;
        let n = self.intrinsics.pixel_count();
        match self.depth_encoding {
            DepthEncoding::U16Le => Ok(self
                .depth
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]))
                .collect()),
            DepthEncoding::DeltaVarint => Ok(depth_codec::decompress(self.depth, n)?),
        }
    }
}

impl RgbdFrame {
    pub fn view(&self) -> RgbdFrameView<'_> {
        RgbdFrameView {
            sequence: self.sequence,
            capture_time_ns: self.capture_time_ns,
            intrinsics: self.intrinsics,
            depth_scale_m: self.depth_scale_m,
            color_encoding: self.color_encoding,
            color: &self.color,
            depth_encoding: self.depth_encoding,
            depth: &self.depth,
        }
    }
}

/// The payload of a `camera/capture` query: a frame exposed after the query arrived.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CaptureRequest {
    pub request_id: u64,
    pub color_encoding: ColorEncoding,
    pub depth_encoding: DepthEncoding,
}

impl Message for CaptureRequest {
    const KIND: MessageKind = MessageKind::CaptureRequest;
}

/// Lossless depth compression: each pixel's difference from the previous one in row-major
/// order, zig-zag mapped and written as a LEB128 varint. Smooth surfaces cost one byte a pixel.
pub mod depth_codec {
    #[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
    pub enum DepthCodecError {
        #[error("stream ends inside pixel {index}")]
        Truncated { index: usize },
        #[error("varint at pixel {index} is longer than 3 bytes")]
        Overlong { index: usize },
        #[error("pixel {index} decodes to {value}, outside 0..=65535")]
        OutOfRange { index: usize, value: i64 },
        #[error("{extra} bytes follow the last of {expected} pixels")]
        Trailing { expected: usize, extra: usize },
    }

    pub fn compress(depth: &[u16]) -> Vec<u8> {
        let mut out = Vec::with_capacity(depth.len() + depth.len() / 4);
        let mut prev = 0i32;
        for &v in depth {
            let d = v as i32 - prev;
            prev = v as i32;
            let mut z = ((d << 1) ^ (d >> 31)) as u32;
            while z >= 0x80 {
                out.push((z as u8) | 0x80);
                z >>= 7;
            }
            out.push(z as u8);
        }
        out
    }

    pub fn decompress(bytes: &[u8], expected: usize) -> Result<Vec<u16>, DepthCodecError> {
        let mut out = Vec::with_capacity(expected);
        let mut it = bytes.iter();
        let mut prev = 0i64;
        for index in 0..expected {
            let mut z = 0u32;
            let mut shift = 0;
            loop {
                let b = *it.next().ok_or(DepthCodecError::Truncated { index })?;
                if shift > 14 {
                    return Err(DepthCodecError::Overlong { index });
                }
                z |= ((b & 0x7f) as u32) << shift;
                shift += 7;
                if b & 0x80 == 0 {
                    break;
                }
            }
            let d = ((z >> 1) as i64) ^ -((z & 1) as i64);
            let v = prev + d;
            if !(0..=65535).contains(&v) {
                return Err(DepthCodecError::OutOfRange { index, value: v });
            }
            out.push(v as u16);
            prev = v;
        }
        let extra = it.len();
        if extra > 0 {
            return Err(DepthCodecError::Trailing { expected, extra });
        }
        Ok(out)
    }

    #[cfg(test)]
    mod tests {
        use super::*;
        use proptest::prelude::*;

        #[test]
        fn extremes_round_trip() {
            let d = [0u16, 65535, 0, 1, 65534, 800, 801, 0];
            assert_eq!(decompress(&compress(&d), d.len()).unwrap(), d);
        }

        #[test]
        fn smooth_depth_costs_about_a_byte_per_pixel() {
            let d: Vec<u16> = (0..10_000).map(|i| 800 + (i % 50) as u16).collect();
            assert!(compress(&d).len() < 10_500);
        }

        #[test]
        fn errors() {
            assert!(matches!(
                decompress(&[0x80], 1),
                Err(DepthCodecError::Truncated { .. })
            ));
            assert!(matches!(
                decompress(&[0, 0], 1),
                Err(DepthCodecError::Trailing { .. })
            ));
            assert!(matches!(
                decompress(&[1], 1),
                Err(DepthCodecError::OutOfRange { .. })
            ));
            assert!(matches!(
                decompress(&[0xff, 0xff, 0xff, 0x01], 1),
                Err(DepthCodecError::Overlong { .. })
            ));
        }

        proptest! {
            #[test]
            fn round_trip(d in proptest::collection::vec(any::<u16>(), 0..500)) {
                prop_assert_eq!(decompress(&compress(&d), d.len()).unwrap(), d);
            }

            #[test]
            fn never_panics(b in proptest::collection::vec(any::<u8>(), 0..64), n in 0usize..64) {
                let _ = decompress(&b, n);
            }
        }
    }
}
