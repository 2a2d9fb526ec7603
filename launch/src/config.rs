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
    /// The world ticks on the wall clock at 1/dt and holds missed commands; it skips a
    /// tick begun a period late, and stops the run if still behind 1 s later.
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

/// A wait strategy, or `auto`: the one measured best for the mode, the tick and the
/// agent processes on this machine ([`crate::auto::wait`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitChoice {
    Auto,
    Fixed(Wait),
}

impl WaitChoice {
    /// The strategy of a run in `mode` with ticks of `dt_s` and `agent_processes`, under
    /// SCHED_FIFO or not (`fifo`).
    pub fn resolve(self, mode: Mode, dt_s: f64, agent_processes: usize, fifo: bool) -> Wait {
        match self {
            WaitChoice::Fixed(w) => w,
            WaitChoice::Auto => {
                crate::auto::wait(mode, dt_s, agent_processes, crate::auto::cores(), fifo)
            }
        }
    }

    /// The strategy when it is fixed (`None`: `auto`).
    pub fn fixed(self) -> Option<Wait> {
        match self {
            WaitChoice::Fixed(w) => Some(w),
            WaitChoice::Auto => None,
        }
    }
}

impl FromStr for WaitChoice {
    type Err = anyhow::Error;
    /// `auto`, or a wait strategy: block, spin, hybrid, hybrid:<us>, paced, paced:<us>.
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
    /// The hosts the agents are spread over (`--hosts`), each with its own iceoryx2
    /// domain and link; `None`: every agent on host 0, no link.
    pub hosts: Option<crate::hosts::Hosts>,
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
    /// Realtime on a placement that leaves CPUs free of the swarm (`one-core` on 2 or
    /// more): keep the kernel's movable threads off the swarm's CPUs for the run
    /// ([`crate::kthreads`]).
    pub steer_kernel_threads: bool,
}

impl LaunchConfig {
    /// Does the launcher start agent `i`'s process (not an external one, nor one of a
    /// host that runs elsewhere)?
    pub fn starts_agent(&self, i: u32) -> bool {
        !self.external.contains(&i)
            && self
                .agents
                .hosts
                .as_ref()
                .is_none_or(|h| h.starts_host(h.host_of(i)))
    }

    /// The process whose end is the run's end: the world, or on a far host its link.
    pub fn main_role(&self) -> crate::role::Role {
        match self.agents.hosts.as_ref().map(|h| h.here) {
            Some(crate::hosts::Here::Far(h)) => crate::role::Role::Link(h),
            _ => crate::role::Role::World,
        }
    }

    /// Does the launcher start the world and the navigator (not when it starts only a far
    /// host's processes)?
    pub fn starts_world(&self) -> bool {
        !matches!(
            self.agents.hosts.as_ref().map(|h| h.here),
            Some(crate::hosts::Here::Far(_))
        )
    }
}

