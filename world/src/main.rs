//! `swarm-world`: the world process of a run (normally started by `swarm run`).

use anyhow::Result;
use clap::Parser;
use launch::child::CommonArgs;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use world::bench::BenchObserver;
use world::runtime::{self, NoObserver, WorldSettings};

/// The world of a swarm run: owns the true state, integrates the dynamics, applies the
/// sensing-radius filter, publishes one perception per agent over iceoryx2 shared memory,
/// collects the agents' commands and records the run folder.
///
/// Start it first; then the navigator and the agents with the same --run-id, --scenario
/// and --wait (any order). It waits for all of them before tick 0.
/// Exit codes: 0 run complete; 1 error; 2 bad arguments; 130 stopped by SIGINT/SIGTERM
/// (files complete up to the last tick).
#[derive(Parser, Debug)]
#[command(name = "swarm-world", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Run folder to write.
    #[arg(long)]
    out: PathBuf,
    /// lockstep: wait for every command; realtime: tick on the wall clock at 1/dt.
    #[arg(long, default_value = "lockstep")]
    mode: String,
    /// Print `progress tick=...` lines on stdout every half second.
    #[arg(long)]
    progress: bool,
    /// Realtime: seconds without a valid command before an agent gets the braking failsafe (0: off).
    #[arg(long, default_value_t = 1.0)]
    watchdog: f64,
    /// Failsafe braking time constant tau in u = -v / tau (seconds).
    #[arg(long, default_value_t = 1.0)]
    brake_tau: f64,
    /// Reject commands with |u| above this.
    #[arg(long, default_value_t = 1e6)]
    max_command: f64,
    /// Agents woken together, as id ranges (e.g. 0-47,48-95): the agents of one process,
    /// or of one far host's link (`swarm run --hosts`); each group is woken once a tick, on
    /// the wake event of its first agent.
    #[arg(long, value_name = "A-B,..", value_parser = parse_groups, default_value = "")]
    groups: Groups,
    /// Agents of processes outside the runtime (`swarm run --external`, e.g. 1,4): they
    /// are woken, and wake the world, through iceoryx2's standard `ipc` events.
    #[arg(long, value_name = "I,..", value_delimiter = ',')]
    external: Vec<u32>,
    /// Realtime: wake this many microseconds before a tick is due and spin to its start
    /// (default: the lead of `--wait paced`; with another wait 200 us for ticks of 2 ms or
    /// less, else 0: sleep to the start).
    #[arg(long, value_name = "US")]
    spin_start_us: Option<u64>,
    /// Publish the swarm's state for a viewer (swarm-viewer) on the run's state service,
    /// at most 60 samples a second; a viewer never delays a tick, it only loses samples.
    #[arg(long)]
    state: bool,
    /// Latency benchmark: fill HdrHistograms and write FILE.json and FILE.hlog at the end.
    #[arg(long, value_name = "FILE")]
    bench: Option<PathBuf>,
}

/// Agent id ranges woken together.
#[derive(Debug, Clone, Default)]
struct Groups(Vec<std::ops::RangeInclusive<u32>>);

fn parse_groups(s: &str) -> Result<Groups, String> {
    launch::hosts::parse_ranges(s).map(Groups)
}

fn settings(a: &Args) -> Result<WorldSettings> {
    let c = a.common.start(Some(a.out.join("logs/world.log")))?;
    for (name, v) in [
        ("--watchdog", a.watchdog),
        ("--brake-tau", a.brake_tau),
        ("--max-command", a.max_command),
    ] {
        anyhow::ensure!(
            v.is_finite() && v >= 0.0,
            "{name} must be a finite number >= 0, not {v}"
        );
    }
    anyhow::ensure!(a.brake_tau > 0.0, "--brake-tau must be > 0");
    let n = c.scenario.n() as u32;
    if let Some(r) = a.groups.0.iter().find(|r| *r.end() >= n) {
        anyhow::bail!(
            "--groups: {}-{} is beyond the scenario's {n} agents",
            r.start(),
            r.end()
        );
    }
    if let Some(i) = a.external.iter().find(|&&i| i >= n) {
        anyhow::bail!("--external: agent {i} is beyond the scenario's {n} agents");
    }
    let spin_start = a.spin_start_us.map_or_else(
        || world::runtime::spin_start_for(c.wait, c.scenario.dt),
        Duration::from_micros,
    );
    Ok(WorldSettings {
        run_id: c.run_id,
        scenario: c.scenario,
        out: a.out.clone(),
        mode: a.mode.parse()?,
        wait: c.wait,
        start_timeout: c.start_timeout,
        progress: a.progress,
        watchdog: if a.watchdog > 0.0 {
            Some(Duration::from_secs_f64(a.watchdog))
        } else {
            None
        },
        brake_tau: a.brake_tau,
        max_command: a.max_command,
        hosts: a.groups.0.clone(),
        external: a.external.clone(),
        spin_start,
        state: a.state,
        rt: c.rt,
    })
}

fn main() -> ExitCode {
    let a = Args::parse();
    let s = match settings(&a) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("swarm-world: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    let mut bench = a
        .bench
        .as_ref()
        .map(|_| BenchObserver::new(s.mode, s.scenario.dt, s.scenario.ticks));
    let observer: &mut dyn runtime::TickObserver = match bench.as_mut() {
        Some(b) => b,
        None => &mut NoObserver,
    };
    let result = runtime::run(&s, observer);
    if let (Some(b), Some(path), Ok(_)) = (&mut bench, &a.bench, &result) {
        if let Err(e) = b.write(path) {
            eprintln!("swarm-world: error: {e:#}");
            return ExitCode::from(1);
        }
    }
    let code = result.map(|o| if o.interrupted { 130 } else { 0 });
    transport::exit::exit_code("swarm-world", code)
}
