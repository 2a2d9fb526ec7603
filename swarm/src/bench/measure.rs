//! One configuration of `swarm bench`: its scenario (the lattice at the bench rate), its
//! run as the real swarm through the launch library (the world fills its histograms,
//! the launcher counts CPU per role; realtime: the machine probe runs beside it and the
//! processes' PSS is sampled near the end), and its row of `bench.json`.

use super::probe::{Probe, ThreadWakes};
use super::stalls::{self, Wakes};
use crate::launching::prepare_out;
use crate::{load, Failure};
use anyhow::{bail, Context, Result};
use contract::bench::{
    BenchResult, ByUnexplained, CpuPerAgentTick, CpuSeconds, Floor, Hop, Hops, LateCommands,
    LinkLatency, MissedTicks, ProbeStats, PssKb, Ratio, Tally, UnexplainedTick, WorldBench,
    MAX_UNEXPLAINED_TICKS,
};
use contract::events::Event;
use contract::progress::Progress;
use contract::run_folder::{EVENTS_FILE, LINK_LATENCY_FILE};
use hdrhistogram::Histogram;
use launch::reap::Cpu;
use launch::{
    read_summary, supervise, AgentOptions, Hosts, LaunchConfig, Mode, Placement, Role, RtPlan,
    RunId, Supervisor, Swarm, WorldOptions,
};
use shared::scenario::Scenario;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Duration;
use transport::time::mono_ns;
use transport::wait::Wait;

/// The scenario of a benchmark with n agents: the lattice at the bench rate.
pub fn bench_scenario(n: usize, rate: f64, ticks: u64) -> Result<Scenario, Failure> {
    let dt = 1.0 / rate;
    let box_size = (13.0 * (n as f64).sqrt()).max(30.0);
    let sets = vec![
        format!("initial.count={n}"),
        format!("initial.box_size={box_size:?}"),
        format!("run.dt={dt:?}"),
        format!("run.duration={:?}", ticks as f64 * dt),
        "run.record_every=100".to_string(),
    ];
    let mut s = load::parse("lattice-50", &sets)?;
    // The duration went through floating point: fix the tick count exactly.
    s.ticks = ticks;
    Ok(s)
}

/// One configuration to run.
pub struct Config<'a> {
    pub run_id: RunId,
    pub scenario: &'a Scenario,
    pub mode: Mode,
    pub wait: Wait,
    pub placement: &'a Placement,
    /// Its run folder.
    pub dir: PathBuf,
    /// The world writes `<bench_base>.json` and `.hlog`.
    pub bench_base: PathBuf,
    /// Agents started from outside (`--external`).
    pub external: &'a [u32],
    /// Agents that sleep before each command, and how long (us; `--agent-delay`).
    pub agent_delays: &'a [(u32, u64)],
    /// `--rt` where it is in force.
    pub rt: Option<RtPlan>,
    /// Keep the kernel's movable threads off a realtime configuration's own CPUs.
    pub steer_kernel_threads: bool,
    /// Agents to an agent process (`--agents-per-process`).
    pub per_process: usize,
    /// Hosts the agents are split over on this machine (placement `remote`: 2), 1 for none.
    pub hosts: usize,
}

/// What one configuration measured.
pub struct Measured {
    pub world: WorldBench,
    /// The agents' deadline misses as the world's summary counts them.
    pub agent_deadline_misses: Option<u64>,
    pub cpu: Cpu,
    pub wall_s: f64,
    pub steal_percent: Option<f64>,
    /// The kernel threads kept off the swarm's CPUs (`None`: not steered).
    pub kernel_threads_moved: Option<Vec<String>>,
    /// Realtime: what the probe saw over the recorded ticks.
    pub probe: Option<Probed>,
    pub pss_kb: Option<PssKb>,
    /// The first and the last CPU sample while the swarm ticked.
    cpu_ticking: (Option<CpuSample>, Option<CpuSample>),
    /// Over hosts: what the links added (host 0's link's `link-latency.json`).
    pub link: Option<LinkLatency>,
}

