//! Agents from outside the launcher (`--external`): what an outside process needs to
//! join the run (printed when the run starts), and the watch that fails the run, naming
//! the agent, when one never shows up within the start timeout or stays away that long.
//!
//! An external agent is present while its perception service has a subscriber (the
//! first port docs/wire.md asks an agent to create); the world itself waits for the
//! rest of its ports before tick 0.

use crate::config::LaunchConfig;
use contract::names::ServiceNames;
use contract::run_folder::IOX2_CONFIG_FILE;
use iceoryx2::prelude::{Node, PortFactory};
use std::path::Path;
use std::time::{Duration, Instant};
use transport::services::{self, Open, PerceptionService};
use transport::Ipc;

/// How often the watch looks before every external agent is there, and after.
const LOOK_STARTING: Duration = Duration::from_millis(50);
const LOOK_RUNNING: Duration = Duration::from_millis(500);

/// `3`, `1, 4`.
fn list(ids: &[u32]) -> String {
    ids.iter()
        .map(u32::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// What an outside process needs to take the external agents' places: the run id, the
/// scenario file, the iceoryx2 config, the mode, and a command that does it.
pub fn instructions(cfg: &LaunchConfig) -> String {
    let scenario =
        std::path::absolute(&cfg.scenario_file).unwrap_or_else(|_| cfg.scenario_file.clone());
    let id = cfg.run_id.as_str();
    let mut s = format!(
        "swarm: run {id}: agent(s) {} external: start them now (the world waits {:.0} s for them)\n",
        list(&cfg.external),
        cfg.start_timeout.as_secs_f64()
    );
    s += &format!("  run id         {id}\n");
    s += &format!("  scenario       {}\n", scenario.display());
    s += &format!(
        "  iceoryx2       0.10, the default config with global.prefix = \"{}\" and root-path = \"{}\" (docs/wire.md)\n",
        transport::node::run_prefix(id),
        transport::node::ROOT_PATH
    );
    let out = std::path::absolute(&cfg.out).unwrap_or_else(|_| cfg.out.clone());
    s += &format!(
        "  config file    {} (the same, as TOML)\n",
        out.join(IOX2_CONFIG_FILE).display()
    );
    s += &format!(
        "  inspect        cd {} && iox2 service list && iox2 node list   (iceoryx2-cli 0.10 on PATH: scripts/iox2-cli)\n",
        shell_word(&out)
    );
    s += &format!(
        "  mode           {} (wait {}: {})\n",
        cfg.mode,
        cfg.wait,
        if cfg.wait.needs_notify() {
            "the world notifies swarm/<ID>/agent/<i>/wake; notify swarm/<ID>/world/wake-external"
        } else {
            "nobody notifies; poll the perception"
        }
    );
    for &i in &cfg.external {
        s += &format!(
            "  agent {i:<8} SWARM_RUN_ID={id} SWARM_SCENARIO={} .venv/bin/python clients/python/swarm_agent.py --id {i}\n",
            shell_word(&scenario)
        );
    }
    s
}

/// `p` as one shell word.
fn shell_word(p: &Path) -> String {
    let t = p.display().to_string();
    if t.bytes()
        .all(|b| b.is_ascii_alphanumeric() || b"/._-+:=@".contains(&b))
    {
        t
    } else {
        format!("'{}'", t.replace('\'', r"'\''"))
    }
}

/// One external agent: its perception service once the world has made it, and since
/// when it has been absent.
struct Watched {
    id: u32,
    service: Option<PerceptionService>,
    absent_since: Option<Instant>,
    seen: bool,
}

/// Watches the external agents of a run from the launcher.
pub struct ExternalWatch {
    run_id: String,
    names: ServiceNames,
    timeout: Duration,
    agents: Vec<Watched>,
    started: Instant,
    next_look: Instant,
    // Declared last: the services above hold the node's resources.
    node: Option<Node<Ipc>>,
}

impl ExternalWatch {
    /// A watch of `cfg`'s external agents; `None` if it has none.
    pub fn new(cfg: &LaunchConfig) -> Option<Self> {
        if cfg.external.is_empty() {
            return None;
        }
        let now = Instant::now();
        Some(ExternalWatch {
            run_id: cfg.run_id.as_str().to_string(),
            names: ServiceNames::new(cfg.run_id.as_str()),
            timeout: cfg.start_timeout,
            agents: cfg
                .external
                .iter()
                .map(|&id| Watched {
                    id,
                    service: None,
                    absent_since: Some(now),
                    seen: false,
                })
                .collect(),
            started: now,
            next_look: now,
            node: None,
        })
    }

    /// Look (at most every 50 ms until all are there, every 0.5 s after); a reason to
    /// fail the run when an external agent never showed up within the start timeout, or
    /// has been away that long.
    pub fn round(&mut self) -> Option<String> {
        let now = Instant::now();
        if now >= self.next_look {
            self.look(now);
        }
        self.verdict(now)
    }

    /// Which external agents are there now.
    fn look(&mut self, now: Instant) {
        let all_seen = self.agents.iter().all(|a| a.seen);
        let every = if all_seen {
            LOOK_RUNNING
        } else {
            LOOK_STARTING
        };
        self.next_look = now + every;
        if self.node.is_none() {
            // The world may not have created anything yet; try again next round.
            self.node = transport::node::create_node(&self.run_id, "launcher").ok();
        }
        let Some(node) = self.node.as_ref() else {
            return;
        };
        if all_seen {
            // A killed agent's ports stay registered until someone removes its dead
            // node; without this its absence would never show.
            let _ = node.try_cleanup_dead_nodes();
        }
        for a in &mut self.agents {
            if a.service.is_none() {
                a.service = services::perception(node, &self.names, a.id, Open).ok();
            }
            let present = a
                .service
                .as_ref()
                .is_some_and(|s| s.dynamic_config().number_of_subscribers() > 0);
            match (present, a.absent_since) {
                (true, Some(_)) => {
                    a.absent_since = None;
                    eprintln!(
                        "swarm: external agent {} {}",
                        a.id,
                        if a.seen { "is back" } else { "connected" }
                    );
                    a.seen = true;
                }
                (false, None) => {
                    a.absent_since = Some(now);
                    eprintln!("swarm: external agent {} left the run", a.id);
                }
                _ => {}
            }
        }
    }

    /// The external agents not seen so far, as the reason a run fails, if any.
    pub fn never_seen(&self) -> Option<String> {
        let never: Vec<u32> = self
            .agents
            .iter()
            .filter(|a| !a.seen)
            .map(|a| a.id)
            .collect();
        (!never.is_empty()).then(|| {
            format!(
                "external agent(s) {} never showed up within {:.0} s (nothing subscribed to {})",
                list(&never),
                self.timeout.as_secs_f64(),
                never
                    .iter()
                    .map(|&i| self.names.perception(i))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    }

    /// Why the run must fail now, if it must.
    fn verdict(&self, now: Instant) -> Option<String> {
        if now.duration_since(self.started) > self.timeout {
            if let Some(never) = self.never_seen() {
                return Some(never);
            }
        }
        let gone: Vec<u32> = self
            .agents
            .iter()
            .filter(|a| {
                a.seen
                    && a.absent_since
                        .is_some_and(|s| now.duration_since(s) > self.timeout)
            })
            .map(|a| a.id)
            .collect();
        (!gone.is_empty()).then(|| {
            format!(
                "external agent(s) {} left the run and did not come back within {:.0} s",
                list(&gone),
                self.timeout.as_secs_f64()
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{AgentOptions, Mode, WorldOptions};
    use crate::placement::{Placement, PlacementKind};
    use crate::run_id::RunId;

    #[test]
    fn the_instructions_name_the_run_its_config_and_a_command_per_agent() {
        let cfg = LaunchConfig {
            run_id: RunId::parse("r-7").unwrap(),
            scenario_file: "/runs/a b/scenario.toml".into(),
            out: "/runs/a b".into(),
            n: 6,
            mode: Mode::Realtime,
            wait: transport::wait::Wait::Block,
            placement: Placement::new(PlacementKind::Default).unwrap(),
            log_level: None,
            start_timeout: Duration::from_secs(60),
            world: WorldOptions::default(),
            agents: AgentOptions::default(),
            external: vec![1, 4],
            viewer: None,
            rt: None,
            steer_kernel_threads: false,
        };
        let s = instructions(&cfg);
        assert!(
            s.starts_with("swarm: run r-7: agent(s) 1, 4 external"),
            "{s}"
        );
        assert!(s.contains("global.prefix = \"iox2_swarm_r-7_\""), "{s}");
        assert!(
            s.contains("  config file    /runs/a b/config/iceoryx2.toml (the same, as TOML)\n"),
            "{s}"
        );
        assert!(
            s.contains("  inspect        cd '/runs/a b' && iox2 service list && iox2 node list "),
            "{s}"
        );
        assert!(s.contains("mode           realtime (wait block"), "{s}");
        assert!(
            s.contains("SWARM_RUN_ID=r-7 SWARM_SCENARIO='/runs/a b/scenario.toml' .venv/bin/python clients/python/swarm_agent.py --id 4\n"),
            "{s}"
        );
        assert!(cfg.starts_agent(0) && !cfg.starts_agent(1) && !cfg.starts_agent(4));
    }
}
