//! The local stack of `demo` and `bench`: the twin (`pillow-sim serve`), the edge controller
//! driving it through its real TCP and Modbus drivers, and the vision host (`calibrate`, then
//! `run`), as separate processes that are Zenoh peers on loopback with free ports. Binaries are
//! taken from one directory (by default the one pillowctl itself runs from, i.e. the same
//! `target/<profile>`); each process's output goes to `<work dir>/<name>.log`; every child is
//! killed when the [`Stack`] is dropped (on Ctrl-C too, since the future holding it is dropped).
//!
//! Touches processes, local ports and files under the work directory. Relative paths
//! (`deploy/`, `models/`) are resolved from the current directory: run from the repository root.

use anyhow::Context;
use pillow_protocol::keys::RobotId;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use tokio::time::Instant;

/// The binaries a stack needs, each with the package that builds it.
pub const BINARIES: [(&str, &str); 3] = [
    ("pillow-sim", "pillow-sim"),
    ("edge-controller", "edge-controller"),
    ("vision-host", "vision-host"),
];

/// What to start.
#[derive(Debug, Clone)]
pub struct StackConfig {
    pub robot: RobotId,
    pub work_dir: PathBuf,
    pub bin_dir: PathBuf,
    /// The detector passed to `vision-host run --model`.
    pub model: PathBuf,
    pub camera_error_seed: u64,
    pub edge_config: PathBuf,
    pub calibrate_timeout: Duration,
    /// Passed to `vision-host run --rerun`.
    pub rerun: String,
}

/// The directory with the stack's binaries: pillowctl's own (`target/<profile>`), or
/// `target/release` under the current directory when `release`.
pub fn bin_dir(release: bool) -> PathBuf {
    if release {
        return PathBuf::from("target/release");
    }
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("target/debug"))
}

/// Checks that the stack can start here: binaries, the edge configuration, the detector.
pub fn preflight(cfg: &StackConfig) -> anyhow::Result<()> {
    let missing: Vec<&str> = BINARIES
        .iter()
        .filter(|(bin, _)| !cfg.bin_dir.join(bin).is_file())
        .map(|(bin, _)| *bin)
        .collect();
    if !missing.is_empty() {
        let release = if cfg.bin_dir.ends_with("release") {
            " --release"
        } else {
            ""
        };
        anyhow::bail!(
            "{} missing from {}: build them with `cargo build{release} -p pillow-sim -p edge-controller -p vision-host`",
            missing.join(", "),
            cfg.bin_dir.display()
        );
    }
    anyhow::ensure!(
        cfg.edge_config.is_file(),
        "the edge configuration {} is missing: run pillowctl from the repository root",
        cfg.edge_config.display()
    );
    anyhow::ensure!(
        cfg.model.is_file(),
        "the detector {} is missing: train one (`make train`), or pass --model PATH (or set PILLOW_MODEL)",
        cfg.model.display()
    );
    Ok(())
}

/// A free TCP port on loopback, outside the ephemeral range ([`pillow_protocol::node::free_loopback_port`]).
pub fn free_port() -> anyhow::Result<u16> {
    pillow_protocol::node::free_loopback_port().context("finding a free port on 127.0.0.1")
}

/// A child process, killed when dropped.
pub struct Proc {
    pub name: String,
    pub log: PathBuf,
    child: Child,
}

impl Proc {
    pub fn spawn(name: &str, program: &Path, args: &[String], log_dir: &Path) -> anyhow::Result<Proc> {
        let log = log_dir.join(format!("{name}.log"));
        let out = std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
        let err = out.try_clone()?;
        tracing::debug!("starting {} {}", program.display(), args.join(" "));
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .with_context(|| format!("starting {}", program.display()))?;
        Ok(Proc {
            name: name.to_owned(),
            log,
            child,
        })
    }

    /// `Some(exit code)` once the process has ended (-1 when killed by a signal).
    pub fn exited(&mut self) -> Option<i32> {
        match self.child.try_wait() {
            Ok(Some(status)) => Some(status.code().unwrap_or(-1)),
            Ok(None) => None,
            Err(_) => Some(-1),
        }
    }

    /// The last lines of its log, for error messages.
    pub fn log_tail(&self, lines: usize) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let all: Vec<&str> = text.lines().collect();
        all[all.len().saturating_sub(lines)..].join("\n")
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            tracing::debug!("stopping {} (pid {})", self.name, self.child.id());
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// The running stack; dropping it stops every process (the vision host first).
pub struct Stack {
    pub robot: RobotId,
    /// The twin's Zenoh endpoint; every other process connects to it.
    pub endpoint: String,
    pub work_dir: PathBuf,
    pub calibration: PathBuf,
    procs: Vec<Proc>,
}

impl Drop for Stack {
    fn drop(&mut self) {
        while let Some(p) = self.procs.pop() {
            drop(p);
        }
    }
}

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| (*s).to_owned()).collect()
}

