//! `swarm run`: the multi-process swarm. Arguments -> launch settings -> the launch
//! library's supervision (with a progress line and, if asked, agent restarts) -> the
//! summary.

use crate::cli::{OnAgentExit, RunArgs};
use crate::progress::Progress;
use crate::{finish, launching, load, CmdResult};
use contract::progress::Progress as WorldProgress;
use launch::{supervise, Ended, Role, Supervisor, Swarm};

/// `swarm run`'s part of the supervision: the progress line and agent restarts.
struct RunView {
    on_agent_exit: OnAgentExit,
    progress: Option<Progress>,
    ticks: u64,
}

impl Supervisor for RunView {
    fn on_progress(&mut self, p: &WorldProgress) {
        if let Some(line) = &mut self.progress {
            let min_d = p.min_distance.map_or("?".into(), |d| format!("{d:.4}"));
            let extra = format!("misses {} min_d {min_d} contacts {}", p.misses, p.contacts);
            line.update(p.tick, self.ticks, &extra);
        }
    }

    fn on_exit(&mut self, swarm: &mut Swarm, e: &Ended, what: &str) -> bool {
        let nl = if self.progress.is_some() { "\n" } else { "" };
        eprintln!("{nl}swarm: {} (pid {}) {what}", e.role.label(), e.pid);
        if self.on_agent_exit == OnAgentExit::Restart && matches!(e.role, Role::Agent(_)) {
            match swarm.restart(e.role) {
                Ok(pid) => {
                    tracing::warn!(role = e.role.label(), pid, "restarted");
                    return true;
                }
                Err(err) => tracing::error!("restarting {}: {err:#}", e.role.label()),
            }
        }
        false
    }

    fn on_stop(&mut self, _swarm: &mut Swarm) {
        if let Some(line) = &mut self.progress {
            line.finish();
        }
    }
}

/// What the other machines run to join (`--remote-hosts`), on stderr.
fn announce_remote_hosts(cfg: &launch::LaunchConfig) {
    let Some(h) = cfg
        .agents
        .hosts
        .as_ref()
        .filter(|h| h.here == launch::hosts::Here::Home)
    else {
        return;
    };
    eprintln!(
        "swarm: run {} waits {:.0} s for {}; copy {} to each and run there:",
        cfg.run_id,
        cfg.start_timeout.as_secs_f64(),
        match h.count() {
            2 => "host 1".to_string(),
            k => format!("hosts 1-{}", k - 1),
        },
        cfg.scenario_file.display()
    );
    for (k, r) in h.agents.iter().enumerate().skip(1) {
        eprintln!(
            "  swarm host --connect {} --run-id {} --scenario scenario.toml --host {k} --agents {}",
            h.endpoint,
            cfg.run_id,
            launch::hosts::range_text(r)
        );
    }
    if h.endpoint.contains("0.0.0.0") {
        eprintln!("  (with this machine's address in place of 0.0.0.0)");
    }
}

pub fn run(a: &RunArgs) -> CmdResult {
    let s = load::load(&a.scenario)?;
    let delays = launching::agent_delays(&a.agent_delay, s.n())?;
    let out = a
        .common
        .output
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("run", &s.name));
    let hosts = (&a.hosts, a.remote_hosts);
    let mut cfg =
        launching::launch_config(&a.common, a.mode, &s, a.agents_per_process, &out, hosts)?;
    cfg.agents.delay_us = delays;
    let json = a.common.output.json;
    let mut view = RunView {
        on_agent_exit: a.on_agent_exit,
        progress: (!json).then(|| Progress::new(&format!("run [{}]", a.mode))),
        ticks: s.ticks,
    };
    launching::announce_viewer(&cfg);
    announce_remote_hosts(&cfg);
    let viewer = cfg.viewer.is_some();
    let per_process = cfg.agents.per_process;
    let links = cfg
        .agents
        .hosts
        .as_ref()
        .map_or(0, |h| h.links_here().len());
    let here = (0..s.n() as u32).filter(|&i| cfg.starts_agent(i)).count();
    let elsewhere = s.n() - here - cfg.external.len();
    let o = supervise(cfg, &mut view, None)?;
    let (summary, code) = finish::finish(&o, &out, &s, a.mode, per_process)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{}", summary.human());
        let ext = &a.common.processes.external;
        println!(
            "  processes      {} (world, navigator, {}{}{} agents{}){}",
            summary.processes.as_ref().map_or(0, Vec::len),
            if viewer { "viewer, " } else { "" },
            match links {
                0 => String::new(),
                1 => "1 link, ".into(),
                h => format!("{h} links, "),
            },
            here,
            match (per_process, here.div_ceil(per_process)) {
                (1, _) => String::new(),
                (_, 1) => " in 1 process".to_string(),
                (_, p) => format!(" in {p} processes"),
            },
            if ext.is_empty() {
                String::new()
            } else {
                format!(" + {} external agent(s)", ext.len())
            } + &match elsewhere {
                0 => String::new(),
                k => format!(" + {k} agents on the other hosts"),
            }
        );
        println!("  run folder     {}", out.display());
    }
    if let Some(f) = o.ending.reason() {
        eprintln!("swarm: run stopped: {f}");
    }
    Ok(crate::cmd_plot::after_run(
        &out,
        a.common.figures,
        code,
        json,
    ))
}
