//! `pillowctl`: glue over the library (see its modules for what each part does).

use anyhow::Context;
use clap::{Args, Parser, Subcommand, ValueEnum};
use pillow_protocol::edge_to_host::CommandState;
use pillow_protocol::keys::RobotId;
use pillow_protocol::node::ZenohArgs;
use pillow_protocol::operator::{Strategy, TaskReply, TaskState};
use pillowctl::local::{self, BenchOptions, Session};
use pillowctl::stack::{self, Stack, StackConfig};
use pillowctl::task::{RawTaskOptions, TaskOptions};
use pillowctl::{fleet, goals, net, report};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Exit code of a task the vision host rejected.
const EXIT_REJECTED: u8 = 2;

#[derive(Parser)]
#[command(
    name = "pillowctl",
    version,
    about = "The operator's tool for pillow placement: tasks, progress, fleet status, stop; the local demo and the paper's benchmark",
    after_help = "Every command that talks to robots takes the Zenoh flags (--connect ENDPOINT to reach a router or a peer). Logs: RUST_LOG=debug."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum StrategyArg {
    /// The paper's process as published.
    Paper,
    /// This project's improvements.
    Default,
}

impl From<StrategyArg> for Strategy {
    fn from(s: StrategyArg) -> Strategy {
        match s {
            StrategyArg::Paper => Strategy::Paper,
            StrategyArg::Default => Strategy::Default,
        }
    }
}

#[derive(Args, Clone, Copy)]
struct TaskArgs {
    /// The placement method.
    #[arg(long, value_enum, default_value_t = StrategyArg::Default)]
    strategy: StrategyArg,
    /// Position tolerance ε, cm: a pillow within it of its goal is placed.
    #[arg(long, default_value_t = 3.7)]
    epsilon_cm: f64,
    /// Orientation tolerance ε, degrees.
    #[arg(long, default_value_t = 15.0)]
    epsilon_deg: f64,
    /// Most actions the whole task may use.
    #[arg(long, default_value_t = 40)]
    max_actions: u16,
    /// Most actions spent on one pillow before giving it up.
    #[arg(long, default_value_t = 8)]
    max_actions_per_pillow: u16,
}

impl TaskArgs {
    fn validate(&self) -> anyhow::Result<TaskOptions> {
        RawTaskOptions {
            strategy: self.strategy.into(),
            epsilon_cm: self.epsilon_cm,
            epsilon_deg: self.epsilon_deg,
            max_actions: self.max_actions,
            max_actions_per_pillow: self.max_actions_per_pillow,
        }
        .validate()
        .map_err(anyhow::Error::msg)
    }
}

#[derive(Args, Clone)]
struct LocalStackArgs {
    /// Where the processes' logs, the calibration and results go.
    #[arg(long, default_value = "target/demo")]
    work_dir: PathBuf,
    /// Use the binaries in target/release instead of the ones next to pillowctl.
    #[arg(long)]
    release: bool,
    /// The detector the vision host runs.
    #[arg(long, env = "PILLOW_MODEL", default_value = "models/pillow-yolov4-tiny.onnx")]
    model: PathBuf,
    /// The twin's camera-mount error seed (calibration recovers the mount).
    #[arg(long, default_value_t = 1)]
    camera_error_seed: u64,
    /// The edge controller's configuration.
    #[arg(long, default_value = "deploy/edge.toml")]
    edge_config: PathBuf,
    /// The robot id of the local stack (with bench --connect: of the stack reached).
    #[arg(long, default_value = "demo-1")]
    robot: String,
    /// The vision host's Rerun log: off, spawn (a viewer), connect[=URL] or save=FILE.rrd.
    /// Default: demo saves <work-dir>/demo.rrd, bench logs nothing.
    #[arg(long)]
    rerun: Option<String>,
}

impl LocalStackArgs {
    fn config(&self) -> anyhow::Result<StackConfig> {
        Ok(StackConfig {
            robot: RobotId::new(self.robot.clone()).context("--robot")?,
            work_dir: self.work_dir.clone(),
            bin_dir: stack::bin_dir(self.release),
            model: self.model.clone(),
            camera_error_seed: self.camera_error_seed,
            edge_config: self.edge_config.clone(),
            calibrate_timeout: Duration::from_secs(600),
            rerun: self.rerun.clone().unwrap_or_else(|| "off".into()),
        })
    }
}

