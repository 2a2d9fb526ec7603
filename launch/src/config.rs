//! What a run is started with: the run id, the scenario file, the mode, the wait
//! strategy, the placement, the options of the world and of the agents, and the live
//! viewer if one is wanted.

use crate::placement::Placement;
use crate::run_id::RunId;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;
use transport::wait::Wait;

/// How the world paces the ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// The world waits for every command (deterministic, equals `swarm sim`).
    Lockstep,
    /// The world ticks on the wall clock at 1/dt and holds missed commands.
    Realtime,
}

impl Mode {
    /// `lockstep` or `realtime`, as the world's `--mode` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A wait strategy, or `auto`: the one measured best for the mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitChoice {
    Auto,
    Fixed(Wait),
}

impl WaitChoice {
    /// `auto`: hybrid in lockstep (fastest on 2 cores), block in realtime (least CPU,
    /// fewest misses).
    pub fn resolve(self, mode: Mode) -> Wait {
        match (self, mode) {
            (WaitChoice::Fixed(w), _) => w,
            (WaitChoice::Auto, Mode::Lockstep) => Wait::Hybrid {
                spin: transport::wait::HYBRID_SPIN,
            },
            (WaitChoice::Auto, Mode::Realtime) => Wait::Block,
        }
    }
}

impl FromStr for WaitChoice {
    type Err = anyhow::Error;
    /// `auto`, or a wait strategy: block, spin, hybrid, hybrid:<us>.
    fn from_str(s: &str) -> anyhow::Result<Self> {
        if s == "auto" {
            return Ok(WaitChoice::Auto);
        }
        s.parse()
            .map(WaitChoice::Fixed)
            .map_err(|e| anyhow::anyhow!("{e}, or auto"))
    }
}

/// The world's options beyond the common ones.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldOptions {
    /// Realtime: seconds without a valid command before an agent is braked (0: off).
    pub watchdog_s: f64,
    /// The failsafe's braking time constant (seconds).
    pub brake_tau_s: f64,
    /// Latency benchmark: the world writes `<file>.json` and `<file>.hlog`.
    pub bench: Option<PathBuf>,
}

impl Default for WorldOptions {
    fn default() -> Self {
        WorldOptions {
            watchdog_s: 1.0,
            brake_tau_s: 1.0,
            bench: None,
        }
    }
}

/// The agents' options beyond the common ones.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AgentOptions {
    /// Test only: agent id sleeps this many microseconds before each command.
    pub delay_us: Vec<(u32, u64)>,
    /// Soak: the compute delay a SIGUSR2 switches on (microseconds).
    pub slow_us: Option<u64>,
    /// Agents per process (0 or 1: one process per agent). Each agent keeps its own
    /// node, ports and deadline; the process is woken once a tick.
    pub per_process: usize,
}

/// The live Foxglove view of the run (`swarm run --foxglove`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ViewerOptions {
    /// Where the viewer serves the Foxglove WebSocket protocol.
    pub addr: SocketAddr,
}

/// How to start the processes of a run.
#[derive(Debug, Clone)]
pub struct LaunchConfig {
    pub run_id: RunId,
    /// The resolved scenario every process reads.
    pub scenario_file: PathBuf,
    /// The run folder.
    pub out: PathBuf,
    /// Agents.
    pub n: usize,
    pub mode: Mode,
    pub wait: Wait,
    pub placement: Placement,
    pub log_level: Option<String>,
    /// How long the processes wait for each other at start (and a restarted one to rejoin).
    pub start_timeout: Duration,
    pub world: WorldOptions,
    pub agents: AgentOptions,
    /// Agents the launcher does not start: processes from outside take their place
    /// (`--external`; docs/wire.md). Ascending, each below `n`.
    pub external: Vec<u32>,
    /// Start a live viewer too (and have the world publish its state for it).
    pub viewer: Option<ViewerOptions>,
    /// `--rt` where it is in force: SCHED_FIFO (and locked memory) in world, navigator
    /// and agents.
    pub rt: Option<crate::rt::RtPlan>,
}

impl LaunchConfig {
    /// Does the launcher start agent `i`'s process?
    pub fn starts_agent(&self, i: u32) -> bool {
        !self.external.contains(&i)
    }
}

impl LaunchConfig {
    /// The agent processes the launcher starts: the id range each one hosts, in id
    /// order. External agents are in none; a range they would split is cut around them
    /// (an external agent is always woken on its own wake event).
    pub fn agent_processes(&self) -> Vec<std::ops::RangeInclusive<u32>> {
        let k = self.agents.per_process.max(1);
        let mut out = Vec::new();
        for first in (0..self.n).step_by(k) {
            let ids = first as u32..=((first + k).min(self.n) - 1) as u32;
            let mut start = None;
            for i in ids.clone() {
                match (self.starts_agent(i), start) {
                    (true, None) => start = Some(i),
                    (false, Some(s)) => {
                        out.push(s..=i - 1);
                        start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = start {
                out.push(s..=*ids.end());
            }
        }
        out
    }

    /// The agents hosted by the process of `Role::Agent(first)`.
    pub fn hosted(&self, first: u32) -> std::ops::RangeInclusive<u32> {
        self.agent_processes()
            .into_iter()
            .find(|r| *r.start() == first)
            .unwrap_or(first..=first)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agent_processes_leave_out_the_external_agents() {
        let mut c = LaunchConfig {
            run_id: crate::run_id::RunId::parse("t-1").unwrap(),
            scenario_file: "/r/scenario.toml".into(),
            out: "/r".into(),
            n: 7,
            mode: Mode::Lockstep,
            wait: Wait::Block,
            placement: Placement::new(crate::placement::PlacementKind::Default).unwrap(),
            log_level: None,
            start_timeout: Duration::from_secs(60),
            world: WorldOptions::default(),
            agents: AgentOptions {
                per_process: 3,
                ..AgentOptions::default()
            },
            external: Vec::new(),
            viewer: None,
            rt: None,
        };
        assert_eq!(c.agent_processes(), vec![0..=2, 3..=5, 6..=6]);
        c.external = vec![1, 5];
        assert_eq!(c.agent_processes(), vec![0..=0, 2..=2, 3..=4, 6..=6]);
        c.agents.per_process = 1;
        assert_eq!(c.agent_processes(), vec![0..=0, 2..=2, 3..=3, 4..=4, 6..=6]);
        assert!(!c.starts_agent(5) && c.starts_agent(6));
    }

    #[test]
    fn auto_waits_by_mode_and_a_fixed_wait_stays() {
        let auto: WaitChoice = "auto".parse().unwrap();
        assert_eq!(auto.resolve(Mode::Lockstep).to_string(), "hybrid");
        assert_eq!(auto.resolve(Mode::Realtime), Wait::Block);
        let spin: WaitChoice = "spin".parse().unwrap();
        assert_eq!(spin.resolve(Mode::Lockstep), Wait::Spin);
        let h: WaitChoice = "hybrid:20".parse().unwrap();
        assert_eq!(h.resolve(Mode::Realtime).to_string(), "hybrid:20");
        let e = "sleepy".parse::<WaitChoice>().unwrap_err().to_string();
        assert!(e.contains("sleepy") && e.contains("auto"), "{e}");
    }
}
