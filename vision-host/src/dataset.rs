//! Reader of the `pillow-dataset/1` format (`docs/dataset.md`): the twin's labelled scenes, and
//! real recordings written in the same layout. Reads only the files of the folder it is given.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {reason}")]
    File { path: String, reason: String },
    #[error("{path}: format `{found}`, this reader reads `pillow-dataset/1`")]
    Format { path: String, found: String },
    #[error("{path}: image is {width}×{height}, the metadata says {meta_w}×{meta_h}")]
    Size {
        path: String,
        width: u32,
        height: u32,
        meta_w: u32,
        meta_h: u32,
    },
}

fn file_err(path: &Path, reason: impl std::fmt::Display) -> DatasetError {
    DatasetError::File {
        path: path.display().to_string(),
        reason: reason.to_string(),
    }
}

#[derive(Debug, Clone, Deserialize)]
pub struct Intrinsics {
    pub width_px: u32,
    pub height_px: u32,
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
}

#[derive(Debug, Clone, Deserialize)]
pub struct PoseLabel {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

#[derive(Debug, Clone, Deserialize)]
pub struct SizeLabel {
    pub length_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
pub struct PillowLabel {
    pub pillow_id: u32,
    pub kind: String,
    pub size: SizeLabel,
    pub pose: PoseLabel,
    pub footprint_in_robot_m: Vec<[f64; 2]>,
    pub visible_fraction: f64,
}

#[derive(Debug, Clone, Deserialize)]
struct Meta {
    format: String,
    seed: u64,
    intrinsics: Intrinsics,
    depth_scale_m: f64,
    robot_from_camera_matrix: [[f64; 4]; 4],
    bed_top_z_m: f64,
    pillows: Vec<PillowLabel>,
}

/// One scene, decoded.
#[derive(Debug, Clone)]
pub struct Scene {
    pub dir: PathBuf,
    pub seed: u64,
    pub intrinsics: Intrinsics,
    pub depth_scale_m: f64,
    /// The pose recorded with the scene (for the twin's scenes: the true mount).
    pub recorded_robot_from_camera: Isometry3<f64>,
    pub bed_top_z_m: f64,
    pub rgb: Vec<u8>,
    pub depth: Vec<u16>,
    pub pillows: Vec<PillowLabel>,
}

/// The scene folders of a dataset, in seed order.
pub fn scene_dirs(dataset: &Path) -> Result<Vec<PathBuf>, DatasetError> {
    let scenes = dataset.join("scenes");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&scenes)
        .map_err(|e| file_err(&scenes, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.join("meta.json").is_file())
        .collect();
    dirs.sort();
    Ok(dirs)
}

fn read_png(path: &Path) -> Result<(u32, u32, png::ColorType, png::BitDepth, Vec<u8>), DatasetError> {
    let file = std::fs::File::open(path).map_err(|e| file_err(path, e))?;
    let decoder = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = decoder.read_info().map_err(|e| file_err(path, e))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| file_err(path, e))?;
    buf.truncate(info.buffer_size());
    Ok((info.width, info.height, info.color_type, info.bit_depth, buf))
}

/// Reads one scene folder.
pub fn read_scene(dir: &Path) -> Result<Scene, DatasetError> {
    let meta_path = dir.join("meta.json");
    let text = std::fs::read_to_string(&meta_path).map_err(|e| file_err(&meta_path, e))?;
    let meta: Meta = serde_json::from_str(&text).map_err(|e| file_err(&meta_path, e))?;
    if meta.format != "pillow-dataset/1" {
        return Err(DatasetError::Format {
            path: meta_path.display().to_string(),
            found: meta.format,
        });
    }
    let (iw, ih) = (meta.intrinsics.width_px, meta.intrinsics.height_px);
    let rgb_path = dir.join("rgb.png");
    let (w, h, colour, bits, rgb) = read_png(&rgb_path)?;
    if (w, h) != (iw, ih) {
        return Err(DatasetError::Size {
            path: rgb_path.display().to_string(),
            width: w,
            height: h,
            meta_w: iw,
            meta_h: ih,
        });
    }
    if colour != png::ColorType::Rgb || bits != png::BitDepth::Eight {
        return Err(file_err(
            &rgb_path,
            format!("expected 8-bit RGB, found {colour:?} {bits:?}"),
        ));
    }
    let depth_path = dir.join("depth.png");
    let (w, h, colour, bits, raw) = read_png(&depth_path)?;
    if (w, h) != (iw, ih) || colour != png::ColorType::Grayscale || bits != png::BitDepth::Sixteen {
        return Err(file_err(
            &depth_path,
            format!("expected a {iw}×{ih} 16-bit grey image, found {w}×{h} {colour:?} {bits:?}"),
        ));
    }
    let depth = raw
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]))
        .collect();
    let m = meta.robot_from_camera_matrix;
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let pose = Isometry3::from_parts(
        Translation3::from(Vector3::new(m[0][3], m[1][3], m[2][3])),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    );
    Ok(Scene {
        dir: dir.to_path_buf(),
        seed: meta.seed,
        intrinsics: meta.intrinsics,
        depth_scale_m: meta.depth_scale_m,
        recorded_robot_from_camera: pose,
        bed_top_z_m: meta.bed_top_z_m,
        rgb,
        depth,
        pillows: meta.pillows,
    })
}