#[derive(Subcommand)]
enum Command {
    /// Tasks: submit goal poses to a robot's vision host.
    #[command(subcommand)]
    Task(TaskCommand),
    /// Print one line per progress message of a robot's tasks.
    ///
    /// Iteration, actions, state, the host's message and each pillow's outcome. With --task-id,
    /// exits when that task ends (0 when it finished).
    Watch {
        /// The robot: its keys are pillow/<robot>/...
        #[arg(long, default_value = "niryo-1")]
        robot: String,
        /// Only this task; exit when it is no longer running.
        #[arg(long)]
        task_id: Option<u64>,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// The robots seen: edge and host liveliness, owner, tool, software, regions.
    ///
    /// From the liveliness tokens pillow/*/alive/** and the edges' hellos on
    /// pillow/*/edge/hello.
    Status {
        /// Only this robot (exit code 1 when it is not seen).
        #[arg(long)]
        robot: Option<String>,
        /// How long to listen for liveliness tokens and hellos, seconds.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// Stop the arm now: a Stop command to the robot's edge (preempts what runs).
    ///
    /// Signed `pillowctl`; waits for the edge's final status (exit code 0 when Done). The
    /// running task ends stopped.
    Stop {
        /// The robot: its keys are pillow/<robot>/...
        #[arg(long, default_value = "niryo-1")]
        robot: String,
        /// How long to wait for the edge's final status, seconds.
        #[arg(long, default_value_t = 5.0)]
        wait_s: f64,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
    /// Start the local stack, place pillows on the twin and judge the result.
    ///
    /// Starts the twin, the edge controller and the vision host as processes on loopback
    /// (calibrating the camera first), lays out pillows with the paper's protocol, submits the
    /// task on the drawn goals, shows its progress, and judges the twin's truth against the
    /// goals with ε. Run from the repository root (deploy/ and models/ are relative paths).
    /// Exit code 0 when the task ended.
    Demo {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 2)]
        pillows: u8,
        /// 0 none, 1 a fold and a toy, 2 folds and toys, 3 heavy.
        #[arg(long, default_value_t = 0)]
        clutter: u8,
        /// Give up on the task after this long, seconds (the arm is stopped).
        #[arg(long, default_value_t = 900)]
        timeout_s: u64,
        /// Start the stack, lay out the seeded pillows, and keep it up (no task) until Ctrl-C,
        /// for `pillowctl task submit` and the others with the printed --connect; the layout's
        /// goals are written to `<work dir>/layout-goals.toml`.
        #[arg(long)]
        serve: bool,
        #[command(flatten)]
        task: TaskArgs,
        #[command(flatten)]
        stack: LocalStackArgs,
    },
    /// The paper's experiment (Sec. 4.3) on the twin: Table 3, success rate, s_mean.
    ///
    /// N runs, each a twin reset with starts uniform over R_A and goals in R_P, the task run to
    /// its end, the result scored against the twin's truth with ε. Prints a per-run table and
    /// the summary; --json writes everything (schema: docs/bench.md). Starts the local stack
    /// (as `demo` does) unless --connect reaches a running one, e.g. `pillowctl demo --serve`.
    /// Exit code 0 when every run ended (whether or not it succeeded).
    Bench {
        #[arg(long, default_value_t = 50)]
        runs: usize,
        /// Run i uses seed + i.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 2)]
        pillows: u8,
        #[arg(long, default_value_t = 0)]
        clutter: u8,
        /// Write the results here (schema: docs/bench.md).
        #[arg(long)]
        json: Option<PathBuf>,
        /// A run that has not ended after this long is stopped and counted as timed out.
        #[arg(long, default_value_t = 600)]
        run_timeout_s: u64,
        #[command(flatten)]
        task: TaskArgs,
        #[command(flatten)]
        stack: LocalStackArgs,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
}

#[derive(Subcommand)]
enum TaskCommand {
    /// Submit goal poses as a task; the host accepts it or says why not.
    ///
    /// Goals as TOML (`[[goal]]` tables with x_m, y_m, theta_deg) or JSON
    /// (`{"goal": [{"x_m": .., "y_m": .., "theta_deg": ..}]}`), by the file's extension; robot
    /// frame, metres and degrees. A robot whose edge is not alive is refused before submitting.
    /// Exit code 2 when the host rejects the task; with --wait, 0 only when it finishes.
    Submit {
        /// The robot: its keys are pillow/<robot>/...
        #[arg(long, default_value = "niryo-1")]
        robot: String,
        /// The goal file, *.toml or *.json (robot frame: metres and degrees).
        #[arg(long)]
        goals: PathBuf,
        /// Default: the wall clock in milliseconds.
        #[arg(long)]
        task_id: Option<u64>,
        /// Follow the task to its end and print the per-pillow report.
        #[arg(long)]
        wait: bool,
        /// How long to look for the robot and its host, seconds.
        #[arg(long, default_value_t = 10.0)]
        wait_s: f64,
        #[command(flatten)]
        task: TaskArgs,
        #[command(flatten)]
        zenoh: ZenohArgs,
    },
}

fn seconds(flag: &str, s: f64) -> anyhow::Result<Duration> {
    anyhow::ensure!(
        s.is_finite() && s > 0.0 && s <= 3600.0,
        "{flag} {s}: give a number of seconds in (0, 3600]"
    );
    Ok(Duration::from_secs_f64(s))
}

fn robot_id(s: &str) -> anyhow::Result<RobotId> {
    RobotId::new(s).with_context(|| format!("--robot {s:?}"))
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "warn,zenoh=error,pillowctl=info".into()),
        )
        .with_writer(std::io::stderr)
        // colours only on a terminal: log files and journald get plain text
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    let rt = match tokio::runtime::Builder::new_multi_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    let result = rt.block_on(async {
        tokio::select! {
            r = run(cli.command) => r,
            why = shutdown_signal() => {
                eprintln!("{why}: stopping");
                Ok(ExitCode::from(130))
            }
        }
    });
    // every child process is gone by now: the future that held the stack was dropped
    rt.shutdown_timeout(Duration::from_secs(1));
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Ctrl-C, or SIGTERM on Unix.
async fn shutdown_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => tokio::select! {
                _ = tokio::signal::ctrl_c() => "interrupted",
                _ = term.recv() => "terminated",
            },
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                "interrupted"
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
        "interrupted"
    }
}

async fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Task(TaskCommand::Submit {
            robot,
            goals,
            task_id,
            wait,
            wait_s,
            task,
            zenoh,
        }) => submit(&robot, &goals, task_id, wait, wait_s, &task, &zenoh).await,
        Command::Watch {
            robot,
            task_id,
            zenoh,
        } => watch(&robot, task_id, &zenoh).await,
        Command::Status { robot, wait_s, zenoh } => status(robot.as_deref(), wait_s, &zenoh).await,
        Command::Stop { robot, wait_s, zenoh } => stop(&robot, wait_s, &zenoh).await,
        Command::Demo {
            seed,
            pillows,
            clutter,
            timeout_s,
            serve,
            task,
            stack,
        } => {
            let mut stack = stack;
            if stack.rerun.is_none() {
                stack.rerun = Some(format!("save={}", stack.work_dir.join("demo.rrd").display()));
            }
            demo(seed, pillows, clutter, timeout_s, serve, &task, &stack).await
        }
        Command::Bench {
            runs,
            seed,
            pillows,
            clutter,
            json,
            run_timeout_s,
            task,
            stack,
            zenoh,
        } => {
            anyhow::ensure!(runs >= 1, "--runs 0: give at least one run");
            check_pillows(pillows)?;
            anyhow::ensure!(
                run_timeout_s >= 10,
                "--run-timeout-s {run_timeout_s}: give at least 10 s"
            );
            let opts = BenchOptions {
                runs,
                seed,
                pillows,
                clutter,
                task: task.validate()?,
                run_timeout: Duration::from_secs(run_timeout_s),
                json,
            };
            bench(&opts, &stack, &zenoh).await
        }
    }
}

fn check_pillows(pillows: u8) -> anyhow::Result<()> {
    anyhow::ensure!(
        (1..=goals::MAX_GOALS).contains(&(pillows as usize)),
        "--pillows {pillows}: give 1 to {}",
        goals::MAX_GOALS
    );
    Ok(())
}

