//! `swarm-link`: one host's link of a run spread over hosts (`swarm run --hosts`,
//! `swarm host`); see the crate's documentation and docs/hosts.md.

use anyhow::Result;
use clap::Parser;
use launch::child::CommonArgs;
use launch::hosts::{check_endpoint, parse_ranges};
use std::ops::RangeInclusive;
use std::process::ExitCode;

/// The link of one host of a swarm run spread over hosts: joins this host's iceoryx2
/// domain to host 0's over Zenoh (TCP, explicit endpoints, no scouting). Host 0's link
/// (--host 0) listens and stands in for the far agents in the world's domain; host h's
/// (--host h) connects and stands in for the world in domain h.
/// Normally started by `swarm run --hosts` or `swarm host`.
/// Exit codes: 0 the world's stop went through; 1 error; 2 bad arguments; 130 SIGINT/SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "swarm-link", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// This link's host (its iceoryx2 domain): 0 is the world's.
    #[arg(long)]
    host: u32,
    /// Host 0: the Zenoh endpoint to listen on, tcp/HOST:PORT.
    #[arg(long, value_name = "tcp/HOST:PORT", value_parser = endpoint)]
    listen: Option<String>,
    /// Host 0: write what the links added (latencies) to this file at the end.
    #[arg(long, value_name = "FILE")]
    latency_out: Option<std::path::PathBuf>,
    /// Host 0: the agents of hosts 1, 2, ... in host order (e.g. 3-5 or 4-5,6-7).
    #[arg(long, value_name = "A-B,..", value_parser = ranges)]
    remote: Option<Ranges>,
    /// Host h > 0: host 0's Zenoh endpoint, tcp/HOST:PORT.
    #[arg(long, value_name = "tcp/HOST:PORT", value_parser = endpoint)]
    connect: Option<String>,
    /// Host h > 0: the agents this host runs, a range A-B.
    #[arg(long, value_name = "A-B", value_parser = ranges)]
    agents: Option<Ranges>,
    /// Host h > 0: agents that share a process (woken once a tick on the first's wake).
    #[arg(long, value_name = "A-B,..", value_parser = ranges, default_value = "")]
    groups: Ranges,
}

#[derive(Debug, Clone)]
struct Ranges(Vec<RangeInclusive<u32>>);

fn ranges(s: &str) -> Result<Ranges, String> {
    parse_ranges(s).map(Ranges)
}

fn endpoint(s: &str) -> Result<String, String> {
    check_endpoint(s).map(|()| s.to_string())
}

enum Side {
    Home(link::home::HomeSettings),
    Far(link::far::FarSettings),
}

fn settings(a: &Args) -> Result<Side> {
    let c = a.common.start(None)?;
    let n = c.scenario.n() as u32;
    let beyond = |r: &RangeInclusive<u32>| *r.end() >= n;
    if a.host == 0 {
        let (Some(listen), Some(remote)) = (&a.listen, &a.remote) else {
            anyhow::bail!("--host 0 needs --listen and --remote");
        };
        anyhow::ensure!(
            a.connect.is_none() && a.agents.is_none(),
            "--host 0 takes --listen and --remote, not --connect or --agents"
        );
        anyhow::ensure!(!remote.0.is_empty(), "--remote: no agents given");
        if let Some(r) = remote.0.iter().find(|r| beyond(r)) {
            anyhow::bail!(
                "--remote {}-{}: the scenario has {n} agents",
                r.start(),
                r.end()
            );
        }
        let far = *remote.0[0].start()..=*remote.0[remote.0.len() - 1].end();
        anyhow::ensure!(
            remote
                .0
                .windows(2)
                .all(|w| *w[0].end() + 1 == *w[1].start())
                && *far.end() == n - 1,
            "--remote: the far hosts' agents must follow each other up to the last agent ({})",
            n - 1
        );
        return Ok(Side::Home(link::home::HomeSettings {
            run_id: c.run_id,
            n: n as usize,
            wait: c.wait,
            start_timeout: c.start_timeout,
            remote: remote.0.clone(),
            listen: listen.clone(),
            latency_out: a.latency_out.clone(),
        }));
    }
    let (Some(connect), Some(agents)) = (&a.connect, &a.agents) else {
        anyhow::bail!("--host {} needs --connect and --agents", a.host);
    };
    anyhow::ensure!(
        a.listen.is_none() && a.remote.is_none(),
        "--host {} takes --connect and --agents, not --listen or --remote",
        a.host
    );
    let [mine] = agents.0.as_slice() else {
        anyhow::bail!("--agents: one range A-B");
    };
    anyhow::ensure!(
        !beyond(mine),
        "--agents {}-{}: the scenario has {n} agents",
        mine.start(),
        mine.end()
    );
    if let Some(g) = a
        .groups
        .0
        .iter()
        .find(|g| !(mine.contains(g.start()) && mine.contains(g.end())))
    {
        anyhow::bail!("--groups {}-{}: not among --agents", g.start(), g.end());
    }
    Ok(Side::Far(link::far::FarSettings {
        run_id: c.run_id,
        host: a.host,
        n: n as usize,
        wait: c.wait,
        start_timeout: c.start_timeout,
        agents: mine.clone(),
        groups: a.groups.0.clone(),
        connect: connect.clone(),
    }))
}

fn main() -> ExitCode {
    let a = Args::parse();
    let side = match settings(&a) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("swarm-link {}: error: {e:#}", a.host);
            return ExitCode::from(2);
        }
    };
    let result = match &side {
        Side::Home(s) => link::home::run(s),
        Side::Far(s) => link::far::run(s),
    };
    match result {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("swarm-link {}: error: {e:#}", a.host);
            ExitCode::from(1)
        }
    }
}
