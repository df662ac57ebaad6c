//! `pillow-sim`: the digital twin as a process (see the library for what each part does).

use anyhow::Context;
use clap::{Parser, Subcommand};
use pillow_protocol::keys::RobotId;
use pillow_protocol::node::ZenohArgs;
use pillow_protocol::site::Site;
use pillow_sim::arm::{Arm, ArmConfig};
use pillow_sim::camera::{CameraTwin, true_mount};
use pillow_sim::dataset::{DatasetArgs, write_dataset};
use pillow_sim::node::{TwinServices, serve};
use pillow_sim::params::PhysicsParams;
use pillow_sim::twin::{Twin, TwinState};
use pillow_sim::world::World;
use std::net::IpAddr;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "pillow-sim",
    version,
    about = "Digital twin of the pillow-placement set-up: a Niryo One serving its real TCP and Modbus servers, bed physics, and a D415 that renders"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Serve the robot's TCP (2.x) and Modbus servers, and the camera and sim keys on Zenoh.
    Serve(ServeArgs),
    /// Write a labelled dataset of rendered scenes (docs/dataset.md).
    Dataset(DatasetArgs),
    /// Check the twin against the paper (docs/twin.md): small-moves or off-centre.
    Experiment(ExperimentArgs),
}

#[derive(clap::Args)]
struct ExperimentArgs {
    /// small-moves: naive-move success against the requested change; off-centre: grasp
    /// success against the distance of the grasp from the true centre.
    #[arg(value_parser = ["small-moves", "off-centre"])]
    which: String,
    /// Trials per row.
    #[arg(long, default_value_t = 40)]
    trials: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The site file.
    #[arg(long, default_value = "deploy/site.toml")]
    site: PathBuf,
    /// Also write the rows as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn experiment_main(args: ExperimentArgs) -> anyhow::Result<()> {
    use pillow_sim::experiments::{off_centre, small_moves};
    let site =
        Site::load(&args.site).with_context(|| format!("loading the site file {}", args.site.display()))?;
    let params = PhysicsParams::default();
    let started = std::time::Instant::now();
    let rows = if args.which == "small-moves" {
        small_moves(&site, params, args.trials, args.seed)
    } else {
        off_centre(&site, params, args.trials, args.seed)
    };
    println!("| requested | trials | success | mean residual |");
    println!("|---|---|---|---|");
    for r in &rows {
        let residual_unit = if r.unit == "deg" { "°" } else { " cm" };
        println!(
            "| {} {} | {} | {:.0}% | {:.2}{residual_unit} |",
            r.requested,
            r.unit,
            r.trials,
            100.0 * r.rate(),
            r.mean_residual
        );
    }
    println!(
        "({} trials in {:.1} s)",
        rows.iter().map(|r| r.trials).sum::<usize>(),
        started.elapsed().as_secs_f64()
    );
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_string_pretty(&rows)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

#[derive(clap::Args)]
struct ServeArgs {
    /// The site file (bed, camera mount, tool).
    #[arg(long, default_value = "deploy/site.toml")]
    site: PathBuf,
    /// Robot id: the Zenoh namespace pillow/<robot>/...
    #[arg(long, default_value = "niryo-1")]
    robot: String,
    /// Address the robot's servers listen on.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Port of the 2.x TCP server (the robot's is 40001).
    #[arg(long, default_value_t = 40001)]
    tcp_port: u16,
    /// Port of the Modbus TCP server (the robot's is 5020).
    #[arg(long, default_value_t = 5020)]
    modbus_port: u16,
    /// Keep simulated time at wall-clock pace (default: as fast as the CPU allows).
    #[arg(long)]
    realtime: bool,
    /// Publish frames on camera/rgbd at this rate; 0 = only on capture queries.
    #[arg(long, default_value_t = 0.0)]
    stream_hz: f64,
    /// Seed of the camera mount's error from the nominal mount; the mount is exact with --exact-camera.
    #[arg(long, default_value_t = 1)]
    camera_error_seed: u64,
    #[arg(long)]
    exact_camera: bool,
    /// Start as the robot is after power-up (calibration needed, learning mode on) instead of ready.
    #[arg(long)]
    cold_start: bool,
    /// Lay a 7 × 5 checkerboard of 3 cm squares on the bed (calibration cross-check).
    #[arg(long)]
    checkerboard: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        // colours only on a terminal: log files and journald get plain text
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stdout()))
        .init();
    match Cli::parse().command {
        Command::Serve(args) => serve_main(args),
        Command::Dataset(args) => write_dataset(&args),
        Command::Experiment(args) => experiment_main(args),
    }
}

#[tokio::main]
async fn serve_main(args: ServeArgs) -> anyhow::Result<()> {
    let site =
        Site::load(&args.site).with_context(|| format!("loading the site file {}", args.site.display()))?;
    let robot = RobotId::new(args.robot.clone()).context("--robot")?;
    let params = PhysicsParams::default();
    let arm = if args.cold_start {
        Arm::new(ArmConfig::default())
    } else {
        Arm::ready(ArmConfig::default(), niryo_one::kinematics::Joints::RESTING)
    };
    let world = World::new(&site, params);
    let mount_seed = (!args.exact_camera).then_some(args.camera_error_seed);
    let camera = CameraTwin::new(true_mount(&site, mount_seed, 0.008, 1f64.to_radians()), 7);
    let twin = Twin::new(TwinState::new(arm, world, site), args.realtime);
    let _clock = twin.spawn().context("starting the twin's clock")?;
    let (tcp, modbus) =
        pillow_sim::start_robot_servers(twin.clone(), args.bind, args.tcp_port, args.modbus_port)
            .await
            .with_context(|| {
                format!(
                    "binding the robot servers on {} ports {} and {}",
                    args.bind, args.tcp_port, args.modbus_port
                )
            })?;
    tracing::info!(%tcp, %modbus, realtime = args.realtime, "robot servers up (TCP 2.x, Modbus)");
    let node = pillow_protocol::node::open(&args.zenoh).await?;
    let site = twin.with(|s| s.site.clone());
    let services = if args.checkerboard {
        TwinServices::with_checkerboard(
            twin.clone(),
            robot.clone(),
            params,
            camera,
            pillow_sim::camera::Checkerboard::centred(&site),
        )
    } else {
        TwinServices::new(twin.clone(), robot.clone(), params, camera)
    };
    tracing::info!(robot = %robot, "serving pillow/{robot}/camera/capture, sim/reset, sim/truth");
    tokio::select! {
        r = serve(node, services, args.stream_hz) => r?,
        _ = tokio::signal::ctrl_c() => tracing::info!("interrupted"),
    }
    twin.shutdown();
    Ok(())
}