/// The machine probe over one realtime configuration's recorded ticks.
pub struct Probed {
    pub stats: ProbeStats,
    /// Wake-up lateness (ns), for the floors over every configuration.
    pub lateness: Histogram<u64>,
    /// `None`: the world reported no tick-0 time (a run shorter than its first progress
    /// report), so its ticks cannot be placed in time.
    pub misses_unexplained: Option<u64>,
    /// The same against wake-ups half a period late or more.
    pub misses_without_half_stall: Option<u64>,
    /// The world's late commands of the recorded ticks by where their deadline passed
    /// (`None` as for `misses_unexplained`).
    pub late: Option<LateCommands>,
    /// The recorded missed ticks by how the world began them (`None` likewise).
    pub missed: Option<MissedTicks>,
    /// The unexplained ticks with the probe's latest wake-up near each.
    pub unexplained: Vec<UnexplainedTick>,
}

/// Watches a benchmark run: tick 0's time from the world's progress, and the PSS of every
/// process once 90 % of the ticks are due.
struct Watch {
    dt_ns: u64,
    ticks: u64,
    sample_pss: bool,
    start_ns: Option<u64>,
    pss_kb: Option<PssKb>,
    /// CPU samples from the world's progress: no sample before this tick.
    warmup: u64,
    /// The tick of the last progress report, and whether it has been sampled.
    progress_tick: Option<u64>,
    sampled: bool,
    /// The first sample after the warm-up, and the latest one.
    cpu_first: Option<CpuSample>,
    cpu_last: Option<CpuSample>,
    /// The ticks done so far, on stderr (in place on a terminal, else every few seconds).
    line: crate::progress::Progress,
}

/// The CPU seconds of the run's processes at one progress report, and the times their
/// threads were put on a CPU.
#[derive(Debug, Clone, Copy)]
struct CpuSample {
    tick: u64,
    world: f64,
    agents: f64,
    all: f64,
    world_runs: u64,
    all_runs: u64,
}

impl Supervisor for Watch {
    fn on_progress(&mut self, p: &Progress) {
        self.start_ns.get_or_insert(p.start_ns);
        if self.progress_tick != Some(p.tick) {
            self.progress_tick = Some(p.tick);
            self.sampled = false;
        }
        let misses = format!("misses {}", p.misses);
        self.line.update(p.tick, self.ticks, &misses);
    }

    fn on_stop(&mut self, _swarm: &mut Swarm) {
        self.line.finish();
    }

    fn round(&mut self, swarm: &mut Swarm) -> Option<String> {
        if let (true, None, Some(start)) = (self.sample_pss, self.pss_kb, self.start_ns) {
            if mono_ns() >= start + self.ticks * self.dt_ns / 10 * 9 {
                self.pss_kb = Some(pss_of(swarm));
            }
        }
        if let (Some(tick), false) = (self.progress_tick, self.sampled) {
            self.sampled = true;
            if tick >= self.warmup && tick < self.ticks {
                let s = cpu_of(swarm, tick);
                self.cpu_first.get_or_insert(s);
                self.cpu_last = Some(s);
            }
        }
        None
    }
}

/// The CPU seconds the running processes have used so far, by role.
fn cpu_of(swarm: &Swarm, tick: u64) -> CpuSample {
    let mut s = CpuSample {
        tick,
        world: 0.0,
        agents: 0.0,
        all: 0.0,
        world_runs: 0,
        all_runs: 0,
    };
    for (role, pid) in swarm.running_roles() {
        let cpu = launch::procfs::cpu_use(pid).unwrap_or_default();
        match role {
            Role::World => {
                s.world += cpu.seconds;
                s.world_runs += cpu.runs;
            }
            Role::Agent(_) => s.agents += cpu.seconds,
            Role::Viewer => continue,
            Role::Navigator | Role::Link(_) => {}
        }
        s.all += cpu.seconds;
        s.all_runs += cpu.runs;
    }
    s
}

