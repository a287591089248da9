//! The `marlas` binary: parses the command line and calls the library.

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

#[derive(Parser)]
#[command(name = "marlas", version = marlas_shared::VERSION, about = "MARLAS: decentralised multi-robot adaptive sampling")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode in one process and write its outputs
    Sim(marlas_launch::sim::SimArgs),
    /// Train a policy: REINFORCE or imitation of the centralised oracle, from a training spec (centralised training, decentralised execution)
    Train(marlas_launch::train::TrainArgs),
    /// Compare controllers on the training setting and the four test fields (quality table)
    Evaluate(marlas_launch::evaluate::EvalArgs),
    /// Run one of the paper's experiments (or all) and write its table, results and plots
    Experiment(marlas_launch::experiment::ExperimentArgs),
    /// Run one episode as N robot processes and a coordinator over Zenoh (same flags as sim)
    #[cfg(feature = "net")]
    Run(marlas_launch::run::RunCmdArgs),
    /// Watch a running team live in the terminal (read-only): marlas watch --run NAME --connect ENDPOINT
    #[cfg(feature = "net")]
    Watch(marlas_launch::watch::WatchArgs),
    /// Print a shell completion script: marlas completions bash > ~/.local/share/bash-completion/completions/marlas
    Completions {
        /// bash | zsh | fish | elvish | powershell
        shell: clap_complete::Shell,
    },
}

/// The completion script for `shell`.
fn completions(shell: clap_complete::Shell) -> Vec<u8> {
    let mut out = Vec::new();
    clap_complete::generate(shell, &mut Cli::command(), "marlas", &mut out);
    out
}

fn main() -> ExitCode {
    #[cfg(feature = "net")]
    marlas_shared::net::init_tracing();
    let matches = Cli::command().get_matches();
    let mut cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    // Flags typed after `--spec FILE` override the file (marlas_coordinator::spec).
    let typed = matches.subcommand().map(|(_, m)| marlas_coordinator::spec::Typed::from_matches(m)).unwrap_or_default();
    match &mut cli.command {
        Command::Sim(a) => a.run.typed = typed,
        #[cfg(feature = "net")]
        Command::Run(a) => a.run.typed = typed,
        Command::Train(a) => a.typed = typed,
        _ => {}
    }
    let result = match cli.command {
        Command::Sim(args) => marlas_launch::sim::run(&args).map(|s| {
            say(&marlas_coordinator::output::table(&s));
            say(&format!("outputs in {}\n", args.out.display()));
        }),
        Command::Train(args) => marlas_launch::train::spec::train(&args).map(|_| ()),
        Command::Evaluate(args) => marlas_launch::evaluate::run(&args).map(|_| ()),
        Command::Experiment(args) => marlas_launch::experiment::run(&args).map(|_| ()),
        #[cfg(feature = "net")]
        Command::Run(args) => marlas_launch::run::run(&args).map(|s| {
            say(&marlas_coordinator::output::table(&s));
            say(&format!("outputs in {}\n", args.out.display()));
        }),
        #[cfg(feature = "net")]
        Command::Watch(args) => marlas_launch::watch::run(&args).map(|_| ()),
        Command::Completions { shell } => {
            say(&String::from_utf8_lossy(&completions(shell)));
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Prints to stdout, ignoring a closed pipe (`marlas sim | head` must not panic).
fn say(s: &str) {
    use std::io::Write;
    let _ = std::io::stdout().write_all(s.as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completion_scripts_know_the_commands_and_flags() {
        for shell in [clap_complete::Shell::Bash, clap_complete::Shell::Zsh, clap_complete::Shell::Fish] {
            let script = String::from_utf8(completions(shell)).unwrap();
            for word in ["sim", "run", "experiment", "completions", "field", "gif"] {
                assert!(script.contains(word), "{shell:?} completion lacks {word}");
            }
        }
        Cli::command().debug_assert();
    }
}
