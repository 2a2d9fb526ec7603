//! The latency benchmark's files: `bench.json` (written by `swarm bench`, read back as
//! `--baseline`) and the world's `<FILE>.json` (`swarm-world --bench FILE`: percentiles
//! of its histograms). The keys and values are those the files have always had, so an
//! older `bench.json` still loads.

use serde::{Deserialize, Deserializer, Serialize};
use std::collections::BTreeMap;

/// The benchmark's document, in its output folder.
pub const BENCH_FILE: &str = "bench.json";

/// JSON has no NaN: a non-finite number is written as `null` and read back as NaN.
pub(crate) fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Pretty JSON with every object's keys in sorted order: the layout bench files have.
pub fn to_sorted_json<T: Serialize>(v: &T) -> serde_json::Result<String> {
    serde_json::to_string_pretty(&serde_json::to_value(v)?)
}

/// Percentiles (us) and the distribution curve of one world histogram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistogramStats {
    pub count: u64,
    pub min_us: f64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    /// `[quantile, latency_us]`, ascending quantile.
    pub curve: Vec<[f64; 2]>,
}

/// The world's five histograms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldHistograms {
    /// Tick latency: lockstep from the first perception, realtime from the scheduled start.
    pub tick: HistogramStats,
    /// Perception published -> received by the agent.
    pub deliver: HistogramStats,
    /// Received -> command sent (the agent's compute).
    pub compute: HistogramStats,
    /// Command sent -> received by the world.
    #[serde(rename = "return")]
    pub ret: HistogramStats,
    /// Realtime: first perception published after the scheduled tick start.
    pub jitter: HistogramStats,
}

/// `<FILE>.json` of `swarm-world --bench FILE`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldBench {
    pub mode: String,
    pub warmup_ticks: u64,
    /// Ticks recorded (after warm-up).
    pub ticks: u64,
    pub ticks_per_s: f64,
    pub deadline_misses: u64,
    pub period_us: f64,
    pub histograms: WorldHistograms,
    /// Realtime: the commands that came after their tick's deadline (the first
    /// [`MAX_TICK_RECORDS`] recorded), with the time stamps they carried.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub late_commands: Vec<LateCommand>,
    /// Realtime: how the world began each missed tick (the first [`MAX_TICK_RECORDS`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub missed_ticks: Vec<MissedTick>,
}

/// How the world began a tick that some agent missed, in us after the tick's scheduled
/// start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MissedTick {
    pub tick: u64,
    /// The world's work of the previous tick was done (a few us after this tick's start
    /// when the world waited for a command until the deadline, which is this tick's
    /// start). None for the first tick.
    pub previous_end_us: Option<f64>,
    /// The world came out of its wait for this tick.
    pub woke_us: f64,
    /// Its last perception went out (the world skipped the tick if `woke_us` is more than
    /// a period).
    pub published_us: f64,
}

/// How the world began a missed tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorldStart {
    /// Its previous tick's work ran more than half a period into this tick.
    Overran,
    /// It came out of its wait more than half a period late (not overrun).
    WokeLate,
    /// Neither: the agents, or the way to and from them, were late.
    OnTime,
}

impl MissedTick {
    pub fn world_start(&self, period_us: f64) -> WorldStart {
        let half = period_us / 2.0;
        if self.previous_end_us.is_some_and(|e| e > half) {
            WorldStart::Overran
        } else if self.woke_us > half {
            WorldStart::WokeLate
        } else {
            WorldStart::OnTime
        }
    }
}

/// The missed ticks of a configuration by how the world began them.
pub type MissedTicks = ByUnexplained<StartCounts>;

/// Missed ticks counted by [`WorldStart`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StartCounts {
    pub overran: u64,
    pub woke_late: u64,
    pub on_time: u64,
}

impl Tally for StartCounts {
    type Kind = WorldStart;
    fn count(&mut self, s: WorldStart) {
        *match s {
            WorldStart::Overran => &mut self.overran,
            WorldStart::WokeLate => &mut self.woke_late,
            WorldStart::OnTime => &mut self.on_time,
        } += 1;
    }
}

impl StartCounts {
    pub fn total(&self) -> u64 {
        self.overran + self.woke_late + self.on_time
    }
}

/// The most late commands, and the most missed ticks, the world records in its bench file.
pub const MAX_TICK_RECORDS: usize = 10_000;