/// CPU per agent-tick between two samples, beside the compute floor per agent-tick (the
/// mean of the in-process simulator's CPU per tick in the passes before and after, `[us;
/// 2]`), against the paced pass's (realtime: the same ticks at the period, per tick) and
/// (given the machine probe's CPU per wake-up) what the runs' wake-ups alone cost;
/// `None` without two samples a tick apart or if a process was restarted between them.
fn per_agent_tick(
    first: Option<CpuSample>,
    last: Option<CpuSample>,
    n: usize,
    cpu_floor_tick_us: [f64; 2],
    cpu_paced_tick_us: Option<f64>,
    cpu_per_wake_us: Option<f64>,
) -> Option<CpuPerAgentTick> {
    let (a, b) = (first?, last?);
    let ticks = b.tick.checked_sub(a.tick).filter(|&t| t > 0)?;
    if b.all < a.all || b.all_runs < a.all_runs {
        return None;
    }
    let per = |x: f64, y: f64| (y - x) * 1e6 / (ticks as f64 * n as f64);
    let per_tick = |x: u64, y: u64| y.saturating_sub(x) as f64 / ticks as f64;
    let [before, after] = cpu_floor_tick_us.map(|us| us / n as f64);
    let floor_us = (before + after) / 2.0;
    let all_us = per(a.all, b.all);
    let runs_per_tick = per_tick(a.all_runs, b.all_runs);
    let paced_us = cpu_paced_tick_us.map(|us| us / n as f64);
    Some(CpuPerAgentTick {
        ticks,
        all_us,
        world_us: per(a.world, b.world),
        agents_us: per(a.agents, b.agents),
        floor_us,
        floor_before_us: Some(before),
        floor_after_us: Some(after),
        to_floor: all_us / floor_us,
        floor_paced_us: paced_us,
        to_paced_floor: paced_us.map(|p| all_us / p),
        runs_per_tick: Some(runs_per_tick),
        world_runs_per_tick: Some(per_tick(a.world_runs, b.world_runs)),
        wakes_us: cpu_per_wake_us.map(|w| runs_per_tick * w / n as f64),
    })
}

/// The PSS of the running processes, by role (the viewer's and any link's are left out).
fn pss_of(swarm: &Swarm) -> PssKb {
    let mut p = PssKb {
        world: 0,
        navigator: 0,
        agents_total: 0,
        agent_processes: 0,
    };
    for (role, pid) in swarm.running_roles() {
        let kb = launch::procfs::pss_kb(pid).unwrap_or(0);
        match role {
            Role::World => p.world += kb,
            Role::Navigator => p.navigator += kb,
            Role::Agent(_) => {
                p.agents_total += kb;
                p.agent_processes += 1;
            }
            Role::Viewer | Role::Link(_) => {}
        }
    }
    p
}

/// The ticks of `dir`'s `events.jsonl` at which some agent missed its deadline.
fn missed_ticks(dir: &Path) -> Result<Vec<u64>> {
    let path = dir.join(EVENTS_FILE);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    Ok(text
        .lines()
        .filter_map(|l| match serde_json::from_str::<Event>(l) {
            Ok(Event::DeadlineMiss { tick, .. }) => Some(tick),
            _ => None,
        })
        .collect())
}

/// The probe's figures over the recorded ticks `warmup..warmup + ticks` of a run whose
/// tick 0 was due at `start_ns` (unknown: every wake-up the probe made).
fn probed(
    threads: &[ThreadWakes],
    fifo_priority: Option<u8>,
    start_ns: Option<u64>,
    world: &WorldBench,
    dt_ns: u64,
    missed: &[u64],
) -> Probed {
    let wakes: Vec<Wakes<'_>> = threads.iter().map(ThreadWakes::wakes).collect();
    let dropped: u64 = threads.iter().map(|t| t.dropped).sum();
    if dropped > 0 {
        eprintln!("swarm bench: the machine probe kept no record of its last {dropped} wake-up(s) (buffer full)");
    }
    let (from, to) = match start_ns {
        Some(s) => (
            s + world.warmup_ticks * dt_ns,
            s + (world.warmup_ticks + world.ticks) * dt_ns,
        ),
        None => (0, u64::MAX),
    };
    let lateness = stalls::lateness(&wakes, from, to);
    let stalls = stalls::stalls(&wakes, from, to, dt_ns);
    let half_stalls = stalls::stalls(&wakes, from, to, dt_ns / 2);
    let recorded = world.warmup_ticks..world.warmup_ticks + world.ticks;
    let unexplained = |by: &[stalls::Stall]| {
        start_ns.map(|s| {
            let in_window = missed.iter().copied().filter(|k| recorded.contains(k));
            stalls::unexplained_ticks(in_window, s, dt_ns, by)
        })
    };
    let unexplained_ticks = unexplained(&stalls);
    let misses_unexplained = unexplained_ticks.as_ref().map(|t| t.len() as u64);
    let misses_without_half_stall = unexplained(&half_stalls).map(|t| t.len() as u64);
    let period = world.period_us;
    let late: Option<LateCommands> = unexplained_ticks.as_ref().map(|ticks| {
        by_unexplained(&world.late_commands, ticks, |c| {
            (c.tick, c.passed_in(period))
        })
    });
    let near = match (start_ns, &unexplained_ticks) {
        (Some(s), Some(ticks)) => probe_near(&wakes, ticks, s, dt_ns),
        _ => Vec::new(),
    };
    let missed: Option<MissedTicks> = unexplained_ticks.as_ref().map(|ticks| {
        by_unexplained(&world.missed_ticks, ticks, |t| {
            (t.tick, t.world_start(period))
        })
    });
    let us = |ns: u64| ns as f64 / 1e3;
    let stats = ProbeStats {
        threads: threads.len(),
        wakes: lateness.len(),
        p50_us: us(lateness.value_at_quantile(0.5)),
        p99_us: us(lateness.value_at_quantile(0.99)),
        max_us: us(lateness.max()),
        stalls: stalls.len() as u64,
        fifo_priority,
        cpu_per_wake_us: cpu_per_wake_us(threads),
    };
    Probed {
        stats,
        lateness,
        misses_unexplained,
        misses_without_half_stall,
        late,
        missed,
        unexplained: near,
    }
}

