//! The deadman, measured as the issue asks: a twin on the real-time clock and the edge node in
//! this process, the owning host's heartbeats from a separate *process* (this binary run with
//! `--host-child`), which is frozen with SIGSTOP in the middle of a long move.
//!
//! Per trial: the arm swings joint 1 (a point move from y = -0.28 to y = +0.28 m at 30 %);
//! while it cruises, the heartbeat process is frozen. Measured from the last heartbeat the
//! child sent (it prints each one's wall-clock time after sending it, so a heartbeat that was
//! sent but not printed makes the figure larger, never smaller):
//! - *braking*: when the twin's arm starts to decelerate (the stop reached the robot), seen in
//!   the twin's joint 1 at its own 120 Hz steps;
//! - *aborted*: when the host sees the command's Aborted status;
//! - *shortfall*: how far joint 1 ends from the target when the arm is at rest.
//!
//! Then the child is resumed, the robot claimed again (the edge holds after a deadman stop),
//! and the arm returned for the next trial.
//!
//! ```text
//! cargo run -p edge-controller --release --example deadman_bench -- [TRIALS] [WATCHDOG_MS]
//! ```

mod common;

use common::{BenchResult, Host, free_port, settings, summary};
use edge_controller::driver::NiryoOneDriver;
use edge_controller::owner::Ownership;
use pillow_protocol::edge_to_host::CommandState;
use pillow_protocol::geometry::PointInRobot3;
use pillow_protocol::host_to_edge::{Action, Heartbeat, PointMove};
use pillow_protocol::keys::{HostId, RobotId};
use pillow_protocol::node::ZenohArgs;
use std::io::{BufRead, BufReader};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const SPEED_PERCENT: u8 = 30;
const HEARTBEAT_PERIOD: Duration = Duration::from_millis(50);

fn point(y_m: f64) -> Action {
    Action::PointMove(PointMove {
        marker_in_robot: PointInRobot3 {
            x_m: 0.25,
            y_m,
            z_m: 0.15,
        },
        speed_percent: SPEED_PERCENT,
    })
}

fn unix_now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The child: declare the host token, then send heartbeats forever, printing each one's time.
async fn host_child(endpoint: &str, robot: &str, host: &str) -> BenchResult<()> {
    let robot = RobotId::new(robot)?;
    let id = HostId::new(host)?;
    let node =
        pillow_protocol::node::open(&ZenohArgs::loopback_peer(vec![], vec![endpoint.to_owned()])).await?;
    let _token = node
        .liveliness_token(&Ownership::named_token_key(&robot, &id))
        .await?;
    let publisher = node
        .publisher::<Heartbeat>(&robot.edge_heartbeat(), false)
        .await?;
    println!("ready");
    for sequence in 0.. {
        publisher
            .put(&Heartbeat {
                sender: id.clone(),
                sequence,
            })
            .await?;
        println!("hb {sequence} {:.6}", unix_now_s());
        tokio::time::sleep(HEARTBEAT_PERIOD).await;
    }
    Ok(())
}

fn signal(pid: u32, sig: &str) -> BenchResult<()> {
    let status = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("kill {sig} {pid} failed").into())
    }
}

async fn claim(host: &mut Host) -> BenchResult<()> {
    let seq = host.send(Action::Claim).await?;
    match host.outcome(seq, Duration::from_secs(10)).await? {
        CommandState::Done => Ok(()),
        other => Err(format!("claim: {other:?}").into()),
    }
}

