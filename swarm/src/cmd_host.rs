//! `swarm host`: this machine as host h of a run whose world is on another machine
//! (`swarm run --hosts H --remote-hosts`): host h's link and agent processes, in iceoryx2
//! domain h, supervised until the run's stop has come through the link.

use crate::cli::HostArgs;
use crate::{load, CmdResult, Failure};
use anyhow::{anyhow, Context};
use launch::{
    supervise, AgentOptions, Ending, Hosts, LaunchConfig, Mode, Placement, PlacementKind,
    Unsupervised, WorldOptions,
};
use shared::scenario::Scenario;
use std::time::Duration;

pub fn host(a: &HostArgs) -> CmdResult {
    let path = &a.scenario;
    let text = launch::scenario_file::read(path).map_err(|e| Failure::bad_input(anyhow!(e)))?;
    let s = Scenario::parse(&text, &[])
        .map_err(|e| Failure::bad_input(anyhow!("scenario {}: {e}", path.display())))?;
    let n = s.n() as u32;
    if *a.agents.end() >= n {
        return Err(Failure::bad_input(anyhow!(
            "--agents {}: the scenario has {n} agents (0..{})",
            launch::hosts::range_text(&a.agents),
            n - 1
        )));
    }
    let hosts = Hosts::far(a.host, a.agents.clone(), &a.connect)
        .map_err(|e| Failure::bad_input(anyhow!(e)))?;
    launch::spawn::binary("swarm-link").map_err(Failure::bad_input)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| load::default_out(&format!("host{}", a.host), &s.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let scenario_file =
        std::fs::canonicalize(path).with_context(|| format!("locating {}", path.display()))?;
    let cfg = LaunchConfig {
        run_id: a.run_id.clone(),
        scenario_file,
        out: out.clone(),
        n: n as usize,
        // The world's mode is host 0's; the agents and the link do not take one.
        mode: Mode::Lockstep,
        wait: a.wait,
        placement: Placement::new(PlacementKind::Default)?,
        log_level: a.log_level.clone(),
        start_timeout: Duration::from_secs_f64(a.start_timeout),
        world: WorldOptions::default(),
        agents: AgentOptions {
            per_process: a.agents_per_process as usize,
            hosts: Some(hosts),
            ..AgentOptions::default()
        },
        external: Vec::new(),
        viewer: None,
        // A joining host runs with normal scheduling (`--rt` is host 0's option).
        rt: None,
        steer_kernel_threads: false,
    };
    let agents = launch::hosts::range_text(&a.agents);
    eprintln!(
        "swarm: host {} of run {}: agents {agents}, joining {} (logs in {})",
        a.host,
        a.run_id,
        a.connect,
        out.join(contract::run_folder::LOGS_DIR).display()
    );
    let o = supervise(cfg, &mut Unsupervised, None)?;
    let took = o.all_stopped.duration_since(o.started).as_secs_f64();
    match o.ending {
        Ending::Complete => {
            println!(
                "host {}: agents {agents} ran until the run's stop ({:.2} s); {} processes",
                a.host,
                took,
                o.processes.len()
            );
            Ok(crate::exit::OK)
        }
        Ending::Failed(f) => Err(Failure {
            code: crate::exit::FAILED,
            error: anyhow!("host {}: {f}", a.host),
        }),
        Ending::Signalled(sig) => {
            eprintln!(
                "swarm: host {} stopped by {}",
                a.host,
                transport::signals::name(sig)
            );
            Ok(crate::exit::INTERRUPTED)
        }
    }
}