/// Each unexplained tick (tick `k` from `start_ns + k dt_ns` to its deadline) with the
/// latest wake-up of each probe thread due from a period before it to its deadline.
fn probe_near(
    wakes: &[Wakes<'_>],
    ticks: &BTreeSet<u64>,
    start_ns: u64,
    dt_ns: u64,
) -> Vec<UnexplainedTick> {
    let us = |ns: u64| ns as f64 / 1e3;
    ticks
        .iter()
        .take(MAX_UNEXPLAINED_TICKS)
        .map(|&k| {
            let begin = start_ns + k * dt_ns;
            UnexplainedTick {
                tick: k,
                probe_worst_us: wakes
                    .iter()
                    .map(|w| {
                        us(stalls::worst_within(
                            w,
                            begin.saturating_sub(dt_ns),
                            begin + dt_ns,
                        ))
                    })
                    .collect(),
            }
        })
        .collect()
}

/// `items` counted by their kind, all and those of the `unexplained` ticks;
/// `tick_kind`: an item's tick and kind.
fn by_unexplained<T, C>(
    items: &[T],
    unexplained: &BTreeSet<u64>,
    tick_kind: impl Fn(&T) -> (u64, C::Kind),
) -> ByUnexplained<C>
where
    C: Tally + Default,
    C::Kind: Copy,
{
    let mut b = ByUnexplained::<C>::default();
    for it in items {
        let (tick, kind) = tick_kind(it);
        b.count(kind, unexplained.contains(&tick));
    }
    b
}

/// The probe threads' CPU time per wake-up (us), over all of them.
fn cpu_per_wake_us(threads: &[ThreadWakes]) -> Option<f64> {
    let wakes: u64 = threads
        .iter()
        .map(|t| t.late_ns.len() as u64 + t.dropped)
        .sum();
    let cpu_ns: u64 = threads.iter().map(|t| t.cpu_ns).sum();
    (wakes > 0).then(|| cpu_ns as f64 / wakes as f64 / 1e3)
}

/// Run one configuration of the swarm to its end.
pub fn run_config(c: &Config<'_>) -> Result<Measured> {
    let s = c.scenario;
    let cfg = LaunchConfig {
        run_id: c.run_id.clone(),
        scenario_file: prepare_out(&c.dir, s)?,
        out: c.dir.clone(),
        n: s.n(),
        mode: c.mode,
        wait: c.wait,
        placement: c.placement.clone(),
        log_level: None,
        start_timeout: Duration::from_secs(60),
        world: WorldOptions {
            watchdog_s: 0.0,
            bench: Some(c.bench_base.clone()),
            ..WorldOptions::default()
        },
        agents: AgentOptions {
            per_process: c.per_process,
            delay_us: c.agent_delays.to_vec(),
            ..AgentOptions::default()
        },
        external: c.external.to_vec(),
        viewer: None,
        rt: c.rt,
        steer_kernel_threads: c.steer_kernel_threads,
    };
    let mut cfg = cfg;
    if c.hosts > 1 {
        let endpoint = launch::hosts::free_loopback_endpoint()
            .map_err(|e| anyhow::anyhow!("finding a free loopback port for the link: {e}"))?;
        cfg.agents.hosts =
            Some(Hosts::split(s.n(), c.hosts, &endpoint).map_err(|e| anyhow::anyhow!(e))?);
    }
    // Start-up (n processes) may take long on a loaded machine; then ten times the nominal.
    let limit = Duration::from_secs(90) + Duration::from_secs_f64(10.0 * s.ticks as f64 * s.dt);
    let realtime = c.mode == Mode::Realtime;
    let dt_ns = (s.dt * 1e9).round() as u64;
    let mut watch = Watch {
        dt_ns,
        ticks: s.ticks,
        sample_pss: realtime,
        start_ns: None,
        pss_kb: None,
        warmup: (s.ticks / 20).min(200),
        progress_tick: None,
        sampled: false,
        cpu_first: None,
        cpu_last: None,
        line: crate::progress::Progress::new("      ticks"),
    };
    let probe = if realtime {
        let fifo = c.rt.map(|_| transport::rt::PROBE_PRIORITY);
        let period = super::probe::period_for(Duration::from_nanos(dt_ns));
        // Room for the ticks and a minute of start-up.
        let expected = ((s.ticks as f64 * s.dt + 60.0) / period.as_secs_f64()) as usize;
        let lead = world::runtime::spin_start_for(c.wait, s.dt);
        let phases = super::probe::phases(Duration::from_nanos(dt_ns), lead);
        Some(Probe::start(period, &phases, fifo, expected)?)
    } else {
        None
    };
    let supervised = supervise(cfg, &mut watch, Some(limit));
    let probe = probe.map(|p| (p.fifo_priority, p.stop()));
    let o = supervised?;
    if let Some(f) = o.ending.reason() {
        bail!(
            "{f} (logs in {})",
            c.dir.join(contract::run_folder::LOGS_DIR).display()
        );
    }
    let world: WorldBench = read_json(&c.bench_base.with_extension("json"))?;
    let probe = match probe {
        Some((fifo, threads)) => {
            let threads = threads?;
            let missed = missed_ticks(&c.dir)?;
            Some(probed(
                &threads,
                fifo,
                watch.start_ns,
                &world,
                dt_ns,
                &missed,
            ))
        }
        None => None,
    };
    Ok(Measured {
        world,
        agent_deadline_misses: read_summary(&c.dir, s, c.mode.name()).deadline_misses,
        cpu: o.cpu,
        wall_s: o.all_stopped.duration_since(o.started).as_secs_f64(),
        steal_percent: o.steal_percent,
        kernel_threads_moved: o.kernel_threads_moved.clone(),
        probe,
        pss_kb: watch.pss_kb,
        cpu_ticking: (watch.cpu_first, watch.cpu_last),
        link: if c.hosts > 1 {
            Some(read_json(&c.dir.join(LINK_LATENCY_FILE))?)
        } else {
            None
        },
    })
}

fn read_json<T: serde::de::DeserializeOwned>(p: &std::path::Path) -> Result<T> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))
}