/// The most unexplained ticks `bench.json` lists per configuration.
pub const MAX_UNEXPLAINED_TICKS: usize = 1000;

/// A missed tick no probe stall explains, and the probe's latest wake-up near it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnexplainedTick {
    pub tick: u64,
    /// Per probe thread (one per CPU, in CPU order), the latest of its wake-ups due from a
    /// period before the tick's start to its deadline (us).
    pub probe_worst_us: Vec<f64>,
}

/// A command that came after its tick's deadline: when each step of its tick happened,
/// in us after the tick's scheduled start (one CLOCK_MONOTONIC: the same machine).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LateCommand {
    pub tick: u64,
    pub agent: u32,
    /// The world published the agent's perception.
    pub published_us: f64,
    /// The agent held its perception (and the reference).
    pub received_us: f64,
    /// The agent published the command.
    pub sent_us: f64,
    /// The world received it (after the deadline, at `period_us` and more).
    pub arrived_us: f64,
}

/// Where a late command's tick passed its deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PassedIn {
    /// Before the world published the perception (a late tick start).
    Start,
    /// Between the world's publishing and the agent holding the perception.
    Deliver,
    /// While the agent held it and had not yet published its command.
    Compute,
    /// On the way back: the command was out in time.
    Return,
}

impl LateCommand {
    /// The step during which `deadline_us` (after the tick's start) passed.
    pub fn passed_in(&self, deadline_us: f64) -> PassedIn {
        if self.published_us > deadline_us {
            PassedIn::Start
        } else if self.received_us > deadline_us {
            PassedIn::Deliver
        } else if self.sent_us > deadline_us {
            PassedIn::Compute
        } else {
            PassedIn::Return
        }
    }
}

/// Counts of a configuration's events by kind, all of them and those in the misses no
/// probe stall explains.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ByUnexplained<C> {
    pub all: C,
    pub unexplained: C,
}

/// Counts by a kind.
pub trait Tally {
    type Kind;
    fn count(&mut self, kind: Self::Kind);
}

impl<C: Tally> ByUnexplained<C> {
    /// One event of `kind`, in an unexplained miss or not.
    pub fn count(&mut self, kind: C::Kind, unexplained: bool)
    where
        C::Kind: Copy,
    {
        self.all.count(kind);
        if unexplained {
            self.unexplained.count(kind);
        }
    }
}

/// The late commands of a configuration by where their deadline passed.
pub type LateCommands = ByUnexplained<PassedCounts>;

/// Late commands counted by [`PassedIn`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PassedCounts {
    pub start: u64,
    pub deliver: u64,
    pub compute: u64,
    #[serde(rename = "return")]
    pub ret: u64,
}

impl Tally for PassedCounts {
    type Kind = PassedIn;
    fn count(&mut self, p: PassedIn) {
        *match p {
            PassedIn::Start => &mut self.start,
            PassedIn::Deliver => &mut self.deliver,
            PassedIn::Compute => &mut self.compute,
            PassedIn::Return => &mut self.ret,
        } += 1;
    }
}

impl PassedCounts {
    pub fn total(&self) -> u64 {
        self.start + self.deliver + self.compute + self.ret
    }
}

/// One hop's percentiles in `bench.json` (a histogram without its curve).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hop {
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl HistogramStats {
    /// The figures of a histogram of nanoseconds (every percentile the bench reports is
    /// read here).
    pub fn of(h: &hdrhistogram::Histogram<u64>) -> Self {
        let us = |ns: u64| ns as f64 / 1e3;
        HistogramStats {
            count: h.len(),
            min_us: us(if h.is_empty() { 0 } else { h.min() }),
            mean_us: h.mean() / 1e3,
            p50_us: us(h.value_at_quantile(0.5)),
            p90_us: us(h.value_at_quantile(0.9)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
            curve: h
                .iter_quantiles(2)
                .map(|v| [v.quantile_iterated_to(), us(v.value_iterated_to())])
                .collect(),
        }
    }
}

impl From<&HistogramStats> for Hop {
    fn from(h: &HistogramStats) -> Self {
        Hop {
            p50_us: h.p50_us,
            p90_us: h.p90_us,
            p99_us: h.p99_us,
            p999_us: h.p999_us,
            max_us: h.max_us,
            count: h.count,
        }
    }
}

/// The three hops of a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hops {
    pub deliver: Hop,
    pub compute: Hop,
    #[serde(rename = "return")]
    pub ret: Hop,
}

