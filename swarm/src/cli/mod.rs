//! The command line (clap): the commands and their arguments. Every value is typed and
//! checked as it is parsed (see [`values`]); what depends on several options is checked
//! by each command before it starts anything.

pub mod groups;
pub mod values;

pub use groups::{FigureArgs, OutputArgs, RunOptions, ScenarioArgs};

use clap::{Args, Parser, Subcommand};
use launch::{Mode, RunId};
use std::path::PathBuf;
use transport::wait::Wait;
use values::Seconds;

#[derive(Parser, Debug)]
#[command(
    name = "swarm",
    version,
    about = "Formation tracking swarm (Qiao et al., Drones 2022) over iceoryx2 shared memory",
    long_about = "Formation tracking swarm (Qiao et al., Drones 2022): the in-process reference simulator, \
and a multi-process runtime (world, navigator and one process per agent over iceoryx2 shared memory).\n\n\
SCENARIO is the name of a built-in scenario (see `swarm scenarios`) or the path of a TOML file.",
    after_help = "Exit codes: 0 success; 1 the run failed (a process died, a write failed, an invariant broke); \
2 bad input (usage, an invalid option, a broken scenario file); 130 interrupted by SIGINT/SIGTERM."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// List the built-in scenarios.
    Scenarios,
    /// Validate a scenario without running it.
    Check(CheckArgs),
    /// Run the in-process reference simulator and write a run folder.
    Sim(SimArgs),
    /// Run many independent velocity draws in parallel: the contact rate and the d_min distribution.
    Sweep(SweepArgs),
    /// Run the multi-process swarm: world, navigator and one process per agent over iceoryx2.
    Run(RunArgs),
    /// Join a run on another machine as one of its hosts (`swarm run --hosts --remote-hosts`).
    Host(HostArgs),
    /// Remove shared-memory resources left by runs that crashed or were killed.
    Clean(CleanArgs),
    /// Latency benchmark of the multi-process swarm, with its compute and IPC floors.
    Bench(BenchArgs),
    /// Internal: the peer process of `swarm bench`'s IPC floor.
    #[command(hide = true)]
    IpcPong(IpcPongArgs),
    /// Draw the figures (PNG) and write run.mcap (Foxglove) for a run folder.
    Plot(PlotArgs),
    /// Print a finished run's summary again; compare paper-* runs with the paper.
    Report(ReportArgs),
    /// Run the swarm in realtime for a long time while faults are injected; check it lost nothing.
    Soak(SoakArgs),
}