/// The floors a configuration's figures are divided by.
pub struct Floors {
    /// The in-process simulator's wall-clock per tick (us), at the bench's start.
    pub compute_tick_us: f64,
    /// Half the IPC floor's p50 round trip (us).
    pub one_way_us: f64,
    /// The in-process simulator's CPU per tick (us), right before and right after the
    /// configuration ran.
    pub cpu_tick_us: [f64; 2],
    /// Realtime: its CPU per tick when ticking at the configuration's period
    /// ([`crate::bench::floor::paced_floor`]), right before the configuration ran.
    pub cpu_paced_tick_us: Option<f64>,
}

/// The row of `bench.json` for a measured configuration. Its targets are filled in by
/// the caller.
pub fn result(
    label: &str,
    c: &Config<'_>,
    m: &Measured,
    rate_hz: f64,
    floor: &Floors,
) -> BenchResult {
    let n = c.scenario.n();
    let h = &m.world.histograms;
    let (compute, one_way) = (floor.compute_tick_us, floor.one_way_us);
    let bound = compute + 1.5 * n as f64 * one_way;
    let p50 = h.tick.p50_us;
    let recorded = m.world.ticks;
    let misses = m.world.deadline_misses;
    BenchResult {
        label: label.into(),
        round: None,
        agents: n,
        agents_per_process: c.per_process,
        mode: c.mode.to_string(),
        wait: c.wait.to_string(),
        placement: c.placement.name.clone(),
        rate_hz,
        ticks: recorded,
        warmup_ticks: m.world.warmup_ticks,
        ticks_per_s: m.world.ticks_per_s,
        tick_p50_us: h.tick.p50_us,
        tick_p90_us: h.tick.p90_us,
        tick_p99_us: h.tick.p99_us,
        tick_p999_us: h.tick.p999_us,
        tick_max_us: h.tick.max_us,
        tick_mean_us: h.tick.mean_us,
        deadline_misses: misses,
        deadline_miss_rate: if recorded > 0 {
            misses as f64 / recorded as f64
        } else {
            0.0
        },
        agent_deadline_misses: m.agent_deadline_misses,
        jitter: (c.mode == Mode::Realtime).then(|| Hop::from(&h.jitter)),
        hops: Hops {
            deliver: Hop::from(&h.deliver),
            compute: Hop::from(&h.compute),
            ret: Hop::from(&h.ret),
        },
        cpu_s: CpuSeconds {
            world: m.cpu.world,
            navigator: m.cpu.navigator,
            agents_total: m.cpu.agents,
            agent_mean: m.cpu.agents / n as f64,
            links: (c.hosts > 1).then_some(m.cpu.links),
        },
        wall_s: m.wall_s,
        floor: Floor {
            compute_tick_us: compute,
            ipc_one_way_p50_us: one_way,
            bound_us: bound,
        },
        ratio: Ratio {
            to_compute: p50 / compute,
            to_ipc_one_way: p50 / one_way,
            to_bound: p50 / bound,
        },
        hlog: format!("hlog/{label}.hlog"),
        distribution: h.tick.curve.clone(),
        targets: Vec::new(),
        probe: m.probe.as_ref().map(|p| p.stats.clone()),
        steal_percent: m.steal_percent,
        kernel_threads_moved: m.kernel_threads_moved.clone(),
        misses_unexplained: m.probe.as_ref().and_then(|p| p.misses_unexplained),
        misses_without_half_stall: m.probe.as_ref().and_then(|p| p.misses_without_half_stall),
        late_commands: m.probe.as_ref().and_then(|p| p.late),
        missed_ticks: m.probe.as_ref().and_then(|p| p.missed),
        unexplained_ticks: m
            .probe
            .as_ref()
            .map(|p| p.unexplained.clone())
            .unwrap_or_default(),
        pss_kb: m.pss_kb,
        link: m.link.clone(),
        cpu_per_agent_tick: per_agent_tick(
            m.cpu_ticking.0,
            m.cpu_ticking.1,
            n,
            floor.cpu_tick_us,
            floor.cpu_paced_tick_us,
            m.probe.as_ref().and_then(|p| p.stats.cpu_per_wake_us),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_per_agent_tick_is_divided_by_the_mean_of_the_floors_before_and_after() {
        let at = |tick, s: f64| CpuSample {
            tick,
            world: s * 0.6,
            agents: s * 0.4,
            all: s,
            world_runs: tick * 2,
            all_runs: tick * 3,
        };
        // 100 ticks of 10 agents in 0.003 CPU-s: 3 us per agent-tick; the floor passes
        // 8 and 12 us per tick: 1 us per agent-tick.
        let c = per_agent_tick(
            Some(at(50, 1.0)),
            Some(at(150, 1.003)),
            10,
            [8.0, 12.0],
            Some(15.0),
            None,
        )
        .unwrap();
        assert!((c.all_us - 3.0).abs() < 1e-9, "{}", c.all_us);
        assert!((c.world_us - 1.8).abs() < 1e-9, "{}", c.world_us);
        assert_eq!(
            (c.floor_before_us, c.floor_after_us),
            (Some(0.8), Some(1.2))
        );
        assert!((c.floor_us - 1.0).abs() < 1e-12 && (c.to_floor - 3.0).abs() < 1e-9);
        // The paced pass, 15 us per tick: 1.5 us per agent-tick, 2 x.
        assert_eq!(c.floor_paced_us, Some(1.5));
        assert!((c.to_paced_floor.unwrap() - 2.0).abs() < 1e-9);
        assert_eq!(
            (c.runs_per_tick, c.world_runs_per_tick),
            (Some(3.0), Some(2.0))
        );
        // No span, or a process restarted between the samples (its CPU fell): no figure.
        assert!(per_agent_tick(
            Some(at(50, 1.0)),
            Some(at(50, 1.0)),
            10,
            [8.0, 12.0],
            None,
            None
        )
        .is_none());
        assert!(per_agent_tick(
            Some(at(50, 1.0)),
            Some(at(150, 0.5)),
            10,
            [8.0, 12.0],
            None,
            None
        )
        .is_none());
    }
}
