//! `swarm bench`'s measurement: the floors first, then every configuration (agents x
//! mode x wait x placement) run as the real multi-process swarm (realtime ones with the
//! machine probe beside them), gathered into the [`Bench`] document that is `bench.json`.

pub mod floor;
pub mod measure;
pub mod probe;
pub mod report;
pub mod stalls;
pub mod targets;

use anyhow::{Context, Result};
use contract::bench::{Bench, BenchConfig, FailedConfig, Floors, Machine};
use floor::{compute_floor, ipc_floor, paced_floor, IpcFloor, PACED_FLOOR_WALL};
use hdrhistogram::Histogram;
use launch::{Mode, Placement, RunId};
use shared::scenario::Scenario;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use transport::wait::Wait;

/// The placement whose agents are split over two hosts on this machine (two iceoryx2
/// domains joined by links over Zenoh); its processes are not pinned.
pub const REMOTE: &str = "remote";

/// How many hosts a placement spreads the agents over.
fn hosts_of(p: &Placement) -> usize {
    if p.name == REMOTE {
        2
    } else {
        1
    }
}

/// Validated settings of one benchmark.
pub struct Settings {
    pub agents: Vec<usize>,
    /// Agents to an agent process, each value its own configurations.
    pub per_process: Vec<usize>,
    /// The scenario of each agent count.
    pub scenarios: BTreeMap<usize, Scenario>,
    pub modes: Vec<Mode>,
    pub waits: Vec<Wait>,
    pub placements: Vec<Placement>,
    pub rate_hz: f64,
    pub ticks: u64,
    pub quick: bool,
    pub out: PathBuf,
    /// Configurations append `-c<k>`, floors `-f<k>`.
    pub run_id: RunId,
    pub round_trips: u64,
    /// Agents started from outside in every configuration (`--external`).
    pub external: Vec<u32>,
    /// `--agent-delay` (test only): agents that sleep before each command, and how long (us).
    pub agent_delays: Vec<(u32, u64)>,
    /// `--rt` where it is in force.
    pub rt: Option<launch::RtPlan>,
    /// Keep the kernel's movable threads off a realtime configuration's own CPUs (not
    /// `--leave-kernel-threads`).
    pub steer_kernel_threads: bool,
    /// `--repeat`: how many times every configuration is measured, in rounds.
    pub rounds: u32,
}

impl Settings {
    /// The configurations of one round.
    pub fn configurations(&self) -> usize {
        self.agents.len()
            * self.per_process.len()
            * self.modes.len()
            * self.waits.len()
            * self.placements.len()
    }

    /// The configurations' runs in all: every round's.
    pub fn runs(&self) -> usize {
        self.configurations() * self.rounds as usize
    }
}

/// `n<agents>[-k<K>]-<mode>-<wait>-<placement>` (`-k<K>` for K agents to a process, K > 1):
/// a configuration's folder and hlog name.
fn label(n: usize, k: usize, mode: Mode, wait: Wait, placement: &str) -> String {
    let per = if k > 1 {
        format!("-k{k}")
    } else {
        String::new()
    };
    format!(
        "n{n}{per}-{mode}-{}-{placement}",
        wait.to_string().replace(':', "_")
    )
}

fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    Machine {
        cpu_model: cpu,
        cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        kernel,
        loadavg_start: loadavg(),
        loadavg_end: String::new(),
    }
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

/// The IPC floors: per placement, block and spin (the bound's reference) and every
/// wait of the benchmark. `None`: interrupted.
fn ipc_floors(st: &Settings) -> Result<Option<Vec<IpcFloor>>> {
    let mut ipc = Vec::new();
    let mut k = 0;
    for p in &st.placements {
        let mut ws = vec![Wait::Block, Wait::Spin];
        for w in &st.waits {
            if !ws.contains(w) {
                ws.push(*w);
            }
        }
        for w in ws {
            if transport::signals::stop_requested() {
                return Ok(None);
            }
            let id = st.run_id.with_suffix('f', k)?;
            k += 1;
            let fl = ipc_floor(&id, w, p, st.round_trips)
                .with_context(|| format!("IPC floor ({w}, {})", p.name))?;
            eprintln!(
                "  floor: IPC round trip {:>6} {:<9} p50 {:.1} us",
                w.to_string(),
                p.name,
                fl.p50_us()
            );
            ipc.push(fl);
        }
    }
    Ok(Some(ipc))
}