#[derive(Args, Debug)]
#[command(
    after_help = "Writes bench.json, hlog/*.hlog (HdrHistogram logs), tick_latency_vs_n.png, \
latency_distribution.png and one run folder per configuration under --out. \
Targets are printed as met / not met; see docs/performance.md."
)]
pub struct BenchArgs {
    /// Agent counts, comma-separated (default 6,24,96; --quick 6,24).
    #[arg(long, value_name = "N,N,..", value_delimiter = ',',
          value_parser = clap::value_parser!(u64).range(2..=2000))]
    pub agents: Option<Vec<u64>>,
    /// Agents per agent process, comma-separated: each K its own configurations (label
    /// `n<N>-k<K>-...`), so one process per agent (1) and K to a process are measured side
    /// by side.
    #[arg(long, value_name = "K,K,..", value_delimiter = ',', default_value = "1",
          value_parser = clap::value_parser!(u32).range(1..))]
    pub agents_per_process: Vec<u32>,
    /// Modes, comma-separated.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "lockstep,realtime"
    )]
    pub modes: Vec<Mode>,
    /// Tick rate (Hz): dt = 1/rate for both modes; realtime ticks on the wall clock at it.
    #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
    pub rate: f64,
    /// Wait strategies: block, spin, hybrid, hybrid:<us>, paced, paced:<us> (default
    /// block,spin,hybrid; --quick block,spin; with --rt without spin).
    #[arg(long, value_name = "W,W,..", value_delimiter = ',', value_parser = values::wait)]
    pub wait: Option<Vec<Wait>>,
    /// Real-time scheduling in every configuration, and for the machine probe (see
    /// `swarm run --rt`).
    #[arg(long)]
    pub rt: bool,
    /// Placements, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "default")]
    pub placement: Vec<BenchPlacement>,
    /// Realtime configurations on `one-core`: leave the kernel's movable threads where
    /// they are (as `swarm run --leave-kernel-threads`; by default each such
    /// configuration keeps them off its CPU and bench.json lists them per result,
    /// `kernel_threads_moved`).
    #[arg(long)]
    pub leave_kernel_threads: bool,
    /// Ticks per configuration (default 3 s worth at --rate; --quick 1000).
    #[arg(long, conflicts_with = "duration",
          value_parser = clap::value_parser!(u64).range(20..=100_000_000))]
    pub ticks: Option<u64>,
    /// Time per configuration (ticks = duration x rate): 90s, 30m, 1h30m or seconds.
    #[arg(long, value_parser = values::duration)]
    pub duration: Option<Seconds>,
    /// Measure every configuration this many times, in rounds (each configuration once,
    /// then each again), so that a host whose speed drifts meets them alike; results are
    /// labelled `-r<round>` and each target is counted over the rounds (met in k of N).
    #[arg(long, default_value_t = 1, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..=100))]
    pub repeat: u32,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A short run: fewer agent counts, waits, ticks and round trips (under two minutes).
    #[arg(long)]
    pub quick: bool,
    /// Print the change against an earlier run's bench.json.
    #[arg(long, value_name = "OLD/bench.json")]
    pub baseline: Option<PathBuf>,
    /// Run id prefix (1-34 characters of a-z, 0-9, -); configurations append -cK, floors -fK.
    #[arg(long, value_name = "ID", value_parser = values::run_id_prefix)]
    pub run_id: Option<RunId>,
    /// Agents the launcher does not start in any configuration (e.g. 3, or 1,4): processes from outside take
    /// their places (docs/wire.md). The run prints the run id and what they need, and
    /// fails naming any that does not connect within --start-timeout.
    #[arg(long, value_name = "ID,ID,..", value_delimiter = ',')]
    pub external: Vec<u32>,
    /// Test only: make agent ID sleep US microseconds before each command in every
    /// configuration (ID:US, repeatable).
    #[arg(long, value_name = "ID:US", hide = true)]
    pub agent_delay: Vec<String>,
}

/// Where `swarm bench` runs a configuration's processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchPlacement {
    /// The kernel decides.
    Default,
    /// World and navigator on CPU 0, agents on the other CPUs.
    Split,
    /// Everything on CPU 0.
    OneCore,
    /// The agents split over two hosts on this machine: two iceoryx2 domains joined by
    /// their links over Zenoh on loopback TCP (as `swarm run --hosts 2`; needs the build
    /// with `--features zenoh`), with a Zenoh-only ping-pong floor beside them.
    Remote,
}

#[derive(Args, Debug)]
pub struct IpcPongArgs {
    #[arg(long, value_parser = values::run_id)]
    pub run_id: RunId,
    #[arg(long, default_value = "block", value_parser = values::wait)]
    pub wait: Wait,
    #[arg(long)]
    pub cpus: Option<String>,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// The run folder (of `swarm sim`, `swarm run` or `swarm soak`).
    pub run_dir: PathBuf,
    /// Do not write run.mcap.
    #[arg(long)]
    pub no_mcap: bool,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The run folder (of `swarm sim`, `swarm run` or `swarm soak`).
    pub run_dir: PathBuf,
}