impl Stack {
    /// Starts the twin, the edge, calibrates, then starts the vision host. `stage` hears what
    /// is being done (for a spinner).
    pub async fn start(cfg: &StackConfig, mut stage: impl FnMut(&str)) -> anyhow::Result<Stack> {
        preflight(cfg)?;
        std::fs::create_dir_all(&cfg.work_dir)
            .with_context(|| format!("creating the work directory {}", cfg.work_dir.display()))?;
        let robot = cfg.robot.as_str();
        let (tcp, modbus) = (free_port()?, free_port()?);
        let (zenoh_sim, zenoh_edge, zenoh_cal, zenoh_host) =
            (free_port()?, free_port()?, free_port()?, free_port()?);
        let endpoint = format!("tcp/127.0.0.1:{zenoh_sim}");
        let calibration = cfg.work_dir.join("calibration.toml");
        let mut stack = Stack {
            robot: cfg.robot.clone(),
            endpoint: endpoint.clone(),
            work_dir: cfg.work_dir.clone(),
            calibration: calibration.clone(),
            procs: Vec::new(),
        };
        let bin = |name: &str| cfg.bin_dir.join(name);

        stage("starting the twin (pillow-sim)");
        let mut sim_args = args(&["serve", "--robot", robot]);
        sim_args.extend([
            "--tcp-port".into(),
            tcp.to_string(),
            "--modbus-port".into(),
            modbus.to_string(),
            "--listen".into(),
            endpoint.clone(),
            "--camera-error-seed".into(),
            cfg.camera_error_seed.to_string(),
        ]);
        stack.procs.push(Proc::spawn(
            "pillow-sim",
            &bin("pillow-sim"),
            &sim_args,
            &cfg.work_dir,
        )?);
        // the robot's servers must accept before the edge connects
        let deadline = Instant::now() + Duration::from_secs(60);
        while std::net::TcpStream::connect(("127.0.0.1", modbus)).is_err() {
            stack.check()?;
            anyhow::ensure!(
                Instant::now() < deadline,
                "the twin did not open its Modbus port {modbus} within 60 s; see {}",
                cfg.work_dir.join("pillow-sim.log").display()
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }

        stage("starting the edge controller");
        let mut edge_args = vec![
            "--edge-config".to_owned(),
            cfg.edge_config.display().to_string(),
            "--robot-id".into(),
            robot.into(),
        ];
        edge_args.extend([
            "--tcp-port".into(),
            tcp.to_string(),
            "--modbus-port".into(),
            modbus.to_string(),
            "--listen".into(),
            format!("tcp/127.0.0.1:{zenoh_edge}"),
            "--connect".into(),
            endpoint.clone(),
        ]);
        stack.procs.push(Proc::spawn(
            "edge-controller",
            &bin("edge-controller"),
            &edge_args,
            &cfg.work_dir,
        )?);

        stage("calibrating the camera (vision-host calibrate)");
        let _ = std::fs::remove_file(&calibration);
        let mut cal_args = args(&["calibrate", "--robot", robot, "--connect"]);
        cal_args.extend([
            endpoint.clone(),
            "--out".into(),
            calibration.display().to_string(),
            "--wait-s".into(),
            "60".into(),
            "--listen".into(),
            format!("tcp/127.0.0.1:{zenoh_cal}"),
        ]);
        let mut cal = Proc::spawn(
            "vision-host-calibrate",
            &bin("vision-host"),
            &cal_args,
            &cfg.work_dir,
        )?;
        let deadline = Instant::now() + cfg.calibrate_timeout;
        loop {
            if let Some(code) = cal.exited() {
                anyhow::ensure!(
                    code == 0 && calibration.is_file(),
                    "`vision-host calibrate` failed (exit {code}); the end of {}:\n{}",
                    cal.log.display(),
                    cal.log_tail(15)
                );
                break;
            }
            stack.check()?;
            anyhow::ensure!(
                Instant::now() < deadline,
                "`vision-host calibrate` did not finish within {} s; see {}",
                cfg.calibrate_timeout.as_secs(),
                cal.log.display()
            );
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        drop(cal);

        stage("starting the vision host (vision-host run)");
        let mut run_args = args(&["run", "--robot", robot, "--connect"]);
        run_args.extend([
            endpoint.clone(),
            "--calibration".into(),
            calibration.display().to_string(),
            "--model".into(),
            cfg.model.display().to_string(),
            "--listen".into(),
            format!("tcp/127.0.0.1:{zenoh_host}"),
            "--rerun".into(),
            cfg.rerun.clone(),
        ]);
        stack.procs.push(Proc::spawn(
            "vision-host",
            &bin("vision-host"),
            &run_args,
            &cfg.work_dir,
        )?);
        Ok(stack)
    }

    /// Err naming the first process that has exited, with the end of its log.
    pub fn check(&mut self) -> anyhow::Result<()> {
        for p in &mut self.procs {
            if let Some(code) = p.exited() {
                anyhow::bail!(
                    "{} exited (code {code}); the end of {}:\n{}",
                    p.name,
                    p.log.display(),
                    p.log_tail(15)
                );
            }
        }
        Ok(())
    }

    /// (name, pid, log) of each process.
    pub fn processes(&self) -> Vec<(String, u32, PathBuf)> {
        self.procs
            .iter()
            .map(|p| (p.name.clone(), p.pid(), p.log.clone()))
            .collect()
    }
}
