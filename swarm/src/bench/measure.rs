//! One configuration of `swarm bench`: its scenario (the lattice at the bench rate), its
//! run as the real swarm through the launch library (the world fills its histograms,
//! the launcher counts CPU per role), and its row of `bench.json`.

use crate::launching::prepare_out;
use crate::{load, Failure};
use anyhow::{bail, Context, Result};
use contract::bench::{BenchResult, CpuSeconds, Floor, Hop, Hops, Ratio, WorldBench};
use launch::reap::Cpu;
use launch::{
    read_summary, supervise, AgentOptions, LaunchConfig, Mode, Placement, RunId, Unsupervised,
    WorldOptions,
};
use shared::scenario::Scenario;
use std::path::PathBuf;
use std::time::Duration;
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
}

/// What one configuration measured.
pub struct Measured {
    pub world: WorldBench,
    /// The agents' deadline misses as the world's summary counts them.
    pub agent_deadline_misses: Option<u64>,
    pub cpu: Cpu,
    pub wall_s: f64,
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
        agents: AgentOptions::default(),
        external: c.external.to_vec(),
        viewer: None,
    };
    // Start-up (n processes) may take long on a loaded machine; then ten times the nominal.
    let limit = Duration::from_secs(90) + Duration::from_secs_f64(10.0 * s.ticks as f64 * s.dt);
    let o = supervise(cfg, &mut Unsupervised, Some(limit))?;
    if let Some(f) = o.ending.reason() {
        bail!(
            "{f} (logs in {})",
            c.dir.join(contract::run_folder::LOGS_DIR).display()
        );
    }
    let wj = c.bench_base.with_extension("json");
    let text = std::fs::read_to_string(&wj).with_context(|| format!("reading {}", wj.display()))?;
    let world: WorldBench =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", wj.display()))?;
    Ok(Measured {
        world,
        agent_deadline_misses: read_summary(&c.dir, s, c.mode.name()).deadline_misses,
        cpu: o.cpu,
        wall_s: o.all_stopped.duration_since(o.started).as_secs_f64(),
    })
}

/// The row of `bench.json` for a measured configuration; `floor` is (compute us/tick,
/// one-way IPC p50 us). Its targets are filled in by the caller.
pub fn result(
    label: &str,
    c: &Config<'_>,
    m: &Measured,
    rate_hz: f64,
    floor: (f64, f64),
) -> BenchResult {
    let n = c.scenario.n();
    let h = &m.world.histograms;
    let (compute, one_way) = floor;
    let bound = compute + 1.5 * n as f64 * one_way;
    let p50 = h.tick.p50_us;
    let recorded = m.world.ticks;
    let misses = m.world.deadline_misses;
    BenchResult {
        label: label.into(),
        agents: n,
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
    }
}
