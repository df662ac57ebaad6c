//! Helpers for the system tests: locate (or build) the workspace's binaries, start them as
//! separate processes on loopback ports, and stop them when dropped.
//!
//! `CARGO_BIN_EXE_*` only covers a package's own binaries, so the binaries are looked up in the
//! target directory this test runs from, after `cargo build -p <package> --bin <bin>` (which
//! does nothing when they are up to date).

#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;

/// The workspace root (this crate lives in `<root>/tests`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// `target/<profile>` of the running test executable (`target/<profile>/deps/<test>`).
fn profile_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent()?.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| workspace_root().join("target/debug"))
}

static BUILD: Mutex<()> = Mutex::new(());

/// The path of `bin` from `package`, built first (cargo does nothing when it is up to date, and
/// a stale binary from an older checkout would test old code against new).
pub fn bin(package: &str, bin: &str) -> anyhow::Result<PathBuf> {
    let dir = profile_dir();
    let path = dir.join(bin);
    let _one_build_at_a_time = BUILD.lock().unwrap_or_else(|p| p.into_inner());
    let mut cargo = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
    cargo.args(["build", "--quiet", "-p", package, "--bin", bin]);
    if dir.file_name().is_some_and(|n| n == "release") {
        cargo.arg("--release");
    }
    let status = cargo
        .current_dir(workspace_root())
        .status()
        .with_context(|| format!("running cargo build -p {package}"))?;
    anyhow::ensure!(status.success(), "cargo build -p {package} --bin {bin} failed");
    anyhow::ensure!(path.is_file(), "{} is missing after the build", path.display());
    Ok(path)
}

pub fn free_port() -> u16 {
    pillow_protocol::node::free_loopback_port().unwrap_or(0)
}

/// A child process killed when dropped; its output goes to `<log dir>/<name>.log`.
pub struct Proc {
    pub name: String,
    child: Child,
    pub log: PathBuf,
}

impl Proc {
    pub fn spawn(name: &str, program: &Path, args: &[String], log_dir: &Path) -> anyhow::Result<Proc> {
        std::fs::create_dir_all(log_dir)?;
        let log = log_dir.join(format!("{name}.log"));
        let out = std::fs::File::create(&log)?;
        let child = Command::new(program)
            .args(args)
            .current_dir(workspace_root())
            .stdin(Stdio::null())
            .stdout(out.try_clone()?)
            .stderr(out)
            .spawn()
            .with_context(|| format!("starting {}", program.display()))?;
        Ok(Proc {
            name: name.to_owned(),
            child,
            log,
        })
    }

    /// Still running?
    pub fn alive(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The twin and the edge controller for one robot, as separate processes: the twin listens on
/// `zenoh_endpoint`, the edge connects to it and drives the twin's TCP and Modbus servers.
pub struct Stack {
    pub robot: String,
    pub zenoh_endpoint: String,
    pub dir: PathBuf,
    pub procs: Vec<Proc>,
}

impl Stack {
    pub fn start(robot: &str, camera_error_seed: u64, dir: &Path) -> anyhow::Result<Stack> {
        Stack::start_with(robot, camera_error_seed, &[], dir)
    }

    /// [`Stack::start`] with extra `pillow-sim serve` flags (e.g. `--checkerboard`).
    pub fn start_with(
        robot: &str,
        camera_error_seed: u64,
        extra_sim_args: &[&str],
        dir: &Path,
    ) -> anyhow::Result<Stack> {
        let (tcp, modbus, zport) = (free_port(), free_port(), free_port());
        let endpoint = format!("tcp/127.0.0.1:{zport}");
        let sim = bin("pillow-sim", "pillow-sim")?;
        let edge = bin("edge-controller", "edge-controller")?;
        let s = |v: &str| v.to_owned();
        let mut sim_args = extra_sim_args.iter().map(|a| s(a)).collect::<Vec<_>>();
        let mut procs = vec![Proc::spawn(
            "pillow-sim",
            &sim,
            &[
                s("serve"),
                s("--robot"),
                s(robot),
                s("--tcp-port"),
                tcp.to_string(),
                s("--modbus-port"),
                modbus.to_string(),
                s("--camera-error-seed"),
                camera_error_seed.to_string(),
                s("--listen"),
                endpoint.clone(),
            ]
            .into_iter()
            .chain(sim_args.drain(..))
            .collect::<Vec<_>>(),
            dir,
        )?];
        // the robot's servers must be up before the edge connects
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        while std::net::TcpStream::connect(("127.0.0.1", modbus)).is_err() {
            anyhow::ensure!(
                std::time::Instant::now() < deadline,
                "the twin did not open its Modbus port: {}",
                procs[0].log_text()
            );
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        procs.push(Proc::spawn(
            "edge-controller",
            &edge,
            &[
                s("--edge-config"),
                s("deploy/edge.toml"),
                s("--robot-id"),
                s(robot),
                s("--tcp-port"),
                tcp.to_string(),
                s("--modbus-port"),
                modbus.to_string(),
                s("--listen"),
                format!("tcp/127.0.0.1:{}", free_port()),
                s("--connect"),
                endpoint.clone(),
            ],
            dir,
        )?);
        Ok(Stack {
            robot: robot.to_owned(),
            zenoh_endpoint: endpoint,
            dir: dir.to_path_buf(),
            procs,
        })
    }

    /// Every process's log, for failure messages.
    pub fn logs(&self) -> String {
        self.procs
            .iter()
            .map(|p| format!("--- {} ---\n{}", p.name, p.log_text()))
            .collect::<Vec<_>>()
            .join("\n")
    }
}
