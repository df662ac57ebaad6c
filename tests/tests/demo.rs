//! `pillowctl` against the real binaries, each its own process on loopback: `bench` starts the
//! whole stack (twin, edge controller, vision host: calibrate, then run), every run ends and the
//! JSON report parses; `demo --serve` keeps a stack up for the operator commands, where a goal
//! outside R_P is rejected with a reason naming R_P, a robot that is not alive is refused before
//! submitting, a second vision host for an owned robot refuses to start, a task runs to its end
//! without anyone querying the twin's `sim/*` keys, a robot
//! that fails every command (learning mode switched on at it) has each failure reported and
//! retried within the task's bounds, and Ctrl-C takes every child process down.
//!
//! The vision host needs a detector: `models/pillow-yolov4-tiny.onnx`, or the file named by
//! `PILLOW_MODEL`. Without one these tests say so and pass without running.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};
use system_tests::{bin, workspace_root};

/// One local stack at a time: each is four processes on a 2-core machine.
static ONE_STACK: Mutex<()> = Mutex::new(());

fn model() -> Option<PathBuf> {
    let path = std::env::var_os("PILLOW_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("models/pillow-yolov4-tiny.onnx"));
    if path.is_file() {
        Some(path)
    } else {
        eprintln!(
            "SKIPPED: no detector at {} (train one, or set PILLOW_MODEL)",
            path.display()
        );
        None
    }
}

/// Builds (when missing) the stack's binaries next to pillowctl and returns pillowctl.
fn pillowctl() -> PathBuf {
    for (package, name) in [
        ("pillow-sim", "pillow-sim"),
        ("edge-controller", "edge-controller"),
        ("vision-host", "vision-host"),
    ] {
        bin(package, name).unwrap();
    }
    bin("pillowctl", "pillowctl").unwrap()
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pillow-systest-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every `*.log` under `dir`, for failure messages.
fn logs(dir: &Path) -> String {
    let mut out = String::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            let path = e.path();
            if path.extension().is_some_and(|x| x == "log") {
                let text = std::fs::read_to_string(&path).unwrap_or_default();
                let tail: Vec<&str> = text.lines().rev().take(30).collect();
                out.push_str(&format!("--- {} (end) ---\n", path.display()));
                for line in tail.iter().rev() {
                    out.push_str(line);
                    out.push('\n');
                }
            }
        }
    }
    out
}

