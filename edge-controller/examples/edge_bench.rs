//! Edge measurements against the twin (fast clock):
//!
//! 1. command arrival → first robot request, in-process (the node's own timing, see
//!    `Metrics::first_write_latencies`), for point moves and Pillow Moves, with the Modbus
//!    round trip measured beside it;
//! 2. with the release binary given as the first argument: its resident memory idle and
//!    during macros, and its idle CPU, from `/proc/<pid>/`.
//!
//! ```text
//! cargo build -p edge-controller --profile edge-release --bin edge-controller
//! cargo run -p edge-controller --release --example edge_bench -- target/edge-release/edge-controller
//! ```

mod common;

use common::{BenchResult, Host, free_port, settings, summary};
use edge_controller::driver::NiryoOneDriver;
use edge_controller::driver::modbus::{CommandTiming, ModbusLink, NiryoModbus};
use edge_controller::macros::PARK;
use edge_controller::owner::Ownership;
use pillow_protocol::edge_to_host::CommandState;
use pillow_protocol::geometry::{BedPose, PillowSize, PointInRobot3};
use pillow_protocol::host_to_edge::{Action, Heartbeat, PillowMove, PillowRef, PointMove};
use pillow_protocol::keys::{HostId, RobotId, Role};
use pillow_protocol::node::{Node, ZenohArgs};
use std::sync::Arc;
use std::time::{Duration, Instant};

const POINT_MOVES: usize = 200;
const PILLOW_MOVES: usize = 20;
/// The owner's heartbeat rate of the architecture (~10 Hz).
const HEARTBEAT_PERIOD: Duration = Duration::from_millis(100);

fn point(x_m: f64, y_m: f64) -> Action {
    Action::PointMove(PointMove {
        marker_in_robot: PointInRobot3 { x_m, y_m, z_m: 0.10 },
        speed_percent: 50,
    })
}

fn pillow_move(from: BedPose, to: BedPose) -> Action {
    Action::PillowMove(PillowMove {
        pillow: PillowRef {
            id: 0,
            pose: from,
            size: PillowSize {
                length_m: 0.20,
                width_m: 0.13,
                height_m: 0.065,
            },
        },
        target: to,
        grasp_offset_m: [0.0, 0.0],
        via: None,
        speed_percent: 50,
    })
}

fn heartbeats(node: &Node, robot: &RobotId, id: &HostId) -> tokio::task::JoinHandle<()> {
    let (node, key, id) = (node.clone(), robot.edge_heartbeat(), id.clone());
    tokio::spawn(async move {
        let Ok(publisher) = node.publisher::<Heartbeat>(&key, false).await else {
            return;
        };
        for sequence in 0.. {
            let _ = publisher
                .put(&Heartbeat {
                    sender: id.clone(),
                    sequence,
                })
                .await;
            tokio::time::sleep(HEARTBEAT_PERIOD).await;
        }
    })
}

async fn claim(host: &mut Host) -> BenchResult<()> {
    let seq = host.send(Action::Claim).await?;
    match host.outcome(seq, Duration::from_secs(10)).await? {
        CommandState::Done => Ok(()),
        other => Err(format!("claim: {other:?}").into()),
    }
}

fn us(d: &[Duration]) -> Vec<f64> {
    d.iter().map(|d| d.as_secs_f64() * 1e6).collect()
}

fn print_us(name: &str, values: &[f64]) {
    let (min, median, p90, max) = summary(values);
    println!(
        "  {name}: n = {}, min {min:.0} µs, median {median:.0} µs, p90 {p90:.0} µs, max {max:.0} µs",
        values.len()
    );
}