#[derive(Args, Debug)]
#[command(
    after_help = "Fault kinds: kill-agent (SIGKILL, restarted), stall-agent (SIGSTOP for --stall-for, then SIGCONT), \
slow-agent (compute delay of 3 ticks for --slow-for), corrupt-command (next command NaN, inf or 1e300), \
kill-navigator (SIGKILL, restarted), kill-link (SIGKILL a host's link, started again after --link-down-for; needs --hosts), \
kill-world (SIGKILL; ends the run, the rest is stopped cleanly).\n\
--chaos all: every kind (kill-world once, near the end; kill-link only with --hosts). The soak needs --watchdog > 0. Exit codes: 0 every invariant held; 1 one broke \
(see soak.json); 2 bad input; 130 interrupted."
)]
pub struct SoakArgs {
    /// Built-in scenario name or TOML file; its navigator must keep going (e.g. soak-circle).
    #[arg(default_value = "soak-circle")]
    pub scenario: String,
    /// Override a scenario key, e.g. `--set control.bump_h=0.8` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// How long: 2h, 30m, 90s, 1h30m or seconds.
    #[arg(long, default_value = "10m", value_parser = values::duration)]
    pub duration: Seconds,
    /// Tick rate in Hz (default: the scenario's 1/dt).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Faults: none, all, or a comma list of KIND, KIND=EVERY (about once per EVERY, e.g.
    /// kill-agent=30s) and KIND@TIME (once, e.g. kill-world@50s).
    #[arg(long, default_value = "none", value_name = "FAULTS")]
    pub chaos: String,
    /// Seed of the fault schedule (same seed, same faults: a failing soak can be replayed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// How long a stall-agent fault keeps the agent stopped.
    #[arg(long, default_value = "2s", value_name = "DURATION", value_parser = values::seconds_or_zero)]
    pub stall_for: f64,
    /// How long a slow-agent fault keeps the compute delay on.
    #[arg(long, default_value = "3s", value_name = "DURATION", value_parser = values::seconds_or_zero)]
    pub slow_for: f64,
    /// How long a kill-link fault keeps the link down before it is started again.
    #[arg(long, default_value = "2s", value_name = "DURATION", value_parser = values::seconds_or_zero)]
    pub link_down_for: f64,
    /// Record every K-th tick (default: the scenario's run.record_every).
    #[arg(long, value_name = "K")]
    pub record_every: Option<u64>,
    #[command(flatten)]
    pub hosts: HostOptions,
    // The soak needs `--watchdog` > 0: a stalled agent must be braked.
    #[command(flatten)]
    pub common: RunOptions,
}

/// A run spread over hosts (`swarm run`, `swarm soak`).
#[derive(Args, Debug, Clone, Default)]
pub struct HostOptions {
    /// Spread the run over H hosts on this machine: H iceoryx2 domains joined by a link
    /// process each (`swarm-link`, over Zenoh on loopback TCP; needs the build with
    /// `--features zenoh`). Host 0 runs the world, the navigator and the first agents;
    /// the others split the rest (docs/hosts.md).
    #[arg(long, default_value_t = 1, value_name = "H", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub hosts: u32,
    /// With --hosts: where host 0's link listens for the other hosts' links
    /// (default: a free port on 127.0.0.1); tcp/0.0.0.0:PORT lets `swarm host` on
    /// another machine join.
    #[arg(long, value_name = "tcp/HOST:PORT", value_parser = values::endpoint)]
    pub link_endpoint: Option<String>,
}

