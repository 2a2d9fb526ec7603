//! What `auto` picks for the agents per process and the wait strategy, from the mode,
//! the tick period, the number of agents and this machine's cores: the choices measured
//! best on a 2-vCPU machine (docs/performance.md, "Defaults").

use crate::config::Mode;
use std::str::FromStr;
use transport::wait::{Wait, HYBRID_SPIN, PACED_LEAD};

/// Ticks this short or shorter (500 Hz and up) are "fast": a wake-up per hop is a large
/// share of the period, so the agents must be polling when their perception comes.
pub const FAST_TICK_S: f64 = 0.002;

/// More agents than this share agent processes: in realtime one per core the world leaves
/// free, in lockstep one per core.
///
/// Each agent process is woken once a tick and wakes the world once, and on this VM a
/// wake-up costs about 35 us of CPU. At 100 Hz on 2 cores, 384 and 1000 agents in 2
/// processes cost 16-28 % less CPU per agent-tick than in 8, and in 1 process 9-17 % less
/// than in 2, with a lower tick latency too (the pairs in one bench run, twice each; 0
/// misses in all): the agents' parallel compute does not pay for the wake-ups
/// (docs/performance.md, "Agent processes per core", "One agent process beside the world").
/// Lockstep waits for the last agent of every tick, so there the agents compute on every
/// core.
pub const MANY_AGENTS: usize = 64;

/// The CPUs this process may run on.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |c| c.get())
}

/// `auto` agents per process for `n` agents: a realtime run with many agents or fast
/// ticks puts its agents in one process per core the world leaves free (two cores: one
/// agent process; fast ticks: the agents poll without taking the world's core); many
/// agents in lockstep get one process per core; otherwise a process per agent.
pub fn agents_per_process(mode: Mode, dt_s: f64, n: usize, cores: usize) -> usize {
    let beside_the_world = n > MANY_AGENTS || dt_s <= FAST_TICK_S;
    if mode == Mode::Realtime && beside_the_world && cores >= 2 {
        n.div_ceil(cores - 1).max(1)
    } else if n > MANY_AGENTS {
        n.div_ceil(cores.max(1))
    } else {
        1
    }
}

/// `auto` wait: hybrid in lockstep (fastest on 2 cores); in realtime, paced where the
/// ticks are fast, the agent processes fit on the cores beside the world's and the
/// processes run under SCHED_FIFO (`fifo`; under normal scheduling a polling agent gives
/// its core away a time slice at a time: 8 % of the ticks missed against 0.5 % with
/// block), else block (least CPU).
pub fn wait(mode: Mode, dt_s: f64, agent_processes: usize, cores: usize, fifo: bool) -> Wait {
    match mode {
        Mode::Lockstep => Wait::Hybrid { spin: HYBRID_SPIN },
        Mode::Realtime if fifo && dt_s <= FAST_TICK_S && agent_processes < cores => {
            Wait::Paced { lead: PACED_LEAD }
        }
        Mode::Realtime => Wait::Block,
    }
}

/// `auto` placement: agents that wait `paced` poll on CPUs of their own, away from the
/// world's (`split`: measured 1.3 us p50 from perception to agent against 30 us when the
/// kernel placed them). Fast realtime ticks of a few agents in one blocking process run
/// on one CPU (`one-core`), the kernel's movable threads kept off it
/// ([`crate::kthreads`]): no hop of the tick wakes another vCPU, and a reclaim thread of
/// the kernel that takes a millisecond every half second no longer lands on the swarm's
/// (at 1 kHz, 6 agents, 60 s: 6 agent misses against 120-168 on the kernel's placement;
/// tick p99 75-83 us against 125-131). Every other run lets the kernel decide.
pub fn placement(
    mode: Mode,
    dt_s: f64,
    n: usize,
    wait: Wait,
    agent_processes: usize,
    cores: usize,
) -> crate::placement::PlacementKind {
    use crate::placement::PlacementKind;
    let few_fast = mode == Mode::Realtime
        && dt_s <= FAST_TICK_S
        && n <= MANY_AGENTS
        && agent_processes == 1
        && wait == Wait::Block;
    match wait {
        Wait::Paced { .. } if cores >= 2 => PlacementKind::Split,
        _ if few_fast && cores >= 2 => PlacementKind::OneCore,
        _ => PlacementKind::Default,
    }
}

/// Agents per process as given: a number, or `auto`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PerProcess {
    Auto,
    Fixed(usize),
}

impl PerProcess {
    pub fn resolve(self, mode: Mode, dt_s: f64, n: usize) -> usize {
        match self {
            PerProcess::Fixed(k) => k,
            PerProcess::Auto => agents_per_process(mode, dt_s, n, cores()),
        }
    }
}