/// A figure (us) of the probe's merged histogram, if it has any wake-up.
fn wake_us(h: &Option<Histogram<u64>>, f: fn(&Histogram<u64>) -> u64) -> Option<f64> {
    h.as_ref()
        .filter(|h| !h.is_empty())
        .map(|h| f(h) as f64 / 1e3)
}

/// Run the benchmark. `None`: interrupted by a signal.
pub fn run(st: &Settings) -> Result<Option<Bench>> {
    std::fs::create_dir_all(st.out.join("hlog"))
        .with_context(|| format!("creating {}", st.out.join("hlog").display()))?;
    let mut machine = machine();
    let started = Instant::now();

    // Floors first: compute per n, IPC per (wait, placement) plus block and spin.
    let floor_ticks = if st.quick { 1000 } else { 5000 };
    let mut compute = BTreeMap::new();
    for (&n, s) in &st.scenarios {
        let us = compute_floor(s, floor_ticks).wall_us;
        eprintln!("  floor: compute n={n}: {us:.2} us/tick");
        compute.insert(n, us);
    }
    let Some(ipc) = ipc_floors(st)? else {
        return Ok(None);
    };
    let zenoh = if st.placements.iter().any(|p| hosts_of(p) > 1) {
        let id = st.run_id.with_suffix('z', 0)?;
        let z = floor::zenoh_floor(&id, st.round_trips / 4).context("Zenoh floor")?;
        eprintln!(
            "  floor: Zenoh round trip  remote    p50 {:.1} us, p99 {:.1} us",
            z.rtt_p50_us, z.rtt_p99_us
        );
        Some(z)
    } else {
        None
    };
    let one_way = |w: Wait, p: &str| {
        ipc.iter()
            .find(|f| f.wait == w && f.placement == p)
            .map_or(f64::NAN, IpcFloor::one_way_us)
    };

    let total = st.runs();
    // The probe's wake-ups over every realtime configuration: the timer floor.
    let mut timer_wake: Option<Histogram<u64>> = None;
    let mut results = Vec::new();
    let mut failed = Vec::new();
    let mut k = 0;
    // Every configuration in the order they run; those a signal cut short or kept from
    // running go to `not_run`, and what was measured before it is kept.
    let mut not_run = Vec::new();
    let combos = || {
        st.agents.iter().flat_map(|&n| {
            st.per_process.iter().flat_map(move |&k| {
                st.modes.iter().flat_map(move |&mode| {
                    st.waits
                        .iter()
                        .flat_map(move |&w| st.placements.iter().map(move |p| (n, k, mode, w, p)))
                })
            })
        })
    };
    let rounds = (1..=st.rounds).flat_map(|r| combos().map(move |c| (r, c)));
    for (round, (n, per_process, mode, w, p)) in rounds {
        let round = (st.rounds > 1).then_some(round);
        let mut lab = label(n, per_process, mode, w, &p.name);
        if let Some(r) = round {
            lab += &contract::bench::round_suffix(r);
        }
        if transport::signals::stop_requested() {
            not_run.push(lab);
            continue;
        }
        k += 1;
        eprintln!("  [{k}/{total}] {lab} ...");
        let c = measure::Config {
            run_id: st.run_id.with_suffix('c', k)?,
            scenario: &st.scenarios[&n],
            mode,
            wait: w,
            placement: p,
            dir: st.out.join("runs").join(&lab),
            bench_base: st.out.join("hlog").join(&lab),
            external: &st.external,
            agent_delays: &st.agent_delays,
            rt: st.rt,
            steer_kernel_threads: st.steer_kernel_threads,
            per_process,
            hosts: hosts_of(p),
        };
        // The CPU floor beside the configuration, a pass right before and
        // one right after: the host's speed moves by tens of percent within
        // minutes, and the swarm's CPU with it.
        let before = compute_floor(c.scenario, floor_ticks).cpu_us;
        // Realtime: the same ticks at the configuration's period.
        let paced = (mode == Mode::Realtime).then(|| {
            let lead = world::runtime::spin_start_for(w, c.scenario.dt);
            paced_floor(c.scenario, lead, PACED_FLOOR_WALL)
        });
        let measured = measure::run_config(&c);
        let after = compute_floor(c.scenario, floor_ticks).cpu_us;
        eprintln!(
            "      floor: compute CPU before / after: {before:.2} / {after:.2} us/tick{}",
            paced.map_or(String::new(), |p| format!(", at the tick's period {p:.2}"))
        );
        match measured {
            Ok(m) => {
                if let Some(p) = &m.probe {
                    match timer_wake.as_mut() {
                        Some(h) => h
                            .add(&p.lateness)
                            .map_err(|e| anyhow::anyhow!("merging probe histograms: {e}"))?,
                        None => timer_wake = Some(p.lateness.clone()),
                    }
                }
                let floor = measure::Floors {
                    compute_tick_us: compute[&n],
                    one_way_us: one_way(w, &p.name),
                    cpu_tick_us: [before, after],
                    cpu_paced_tick_us: paced,
                };
                let mut r = measure::result(&lab, &c, &m, st.rate_hz, &floor);
                r.round = round;
                r.targets = targets::targets(&r, st.rate_hz, st.ticks);
                results.push(r);
            }
            Err(e) => {
                if transport::signals::stop_requested() {
                    not_run.push(lab);
                    continue;
                }
                eprintln!("swarm bench: configuration {lab} failed: {e:#}");
                failed.push(FailedConfig {
                    label: lab,
                    agents: n,
                    agents_per_process: per_process,
                    mode: mode.to_string(),
                    wait: w.to_string(),
                    placement: p.name.clone(),
                    error: format!("{e:#}"),
                });
            }
        }
    }
    if !not_run.is_empty() {
        eprintln!(
            "swarm bench: stopped by a signal; {} configuration(s) not measured (`not_run` in bench.json), {} kept",
            not_run.len(),
            results.len() + failed.len()
        );
    }

    machine.loadavg_end = loadavg();
    let first = &st.placements[0].name;
    let rtt = |w: Wait| {
        ipc.iter()
            .find(|f| f.wait == w && &f.placement == first)
            .map(IpcFloor::p50_us)
    };
    Ok(Some(Bench {
        machine,
        config: BenchConfig {
            agents: st.agents.clone(),
            modes: st.modes.iter().map(|m| m.to_string()).collect(),
            waits: st.waits.iter().map(|w| w.to_string()).collect(),
            placements: st.placements.iter().map(|p| p.name.clone()).collect(),
            rate_hz: st.rate_hz,
            ticks: st.ticks,
            quick: st.quick,
            scenario: "lattice-50 with initial.count=n, box 13 sqrt(n) m".into(),
            ipc_round_trips: st.round_trips,
            wall_s: started.elapsed().as_secs_f64(),
            realtime_scheduling: Some(if st.rt.is_some() { "fifo" } else { "none" }.into()),
            rounds: (st.rounds > 1).then_some(st.rounds),
        },
        floors: Floors {
            compute_tick_us: compute,
            ipc_rtt_block_p50_us: rtt(Wait::Block),
            ipc_rtt_spin_p50_us: rtt(Wait::Spin),
            ipc_placement: first.clone(),
            ipc: ipc.iter().map(IpcFloor::row).collect(),
            timer_wake_p50_us: wake_us(&timer_wake, |h| h.value_at_quantile(0.5)),
            timer_wake_p99_us: wake_us(&timer_wake, |h| h.value_at_quantile(0.99)),
            timer_wake_max_us: wake_us(&timer_wake, Histogram::max),
            zenoh,
        },
        results,
        failed,
        not_run,
    }))
}
