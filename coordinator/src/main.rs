//! `marlas-coordinator`: the world as its own process, a Zenoh router the robots connect to.
//! Parses the flags, sets up logging and runs [`marlas_coordinator::runtime::run`] until the
//! horizon, SIGTERM/SIGINT, or (with `--exit-on-stdin-eof`, as `marlas run` starts it) the end of
//! standard input, which is how it notices that its launcher died without a chance to clean up.

use std::io::Write;

use clap::{CommandFactory, FromArgMatches, Parser};
use marlas_coordinator::runtime::{self, CoordinatorArgs};

#[derive(Parser)]
#[command(name = "marlas-coordinator", version = marlas_shared::VERSION, about = "The MARLAS world over Zenoh")]
struct Cli {
    #[command(flatten)]
    coordinator: CoordinatorArgs,
    /// Abort the run when standard input closes (the launcher holds the other end)
    #[arg(long, hide = true)]
    exit_on_stdin_eof: bool,
}

/// `marlas-coordinator --health [PORT]`: exits 0 if something accepts TCP connections on
/// 127.0.0.1:PORT (default 7447) within a second, 1 otherwise. A container health check for images
/// without a shell (docker-compose.yml); it is looked for before the other flags are parsed.
fn health_check(args: &[String]) -> Option<i32> {
    if args.get(1).map(String::as_str) != Some("--health") {
        return None;
    }
    let port: u16 = args.get(2).and_then(|p| p.parse().ok()).unwrap_or(7447);
    let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
    match std::net::TcpStream::connect_timeout(&addr, std::time::Duration::from_secs(1)) {
        Ok(_) => Some(0),
        Err(e) => {
            eprintln!("marlas-coordinator: not listening on {addr}: {e}");
            Some(1)
        }
    }
}

fn main() {
    if let Some(code) = health_check(&std::env::args().collect::<Vec<_>>()) {
        std::process::exit(code);
    }
    marlas_shared::net::init_tracing();
    let matches = Cli::command().get_matches();
    let mut cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    cli.coordinator.scenario.typed = marlas_coordinator::spec::Typed::from_matches(&matches);
    let rt = marlas_shared::net::zenoh_runtime().expect("a tokio runtime starts");
    let out = cli.coordinator.out.clone();
    let watch = cli.exit_on_stdin_eof;
    let result = rt.block_on(async move {
        let stop = tokio::spawn(runtime::stop_signal(watch));
        let stop = async move { stop.await.unwrap_or_else(|e| e.to_string()) };
        runtime::run(cli.coordinator, stop).await
    });
    let code = match result {
        Ok(done) => {
            print!("{}", marlas_coordinator::output::table(&done.summary));
            println!(
                "{:.1} ticks/s, {} missed actions; outputs in {}",
                done.report.ticks_per_second,
                done.report.missed_actions,
                out.display()
            );
            0
        }
        Err(e) => {
            eprintln!("marlas-coordinator: error: {e:#}");
            1
        }
    };
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    // Exit without dropping the runtime: zenoh can hold a drop for seconds (issue #2675).
    std::process::exit(code);
}