async fn latency() -> BenchResult<()> {
    println!("1. command arrival → first robot request (in-process edge, twin on the fast clock)");
    let start = BedPose::new(0.30, -0.05, 0.0);
    let robot = common::robot(false, PARK, &[start])?;
    let id = RobotId::new("bench-latency")?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let driver = Arc::new(NiryoOneDriver::connect(&robot.driver_config()).await?);
    let edge = edge_controller::node::start(
        settings(&id, 1000, 0.01),
        driver,
        &ZenohArgs::loopback_peer(vec![endpoint.clone()], vec![]),
    )
    .await?;
    let mut host = Host::join(&endpoint, &id, "bench-host").await?;
    let _token = host
        .node
        .liveliness_token(&Ownership::named_token_key(&id, &host.id))
        .await?;
    claim(&mut host).await?;
    let beats = heartbeats(&host.node, &id, &host.id);
    tokio::time::sleep(Duration::from_millis(200)).await;
    for k in 0..POINT_MOVES {
        let action = if k % 2 == 0 {
            point(0.30, 0.10)
        } else {
            point(0.25, -0.10)
        };
        let seq = host.send(action).await?;
        let state = host.outcome(seq, Duration::from_secs(30)).await?;
        if state != CommandState::Done {
            return Err(format!("point move {k}: {state:?}").into());
        }
    }
    let targets = [BedPose::new(0.28, 0.08, -0.3), start];
    for k in 0..PILLOW_MOVES {
        let truth = robot.twin.with(|s| s.world.truth()).first().map(|p| p.pose);
        let from = truth.ok_or("no pillow")?;
        let seq = host.send(pillow_move(from, targets[k % 2])).await?;
        let state = host.outcome(seq, Duration::from_secs(60)).await?;
        if state != CommandState::Done {
            return Err(format!("pillow move {k}: {state:?}").into());
        }
    }
    let latencies = edge.metrics().first_write_latencies();
    let (points, moves) = latencies.split_at(POINT_MOVES.min(latencies.len()));
    print_us(
        "point moves (first request: write of joint-target register 0)",
        &us(points),
    );
    print_us(
        "Pillow Moves (first request: the read of 150/151 before the gripper write)",
        &us(moves),
    );
    // One Modbus round trip, for what separates a first request from the write after it.
    let mut link = NiryoModbus::new(
        ModbusLink::new(robot.modbus, Default::default(), Default::default()),
        CommandTiming::default(),
    );
    let mut trips = Vec::new();
    for _ in 0..200 {
        let t = Instant::now();
        link.command_state().await?;
        trips.push(t.elapsed().as_secs_f64() * 1e6);
    }
    print_us("one Modbus round trip (read 150-151) on loopback", &trips);
    beats.abort();
    edge.shutdown().await;
    Ok(())
}

/// utime + stime of `pid`, seconds.
fn cpu_s(pid: u32, ticks_per_s: f64) -> BenchResult<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    // fields after the command name (which is in parentheses and may hold spaces)
    let after = stat.rsplit_once(')').map(|(_, a)| a).ok_or("bad /proc stat")?;
    let fields: Vec<&str> = after.split_whitespace().collect();
    let utime: f64 = fields.get(11).ok_or("no utime")?.parse()?;
    let stime: f64 = fields.get(12).ok_or("no stime")?.parse()?;
    Ok((utime + stime) / ticks_per_s)
}

/// CPU per thread since launch (where an idle edge spends its time).
fn print_threads(pid: u32, ticks_per_s: f64, since_launch_s: f64) {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else {
        return;
    };
    let mut by_name: std::collections::BTreeMap<String, (usize, f64)> = Default::default();
    for task in tasks.flatten() {
        let path = task.path();
        let name = std::fs::read_to_string(path.join("comm"))
            .unwrap_or_default()
            .trim()
            .to_owned();
        let Ok(stat) = std::fs::read_to_string(path.join("stat")) else {
            continue;
        };
        let Some((_, after)) = stat.rsplit_once(')') else {
            continue;
        };
        let fields: Vec<&str> = after.split_whitespace().collect();
        let cpu = fields.get(11).and_then(|u| u.parse::<f64>().ok()).unwrap_or(0.0)
            + fields.get(12).and_then(|s| s.parse::<f64>().ok()).unwrap_or(0.0);
        let e = by_name.entry(name).or_default();
        e.0 += 1;
        e.1 += cpu / ticks_per_s;
    }
    let total: usize = by_name.values().map(|v| v.0).sum();
    println!("  {total} threads; CPU since launch ({since_launch_s:.0} s) by thread name:");
    for (name, (n, cpu)) in by_name {
        println!("    {name:>16} ×{n}: {:.3} s", cpu);
    }
}

/// A `/proc/<pid>/status` field in kB.
fn status_kb(pid: u32, field: &str) -> BenchResult<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))?;
    let line = status
        .lines()
        .find(|l| l.starts_with(field))
        .ok_or_else(|| format!("no {field}"))?;
    Ok(line.split_whitespace().nth(1).ok_or("no value")?.parse()?)
}

