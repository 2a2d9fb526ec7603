//! From the option groups `swarm run` and `swarm soak` share to a [`LaunchConfig`]
//! (checked before anything starts), the run folder the processes read their scenario
//! from, and where to watch the run live.

use crate::cli::{HostOptions, RunOptions};
use crate::Failure;
use anyhow::{anyhow, Context, Result};
use contract::run_folder::SCENARIO_FILE;
use launch::{
    AgentOptions, Hosts, LaunchConfig, Mode, PerProcess, Placement, PlacementKind, RunId,
    ViewerOptions, WorldOptions,
};
use shared::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::Duration;
use transport::wait::Wait;

/// The launch of `s` in `mode` into `out`, `per_process` agents to a process: checks
/// what the parsers could not (the placement on this machine), resolves `auto`, then
/// writes `out/scenario.toml`.
pub fn launch_config(
    o: &RunOptions,
    mode: Mode,
    s: &Scenario,
    per_process: PerProcess,
    out: &Path,
    hosts: (&HostOptions, bool),
) -> Result<LaunchConfig, Failure> {
    let (p, f) = (&o.processes, &o.failsafe);
    let external = external_agents(&p.external, s.n())?;
    let per_process = per_process.resolve(mode, s.dt, s.n());
    let hosts = self::hosts(hosts.0, hosts.1, s.n(), &external)?;
    // `auto` never spins, so --rt is decided before it is resolved.
    let rt = launch::rt::plan(p.rt, p.wait.fixed().as_slice())
        .map_err(|e| Failure::bad_input(anyhow!(e)))?;
    let scenario_file = prepare_out(out, s)?;
    let mut cfg = LaunchConfig {
        run_id: p.run_id.clone().unwrap_or_else(RunId::fresh),
        scenario_file,
        out: out.to_path_buf(),
        n: s.n(),
        mode,
        // Resolved below, once the agent processes are known.
        wait: Wait::Block,
        placement: Placement::default(),
        log_level: p.log_level.clone(),
        start_timeout: Duration::from_secs_f64(p.start_timeout),
        world: WorldOptions {
            watchdog_s: f.watchdog,
            brake_tau_s: f.brake_tau,
            bench: None,
        },
        agents: AgentOptions {
            per_process,
            hosts,
            ..AgentOptions::default()
        },
        external,
        viewer: o.live.foxglove.map(|addr| ViewerOptions { addr }),
        rt,
        steer_kernel_threads: !p.leave_kernel_threads,
    };
    // `auto` counts the agent processes this launcher starts, as they are: a group cut
    // around an external agent is two, the hosts' processes on this machine count too.
    let agent_processes = cfg.agent_processes().len();
    cfg.wait = p.wait.resolve(mode, s.dt, agent_processes, rt.is_some());
    let kind = match p.placement {
        PlacementKind::Auto => launch::auto::placement(
            mode,
            s.dt,
            s.n(),
            cfg.wait,
            agent_processes,
            launch::auto::cores(),
        ),
        k => k,
    };
    cfg.placement =
        Placement::new(kind).map_err(|e| Failure::bad_input(anyhow!("--placement: {e}")))?;
    Ok(cfg)
}

/// Say where to watch the run live, if a viewer is started (on stderr: stdout may be
/// the summary's JSON).
pub fn announce_viewer(cfg: &LaunchConfig) {
    if let Some(v) = &cfg.viewer {
        eprintln!(
            "swarm: live view: open Foxglove and connect to ws://{} (Foxglove WebSocket)",
            v.addr
        );
    }
}

/// `--agent-delay ID:US` (test only).
pub fn agent_delays(v: &[String], n: usize) -> Result<Vec<(u32, u64)>, Failure> {
    v.iter()
        .map(|d| {
            let bad = |why: &str| Failure::bad_input(anyhow!("--agent-delay `{d}`: {why}"));
            let (id, us) = d
                .split_once(':')
                .ok_or_else(|| bad("expected ID:MICROSECONDS"))?;
            let id: u32 = id.parse().map_err(|_| bad("bad agent id"))?;
            let us: u64 = us.parse().map_err(|_| bad("bad microseconds"))?;
            if id as usize >= n {
                return Err(bad(&format!("the scenario has {n} agents")));
            }
            Ok((id, us))
        })
        .collect()
}

/// `--external`: agent ids of the scenario, each once; ascending.
pub fn external_agents(ids: &[u32], n: usize) -> Result<Vec<u32>, Failure> {
    let mut v = ids.to_vec();
    v.sort_unstable();
    if let Some(w) = v.windows(2).find(|w| w[0] == w[1]) {
        return Err(Failure::bad_input(anyhow!(
            "--external: agent {} is given twice",
            w[0]
        )));
    }
    if let Some(&bad) = v.iter().find(|&&i| i as usize >= n) {
        return Err(Failure::bad_input(anyhow!(
            "--external {bad}: the scenario has {n} agents (0..{})",
            n.saturating_sub(1)
        )));
    }
    Ok(v)
}

/// Write the resolved scenario where every process reads it; returns its path.
pub fn prepare_out(out: &Path, s: &Scenario) -> Result<PathBuf> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating run folder {}", out.display()))?;
    let p = out.join(SCENARIO_FILE);
    std::fs::write(&p, s.resolved_toml()).with_context(|| format!("writing {}", p.display()))?;
    Ok(p)
}

/// `--hosts H` (with `--link-endpoint`; `remote_hosts`: only host 0 starts here): the
/// agents' split and host 0's endpoint, checked before anything starts.
fn hosts(
    o: &HostOptions,
    remote_hosts: bool,
    n: usize,
    external: &[u32],
) -> Result<Option<Hosts>, Failure> {
    if o.hosts < 2 {
        if o.link_endpoint.is_some() || remote_hosts {
            return Err(Failure::bad_input(anyhow!(
                "--link-endpoint and --remote-hosts need --hosts 2 or more"
            )));
        }
        return Ok(None);
    }
    if !external.is_empty() {
        return Err(Failure::bad_input(anyhow!(
            "--hosts and --external together are not supported (an external agent joins host 0's domain)"
        )));
    }
    // Before anything starts: the link is only there in the build with the feature.
    launch::spawn::binary("swarm-link").map_err(Failure::bad_input)?;
    let endpoint = match &o.link_endpoint {
        Some(e) => e.clone(),
        None => launch::hosts::free_loopback_endpoint()
            .map_err(|e| anyhow!("finding a free loopback port for the link: {e}"))?,
    };
    let mut hosts =
        Hosts::split(n, o.hosts as usize, &endpoint).map_err(|e| Failure::bad_input(anyhow!(e)))?;
    if remote_hosts {
        hosts.here = launch::hosts::Here::Home;
    }
    Ok(Some(hosts))
}
