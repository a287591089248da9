//! `marlas-router`: a Zenoh router of a run's tree ([`marlas_coordinator::router`]). Routes until
//! SIGTERM/SIGINT or, with `--exit-on-stdin-eof` (as `marlas run` starts it), the end of standard
//! input.

use std::io::Write;

use clap::Parser;
use marlas_coordinator::router::{self, RouterArgs};

#[derive(Parser)]
#[command(name = "marlas-router", version = marlas_shared::VERSION, about = "A Zenoh router of a MARLAS run")]
struct Cli {
    #[command(flatten)]
    router: RouterArgs,
}

fn main() {
    marlas_shared::net::init_tracing();
    let cli = Cli::parse();
    let Ok(rt) = marlas_shared::net::zenoh_runtime() else {
        eprintln!("marlas-router: error: cannot start the tokio runtime");
        std::process::exit(1);
    };
    let watch = cli.router.exit_on_stdin_eof;
    let result = rt.block_on(async move {
        let stop = tokio::spawn(marlas_coordinator::runtime::stop_signal(watch));
        let stop = async move { stop.await.unwrap_or_else(|e| e.to_string()) };
        router::serve(cli.router, stop).await
    });
    let code = match result {
        Ok(why) => {
            tracing::info!("router stopped: {why}");
            0
        }
        Err(e) => {
            eprintln!("marlas-router: error: {e:#}");
            1
        }
    };
    let _ = std::io::stdout().flush();
    // Exit without dropping the runtime: zenoh can hold a drop for seconds (issue #2675).
    std::process::exit(code);
}