#[test]
fn bench_runs_every_run_to_its_end_and_writes_json() {
    let Some(model) = model() else { return };
    let _one = ONE_STACK.lock().unwrap_or_else(|p| p.into_inner());
    let exe = pillowctl();
    let dir = fresh_dir("bench");
    let json_path = dir.join("bench.json");
    let started = Instant::now();
    let out = Command::new(&exe)
        .args(["bench", "--runs", "2", "--seed", "3", "--run-timeout-s", "300"])
        .arg("--json")
        .arg(&json_path)
        .arg("--work-dir")
        .arg(&dir)
        .arg("--model")
        .arg(&model)
        .current_dir(workspace_root())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}\n{}", logs(&dir));
    eprintln!(
        "bench --runs 2 in {:.1} s:\n{text}",
        started.elapsed().as_secs_f64()
    );
    assert!(text.contains("Table 3") && text.contains("s_mean"), "{text}");

    let report = json::parse(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    assert_eq!(
        report.get("schema").and_then(json::Value::as_str),
        Some("pillowctl-bench/1")
    );
    let runs = report.get("runs").and_then(json::Value::as_array).unwrap();
    assert_eq!(runs.len(), 2);
    for (i, run) in runs.iter().enumerate() {
        let field = |k: &str| run.get(k).unwrap_or_else(|| panic!("run {i} has no {k}"));
        assert_eq!(
            field("ended").as_bool(),
            Some(true),
            "run {i} did not end: {text}"
        );
        assert_eq!(field("seed").as_f64(), Some(3.0 + i as f64));
        assert_eq!(field("starts").as_array().map(Vec::len), Some(2));
        assert_eq!(field("goals").as_array().map(Vec::len), Some(2));
        assert_eq!(field("scores").as_array().map(Vec::len), Some(2));
        assert!(field("succeeded").as_bool().is_some());
        assert!(field("actions").as_f64().is_some());
    }
    let summary = report.get("summary").unwrap();
    let num = |k: &str| summary.get(k).and_then(json::Value::as_f64).unwrap();
    assert_eq!(num("runs"), 2.0);
    assert_eq!(num("runs_ended"), 2.0);
    assert_eq!(num("pillows"), 4.0);
    let table = summary.get("table3_percent").unwrap();
    let total: f64 = [
        "orientation_correct_position_correct",
        "orientation_correct_position_incorrect",
        "orientation_incorrect_position_correct",
        "orientation_incorrect_position_incorrect",
    ]
    .iter()
    .map(|k| table.get(k).and_then(json::Value::as_f64).unwrap())
    .sum();
    assert!((total - 100.0).abs() < 1e-6, "Table 3 sums to {total}%");
    let min = num("s_mean_min");
    assert!((1.0..=2.0).contains(&min), "s_mean_min {min}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A child interrupted (SIGINT, as Ctrl-C) when dropped, killed if it does not exit.
struct Interruptible {
    child: Child,
}

impl Interruptible {
    fn interrupt(&mut self) -> Option<i32> {
        if let Ok(Some(status)) = self.child.try_wait() {
            return status.code();
        }
        let _ = Command::new("kill")
            .args(["-INT", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(20);
        while Instant::now() < deadline {
            if let Ok(Some(status)) = self.child.try_wait() {
                return status.code();
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        None
    }
}

impl Drop for Interruptible {
    fn drop(&mut self) {
        self.interrupt();
    }
}

fn pids_in(text: &str) -> Vec<u32> {
    text.lines()
        .filter_map(|l| {
            let rest = l.split("(pid ").nth(1)?;
            rest.split(')').next()?.parse().ok()
        })
        .collect()
}

#[test]
fn a_goal_outside_rp_is_rejected_with_the_reason() {
    let Some(model) = model() else { return };
    let _one = ONE_STACK.lock().unwrap_or_else(|p| p.into_inner());
    let exe = pillowctl();
    let dir = fresh_dir("serve");
    let log = dir.join("pillowctl-demo.log");
    let out = std::fs::File::create(&log).unwrap();
    let child = Command::new(&exe)
        .args(["demo", "--serve"])
        .arg("--work-dir")
        .arg(&dir)
        .arg("--model")
        .arg(&model)
        .current_dir(workspace_root())
        .stdin(Stdio::null())
        .stdout(out.try_clone().unwrap())
        .stderr(out)
        .spawn()
        .unwrap();
    let mut demo = Interruptible { child };

    // "stack ready: --connect tcp/127.0.0.1:P --robot demo-1"
    let deadline = Instant::now() + Duration::from_secs(300);
    let endpoint = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(line) = text.lines().find(|l| l.starts_with("stack ready: --connect ")) {
            break line.split_whitespace().nth(3).unwrap().to_owned();
        }
        assert!(
            matches!(demo.child.try_wait(), Ok(None)),
            "pillowctl demo --serve exited:\n{text}\n{}",
            logs(&dir)
        );
        assert!(
            Instant::now() < deadline,
            "no stack within 300 s:\n{text}\n{}",
            logs(&dir)
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    let run = |args: &[&str]| {
        let out = Command::new(&exe)
            .args(args)
            .args(["--connect", &endpoint])
            .current_dir(workspace_root())
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
        (out.status.code(), text)
    };

    let goals = dir.join("goals.toml");
    std::fs::write(
        &goals,
        "[[goal]]\nx_m = 0.30\ny_m = -0.10\ntheta_deg = 0\n\n[[goal]]\nx_m = 0.90\ny_m = 0.50\ntheta_deg = 0\n",
    )
    .unwrap();
    let goals = goals.to_str().unwrap();
    let (code, text) = run(&["task", "submit", "--robot", "demo-1", "--goals", goals]);
    assert_eq!(code, Some(2), "{text}\n{}", logs(&dir));
    assert!(
        text.contains("rejected") && text.contains("R_P") && text.contains("goal 1"),
        "{text}"
    );

    // a robot that is not alive: refused by pillowctl, before any host sees the task
    let (code, text) = run(&[
        "task", "submit", "--robot", "nobody-1", "--goals", goals, "--wait-s", "2",
    ]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("not alive") && text.contains("pillow/nobody-1/alive/edge"),
        "{text}"
    );

    let (code, text) = run(&["status", "--robot", "demo-1"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("edge:      alive") && text.contains("owner:     vision-host"),
        "{text}"
    );

    // A second vision host for the same robot, under another host id, refuses to start: the
    // robot is owned (its own check of the edge's hello, before any claim).
    let mut second = Command::new(bin("vision-host", "vision-host").unwrap())
        .args([
            "run",
            "--robot",
            "demo-1",
            "--host-id",
            "vision-host-2",
            "--rerun",
            "off",
        ])
        .args(["--connect", &endpoint])
        .arg("--calibration")
        .arg(dir.join("calibration.toml"))
        .arg("--model")
        .arg(&model)
        .current_dir(workspace_root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // one that did start would serve forever: wait a bounded time, then fail
    let deadline = Instant::now() + Duration::from_secs(60);
    while matches!(second.try_wait(), Ok(None)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    if matches!(second.try_wait(), Ok(None)) {
        let _ = second.kill();
    }
    let second = second.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&second.stdout).to_string() + &String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "a second host started:\n{text}");
    assert!(
        text.contains("robot demo-1 is owned by host vision-host"),
        "{text}"
    );
    let (_, text) = run(&["status", "--robot", "demo-1"]);
    assert!(
        text.contains("owner:     vision-host") && !text.contains("vision-host-2"),
        "the owner is unchanged:\n{text}"
    );

    // Only the bench and tests read the twin's sim/* keys. A spy queryable on every robot's
    // sim/** (queryables here are not "complete", so a get reaches every matching one) sees
    // no query while a whole task runs, the vision host and the edge controller at work; and
    // it does see a test's own query to sim/truth, so the spy itself works.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let spy_node = rt
        .block_on(pillow_protocol::node::open(&pillow_protocol::node::ZenohArgs {
            connect: vec![endpoint.clone()],
            listen: vec![],
            mode: pillow_protocol::node::Mode::Peer,
            config: None,
            scouting: false,
        }))
        .unwrap();
    let seen = std::sync::Arc::new(Mutex::new(Vec::<String>::new()));
    let spy = {
        let seen = std::sync::Arc::clone(&seen);
        rt.block_on(async {
            spy_node
                .session()
                .declare_queryable("pillow/*/sim/**")
                .callback(move |q| {
                    seen.lock().unwrap().push(q.key_expr().to_string());
                })
                .await
        })
        .unwrap()
    };
    std::thread::sleep(Duration::from_millis(500));
    let placeable = dir.join("placeable.toml");
    std::fs::write(
        &placeable,
        "[[goal]]\nx_m = 0.30\ny_m = -0.12\ntheta_deg = 0\n\n[[goal]]\nx_m = 0.30\ny_m = 0.14\ntheta_deg = 90\n",
    )
    .unwrap();
    let (code, text) = run(&[
        "task",
        "submit",
        "--robot",
        "demo-1",
        "--goals",
        placeable.to_str().unwrap(),
        "--wait",
    ]);
    assert_eq!(code, Some(0), "the task runs to its end: {text}\n{}", logs(&dir));
    assert!(
        !text.contains("no pillow") && !text.contains(" 0 actions:"),
        "the served layout's pillows are seen and acted on: {text}"
    );
    assert!(
        seen.lock().unwrap().is_empty(),
        "sim/* queried during a task: {:?}",
        seen.lock().unwrap()
    );
    let replies = rt.block_on(async {
        let replies = spy_node
            .session()
            .get("pillow/demo-1/sim/truth")
            .timeout(Duration::from_secs(5))
            .await
            .unwrap();
        let mut n = 0;
        while replies.recv_async().await.is_ok() {
            n += 1;
        }
        n
    });
    assert_eq!(
        *seen.lock().unwrap(),
        vec!["pillow/demo-1/sim/truth".to_owned()],
        "the spy sees a query ({replies} replies)"
    );
    drop(spy);
    drop(spy_node);
    drop(rt);

    // A robot that fails every command: once the task's first command is on its way, someone
    // switches learning mode on at the robot (its Modbus register 300; the twin, like the robot,
    // refuses it while the arm moves, so it is written until it holds). Each command the edge
    // then sends fails with the robot's reason; the host reports every failure and retries
    // within the task's bounds (2 actions per pillow here), then ends the task (seen: 2 × 2
    // failed Pillow Moves, both pillows given up, the last failure in the end message).
    let sim_log = strip_ansi(&std::fs::read_to_string(dir.join("pillow-sim.log")).unwrap_or_default());
    let modbus_port: u16 = sim_log
        .lines()
        .find(|l| l.contains("robot servers up"))
        .and_then(|l| l.split("modbus=").nth(1))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|addr| addr.rsplit(':').next())
        .and_then(|port| port.parse().ok())
        .unwrap_or_else(|| panic!("no Modbus port in the twin's log:\n{sim_log}"));
    let moved = dir.join("moved.toml");
    std::fs::write(
        &moved,
        "[[goal]]\nx_m = 0.24\ny_m = -0.14\ntheta_deg = 45\n\n[[goal]]\nx_m = 0.24\ny_m = 0.12\ntheta_deg = 45\n",
    )
    .unwrap();
    let mut submit = Command::new(&exe)
        .args(["task", "submit", "--robot", "demo-1", "--goals"])
        .arg(&moved)
        .args(["--wait", "--max-actions-per-pillow", "2", "--max-actions", "10"])
        .args(["--connect", &endpoint])
        .current_dir(workspace_root())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = submit.stdout.take().unwrap();
    let mut lines = Vec::new();
    let mut switched = false;
    for line in std::io::BufRead::lines(std::io::BufReader::new(stdout)) {
        let line = line.unwrap();
        if !switched && line.contains("running: Pillow") {
            let deadline = Instant::now() + Duration::from_secs(60);
            while modbus::read_input(modbus_port, 300).unwrap() != 1 {
                assert!(
                    Instant::now() < deadline,
                    "learning mode never took:\n{}",
                    logs(&dir)
                );
                modbus::write(modbus_port, 300, 1).unwrap();
                std::thread::sleep(Duration::from_millis(5));
            }
            switched = true;
        }
        lines.push(line);
    }
    let status = submit.wait().unwrap();
    let text = lines.join("\n");
    assert!(switched, "no command was ever sent: {text}\n{}", logs(&dir));
    modbus::write(modbus_port, 300, 0).unwrap();
    assert!(
        status.success(),
        "the task ends (finished): {text}\n{}",
        logs(&dir)
    );
    assert!(
        text.contains("failed: ") && text.contains("ended on the robot with result 2 (Rejected)"),
        "each failure is reported with the robot's reason (over Modbus, its result code): {text}"
    );
    let end = lines
        .iter()
        .find(|l| l.contains(" after ") && l.contains(" iterations and "))
        .unwrap_or_else(|| panic!("no final report: {text}"));
    let total: u32 = end
        .split(" iterations and ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!((1..=4).contains(&total), "2 pillows × 2 actions at most: {end}");
    let per_pillow: Vec<u32> = lines
        .iter()
        .filter(|l| l.trim_start().starts_with("pillow "))
        .map(|l| {
            let n = l
                .split(" actions;")
                .next()
                .unwrap()
                .split_whitespace()
                .last()
                .unwrap();
            n.parse().unwrap()
        })
        .collect();
    assert!(
        !per_pillow.is_empty() && per_pillow.iter().all(|n| *n <= 2),
        "{text}"
    );
    // the first command may still have placed its pillow; the rest cannot be
    assert!(
        lines
            .iter()
            .any(|l| l.trim_start().starts_with("pillow ") && !l.contains(" placed ")),
        "not every pillow is claimed placed: {text}"
    );

    // Ctrl-C: pillowctl ends and takes the stack down with it
    let pids = pids_in(&std::fs::read_to_string(&log).unwrap_or_default());
    assert_eq!(pids.len(), 3, "the demo lists its processes");
    assert_eq!(demo.interrupt(), Some(130));
    let deadline = Instant::now() + Duration::from_secs(10);
    while pids.iter().any(|p| Path::new(&format!("/proc/{p}")).exists()) {
        assert!(Instant::now() < deadline, "children {pids:?} outlived pillowctl");
        std::thread::sleep(Duration::from_millis(100));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The text without ANSI colour sequences (`ESC [ ... m`).
fn strip_ansi(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for d in chars.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// Modbus TCP by hand, enough to write a holding register and read an input register on the
/// twin's real server (unit 1; this crate has no Modbus library).
mod modbus {
    use std::io::{Read, Write};
    use std::net::TcpStream;
    use std::time::Duration;

    fn exchange(port: u16, pdu: &[u8]) -> std::io::Result<Vec<u8>> {
        let mut stream = TcpStream::connect(("127.0.0.1", port))?;
        stream.set_read_timeout(Some(Duration::from_secs(5)))?;
        let mut frame = vec![0x00, 0x01, 0x00, 0x00];
        frame.extend_from_slice(&((pdu.len() + 1) as u16).to_be_bytes());
        frame.push(1);
        frame.extend_from_slice(pdu);
        stream.write_all(&frame)?;
        let mut header = [0u8; 7];
        stream.read_exact(&mut header)?;
        let len = u16::from_be_bytes([header[4], header[5]]) as usize;
        let mut body = vec![0u8; len.saturating_sub(1)];
        stream.read_exact(&mut body)?;
        if body.first().is_some_and(|f| f & 0x80 != 0) {
            return Err(std::io::Error::other(format!("Modbus exception {body:?}")));
        }
        Ok(body)
    }

    pub fn write(port: u16, register: u16, value: u16) -> std::io::Result<()> {
        let mut pdu = vec![0x06];
        pdu.extend_from_slice(&register.to_be_bytes());
        pdu.extend_from_slice(&value.to_be_bytes());
        exchange(port, &pdu).map(|_| ())
    }

    pub fn read_input(port: u16, register: u16) -> std::io::Result<u16> {
        let mut pdu = vec![0x04];
        pdu.extend_from_slice(&register.to_be_bytes());
        pdu.extend_from_slice(&1u16.to_be_bytes());
        let body = exchange(port, &pdu)?;
        match body.as_slice() {
            [0x04, 2, hi, lo] => Ok(u16::from_be_bytes([*hi, *lo])),
            other => Err(std::io::Error::other(format!("unexpected answer {other:?}"))),
        }
    }
}

/// A minimal JSON reader, enough to check the bench's report (this crate has no JSON library).
mod json {
    #[derive(Debug, Clone, PartialEq)]
    pub enum Value {
        Null,
        Bool(bool),
        Number(f64),
        String(String),
        Array(Vec<Value>),
        Object(Vec<(String, Value)>),
    }

    impl Value {
        pub fn get(&self, key: &str) -> Option<&Value> {
            match self {
                Value::Object(fields) => fields.iter().find(|(k, _)| k == key).map(|(_, v)| v),
                _ => None,
            }
        }
        pub fn as_str(&self) -> Option<&str> {
            match self {
                Value::String(s) => Some(s),
                _ => None,
            }
        }
        pub fn as_f64(&self) -> Option<f64> {
            match self {
                Value::Number(n) => Some(*n),
                _ => None,
            }
        }
        pub fn as_bool(&self) -> Option<bool> {
            match self {
                Value::Bool(b) => Some(*b),
                _ => None,
            }
        }
        pub fn as_array(&self) -> Option<&Vec<Value>> {
            match self {
                Value::Array(a) => Some(a),
                _ => None,
            }
        }
    }

    pub fn parse(text: &str) -> Result<Value, String> {
        let chars: Vec<char> = text.chars().collect();
        let mut at = 0;
        let v = value(&chars, &mut at)?;
        skip_ws(&chars, &mut at);
        if at != chars.len() {
            return Err(format!("trailing characters at {at}"));
        }
        Ok(v)
    }

    fn skip_ws(c: &[char], at: &mut usize) {
        while c.get(*at).is_some_and(|x| x.is_whitespace()) {
            *at += 1;
        }
    }

    fn expect(c: &[char], at: &mut usize, want: char) -> Result<(), String> {
        skip_ws(c, at);
        if c.get(*at) == Some(&want) {
            *at += 1;
            Ok(())
        } else {
            Err(format!("expected {want:?} at {at}"))
        }
    }

    fn value(c: &[char], at: &mut usize) -> Result<Value, String> {
        skip_ws(c, at);
        match c.get(*at) {
            Some('{') => {
                *at += 1;
                let mut fields = Vec::new();
                skip_ws(c, at);
                if c.get(*at) == Some(&'}') {
                    *at += 1;
                    return Ok(Value::Object(fields));
                }
                loop {
                    skip_ws(c, at);
                    let Value::String(key) = value(c, at)? else {
                        return Err(format!("object key expected at {at}"));
                    };
                    expect(c, at, ':')?;
                    fields.push((key, value(c, at)?));
                    skip_ws(c, at);
                    match c.get(*at) {
                        Some(',') => *at += 1,
                        Some('}') => {
                            *at += 1;
                            return Ok(Value::Object(fields));
                        }
                        _ => return Err(format!("expected , or }} at {at}")),
                    }
                }
            }
            Some('[') => {
                *at += 1;
                let mut items = Vec::new();
                skip_ws(c, at);
                if c.get(*at) == Some(&']') {
                    *at += 1;
                    return Ok(Value::Array(items));
                }
                loop {
                    items.push(value(c, at)?);
                    skip_ws(c, at);
                    match c.get(*at) {
                        Some(',') => *at += 1,
                        Some(']') => {
                            *at += 1;
                            return Ok(Value::Array(items));
                        }
                        _ => return Err(format!("expected , or ] at {at}")),
                    }
                }
            }
            Some('"') => {
                *at += 1;
                let mut s = String::new();
                loop {
                    match c.get(*at) {
                        None => return Err("unterminated string".into()),
                        Some('"') => {
                            *at += 1;
                            return Ok(Value::String(s));
                        }
                        Some('\\') => {
                            let e = c.get(*at + 1).ok_or("unterminated escape")?;
                            *at += 2;
                            match e {
                                'n' => s.push('\n'),
                                't' => s.push('\t'),
                                'r' => s.push('\r'),
                                'b' => s.push('\u{8}'),
                                'f' => s.push('\u{c}'),
                                'u' => {
                                    let hex: String =
                                        c.get(*at..*at + 4).ok_or("short \\u")?.iter().collect();
                                    let code = u32::from_str_radix(&hex, 16).map_err(|e| e.to_string())?;
                                    s.push(char::from_u32(code).unwrap_or('\u{fffd}'));
                                    *at += 4;
                                }
                                other => s.push(*other),
                            }
                        }
                        Some(ch) => {
                            s.push(*ch);
                            *at += 1;
                        }
                    }
                }
            }
            Some('t') | Some('f') | Some('n') => {
                for (word, v) in [
                    ("true", Value::Bool(true)),
                    ("false", Value::Bool(false)),
                    ("null", Value::Null),
                ] {
                    let w: Vec<char> = word.chars().collect();
                    if c.get(*at..*at + w.len()) == Some(&w[..]) {
                        *at += w.len();
                        return Ok(v);
                    }
                }
                Err(format!("bad literal at {at}"))
            }
            Some(_) => {
                let start = *at;
                while c
                    .get(*at)
                    .is_some_and(|x| x.is_ascii_digit() || matches!(x, '-' | '+' | '.' | 'e' | 'E'))
                {
                    *at += 1;
                }
                let n: String = c[start..*at].iter().collect();
                n.parse::<f64>()
                    .map(Value::Number)
                    .map_err(|e| format!("bad number {n:?} at {start}: {e}"))
            }
            None => Err("unexpected end".into()),
        }
    }

    #[test]
    fn reads_what_serde_json_writes() {
        let v = parse(r#" {"a": [1, -2.5e1, true, null, "x\"\u00e9"], "b": {}, "c": []} "#).unwrap();
        let a = v.get("a").and_then(Value::as_array).unwrap();
        assert_eq!(a[1].as_f64(), Some(-25.0));
        assert_eq!(a[4].as_str(), Some("x\"é"));
        assert!(parse("{\"a\": 1,}").is_err());
        assert!(parse("[1] x").is_err());
    }
}
