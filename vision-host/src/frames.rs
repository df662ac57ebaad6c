//! Frame intake: RGB-D frames from the camera's capture query (or a stream), decoded from every
//! encoding the protocol defines into RGB8 + depth units, checked before perception sees them.
//!
//! Colour: raw RGB8, or JPEG (decoded with OpenCV; OpenCV gives BGR, converted here). Depth:
//! raw little-endian u16, or the protocol's lossless delta-varint codec. A wrong size, an
//! undecodable image or an all-invalid depth image is an error saying which and what to do.

use pillow_protocol::camera::{CaptureRequest, ColorEncoding, DepthEncoding, RgbdFrameView};
use pillow_protocol::keys::RobotId;
use pillow_protocol::node::{Node, NodeError};
use pillow_protocol::{DecodeError, decode};
use std::time::Duration;

/// A decoded frame ready for R2O.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub sequence: u64,
    pub width_px: usize,
    pub height_px: usize,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub depth_scale_m: f64,
    /// RGB8, row-major.
    pub rgb: Vec<u8>,
    /// Depth units (× `depth_scale_m` = metres), 0 = no reading.
    pub depth: Vec<u16>,
}

#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("the frame message is malformed: {0}")]
    Message(#[from] DecodeError),
    #[error("the frame is inconsistent: {0}; check the camera node's encoder")]
    Inconsistent(#[from] pillow_protocol::camera::FrameError),
    #[error("the JPEG colour image does not decode ({0}); the camera node may be sending a truncated image")]
    Jpeg(String),
    #[error("the JPEG is {got_w}×{got_h}, the frame header says {width}×{height}")]
    JpegSize {
        got_w: i32,
        got_h: i32,
        width: u32,
        height: u32,
    },
    #[error(
        "every depth pixel is 0 (no reading): check the camera's depth stream and that the bed is in range"
    )]
    NoDepth,
    #[error("no frame from {key} after {tries} requests: is the camera node (or the twin) running? {last}")]
    NoFrame { key: String, tries: usize, last: String },
}

fn decode_jpeg(bytes: &[u8], width: u32, height: u32) -> Result<Vec<u8>, FrameError> {
    use opencv::core::{Mat, Vector};
    use opencv::prelude::*;
    let buf: Vector<u8> = Vector::from_slice(bytes);
    let bgr = opencv::imgcodecs::imdecode(&buf, opencv::imgcodecs::IMREAD_COLOR)
        .map_err(|e| FrameError::Jpeg(e.to_string()))?;
    if bgr.empty() {
        return Err(FrameError::Jpeg("empty image".into()));
    }
    if bgr.cols() != width as i32 || bgr.rows() != height as i32 {
        return Err(FrameError::JpegSize {
            got_w: bgr.cols(),
            got_h: bgr.rows(),
            width,
            height,
        });
    }
    let mut rgb = Mat::default();
    opencv::imgproc::cvt_color_def(&bgr, &mut rgb, opencv::imgproc::COLOR_BGR2RGB)
        .map_err(|e| FrameError::Jpeg(e.to_string()))?;
    let data = rgb.data_bytes().map_err(|e| FrameError::Jpeg(e.to_string()))?;
    Ok(data.to_vec())
}

/// Decodes a received frame message.
pub fn decode_frame(bytes: &[u8]) -> Result<Frame, FrameError> {
    let view: RgbdFrameView<'_> = decode(bytes)?;
    from_view(&view)
}

/// Decodes a frame view (already parsed from its envelope).
pub fn from_view(view: &RgbdFrameView<'_>) -> Result<Frame, FrameError> {
    view.validate()?;
    let i = view.intrinsics;
    let rgb = match view.color_encoding {
        ColorEncoding::Rgb8 => view.color.to_vec(),
        ColorEncoding::Jpeg => decode_jpeg(view.color, i.width_px, i.height_px)?,
    };
    let depth = view.depth_units()?;
    if depth.iter().all(|d| *d == 0) {
        return Err(FrameError::NoDepth);
    }
    Ok(Frame {
        sequence: view.sequence,
        width_px: i.width_px as usize,
        height_px: i.height_px as usize,
        fx_px: i.fx_px,
        fy_px: i.fy_px,
        cx_px: i.cx_px,
        cy_px: i.cy_px,
        depth_scale_m: view.depth_scale_m as f64,
        rgb,
        depth,
    })
}

/// Asks the camera for a frame exposed after the request, re-requesting a lost or bad one up
/// to `tries` times.
pub async fn capture(
    node: &Node,
    robot: &RobotId,
    timeout: Duration,
    tries: usize,
) -> Result<Frame, FrameError> {
    let key = robot.camera_capture();
    let mut last = String::from("no reply");
    for n in 0..tries.max(1) {
        let request = CaptureRequest {
            request_id: n as u64,
            color_encoding: ColorEncoding::Rgb8,
            depth_encoding: DepthEncoding::DeltaVarint,
        };
        match node.query_bytes(&key, &request, timeout).await {
            Ok(replies) => {
                for bytes in replies {
                    match decode_frame(&bytes) {
                        Ok(f) => return Ok(f),
                        Err(e) => {
                            tracing::warn!("frame from {key} refused: {e}");
                            last = e.to_string();
                        }
                    }
                }
            }
            Err(NodeError::NoReply { .. }) => last = "no reply".into(),
            Err(e) => last = e.to_string(),
        }
        tracing::warn!("no usable frame from {key} (try {}): {last}", n + 1);
    }
    Err(FrameError::NoFrame { key, tries, last })
}