impl FromStr for PerProcess {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "auto" {
            return Ok(PerProcess::Auto);
        }
        match s.parse::<usize>() {
            Ok(k) if k >= 1 => Ok(PerProcess::Fixed(k)),
            _ => Err(format!(
                "`{s}` is not a number of agents (1 or more) or auto"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_realtime_ticks_put_the_agents_beside_the_world_and_pace_them() {
        // 1 kHz, 6 agents, 2 cores: one agent process, paced.
        let k = agents_per_process(Mode::Realtime, 0.001, 6, 2);
        assert_eq!(k, 6);
        let one = 6usize.div_ceil(k);
        let paced = Wait::Paced { lead: PACED_LEAD };
        assert_eq!(wait(Mode::Realtime, 0.001, one, 2, true), paced);
        // Without SCHED_FIFO the agents block.
        assert_eq!(wait(Mode::Realtime, 0.001, one, 2, false), Wait::Block);
        // Four cores: three processes of two.
        assert_eq!(agents_per_process(Mode::Realtime, 0.001, 6, 4), 2);
        // One core: nothing to spare; a process per agent, block.
        assert_eq!(agents_per_process(Mode::Realtime, 0.001, 6, 1), 1);
        assert_eq!(wait(Mode::Realtime, 0.001, 6, 1, true), Wait::Block);
    }

    #[test]
    fn slow_ticks_and_lockstep_keep_a_process_per_agent() {
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 6, 2), 1);
        assert_eq!(wait(Mode::Realtime, 0.01, 6, 2, true), Wait::Block);
        assert_eq!(agents_per_process(Mode::Lockstep, 0.001, 6, 2), 1);
        assert_eq!(
            wait(Mode::Lockstep, 0.001, 1, 2, true).to_string(),
            "hybrid"
        );
        // Fast ticks with more agent processes than the cores beside the world: block.
        assert_eq!(wait(Mode::Realtime, 0.001, 2, 2, true), Wait::Block);
    }

    #[test]
    fn paced_agents_get_cpus_of_their_own() {
        use crate::placement::{Placement, PlacementKind};
        let paced = Wait::Paced { lead: PACED_LEAD };
        let rt = Mode::Realtime;
        let p = Placement::for_cores(placement(rt, 0.001, 6, paced, 1, 2), 2).unwrap();
        assert_eq!(
            (p.name.as_str(), p.world.as_deref(), p.agents.as_deref()),
            ("split", Some("0"), Some("1"))
        );
        let p = Placement::for_cores(placement(rt, 0.01, 6, Wait::Block, 6, 2), 2).unwrap();
        assert_eq!(
            (p.name.as_str(), p.world, p.agents),
            ("default", None, None)
        );
        assert_eq!(placement(rt, 0.001, 6, paced, 1, 1), PlacementKind::Default);
    }

    #[test]
    fn a_few_agents_at_fast_ticks_in_one_blocking_process_share_one_cpu() {
        use crate::placement::PlacementKind::{Default, OneCore};
        let (rt, block) = (Mode::Realtime, Wait::Block);
        // The paper's six agents at 1 kHz without --rt: one process, block.
        assert_eq!(placement(rt, 0.001, 6, block, 1, 2), OneCore);
        assert_eq!(placement(rt, 0.002, 64, block, 1, 2), OneCore);
        // Slower ticks, more agents, more processes, lockstep, one core: the kernel's.
        assert_eq!(placement(rt, 0.0021, 6, block, 1, 2), Default);
        assert_eq!(placement(rt, 0.001, 65, block, 1, 2), Default);
        assert_eq!(placement(rt, 0.001, 6, block, 2, 4), Default);
        assert_eq!(placement(Mode::Lockstep, 0.001, 6, block, 1, 2), Default);
        assert_eq!(placement(rt, 0.001, 6, block, 1, 1), Default);
    }

    #[test]
    fn many_agents_share_the_cores_the_world_leaves_in_realtime_and_all_in_lockstep() {
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 1000, 2), 1000);
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 384, 2), 384);
        assert_eq!(agents_per_process(Mode::Lockstep, 0.01, 384, 2), 192);
        assert_eq!(agents_per_process(Mode::Lockstep, 0.01, 1000, 4), 250);
        assert_eq!(agents_per_process(Mode::Realtime, 0.001, 1000, 4), 334);
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 1000, 4), 334);
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 64, 2), 1);
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 65, 2), 65);
        assert_eq!(agents_per_process(Mode::Lockstep, 0.01, 65, 2), 33);
        // One core: nothing beside the world; every agent in the one process.
        assert_eq!(agents_per_process(Mode::Realtime, 0.01, 65, 1), 65);
    }

    #[test]
    fn a_number_or_auto() {
        assert_eq!("auto".parse(), Ok(PerProcess::Auto));
        assert_eq!("3".parse(), Ok(PerProcess::Fixed(3)));
        let e = "0".parse::<PerProcess>().unwrap_err();
        assert_eq!(e, "`0` is not a number of agents (1 or more) or auto");
        assert!("x".parse::<PerProcess>().is_err());
    }
}
