//! `swarm-viewer`: the live Foxglove view of a run (normally started by
//! `swarm run --foxglove`). Reads the world's state service, never on the tick path,
//! and serves the Foxglove WebSocket protocol through `viz::live`.

mod events;
mod frame;
mod watch;

use anyhow::{Context, Result};
use clap::Parser;
use launch::child::CommonArgs;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use viz::live::{LiveOptions, LiveServer, DEFAULT_ADDR};
use watch::{watch, End, WatchSettings};

/// The live view of a swarm run: follows the world's state (a world started with
/// --state) and serves it over the Foxglove WebSocket protocol: the 3-D scene, poses,
/// commands, metrics and events, with the same topics as run.mcap. The world never
/// waits for it: a slow viewer only loses frames.
///
/// Start it with the world's --run-id and --scenario, before or after the world; it
/// ends when the world does. Open Foxglove and connect to ws://ADDR.
/// Exit codes: 0 the run ended; 1 error (or the world died); 2 bad arguments;
/// 130 stopped by SIGINT/SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "swarm-viewer", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Address to serve the Foxglove WebSocket protocol on (port 0: any free port).
    #[arg(long, default_value = DEFAULT_ADDR)]
    addr: SocketAddr,
    /// The run folder: its events.jsonl is followed for the event log (and the log
    /// goes to DIR/logs/viewer.log unless --log-file says otherwise).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Milliseconds between two looks at the world's state (the scene's frame period).
    #[arg(long, default_value_t = 33)]
    period_ms: u64,
}

fn settings(a: &Args) -> Result<(WatchSettings, LiveOptions)> {
    let c = a
        .common
        .start(a.out.as_ref().map(|o| o.join("logs/viewer.log")))?;
    anyhow::ensure!(
        (1..=10_000).contains(&a.period_ms),
        "--period-ms must be 1 to 10000, not {}",
        a.period_ms
    );
    let p = &c.scenario.params;
    let mut options = LiveOptions::new(p.r_in, p.r_sense);
    options.addr = a.addr;
    options.agents = c.scenario.n();
    let s = WatchSettings {
        run_id: c.run_id,
        scenario: c.scenario,
        start_timeout: c.start_timeout,
        period: Duration::from_millis(a.period_ms),
        out: a.out.clone(),
    };
    Ok((s, options))
}

fn run(s: &WatchSettings, options: &LiveOptions) -> Result<u8> {
    let server = LiveServer::start(options).context("viewer")?;
    let addr = server.local_addr();
    {
        let mut o = std::io::stdout().lock();
        let _ = writeln!(o, "serving ws://{addr}");
        let _ = o.flush();
    }
    tracing::info!(%addr, "serving the Foxglove WebSocket protocol");
    let watched = watch(s, &server);
    let stats = server.stop();
    let (end, seen) = watched?;
    tracing::info!(
        ?end,
        samples = seen.samples,
        skipped = seen.skipped,
        events = seen.events,
        last_tick = ?seen.last_tick,
        offered = stats.offered,
        published = stats.published,
        replaced = stats.replaced,
        busy = stats.busy,
        "viewer done"
    );
    Ok(match end {
        End::Stopped | End::PublisherGone => 0,
        End::Signal => 130,
        End::WorldDead => {
            tracing::error!("the world is gone (its node is dead)");
            eprintln!("swarm-viewer: the world is gone (its node is dead)");
            1
        }
    })
}

fn main() -> ExitCode {
    let a = Args::parse();
    let (s, options) = match settings(&a) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("swarm-viewer: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    transport::exit::exit_code("swarm-viewer", run(&s, &options))
}