async fn footprint(binary: &str) -> BenchResult<()> {
    println!("2. the release binary {binary}: memory and CPU (twin on the fast clock, in this process)");
    let start = BedPose::new(0.30, -0.05, 0.0);
    let robot = common::robot(false, PARK, &[start])?;
    let id = RobotId::new("bench-footprint")?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let site = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/site.toml");
    let mut child = std::process::Command::new(binary)
        .args([
            "--site",
            site,
            "--robot-id",
            id.as_str(),
            "--robot-host",
            "127.0.0.1",
        ])
        .args(["--tcp-port", &robot.tcp.port().to_string()])
        .args(["--modbus-port", &robot.modbus.port().to_string()])
        .args(["--listen", &endpoint, "--watchdog-timeout-ms", "1000"])
        .env("RUST_LOG", "warn")
        .stdout(std::process::Stdio::null())
        .spawn()?;
    let pid = child.id();
    let mut host = Host::join(&endpoint, &id, "bench-host").await?;
    let started = Instant::now();
    loop {
        let alive = host
            .node
            .alive_now(&id.alive(Role::Edge), Duration::from_millis(500))
            .await?;
        if !alive.is_empty() {
            break;
        }
        if started.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            return Err("the edge binary did not announce itself within 60 s".into());
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    println!(
        "  announced {:.1} s after launch",
        started.elapsed().as_secs_f64()
    );
    let _token = host
        .node
        .liveliness_token(&Ownership::named_token_key(&id, &host.id))
        .await?;
    claim(&mut host).await?;
    let beats = heartbeats(&host.node, &id, &host.id);
    tokio::time::sleep(Duration::from_secs(5)).await;
    let ticks: f64 = std::process::Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(100.0);
    let idle_rss_kb = status_kb(pid, "VmRSS:")?;
    let window = Duration::from_secs(60);
    let (c0, t0) = (cpu_s(pid, ticks)?, Instant::now());
    tokio::time::sleep(window).await;
    let (c1, t1) = (cpu_s(pid, ticks)?, Instant::now());
    let idle_cpu = (c1 - c0) / t1.duration_since(t0).as_secs_f64();
    print_threads(pid, ticks, t1.duration_since(started).as_secs_f64());
    println!(
        "  idle (a host connected, heartbeats at 10 Hz, joint state at 10 Hz): RSS {:.1} MB, CPU {:.2} % of a core over {} s",
        idle_rss_kb as f64 / 1024.0,
        idle_cpu * 100.0,
        window.as_secs()
    );
    // macros, sampling RSS meanwhile
    let sampling = Arc::new(std::sync::atomic::AtomicBool::new(true));
    let peak = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let sampler = {
        let (sampling, peak) = (Arc::clone(&sampling), Arc::clone(&peak));
        std::thread::spawn(move || {
            while sampling.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok(kb) = status_kb(pid, "VmRSS:") {
                    peak.fetch_max(kb, std::sync::atomic::Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let targets = [BedPose::new(0.28, 0.08, -0.3), start];
    let (m0, mt0) = (cpu_s(pid, ticks)?, Instant::now());
    for k in 0..6 {
        let from = robot
            .twin
            .with(|s| s.world.truth())
            .first()
            .map(|p| p.pose)
            .ok_or("no pillow")?;
        let seq = host.send(pillow_move(from, targets[k % 2])).await?;
        let state = host.outcome(seq, Duration::from_secs(60)).await?;
        if state != CommandState::Done {
            return Err(format!("pillow move {k}: {state:?}").into());
        }
    }
    let (m1, mt1) = (cpu_s(pid, ticks)?, Instant::now());
    sampling.store(false, std::sync::atomic::Ordering::Relaxed);
    let _ = sampler.join();
    let hwm_kb = status_kb(pid, "VmHWM:")?;
    println!(
        "  during 6 Pillow Moves ({:.1} s): RSS peak {:.1} MB (sampled every 10 ms), VmHWM {:.1} MB, CPU {:.1} % of a core",
        mt1.duration_since(mt0).as_secs_f64(),
        peak.load(std::sync::atomic::Ordering::Relaxed) as f64 / 1024.0,
        hwm_kb as f64 / 1024.0,
        (m1 - m0) / mt1.duration_since(mt0).as_secs_f64() * 100.0
    );
    beats.abort();
    let _ = std::process::Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status();
    let _ = child.wait();
    Ok(())
}

#[tokio::main]
async fn main() -> BenchResult<()> {
    latency().await?;
    if let Some(binary) = std::env::args().nth(1) {
        let size = std::fs::metadata(&binary)?.len();
        println!("  binary size: {:.1} MB", size as f64 / 1e6);
        footprint(&binary).await?;
    } else {
        println!("2. skipped: give the release binary's path to measure memory and CPU");
    }
    Ok(())
}