/// When an agent process dies during `swarm run`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OnAgentExit {
    /// Stop the run (exit 1).
    Stop,
    /// Start a new agent process, which rejoins from the world's state.
    Restart,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// How the world paces the ticks.
    #[arg(long, value_enum, default_value_t = Mode::Lockstep)]
    pub mode: Mode,
    /// When an agent process dies during the run.
    #[arg(long, value_enum, default_value_t = OnAgentExit::Stop)]
    pub on_agent_exit: OnAgentExit,
    /// Test only: make agent ID sleep US microseconds before each command (ID:US, repeatable).
    #[arg(long, value_name = "ID:US", hide = true)]
    pub agent_delay: Vec<String>,
    /// Agents per process: K agents share one process (each still its own perception and
    /// deadline; one command publisher and one clock subscriber for all), woken once a tick
    /// instead of K times. 1: a process per agent. auto: in realtime with more than 64
    /// agents or ticks of 2 ms or less, one process per core the world leaves free (2 cores:
    /// all agents in one); in lockstep with more than 64 agents, one process per core; else
    /// a process per agent.
    #[arg(long, default_value = "auto", value_name = "K", value_parser = values::per_process)]
    pub agents_per_process: launch::PerProcess,
    #[command(flatten)]
    pub hosts: HostOptions,
    /// With --hosts: start only host 0 here; every other host joins from its own machine
    /// with `swarm host` (the commands are printed), within --start-timeout.
    #[arg(long)]
    pub remote_hosts: bool,
    #[command(flatten)]
    pub common: RunOptions,
}

#[derive(Args, Debug)]
#[command(
    after_help = "Exit codes: 0 the run on host 0 ended and its stop reached this host; \
1 a process here failed; 2 bad input; 130 interrupted by SIGINT/SIGTERM."
)]
pub struct HostArgs {
    /// Host 0's link endpoint, as `swarm run --hosts H --remote-hosts --link-endpoint` gave it.
    #[arg(long, value_name = "tcp/HOST:PORT", value_parser = values::endpoint)]
    pub connect: String,
    /// The run's id (printed by `swarm run --remote-hosts`).
    #[arg(long, value_parser = values::run_id)]
    pub run_id: RunId,
    /// The run's resolved scenario (host 0's <run folder>/scenario.toml, copied here).
    #[arg(long)]
    pub scenario: PathBuf,
    /// This host's number (1..H).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub host: u32,
    /// The agents this host runs, a range A-B (as printed).
    #[arg(long, value_name = "A-B", value_parser = values::agent_range)]
    pub agents: std::ops::RangeInclusive<u32>,
    /// How this host's processes wait: block, spin, hybrid, hybrid:<us>, paced or paced:<us>.
    #[arg(long, default_value = "block", value_parser = values::wait)]
    pub wait: Wait,
    /// Agents per process on this host.
    #[arg(long, default_value_t = 1, value_name = "K", value_parser = clap::value_parser!(u32).range(1..))]
    pub agents_per_process: u32,
    /// Seconds the processes wait for each other at start.
    #[arg(long, default_value = "60", value_name = "SECONDS", value_parser = values::seconds)]
    pub start_timeout: f64,
    /// Log level of every process (else RUST_LOG, else info).
    #[arg(long, value_name = "LEVEL", value_parser = values::log_level)]
    pub log_level: Option<String>,
    /// Folder for this host's logs (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct CleanArgs {
    /// Only these runs (their ids, as in `iox2_swarm_<ID>_...`); default: every run that is over.
    #[arg(value_name = "RUN_ID", value_parser = values::run_id)]
    pub runs: Vec<RunId>,
    /// Also remove resources of runs with no live process that are younger than 30 s.
    #[arg(long)]
    pub now: bool,
}

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Built-in scenario name or path to a TOML file.
    pub scenario: String,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the resolved scenario (every drawn value written out).
    #[arg(long)]
    pub resolved: bool,
}

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Record every K-th tick (overrides `run.record_every`; the first and last tick always).
    #[arg(long, value_name = "K")]
    pub record_every: Option<u64>,
    #[command(flatten)]
    pub output: OutputArgs,
    #[command(flatten)]
    pub figures: FigureArgs,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Number of velocity draws (seeds).
    #[arg(long, default_value_t = 100)]
    pub seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub first_seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Output folder for sweep.csv and sweep.json (default: a new folder under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run every seed twice, with `control.safety = "cbf"` and `"none"`, side by side.
    #[arg(long)]
    pub compare_safety: bool,
    /// Agent K ignores its control law and brakes to a hover (a stalled neighbour).
    #[arg(long, value_name = "K")]
    pub stall: Option<usize>,
}