/// CPU seconds (user + system) per role of one configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CpuSeconds {
    pub world: f64,
    pub navigator: f64,
    pub agents_total: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub agent_mean: f64,
    /// Over hosts: the links (every host's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<f64>,
}

/// The floors of one configuration: compute (in-process) and one-way IPC, and the bound
/// `compute + 1.5 n one-way IPC`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Floor {
    #[serde(deserialize_with = "nan_if_null")]
    pub compute_tick_us: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub ipc_one_way_p50_us: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub bound_us: f64,
}

/// The tick p50 divided by each floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ratio {
    #[serde(deserialize_with = "nan_if_null")]
    pub to_compute: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub to_ipc_one_way: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub to_bound: f64,
}

/// A stated performance target and whether this configuration met it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    pub target: String,
    pub met: bool,
    pub detail: String,
}

/// One measured configuration (agents x mode x wait x placement).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchResult {
    /// `n<agents>[-k<K>]-<mode>-<wait>-<placement>[-r<round>]`: the run folder and hlog
    /// name.
    pub label: String,
    /// With `--repeat`: the round (from 1) this result is of; its label ends in
    /// `-r<round>`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub round: Option<u32>,
    pub agents: usize,
    /// Agents hosted by one agent process (`--agents-per-process`); absent when 1.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub agents_per_process: usize,
    pub mode: String,
    pub wait: String,
    pub placement: String,
    pub rate_hz: f64,
    /// Ticks recorded (after warm-up).
    pub ticks: u64,
    pub warmup_ticks: u64,
    pub ticks_per_s: f64,
    pub tick_p50_us: f64,
    pub tick_p90_us: f64,
    pub tick_p99_us: f64,
    pub tick_p999_us: f64,
    pub tick_max_us: f64,
    pub tick_mean_us: f64,
    pub deadline_misses: u64,
    #[serde(deserialize_with = "nan_if_null")]
    pub deadline_miss_rate: f64,
    /// The world's per-agent miss total from `summary.json`, if it wrote one.
    pub agent_deadline_misses: Option<u64>,
    /// Realtime only.
    pub jitter: Option<Hop>,
    pub hops: Hops,
    pub cpu_s: CpuSeconds,
    pub wall_s: f64,
    pub floor: Floor,
    pub ratio: Ratio,
    /// The HdrHistogram log, relative to the bench folder.
    pub hlog: String,
    /// The tick latency's `[quantile, latency_us]` curve.
    pub distribution: Vec<[f64; 2]>,
    pub targets: Vec<Target>,
    /// Realtime: the machine probe's timer wake-ups over the configuration's ticks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probe: Option<ProbeStats>,
    /// The host's steal time over the configuration's run, percent of all CPU time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steal_percent: Option<f64>,
    /// Realtime on CPUs of its own: the kernel threads the launcher kept off them for
    /// the run (`None`: none were steered).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel_threads_moved: Option<Vec<String>>,
    /// Realtime: missed ticks during which no probe saw a stall of a whole period or
    /// longer (a miss the machine does not explain).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub misses_unexplained: Option<u64>,
    /// Realtime: missed ticks during which no probe wake-up came even half a period late
    /// (of the unexplained misses, those with nothing near a stall in their tick).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub misses_without_half_stall: Option<u64>,
    /// Realtime: where the commands that came after their deadline were when it passed
    /// (the world's record of them, `late_commands` of its bench file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub late_commands: Option<LateCommands>,
    /// Realtime: the unexplained missed ticks (the first [`MAX_UNEXPLAINED_TICKS`]) with
    /// the machine probe's latest wake-up on each CPU due from a period before the tick
    /// to its deadline: how near a stall they came.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unexplained_ticks: Vec<UnexplainedTick>,
    /// Realtime: the missed ticks by how the world began them (the world's record,
    /// `missed_ticks` of its bench file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missed_ticks: Option<MissedTicks>,
    /// Realtime: proportional set size per role near the end of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pss_kb: Option<PssKb>,
    /// Placement `remote`: what the links added (host 0's link's measurement).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkLatency>,
    /// CPU per agent-tick while the swarm ticks (start-up and stop left out), beside the
    /// compute floor per agent-tick.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_per_agent_tick: Option<CpuPerAgentTick>,
}