async fn submit(
    robot: &str,
    goals_file: &std::path::Path,
    task_id: Option<u64>,
    wait: bool,
    wait_s: f64,
    task: &TaskArgs,
    zenoh: &ZenohArgs,
) -> anyhow::Result<ExitCode> {
    let robot = robot_id(robot)?;
    let goals = goals::load(goals_file)?;
    let options = task.validate()?;
    let wait_for = seconds("--wait-s", wait_s)?;
    let node = pillow_protocol::node::open(zenoh).await?;
    net::robot_alive(&node, &robot, wait_for)
        .await
        .context("the task was not submitted")?;
    let mut progress = if wait {
        Some(net::progress_channel(&node, &robot).await?)
    } else {
        None
    };
    let task_id = task_id.unwrap_or_else(pillowctl::task::wall_clock_ms);
    let request = options.request(task_id, goals.clone());
    match net::submit(&node, &robot, &request, wait_for).await? {
        TaskReply::Accepted { task_id } => println!("task {task_id} accepted by {robot}'s vision host"),
        TaskReply::Rejected { task_id, reason } => {
            println!("task {task_id} rejected: {reason}");
            return Ok(ExitCode::from(EXIT_REJECTED));
        }
    }
    let Some(progress) = progress.as_mut() else {
        return Ok(ExitCode::SUCCESS);
    };
    let end = net::wait_end(progress, task_id, Duration::from_secs(7 * 24 * 3600), |p| {
        println!("{}", report::progress_line(p));
    })
    .await?;
    let Some(end) = end else {
        anyhow::bail!("task {task_id} did not end");
    };
    print!("{}", report::final_report(&end, &goals));
    Ok(if end.state == TaskState::Finished {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

async fn watch(robot: &str, task_id: Option<u64>, zenoh: &ZenohArgs) -> anyhow::Result<ExitCode> {
    let robot = robot_id(robot)?;
    let node = pillow_protocol::node::open(zenoh).await?;
    let mut progress = net::progress_channel(&node, &robot).await?;
    eprintln!(
        "watching {} (Ctrl-C to end){}",
        robot.vision_progress(),
        task_id.map_or(String::new(), |t| format!(" for task {t}"))
    );
    while let Some(p) = progress.recv().await {
        if task_id.is_some_and(|t| t != p.task_id) {
            continue;
        }
        println!("{}", report::progress_line(&p));
        if task_id.is_some() && p.state != TaskState::Running {
            return Ok(if p.state == TaskState::Finished {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            });
        }
    }
    anyhow::bail!("the progress subscription closed")
}

async fn status(robot: Option<&str>, wait_s: f64, zenoh: &ZenohArgs) -> anyhow::Result<ExitCode> {
    let only = robot.map(robot_id).transpose()?;
    let wait = seconds("--wait-s", wait_s)?;
    let node = pillow_protocol::node::open(zenoh).await?;
    // the session's routes form in the first moments; ask after a short while
    tokio::time::sleep(Duration::from_millis(300).min(wait)).await;
    let (alive, hellos) = fleet::gather(&node, wait).await?;
    let mut rows = fleet::fleet(&alive, &hellos);
    if let Some(r) = &only {
        rows.retain(|row| row.robot == r.as_str());
    }
    if rows.is_empty() {
        let what = only.map_or("no robots".to_owned(), |r| format!("robot {r} not"));
        eprintln!(
            "{what} seen within {wait_s} s: check --connect (a router or a peer of the robots' network)"
        );
        return Ok(ExitCode::FAILURE);
    }
    print!("{}", fleet::format_rows(&rows));
    Ok(ExitCode::SUCCESS)
}

async fn stop(robot: &str, wait_s: f64, zenoh: &ZenohArgs) -> anyhow::Result<ExitCode> {
    let robot = robot_id(robot)?;
    let wait = seconds("--wait-s", wait_s)?;
    let node = pillow_protocol::node::open(zenoh).await?;
    Ok(match net::stop(&node, &robot, wait).await? {
        CommandState::Done => {
            println!("{robot}: stopped");
            ExitCode::SUCCESS
        }
        CommandState::Failed(why) => {
            println!("{robot}: the stop failed: {why}; use the robot's own emergency stop");
            ExitCode::FAILURE
        }
        CommandState::Rejected(why) => {
            println!("{robot}: the stop was rejected: {why}");
            ExitCode::FAILURE
        }
        other => {
            println!("{robot}: the stop ended {other:?}");
            ExitCode::FAILURE
        }
    })
}

async fn start_stack(args: &LocalStackArgs) -> anyhow::Result<Stack> {
    let cfg = args.config()?;
    let spinner = local::spinner("starting the local stack");
    let stack = Stack::start(&cfg, |stage| spinner.set_message(stage.to_owned())).await;
    match &stack {
        Ok(s) => spinner.finish_with_message(format!(
            "stack up on {} (logs in {})",
            s.endpoint,
            s.work_dir.display()
        )),
        Err(_) => spinner.finish_and_clear(),
    }
    stack
}

/// Opens pillowctl's session to a freshly started stack; the vision host may still be loading.
async fn stack_session(stack: &mut Stack) -> anyhow::Result<Session> {
    let args = local::loopback_args(&stack.endpoint)?;
    let session = Session::open(&args, stack.robot.clone(), Duration::from_secs(30)).await;
    stack.check()?;
    session
}

async fn demo(
    seed: u64,
    pillows: u8,
    clutter: u8,
    timeout_s: u64,
    serve: bool,
    task: &TaskArgs,
    stack_args: &LocalStackArgs,
) -> anyhow::Result<ExitCode> {
    check_pillows(pillows)?;
    let options = task.validate()?;
    let mut stack = start_stack(stack_args).await?;
    let mut session = stack_session(&mut stack).await?;
    if serve {
        // the seeded layout on the bed, and its drawn goals in a file to submit
        let (starts, goals) = pillowctl::net::sim_reset(
            &session.node,
            &session.robot,
            local::scenario(seed, pillows, clutter),
            Duration::from_secs(30),
        )
        .await?;
        let goals_file = stack.work_dir.join("layout-goals.toml");
        std::fs::write(&goals_file, goals::to_toml(&goals))
            .with_context(|| format!("writing {}", goals_file.display()))?;
        println!(
            "the twin holds layout seed {seed}: {} pillows, clutter {clutter}; its goals: {}",
            starts.len(),
            goals_file.display()
        );
        println!(
            "the stack serves robot {}; e.g. pillowctl status --connect {}",
            stack.robot, stack.endpoint
        );
        for (name, pid, log) in stack.processes() {
            println!("  {name} (pid {pid}): {}", log.display());
        }
        println!(
            "stack ready: --connect {} --robot {}",
            stack.endpoint, stack.robot
        );
        loop {
            stack.check()?;
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
    }
    let spinner = local::spinner("laying out the pillows and submitting the task");
    let bar = std::cell::RefCell::new(None::<indicatif::ProgressBar>);
    let mut health = || stack.check();
    let goals_count = pillows as usize;
    let record = local::run_once(
        &mut session,
        0,
        local::scenario(seed, pillows, clutter),
        &options,
        pillowctl::task::wall_clock_ms(),
        Duration::from_secs(timeout_s),
        &mut health,
        |p| {
            let mut slot = bar.borrow_mut();
            let b = slot.get_or_insert_with(|| {
                spinner.finish_and_clear();
                local::task_bar(goals_count)
            });
            local::show_progress(b, p);
        },
    )
    .await?;
    spinner.finish_and_clear();
    if let Some(b) = bar.borrow().as_ref() {
        b.finish();
    }
    print!("{}", local::demo_report(&record, &options));
    println!("logs: {}", stack.work_dir.display());
    let ended = matches!(record.end, local::RunEnd::Ended(_));
    drop(session);
    drop(stack);
    Ok(if ended {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

async fn bench(
    opts: &BenchOptions,
    stack_args: &LocalStackArgs,
    zenoh: &ZenohArgs,
) -> anyhow::Result<ExitCode> {
    let robot = RobotId::new(stack_args.robot.clone()).context("--robot")?;
    let started = std::time::Instant::now();
    let attached = !zenoh.connect.is_empty() || zenoh.config.is_some();
    let (summary, _) = if attached {
        let mut session = Session::open(zenoh, robot, Duration::from_secs(10)).await?;
        local::bench(&mut session, opts, None).await?
    } else {
        let mut stack = start_stack(stack_args).await?;
        let mut session = stack_session(&mut stack).await?;
        local::bench(&mut session, opts, Some(&mut stack)).await?
    };
    println!(
        "total wall time {:.1} s (stack start included)",
        started.elapsed().as_secs_f64()
    );
    Ok(if summary.runs_ended == summary.runs {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
