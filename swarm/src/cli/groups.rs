//! The option groups several commands share, each defined once and flattened into its
//! commands: the scenario, the processes of a run, the failsafe, the output, the figures,
//! the live view (and [`RunOptions`], the last five together for `run` and `soak`).

use super::values::{self, Seconds};
use clap::Args;
use launch::{PlacementKind, RunId, WaitChoice};
use std::net::SocketAddr;
use std::path::PathBuf;

/// Which scenario, and changes to it.
#[derive(Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Built-in scenario name or path to a TOML file.
    #[arg(default_value = "paper-triangle")]
    pub scenario: String,
    /// Override a scenario key, e.g. `--set control.bump_h=0.8` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Override `run.duration`: 90s, 30m, 1h30m or seconds.
    #[arg(long, value_parser = values::duration)]
    pub duration: Option<Seconds>,
}

impl ScenarioArgs {
    /// The `--set` overrides, `--duration` last.
    pub fn sets(&self) -> Vec<String> {
        let mut sets = self.set.clone();
        if let Some(Seconds(d)) = self.duration {
            sets.push(format!("run.duration={d:?}"));
        }
        sets
    }
}

/// How the processes of a multi-process run are started.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Processes")]
pub struct ProcessArgs {
    /// How processes wait for samples: block (sleep on an event), spin (poll and yield),
    /// hybrid (spin 50 us, then block), hybrid:<us>, paced (realtime: sleep until 200 us
    /// before the tick's perception is due, poll until 200 us after, then block),
    /// paced:<us>, or auto: hybrid in lockstep; in realtime paced with ticks of 2 ms or
    /// less under --rt when the agent processes fit on the cores beside the world's, else
    /// block (the fastest and the cheapest measured on 2 cores; README, Performance).
    #[arg(long, default_value = "auto", value_name = "WAIT", value_parser = values::wait_choice)]
    pub wait: WaitChoice,
    /// CPU placement of the processes: auto (`one-core` for realtime ticks of 2 ms or
    /// less with the agents in one blocking process, at most 64 of them; `split` with
    /// paced waits; else default), default (the kernel decides), split (world and
    /// navigator on CPU 0, agents on the others), one-core (everything on CPU 0).
    #[arg(long, value_enum, default_value_t = PlacementKind::Auto)]
    pub placement: PlacementKind,
    /// Realtime on a placement that leaves CPUs free of the swarm (`one-core`): leave the
    /// kernel's movable threads where they are. By default the launcher keeps them off
    /// the swarm's CPU for the run, where it may (root or CAP_SYS_NICE), and gives them
    /// their CPUs back at the end; summary.json lists them (`kernel_threads_moved`).
    #[arg(long)]
    pub leave_kernel_threads: bool,
    /// Seconds the processes wait for each other at start (and a restarted one to rejoin).
    #[arg(long, default_value = "60", value_name = "SECONDS", value_parser = values::seconds)]
    pub start_timeout: f64,
    /// Log level of every process (else RUST_LOG, else info); logs go to <out>/logs/.
    #[arg(long, value_name = "LEVEL", value_parser = values::log_level)]
    pub log_level: Option<String>,
    /// Run id: every shared-memory file of the run starts with `iox2_swarm_<ID>_`
    /// (1-40 characters of a-z, 0-9, -; default: fresh from the pid and the clock).
    #[arg(long, value_name = "ID", value_parser = values::run_id)]
    pub run_id: Option<RunId>,
    /// Agents the launcher does not start (e.g. 3, or 1,4): processes from outside take
    /// their places (docs/wire.md). The run prints the run id and what they need, and
    /// fails naming any that does not connect within --start-timeout.
    #[arg(long, value_name = "ID,ID,..", value_delimiter = ',')]
    pub external: Vec<u32>,
    /// Real-time scheduling: SCHED_FIFO world 80 > agents 70 > navigator 60 and locked
    /// memory (mlockall) where this user may (root, CAP_SYS_NICE or RLIMIT_RTPRIO >= 80;
    /// CAP_IPC_LOCK or an unlimited RLIMIT_MEMLOCK to lock memory); elsewhere one line
    /// says why and the run goes on with normal scheduling. Not with --wait spin.
    /// summary.json records what was in force (`realtime_scheduling`).
    #[arg(long)]
    pub rt: bool,
}

/// The world's braking failsafe for an agent that stopped sending valid commands.
#[derive(Args, Debug, Clone, Copy)]
#[command(next_help_heading = "Failsafe")]
pub struct FailsafeArgs {
    /// Realtime: seconds without a valid command before an agent gets the braking
    /// failsafe (0: off).
    #[arg(long, default_value = "1", value_name = "SECONDS", value_parser = values::seconds_or_zero)]
    pub watchdog: f64,
    /// Failsafe braking time constant tau in u = -v / tau (seconds).
    #[arg(long, default_value = "1", value_name = "SECONDS", value_parser = values::seconds)]
    pub brake_tau: f64,
}

/// Where a run goes and how its summary is printed.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Output")]
pub struct OutputArgs {
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary (soak: the report) as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// What `sim`, `run` and `soak` write after the run besides the data.
#[derive(Args, Debug, Clone, Copy)]
#[command(next_help_heading = "Output")]
pub struct FigureArgs {
    /// Write neither the PNG figures nor run.mcap (`swarm plot` makes them later).
    #[arg(long)]
    pub no_plots: bool,
    /// Write the PNG figures but not run.mcap.
    #[arg(long)]
    pub no_mcap: bool,
}

/// Watching the run live in Foxglove.
#[derive(Args, Debug, Clone, Copy)]
#[command(next_help_heading = "Live view")]
pub struct LiveArgs {
    /// Also start the live viewer: serve the run over the Foxglove WebSocket protocol on
    /// ADDR (default 127.0.0.1:8765; connect Foxglove to ws://ADDR). The world never
    /// waits for it. Put it after the scenario (`swarm run paper-triangle --foxglove`),
    /// or give the address as --foxglove=ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8765",
          value_parser = values::live_addr)]
    pub foxglove: Option<SocketAddr>,
}

/// What every multi-process run takes (`swarm run`, `swarm soak`).
#[derive(Args, Debug, Clone)]
pub struct RunOptions {
    #[command(flatten)]
    pub processes: ProcessArgs,
    #[command(flatten)]
    pub failsafe: FailsafeArgs,
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub figures: FigureArgs,
    #[command(flatten)]
    pub live: LiveArgs,
}
