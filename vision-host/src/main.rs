//! `vision-host`: the perception side as a process (see the library for what each part does).

use clap::{Parser, Subcommand};
use pillow_protocol::site::Site;
use std::path::PathBuf;
use vision_host::r2o::OverheadGrid;

#[derive(Parser)]
#[command(
    name = "vision-host",
    version,
    about = "Perception for pillow placement: R2O, YOLOv4-tiny, orientation, calibration"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Turn a twin dataset (docs/dataset.md) into R2O images with YOLO labels for training.
    YoloDataset {
        /// The dataset folder written by `pillow-sim dataset`.
        #[arg(long)]
        dataset: PathBuf,
        /// Where to write images/, labels/ and classes.txt.
        #[arg(long)]
        out: PathBuf,
        /// The site file (the overhead grid covers its bed).
        #[arg(long, default_value = "deploy/site.toml")]
        site: PathBuf,
        /// Overhead resolution, metres per pixel.
        #[arg(long, default_value_t = 0.002)]
        resolution_m: f64,
        /// Margin around the bed, metres.
        #[arg(long, default_value_t = 0.02)]
        margin_m: f64,
        /// Pillows less visible than this are not labelled.
        #[arg(long, default_value_t = 0.25)]
        min_visible: f64,
    },
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    match Cli::parse().command {
        Command::YoloDataset {
            dataset,
            out,
            site,
            resolution_m,
            margin_m,
            min_visible,
        } => {
            anyhow::ensure!(
                resolution_m.is_finite() && (0.0005..=0.05).contains(&resolution_m),
                "--resolution-m {resolution_m} is out of range: use 0.0005 to 0.05 m per pixel"
            );
            let site = Site::load(&site)
                .map_err(|e| anyhow::anyhow!("loading the site file {}: {e}", site.display()))?;
            let corners: Vec<[f64; 2]> = site
                .bed
                .corners_in_robot()
                .iter()
                .map(|c| [c.x_m, c.y_m])
                .collect();
            let grid = OverheadGrid::covering(&corners, margin_m, resolution_m, site.bed.top_z_m);
            let labels = vision_host::yolo_export::export(&dataset, &out, &grid, min_visible)?;
            tracing::info!(
                "wrote {labels} labels ({}×{} px images) to {}",
                grid.width_px,
                grid.height_px,
                out.display()
            );
        }
    }
    Ok(())
}
