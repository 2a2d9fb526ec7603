//! `swarm`: the launcher and the user's front door (sim, sweep, run, bench, soak, ...).

mod bench;
mod cli;
mod cmd_bench;
mod cmd_clean;
mod cmd_host;
mod cmd_plot;
mod cmd_report;
mod cmd_run;
mod cmd_sim;
mod cmd_soak;
mod cmd_sweep;
mod duration;
mod finish;
mod launching;
mod load;
mod progress;
mod soak;

use clap::Parser;
use std::process::ExitCode;

/// Exit codes, documented in `swarm --help`.
pub mod exit {
    /// Success.
    pub const OK: u8 = 0;
    /// The run failed: a process died, a write failed, an invariant broke.
    pub const FAILED: u8 = 1;
    /// Bad input: usage, a broken scenario file, an invalid option.
    pub const BAD_INPUT: u8 = 2;
    /// Stopped by SIGINT or SIGTERM (the run folder is complete up to the last tick).
    pub const INTERRUPTED: u8 = 130;
}

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct Failure {
    pub code: u8,
    pub error: anyhow::Error,
}

impl Failure {
    pub fn bad_input(e: impl Into<anyhow::Error>) -> Self {
        Self {
            code: exit::BAD_INPUT,
            error: e.into(),
        }
    }
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Self {
            code: exit::FAILED,
            error: e.into(),
        }
    }
}

pub type CmdResult = Result<u8, Failure>;

fn main() -> ExitCode {
    // The launcher's own tracing goes to stderr: errors by default (what matters is printed
    // as `swarm: ...` lines anyway), more with RUST_LOG=warn|info|debug.
    let level = std::env::var("RUST_LOG").unwrap_or_else(|_| "error".into());
    if let Err(e) = transport::logging::init(None, Some(&level)) {
        eprintln!("swarm: warning: RUST_LOG: {e:#}");
    }
    let args = cli::Cli::parse();
    let result = match args.command {
        cli::Command::Scenarios => cmd_sim::scenarios(),
        cli::Command::Check(a) => cmd_sim::check(&a),
        cli::Command::Sim(a) => cmd_sim::sim(&a),
        cli::Command::Sweep(a) => cmd_sweep::sweep(&a),
        cli::Command::Run(a) => cmd_run::run(&a),
        cli::Command::Host(a) => cmd_host::host(&a),
        cli::Command::Clean(a) => cmd_clean::clean(&a),
        cli::Command::Bench(a) => cmd_bench::bench(&a),
        cli::Command::IpcPong(a) => bench::floor::pong(&a),
        cli::Command::Plot(a) => cmd_plot::plot(&a),
        cli::Command::Report(a) => cmd_report::report(&a),
        cli::Command::Soak(a) => cmd_soak::soak(&a),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("swarm: error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}
