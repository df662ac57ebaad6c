//! `edge-controller`: reads the configuration, connects to the robot, runs the node until
//! Ctrl-C or SIGTERM, then stops the arm and leaves. All logic lives in the library.

use anyhow::Context;
use edge_controller::config::{EdgeConfig, Flags};
use edge_controller::driver::NiryoOneDriver;
use edge_controller::node;
use std::process::ExitCode;
use std::sync::Arc;

#[tokio::main]
async fn main() -> ExitCode {
    match run().await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Handled once, here: the whole chain of causes on one line.
            eprintln!("edge-controller: {e:#}");
            ExitCode::FAILURE
        }
    }
}

async fn run() -> anyhow::Result<()> {
    let flags = match Flags::parse_from_args(std::env::args_os()) {
        Ok(flags) => flags,
        Err(e) => e.exit(),
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        // colours only on a terminal: log files and journald get plain text
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stdout()))
        .init();
    let config = EdgeConfig::load(&flags).context("invalid configuration")?;
    if flags.check_config {
        println!("{config:#?}");
        return Ok(());
    }
    tracing::info!(
        robot = %config.settings.robot,
        site = %config.site_file.display(),
        host = %config.driver.host,
        "starting the edge controller"
    );
    let driver = NiryoOneDriver::connect(&config.driver)
        .await
        .with_context(|| format!("cannot reach the robot at {}", config.driver.host))?;
    let edge = node::start(config.settings, Arc::new(driver), &config.zenoh)
        .await
        .context("start-up failed")?;
    wait_for_signal().await?;
    tracing::info!("shutting down: stopping the arm");
    edge.shutdown().await;
    Ok(())
}

async fn wait_for_signal() -> anyhow::Result<()> {
    let mut terminate = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .context("cannot listen for SIGTERM")?;
    tokio::select! {
        r = tokio::signal::ctrl_c() => r.context("cannot listen for Ctrl-C")?,
        _ = terminate.recv() => {}
    }
    Ok(())
}