/// The heartbeat process, killed whatever happens (a frozen child must not outlive the bench).
struct ChildGuard(std::process::Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

struct Trial {
    braking_ms: f64,
    aborted_ms: f64,
    shortfall_rad: f64,
}

#[tokio::main]
async fn main() -> BenchResult<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--host-child") {
        let (endpoint, robot, host) = (
            args.get(2).ok_or("endpoint")?,
            args.get(3).ok_or("robot")?,
            args.get(4).ok_or("host")?,
        );
        return host_child(endpoint, robot, host).await;
    }
    let trials: usize = args.get(1).map_or(Ok(20), |s| s.parse())?;
    let watchdog_ms: u64 = args.get(2).map_or(Ok(500), |s| s.parse())?;

    let robot = common::robot(true, edge_controller::macros::PARK, &[])?;
    let id = RobotId::new("bench-deadman")?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let driver = Arc::new(NiryoOneDriver::connect(&robot.driver_config()).await?);
    let edge = edge_controller::node::start(
        settings(&id, watchdog_ms, 0.02),
        driver,
        &ZenohArgs::loopback_peer(vec![endpoint.clone()], vec![]),
    )
    .await?;

    // the heartbeat process
    let host_id = "frozen-host";
    let mut child = ChildGuard(
        std::process::Command::new(std::env::current_exe()?)
            .args(["--host-child", &endpoint, id.as_str(), host_id])
            .stdout(std::process::Stdio::piped())
            .spawn()?,
    );
    let pid = child.0.id();
    let last_beat = Arc::new(Mutex::new(0.0f64));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    {
        let stdout = child.0.stdout.take().ok_or("no child stdout")?;
        let last_beat = Arc::clone(&last_beat);
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if line == "ready" {
                    let _ = ready_tx.send(());
                } else if let Some(t) = line.rsplit(' ').next().and_then(|t| t.parse::<f64>().ok()) {
                    *last_beat.lock().unwrap_or_else(|p| p.into_inner()) = t;
                }
            }
        });
    }
    ready_rx.recv_timeout(Duration::from_secs(30))?;
    tokio::time::sleep(Duration::from_millis(500)).await;

    // commands are sent in the child's name (the edge authenticates nobody; it checks ownership)
    let mut host = Host::join(&endpoint, &id, host_id).await?;
    claim(&mut host).await?;

    println!(
        "deadman_bench: {trials} trials, watchdog {watchdog_ms} ms, heartbeats every {} ms from process {pid}, joint-1 swing at {SPEED_PERCENT} %",
        HEARTBEAT_PERIOD.as_millis()
    );
    let mut results = Vec::new();
    for trial in 0..trials {
        // to the start of the swing
        let seq = host.send(point(-0.28)).await?;
        let state = host.outcome(seq, Duration::from_secs(30)).await?;
        if state != CommandState::Done {
            return Err(format!("trial {trial}: the return move ended {state:?}").into());
        }
        let target_q1 = 0.28f64.atan2(0.25);
        let seq = host.send(point(0.28)).await?;
        host.wait(seq, Duration::from_secs(10), |s| {
            matches!(s, CommandState::Progress { .. })
        })
        .await?;
        // cruising: joint 1 past -0.35 rad; then a varying extra delay (heartbeat phase)
        let t0 = Instant::now();
        while robot.twin.with(|s| s.arm.joints().0[0]) < -0.35 {
            if t0.elapsed() > Duration::from_secs(10) {
                return Err("the arm did not start".into());
            }
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        tokio::time::sleep(Duration::from_millis(7 * (trial as u64 % 8))).await;
        signal(pid, "-STOP")?;
        // sample the twin on a thread (speeds per simulated step, wall time of each sample)
        // while the status is awaited here, so its arrival time is when it came
        let sampler = {
            let twin = Arc::clone(&robot.twin);
            std::thread::spawn(move || {
                let mut samples: Vec<(f64, f64, f64)> = Vec::new(); // (unix s, sim s, q1)
                let mut still = 0;
                let started = Instant::now();
                while still < 40 && started.elapsed() < Duration::from_secs(10) {
                    let (sim_s, q1) = twin.with(|s| (s.sim_time_s, s.arm.joints().0[0]));
                    if samples.last().is_some_and(|l| (l.2 - q1).abs() < 1e-9) {
                        still += 1;
                    } else {
                        still = 0;
                    }
                    samples.push((unix_now_s(), sim_s, q1));
                    std::thread::sleep(Duration::from_millis(2));
                }
                samples
            })
        };
        let (aborted, _) = host
            .wait(seq, Duration::from_secs(10), |s| {
                !matches!(s, CommandState::Accepted | CommandState::Progress { .. })
            })
            .await?;
        let aborted_unix = unix_now_s();
        let samples = sampler.join().map_err(|_| "the sampler panicked")?;
        let last = *last_beat.lock().unwrap_or_else(|p| p.into_inner());
        if !matches!(&aborted, CommandState::Aborted(s) if s.contains("deadman")) {
            return Err(format!("trial {trial}: the move ended {aborted:?}").into());
        }
        let mut speeds = Vec::new();
        let mut previous: Option<(f64, f64)> = None;
        for (wall, sim, q) in &samples {
            if let Some((ps, pq)) = previous {
                if sim - ps > 1e-9 {
                    speeds.push((*wall, (q - pq) / (sim - ps)));
                    previous = Some((*sim, *q));
                }
            } else {
                previous = Some((*sim, *q));
            }
        }
        let cruise = speeds.iter().take(3).map(|s| s.1).fold(0.0, f64::max);
        let braking = speeds
            .iter()
            .find(|s| s.1 < 0.995 * cruise)
            .map(|s| s.0)
            .ok_or("no braking seen")?;
        let end_q1 = samples.last().map_or(f64::NAN, |s| s.2);
        let t = Trial {
            braking_ms: (braking - last) * 1e3,
            aborted_ms: (aborted_unix - last) * 1e3,
            shortfall_rad: target_q1 - end_q1,
        };
        println!(
            "  trial {trial:2}: braking {:6.1} ms, aborted status {:6.1} ms after the last heartbeat; stopped {:.3} rad short (cruise {cruise:.3} rad/s)",
            t.braking_ms, t.aborted_ms, t.shortfall_rad
        );
        results.push(t);
        signal(pid, "-CONT")?;
        tokio::time::sleep(Duration::from_millis(300)).await;
        claim(&mut host).await?;
    }
    let stats = |name: &str, v: Vec<f64>, unit: &str| {
        let (min, median, p90, max) = summary(&v);
        let digits = if unit == "rad" { 3 } else { 1 };
        println!(
            "  {name}: min {min:.digits$}, median {median:.digits$}, p90 {p90:.digits$}, max {max:.digits$} {unit}"
        );
    };
    println!("over {} trials:", results.len());
    stats(
        "braking began after the last heartbeat",
        results.iter().map(|t| t.braking_ms).collect(),
        "ms",
    );
    stats(
        "Aborted status seen after the last heartbeat",
        results.iter().map(|t| t.aborted_ms).collect(),
        "ms",
    );
    stats(
        "stopped short of the target",
        results.iter().map(|t| t.shortfall_rad).collect(),
        "rad",
    );
    let limit = watchdog_ms as f64 + 100.0;
    let within = results.iter().filter(|t| t.braking_ms <= limit).count();
    let short = results.iter().filter(|t| t.shortfall_rad >= 0.3).count();
    println!(
        "  braking within watchdog + 100 ms ({limit:.0} ms): {within}/{}; at least 0.3 rad short: {short}/{}",
        results.len(),
        results.len()
    );
    println!(
        "  the edge's own record (last heartbeat received → register 110 written): {:?} ms",
        edge.metrics()
            .deadman_silences()
            .iter()
            .map(|d| (d.as_secs_f64() * 1e4).round() / 10.0)
            .collect::<Vec<_>>()
    );
    drop(child);
    edge.shutdown().await;
    Ok(())
}