/// The CPU (user + system) every process of a configuration used between two of the
/// world's progress reports, the first after the warm-up and the last before the end
/// (`/proc/PID/stat`, clock ticks of 10 ms), per agent-tick of that span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CpuPerAgentTick {
    /// Ticks between the two samples.
    pub ticks: u64,
    /// Every process of the run (world, navigator, agents, links), per agent-tick (us).
    pub all_us: f64,
    pub world_us: f64,
    pub agents_us: f64,
    /// The compute floor per agent-tick: the in-process simulator's CPU time per tick / n,
    /// the mean of a pass right before the configuration and one right after (files from
    /// before Dec 23 2026: its wall-clock time per tick in one pass at the bench's start).
    #[serde(deserialize_with = "nan_if_null")]
    pub floor_us: f64,
    /// The passes before and after, per agent-tick (us).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_before_us: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_after_us: Option<f64>,
    /// `all_us / floor_us` (null, read back as NaN, if the floor was not measured).
    #[serde(deserialize_with = "nan_if_null")]
    pub to_floor: f64,
    /// Realtime: the compute floor per agent-tick when the simulator ticks at the
    /// configuration's period, sleeping (and spinning into each tick) as the world does:
    /// what a CPU left idle between ticks costs the same work, before any process or IPC
    /// (files from before Dec 24 2026 lack it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_paced_us: Option<f64>,
    /// `all_us / floor_paced_us`: what the processes and their IPC cost above it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_paced_floor: Option<f64>,
    /// Times a thread of the run was put on a CPU, per tick: every process's wake-ups
    /// (and returns after being preempted), and the world's alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runs_per_tick: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_runs_per_tick: Option<f64>,
    /// What those runs cost per agent-tick at the machine probe's CPU per wake-up
    /// (`runs_per_tick x cpu_per_wake_us / n`): the part of `all_us` that is wake-ups.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wakes_us: Option<f64>,
}

/// What the links of a run over hosts add, from the timestamps every command carries
/// (one machine: one CLOCK_MONOTONIC), as host 0's link measured it: `link-latency.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkLatency {
    /// World -> agent on host 0 (iceoryx2 only): the floor the far ones compare with.
    pub local_deliver: Hop,
    /// World -> agent on a far host (iceoryx2, host 0's link, Zenoh, host h's link, iceoryx2).
    pub far_deliver: Hop,
    /// Far agent's command -> published in the world's domain (the same way back).
    pub far_return: Hop,
}

/// The machine probe beside one realtime configuration: one thread per CPU sleeping to
/// absolute deadlines at the tick period (`clock_nanosleep(TIMER_ABSTIME)`), SCHED_FIFO
/// under `--rt`; its wake-up lateness over the configuration's recorded ticks.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeStats {
    /// Probe threads (one per CPU).
    pub threads: usize,
    /// Wake-ups counted (all threads).
    pub wakes: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// Wake-ups a whole period or more late.
    pub stalls: u64,
    /// The probe's SCHED_FIFO priority, if it ran with one.
    pub fifo_priority: Option<u8>,
    /// The probe threads' CPU time per wake-up (us): what a timer wake-up of an idle
    /// thread costs on this machine, at the probe's period.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu_per_wake_us: Option<f64>,
}

/// Proportional set size (kB, `/proc/<pid>/smaps_rollup` `Pss`) of each role's processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct PssKb {
    pub world: u64,
    pub navigator: u64,
    pub agents_total: u64,
    /// Agent processes sampled.
    pub agent_processes: usize,
}

impl PssKb {
    pub fn total(&self) -> u64 {
        self.world + self.navigator + self.agents_total
    }
}

fn one() -> usize {
    1
}

fn is_one(k: &usize) -> bool {
    *k == 1
}

/// A configuration that did not complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailedConfig {
    pub label: String,
    pub agents: usize,
    /// As in [`BenchResult`].
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub agents_per_process: usize,
    pub mode: String,
    pub wait: String,
    pub placement: String,
    pub error: String,
}

/// The machine the benchmark ran on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    pub cpu_model: String,
    pub cores: usize,
    pub kernel: String,
    /// `/proc/loadavg`'s three figures at the start and at the end.
    pub loadavg_start: String,
    pub loadavg_end: String,
}

