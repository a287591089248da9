//! `marlas-agent`: one robot as its own process. Parses the flags, sets up logging and runs
//! [`marlas_agent::runtime::run`]; exits 0 when the world stops it or on SIGTERM/SIGINT, and
//! non-zero with a one-line reason otherwise (for example when the coordinator disappears).

use std::io::Write;

use clap::Parser;
use marlas_agent::runtime::{self, AgentArgs, Outcome};

#[derive(Parser)]
#[command(name = "marlas-agent", version, about = "One MARLAS robot over Zenoh")]
struct Cli {
    #[command(flatten)]
    agent: AgentArgs,
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    // zenoh::open panics on a current-thread runtime; one worker is enough for one robot.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("a tokio runtime starts");
    let result = rt.block_on(runtime::run(cli.agent));
    let code = match result {
        Ok(Outcome::Stopped(reason)) => {
            tracing::info!(?reason, "stopped by the world");
            0
        }
        Ok(Outcome::Signal(name)) => {
            tracing::info!(signal = name, "stopped by signal");
            0
        }
        Err(e) => {
            eprintln!("marlas-agent: error: {e}");
            2
        }
    };
    let _ = std::io::stderr().flush();
    // Exit without dropping the runtime: zenoh's background tasks can hold a drop for seconds
    // (issue #2675), and the session is already closed or abandoned.
    std::process::exit(code);
}