impl LaunchConfig {
    /// The agent processes the launcher starts: the id range each one hosts, in id
    /// order. External agents are in none; a range they would split is cut around them
    /// (an external agent is always woken on its own wake event).
    pub fn agent_processes(&self) -> Vec<std::ops::RangeInclusive<u32>> {
        let k = self.agents.per_process.max(1);
        let mut out = Vec::new();
        // A process never spans two hosts: the groups restart at each host's first agent.
        let spans = match &self.agents.hosts {
            Some(h) => h.agents.clone(),
            None if self.n == 0 => Vec::new(),
            None => vec![0..=(self.n - 1) as u32],
        };
        let starts = spans.iter().flat_map(|r| {
            let (a, b) = (*r.start() as usize, *r.end() as usize + 1);
            (a..b).step_by(k).map(move |f| (f, b))
        });
        for (first, end) in starts {
            let ids = first as u32..=((first + k).min(end) - 1) as u32;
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

    /// The iceoryx2 domain of agent `i`'s process: its host's number (0 without hosts).
    pub fn domain_of(&self, i: u32) -> u32 {
        self.agents.hosts.as_ref().map_or(0, |h| h.host_of(i))
    }

    /// The wake groups the world is told of (`swarm-world --groups`): the agent processes
    /// of host 0 that host several agents, and the agents of every other host as one group
    /// (they follow host 0's, up to the last agent): host 0's link forwards them,
    /// woken once a tick after the last of their perceptions.
    pub fn world_groups(&self) -> Vec<std::ops::RangeInclusive<u32>> {
        let mut groups: Vec<_> = self
            .agent_processes()
            .into_iter()
            .filter(|r| r.end() > r.start() && self.domain_of(*r.start()) == 0)
            .collect();
        if let Some(h) = &self.agents.hosts {
            groups.push(*h.agents[1].start()..=*h.agents[h.count() - 1].end());
        }
        groups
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

    /// A lockstep config of `n` agents, `per_process` to a process, on `hosts`.
    fn config(n: usize, per_process: usize, hosts: Option<crate::hosts::Hosts>) -> LaunchConfig {
        LaunchConfig {
            run_id: crate::run_id::RunId::parse("t-1").unwrap(),
            scenario_file: "/r/scenario.toml".into(),
            out: "/r".into(),
            n,
            mode: Mode::Lockstep,
            wait: Wait::Block,
            placement: Placement::new(crate::placement::PlacementKind::Default).unwrap(),
            log_level: None,
            start_timeout: Duration::from_secs(60),
            world: WorldOptions::default(),
            agents: AgentOptions {
                per_process,
                hosts,
                ..AgentOptions::default()
            },
            external: Vec::new(),
            viewer: None,
            rt: None,
            steer_kernel_threads: false,
        }
    }

    #[test]
    fn agent_processes_leave_out_the_external_agents() {
        let mut c = config(7, 3, None);
        assert_eq!(c.agent_processes(), vec![0..=2, 3..=5, 6..=6]);
        c.external = vec![1, 5];
        assert_eq!(c.agent_processes(), vec![0..=0, 2..=2, 3..=4, 6..=6]);
        c.agents.per_process = 1;
        assert_eq!(c.agent_processes(), vec![0..=0, 2..=2, 3..=3, 4..=4, 6..=6]);
        assert!(!c.starts_agent(5) && c.starts_agent(6));
    }

    #[test]
    fn with_hosts_no_process_spans_two_hosts_and_far_hosts_are_world_groups() {
        let hosts = crate::hosts::Hosts::split(7, 2, "tcp/127.0.0.1:7447").unwrap();
        let mut c = config(7, 3, Some(hosts));
        // Host 0 has 0-3, host 1 has 4-6.
        assert_eq!(c.agent_processes(), vec![0..=2, 3..=3, 4..=6]);
        assert_eq!(c.world_groups(), vec![0..=2, 4..=6]);
        assert_eq!((c.domain_of(3), c.domain_of(4)), (0, 1));
        c.agents.per_process = 1;
        assert_eq!(c.agent_processes().len(), 7);
        assert_eq!(c.world_groups(), vec![4..=6]);
        c.agents.hosts = None;
        assert_eq!(c.world_groups(), vec![]);
        assert_eq!(c.domain_of(6), 0);
    }

    #[test]
    fn auto_waits_by_mode_and_a_fixed_wait_stays() {
        let auto: WaitChoice = "auto".parse().unwrap();
        assert_eq!(
            auto.resolve(Mode::Lockstep, 0.01, 6, false).to_string(),
            "hybrid"
        );
        assert_eq!(auto.resolve(Mode::Realtime, 0.01, 6, true), Wait::Block);
        let spin: WaitChoice = "spin".parse().unwrap();
        assert_eq!(spin.resolve(Mode::Lockstep, 0.01, 6, false), Wait::Spin);
        let h: WaitChoice = "hybrid:20".parse().unwrap();
        assert_eq!(
            h.resolve(Mode::Realtime, 0.001, 1, true).to_string(),
            "hybrid:20"
        );
        let p: WaitChoice = "paced:150".parse().unwrap();
        assert_eq!(
            p.resolve(Mode::Realtime, 0.01, 6, false).to_string(),
            "paced:150"
        );
        assert_eq!(auto.fixed(), None);
        assert_eq!(p.fixed().map(|w| w.to_string()), Some("paced:150".into()));
        let e = "sleepy".parse::<WaitChoice>().unwrap_err().to_string();
        assert!(e.contains("sleepy") && e.contains("auto"), "{e}");
    }
}