/// What was asked for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BenchConfig {
    pub agents: Vec<usize>,
    pub modes: Vec<String>,
    pub waits: Vec<String>,
    pub placements: Vec<String>,
    pub rate_hz: f64,
    /// Ticks per configuration.
    pub ticks: u64,
    pub quick: bool,
    pub scenario: String,
    pub ipc_round_trips: u64,
    pub wall_s: f64,
    /// `"fifo"` with `--rt` where it could be used, else `"none"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime_scheduling: Option<String>,
    /// `--repeat N`, N > 1: every configuration was measured N times, in rounds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<u32>,
}

/// One IPC round-trip floor (a raw iceoryx2 ping-pong).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IpcRoundTrip {
    pub wait: String,
    pub placement: String,
    pub round_trips: u64,
    pub rtt_p50_us: f64,
    pub rtt_p90_us: f64,
    pub rtt_p99_us: f64,
    pub rtt_p999_us: f64,
    pub rtt_max_us: f64,
    pub one_way_p50_us: f64,
}

/// The floors measured in the same run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Floors {
    /// The in-process simulator's time per tick, by agent count.
    pub compute_tick_us: BTreeMap<usize, f64>,
    /// The first placement's block and spin round trips (p50).
    pub ipc_rtt_block_p50_us: Option<f64>,
    pub ipc_rtt_spin_p50_us: Option<f64>,
    pub ipc_placement: String,
    pub ipc: Vec<IpcRoundTrip>,
    /// The machine probe's timer wake-up lateness over every realtime configuration
    /// together (see [`ProbeStats`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timer_wake_p50_us: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timer_wake_p99_us: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timer_wake_max_us: Option<f64>,
    /// Placement `remote`: a Zenoh-only ping-pong between two processes over a session
    /// like the links' (wait `zenoh`, placement `remote`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zenoh: Option<IpcRoundTrip>,
}

/// `bench.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bench {
    pub machine: Machine,
    pub config: BenchConfig,
    pub floors: Floors,
    pub results: Vec<BenchResult>,
    pub failed: Vec<FailedConfig>,
    /// The labels of the configurations a signal (SIGINT, SIGTERM) kept from running or
    /// cut short: the run stopped there and kept what it had measured before.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_run: Vec<String>,
}

/// What a result's label ends in with `--repeat`: `-r<round>`.
pub fn round_suffix(round: u32) -> String {
    format!("-r{round}")
}

impl BenchResult {
    /// The configuration's label without its round ([`round_suffix`]), the same in every
    /// round.
    pub fn configuration(&self) -> &str {
        match self.round {
            Some(r) => self
                .label
                .strip_suffix(&round_suffix(r))
                .unwrap_or(&self.label),
            None => &self.label,
        }
    }

    /// What a baseline's result is matched by: the same configuration at the same rate,
    /// in the same round (a run without rounds counts as round 1).
    pub fn same_config(&self, o: &BenchResult) -> bool {
        self.round.unwrap_or(1) == o.round.unwrap_or(1)
            && self.agents == o.agents
            && self.agents_per_process == o.agents_per_process
            && self.mode == o.mode
            && self.wait == o.wait
            && self.placement == o.placement
            && self.rate_hz == o.rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(p50: f64) -> HistogramStats {
        HistogramStats {
            count: 3,
            min_us: 1.0,
            mean_us: p50,
            p50_us: p50,
            p90_us: p50 * 2.0,
            p99_us: p50 * 3.0,
            p999_us: p50 * 4.0,
            max_us: p50 * 5.0,
            curve: vec![[0.0, 1.0], [1.0, p50 * 5.0]],
        }
    }

    #[test]
    fn the_world_file_keeps_its_keys_and_reads_back() {
        let w = WorldBench {
            mode: "lockstep".into(),
            warmup_ticks: 10,
            ticks: 191,
            ticks_per_s: 900.0,
            deadline_misses: 0,
            period_us: 1000.0,
            histograms: WorldHistograms {
                tick: stats(10.0),
                deliver: stats(2.0),
                compute: stats(3.0),
                ret: stats(4.0),
                jitter: stats(0.0),
            },
            late_commands: Vec::new(),
            missed_ticks: Vec::new(),
        };
        let text = to_sorted_json(&w).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["histograms"]["return"]["p50_us"], 4.0);
        assert_eq!(v["histograms"]["tick"]["curve"][1][1], 50.0);
        let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
        assert_eq!(
            keys,
            [
                "deadline_misses",
                "histograms",
                "mode",
                "period_us",
                "ticks",
                "ticks_per_s",
                "warmup_ticks"
            ]
        );
        assert_eq!(serde_json::from_str::<WorldBench>(&text).unwrap(), w);
    }

