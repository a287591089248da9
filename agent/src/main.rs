//! `marlas-agent`: one robot as its own process. Parses the flags, sets up logging and runs
//! [`marlas_agent::runtime::run`]; exits 0 when the world stops it or on SIGTERM/SIGINT, and
//! non-zero with a one-line reason otherwise (for example when the coordinator disappears).

use std::io::Write;

use clap::Parser;
use marlas_agent::runtime::{self, AgentArgs, Outcome};

#[derive(Parser)]
#[command(name = "marlas-agent", version = marlas_shared::VERSION, about = "One MARLAS robot over Zenoh")]
struct Cli {
    #[command(flatten)]
    agent: AgentArgs,
}

/// The run handles SIGTERM/SIGINT once its session is open, but not while `zenoh::open` waits
/// for the router; as PID 1 in a container (no init), a signal without a handler is ignored, and
/// `docker stop` would wait for its SIGKILL. So: on a signal, give the run a second to stop on
/// its own, then exit 0 (stopped by signal) anyway.
fn stop_on_signal_while_starting(rt: &tokio::runtime::Runtime) {
    use tokio::signal::unix::{SignalKind, signal};
    let (Ok(mut term), Ok(mut int)) = (signal_in(rt, SignalKind::terminate()), signal_in(rt, SignalKind::interrupt()))
    else {
        return;
    };
    rt.spawn(async move {
        let name = tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = int.recv() => "SIGINT",
        };
        tokio::time::sleep(std::time::Duration::from_secs(1)).await;
        eprintln!("marlas-agent: {name} before the run could stop itself; exiting");
        std::process::exit(0);
    });

    fn signal_in(rt: &tokio::runtime::Runtime, kind: SignalKind) -> std::io::Result<tokio::signal::unix::Signal> {
        let _guard = rt.enter();
        signal(kind)
    }
}

fn main() {
    marlas_shared::net::init_tracing();
    let cli = Cli::parse();
    let rt = marlas_shared::net::zenoh_runtime().expect("a tokio runtime starts");
    stop_on_signal_while_starting(&rt);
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