    #[test]
    fn a_late_command_s_deadline_passed_in_the_first_step_that_ended_after_it() {
        let at = |p, r, s| LateCommand {
            tick: 7,
            agent: 1,
            published_us: p,
            received_us: r,
            sent_us: s,
            arrived_us: 1200.0,
        };
        assert_eq!(
            at(1100.0, 1150.0, 1160.0).passed_in(1000.0),
            PassedIn::Start
        );
        assert_eq!(
            at(20.0, 1010.0, 1020.0).passed_in(1000.0),
            PassedIn::Deliver
        );
        assert_eq!(at(20.0, 40.0, 1020.0).passed_in(1000.0), PassedIn::Compute);
        assert_eq!(at(20.0, 40.0, 999.0).passed_in(1000.0), PassedIn::Return);
        let mut c = PassedCounts::default();
        for p in [PassedIn::Deliver, PassedIn::Deliver, PassedIn::Return] {
            c.count(p);
        }
        assert_eq!((c.deliver, c.ret, c.total()), (2, 1, 3));
        let v = serde_json::to_value(c).unwrap();
        assert_eq!(v["return"], 1);
    }

    #[test]
    fn a_missed_tick_s_start_is_an_overrun_a_late_wake_up_or_on_time() {
        let at = |end, woke| MissedTick {
            tick: 3,
            previous_end_us: end,
            woke_us: woke,
            published_us: woke + 5.0,
        };
        assert_eq!(
            at(Some(620.0), 640.0).world_start(1000.0),
            WorldStart::Overran
        );
        // Waiting to the deadline ends the previous tick just after this one's start.
        assert_eq!(
            at(Some(12.0), 600.0).world_start(1000.0),
            WorldStart::WokeLate
        );
        assert_eq!(at(Some(12.0), 30.0).world_start(1000.0), WorldStart::OnTime);
        assert_eq!(at(None, 501.0).world_start(1000.0), WorldStart::WokeLate);
        assert_eq!(
            at(Some(-300.0), 20.0).world_start(1000.0),
            WorldStart::OnTime
        );
        let mut c = StartCounts::default();
        c.count(WorldStart::Overran);
        c.count(WorldStart::OnTime);
        let mut m = MissedTicks::default();
        m.count(WorldStart::WokeLate, true);
        m.count(WorldStart::WokeLate, false);
        assert_eq!((m.all.woke_late, m.unexplained.woke_late), (2, 1));
        assert_eq!((c.overran, c.woke_late, c.on_time, c.total()), (1, 0, 1, 2));
    }

    #[test]
    fn every_bench_json_in_docs_loads_and_writes_back_the_same_keys_and_values() {
        // Every file under docs/bench, its folders included.
        let mut dirs = vec![std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/bench")];
        let mut files = Vec::new();
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    dirs.push(p);
                } else if p.extension().is_some_and(|x| x == "json") {
                    files.push(p);
                }
            }
        }
        assert!(files.len() >= 40, "{files:?}");
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let old: serde_json::Value = serde_json::from_str(&text).unwrap();
            let b: Bench = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{f:?}: {e}"));
            assert!(!b.results.is_empty(), "{f:?}");
            assert_eq!(serde_json::to_value(&b).unwrap(), old, "{f:?}");
            let again: serde_json::Value =
                serde_json::from_str(&to_sorted_json(&b).unwrap()).unwrap();
            assert_eq!(again, old, "{f:?}");
        }
    }

    #[test]
    fn non_finite_figures_are_written_null_and_read_back_as_nan() {
        let r = Ratio {
            to_compute: 2.0,
            to_ipc_one_way: f64::NAN,
            to_bound: f64::INFINITY,
        };
        let text = serde_json::to_string(&r).unwrap();
        assert_eq!(
            text,
            r#"{"to_compute":2.0,"to_ipc_one_way":null,"to_bound":null}"#
        );
        let back: Ratio = serde_json::from_str(&text).unwrap();
        assert_eq!(back.to_compute, 2.0);
        assert!(back.to_ipc_one_way.is_nan() && back.to_bound.is_nan());
    }
}
