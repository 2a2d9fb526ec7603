//! What `swarm bench` shows of its `bench.json`: the stdout table (every figure with
//! its floors, the machine probe, steal time and memory, and the targets met / not
//! met), the change against a baseline run, and the two PNG figures (percentiles
//! against n, latency distribution).

use anyhow::Result;
use contract::bench::{Bench, BenchResult, Hop};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use viz::plot::bench::{plot_distribution, plot_percentiles, Distribution, PercentileSeries};

fn us(x: f64) -> String {
    if x.is_nan() {
        "-".into()
    } else if x >= 1000.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

/// `n/K mode wait placement` columns of a result (`n`, or `n/K` with K agents to a process).
fn config_cols(r: &BenchResult) -> String {
    format!(
        "{:>8} {:<8} {:<7} {:<9}",
        agents_col(r),
        r.mode,
        r.wait,
        r.placement
    )
}

/// `n`, or `n/K` with K agents to a process.
fn agents_col(r: &BenchResult) -> String {
    match r.agents_per_process {
        0 | 1 => r.agents.to_string(),
        k => format!("{}/{k}", r.agents),
    }
}

fn floors(s: &mut String, doc: &Bench) {
    let _ = writeln!(s, "\nfloors (measured in this run):");
    for (n, v) in &doc.floors.compute_tick_us {
        let _ = writeln!(s, "  compute (in-process sim)  n={n:<5} {} us/tick", us(*v));
    }
    for i in &doc.floors.ipc {
        let _ = writeln!(
            s,
            "  IPC round trip  {:<7} {:<9} p50 {:>6} us  p99 {:>6} us  p99.9 {:>6} us  max {:>6} us",
            i.wait,
            i.placement,
            us(i.rtt_p50_us),
            us(i.rtt_p99_us),
            us(i.rtt_p999_us),
            us(i.rtt_max_us),
        );
    }
    let f = &doc.floors;
    if let Some(z) = &f.zenoh {
        let _ = writeln!(
            s,
            "  Zenoh round trip (1 KiB, loopback TCP)  p50 {:>6} us  p99 {:>6} us  p99.9 {:>6} us  max {:>6} us",
            us(z.rtt_p50_us),
            us(z.rtt_p99_us),
            us(z.rtt_p999_us),
            us(z.rtt_max_us),
        );
    }
    if let (Some(p50), Some(p99), Some(max)) = (
        f.timer_wake_p50_us,
        f.timer_wake_p99_us,
        f.timer_wake_max_us,
    ) {
        let _ = writeln!(
            s,
            "  timer wake-up (machine probe, every realtime configuration)  p50 {:>6} us  p99 {:>6} us  max {:>6} us",
            us(p50),
            us(p99),
            us(max),
        );
    }
}

/// The machine probe, steal time and memory of each configuration that has them.
fn machine(s: &mut String, doc: &Bench) {
    let rows: Vec<&BenchResult> = doc
        .results
        .iter()
        .filter(|r| r.probe.is_some() || r.steal_percent.is_some() || r.pss_kb.is_some())
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nmachine probe (timer wake-up lateness at the tick period or 1 ms, a thread per CPU and \
         phase: ahead of the world's wake-up and, where it runs at the tick's period and that \
         has room, {} us after the tick's start; \
         cpu/wake: its CPU us per wake-up), host steal, \
         misses no probe stall explains (unexpl: no wake-up a period late in the tick; no dt/2: \
         none even half a period late), PSS per role (MiB, near the end)",
        super::probe::AFTER_THE_TICK.as_micros()
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>20} {:>6} {:>4} {:>8} | {:>6} | {:>6} {:>7} {:>8} | {:>7} {:>7} {:>7} {:>7}",
        "n/K",
        "mode",
        "wait",
        "placement",
        "probe p50/p99/max",
        "stalls",
        "fifo",
        "cpu/wake",
        "steal%",
        "misses",
        "unexpl",
        "no dt/2",
        "world",
        "nav",
        "agents",
        "total"
    );
    let mib = |kb: u64| format!("{:.1}", kb as f64 / 1024.0);
    let dash = || "-".to_string();
    for r in rows {
        let (probe, stalls, fifo, per_wake) =
            r.probe
                .as_ref()
                .map_or((dash(), dash(), dash(), dash()), |p| {
                    (
                        format!("{}/{}/{}", us(p.p50_us), us(p.p99_us), us(p.max_us)),
                        p.stalls.to_string(),
                        p.fifo_priority.map_or("no".into(), |f| f.to_string()),
                        p.cpu_per_wake_us.map_or(dash(), |c| format!("{c:.1}")),
                    )
                });
        let pss = r.pss_kb.map_or([dash(), dash(), dash(), dash()], |p| {
            [
                mib(p.world),
                mib(p.navigator),
                mib(p.agents_total),
                mib(p.total()),
            ]
        });
        let _ = writeln!(
            s,
            "{} {:>20} {:>6} {:>4} {:>8} | {:>6} | {:>6} {:>7} {:>8} | {:>7} {:>7} {:>7} {:>7}",
            config_cols(r),
            probe,
            stalls,
            fifo,
            per_wake,
            r.steal_percent.map_or(dash(), |p| format!("{p:.2}")),
            r.deadline_misses,
            r.misses_unexplained.map_or(dash(), |m| m.to_string()),
            r.misses_without_half_stall
                .map_or(dash(), |m| m.to_string()),
            pss[0],
            pss[1],
            pss[2],
            pss[3],
        );
    }
}

fn latencies(s: &mut String, doc: &Bench) {
    let _ = writeln!(
        s,
        "\ntick latency (us; lockstep from the first perception, realtime from the scheduled start)"
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} | {:>7} {:>7} {:>7} {:>7}",
        "n/K", "mode", "wait", "placement", "ticks/s", "p50", "p90", "p99", "p99.9", "max", "miss",
        "compute", "x comp", "x ipc", "x bound"
    );
    for r in &doc.results {
        let _ = writeln!(
            s,
            "{} {:>8.0} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} | {:>7} {:>7.1} {:>7.2} {:>7.2}",
            config_cols(r),
            r.ticks_per_s,
            us(r.tick_p50_us),
            us(r.tick_p90_us),
            us(r.tick_p99_us),
            us(r.tick_p999_us),
            us(r.tick_max_us),
            r.deadline_misses,
            us(r.floor.compute_tick_us),
            r.ratio.to_compute,
            r.ratio.to_ipc_one_way,
            r.ratio.to_bound,
        );
    }
}

fn hops(s: &mut String, doc: &Bench) {
    let _ = writeln!(
        s,
        "\nhops p50/p99 (us), realtime start jitter, CPU seconds per role"
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>13} {:>13} {:>13} {:>13} | {:>6} {:>6} {:>7} {:>7}",
        "n/K",
        "mode",
        "wait",
        "placement",
        "deliver",
        "compute",
        "return",
        "jitter",
        "world",
        "nav",
        "agents",
        "wall"
    );
    let pair = |h: Option<&Hop>| {
        h.map_or("-".to_string(), |h| {
            format!("{}/{}", us(h.p50_us), us(h.p99_us))
        })
    };
    for r in &doc.results {
        let c = &r.cpu_s;
        let _ = writeln!(
            s,
            "{} {:>13} {:>13} {:>13} {:>13} | {:>6.2} {:>6.2} {:>7.2} {:>7.2}",
            config_cols(r),
            pair(Some(&r.hops.deliver)),
            pair(Some(&r.hops.compute)),
            pair(Some(&r.hops.ret)),
            pair(r.jitter.as_ref()),
            c.world,
            c.navigator,
            c.agents_total,
            r.wall_s,
        );
    }
}

fn targets(s: &mut String, doc: &Bench) {
    let _ = writeln!(s, "\ntargets:");
    let mut any = false;
    for r in &doc.results {
        for t in &r.targets {
            any = true;
            let _ = writeln!(
                s,
                "  [{}] {} ({}): {}",
                if t.met { "met" } else { "NOT MET" },
                t.target,
                r.label,
                t.detail,
            );
        }
    }
    if !any {
        let _ = writeln!(
            s,
            "  (no configuration of this run is one a target is stated for: n = 6/24/96 lockstep, \
             6 realtime at 1 kHz, 384 realtime at 100 Hz)"
        );
    }
}

/// The results that have `part`, each with it.
fn having<'a, T>(
    doc: &'a Bench,
    part: impl Fn(&'a BenchResult) -> Option<&'a T>,
) -> Vec<(&'a BenchResult, &'a T)> {
    doc.results
        .iter()
        .filter_map(|r| Some((r, part(r)?)))
        .collect()
}

/// CPU per agent-tick while the swarm ticked, against the compute floor per agent-tick.
fn cpu(s: &mut String, doc: &Bench) {
    let rows = having(doc, |r| r.cpu_per_agent_tick.as_ref());
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nCPU per agent-tick while ticking (us; every process, from /proc between two progress \
         reports), against the compute floor per agent-tick (the in-process sim's CPU per \
         tick / n, the mean of a pass before and one after the configuration) and the paced \
         floor (the same ticks at the configuration's period, sleeping between them as the \
         world does; realtime); runs/tick: \
         times a thread was put on a CPU per tick (all, world); wakes: what that many \
         wake-ups cost per agent-tick at the machine probe's CPU per wake-up"
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} | {:>14} {:>7}",
        "n/K",
        "mode",
        "wait",
        "placement",
        "ticks",
        "all",
        "world",
        "agents",
        "floor",
        "x floor",
        "paced",
        "x paced",
        "runs/tick",
        "wakes"
    );
    for (r, c) in rows {
        let runs = match (c.runs_per_tick, c.world_runs_per_tick) {
            (Some(a), Some(w)) => format!("{a:.1} ({w:.1})"),
            _ => "-".into(),
        };
        let _ = writeln!(
            s,
            "{} {:>7} {:>8.2} {:>8.2} {:>8.2} {:>8.3} {:>8.1} {:>8} {:>8} | {:>14} {:>7}",
            config_cols(r),
            c.ticks,
            c.all_us,
            c.world_us,
            c.agents_us,
            c.floor_us,
            c.to_floor,
            c.floor_paced_us.map_or("-".into(), |p| format!("{p:.3}")),
            c.to_paced_floor.map_or("-".into(), |x| format!("{x:.1}")),
            runs,
            c.wakes_us.map_or("-".into(), |w| format!("{w:.2}")),
        );
    }
}

/// Where the commands that came after their deadline were when it passed.
fn late(s: &mut String, doc: &Bench) {
    let rows = having(doc, |r| {
        r.late_commands.as_ref().filter(|l| l.all.total() > 0)
    });
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nlate commands (those that still came after their deadline), by where the deadline \
         passed: start (the perception went out late), deliver (the agent did not hold it yet), \
         compute (it had not sent its command), return (the command was out in time); all, and \
         in the misses the probe does not explain"
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>33} | {:>29}",
        "n/K", "mode", "wait", "placement", "all: start/deliver/compute/return", "unexplained"
    );
    let cols = |c: &contract::bench::PassedCounts| {
        format!("{}/{}/{}/{}", c.start, c.deliver, c.compute, c.ret)
    };
    for (r, l) in rows {
        let _ = writeln!(
            s,
            "{} {:>33} | {:>29}",
            config_cols(r),
            cols(&l.all),
            cols(&l.unexplained)
        );
    }
}

/// How the world began the missed ticks.
fn missed(s: &mut String, doc: &Bench) {
    let rows = having(doc, |r| {
        r.missed_ticks.as_ref().filter(|m| m.all.total() > 0)
    });
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nmissed ticks by how the world began them: overran (its previous tick's work ran half \
         a period into this one), woke late (out of its wait more than half a period late), on time \
         (the agents or the hops were late); all, and those the probe does not explain"
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>31} | {:>23}",
        "n/K", "mode", "wait", "placement", "all: overran/woke late/on time", "unexplained"
    );
    let cols =
        |c: &contract::bench::StartCounts| format!("{}/{}/{}", c.overran, c.woke_late, c.on_time);
    for (r, m) in rows {
        let _ = writeln!(
            s,
            "{} {:>31} | {:>23}",
            config_cols(r),
            cols(&m.all),
            cols(&m.unexplained)
        );
    }
    // How near a stall the unexplained ticks came, the first few of each configuration.
    for r in doc
        .results
        .iter()
        .filter(|r| !r.unexplained_ticks.is_empty())
    {
        let shown: Vec<String> = r
            .unexplained_ticks
            .iter()
            .take(8)
            .map(|u| {
                let w: Vec<String> = u.probe_worst_us.iter().map(|&x| us(x)).collect();
                format!("{}: {}", u.tick, w.join("/"))
            })
            .collect();
        let more = r.unexplained_ticks.len().saturating_sub(shown.len());
        let _ = writeln!(
            s,
            "  {}: unexplained ticks, the probe's latest wake-up per thread near each (us; CPU by CPU): {}{}",
            r.label,
            shown.join(", "),
            if more > 0 {
                format!(" (+{more} more)")
            } else {
                String::new()
            }
        );
    }
}

/// What the links added in each configuration over hosts, beside the Zenoh floor.
fn links(s: &mut String, doc: &Bench) {
    let over_hosts = having(doc, |r| r.link.as_ref());
    if over_hosts.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "\nlinks p50/p99 (us): world -> agent on host 0 (iceoryx2 only), world -> far agent, \
         far agent -> world's domain; Zenoh one way (round trip / 2); what the links add \
         (p50 far - p50 host 0); CPU s of the links"
    );
    let _ = writeln!(
        s,
        "{:>8} {:<8} {:<7} {:<9} {:>13} {:>13} {:>13} {:>13} {:>7} {:>6}",
        "n/K",
        "mode",
        "wait",
        "placement",
        "host 0",
        "far",
        "far return",
        "zenoh 1-way",
        "added",
        "links"
    );
    let pair = |h: &Hop| format!("{}/{}", us(h.p50_us), us(h.p99_us));
    let zenoh = doc.floors.zenoh.as_ref().map_or("-".to_string(), |z| {
        format!("{}/{}", us(z.rtt_p50_us / 2.0), us(z.rtt_p99_us / 2.0))
    });
    for (r, l) in over_hosts {
        let _ = writeln!(
            s,
            "{} {:>13} {:>13} {:>13} {:>13} {:>7} {:>6.2}",
            config_cols(r),
            pair(&l.local_deliver),
            pair(&l.far_deliver),
            pair(&l.far_return),
            zenoh,
            us(l.far_deliver.p50_us - l.local_deliver.p50_us),
            r.cpu_s.links.unwrap_or(f64::NAN),
        );
    }
}

/// One target of one configuration over the rounds: the rounds it was met in and not.
struct Tally<'a> {
    config: &'a str,
    target: &'a str,
    met: Vec<u32>,
    not: Vec<u32>,
}

/// With `--repeat`: every target of every configuration counted over the rounds that
/// measured it, and the rounds it was not met in.
fn over_rounds(s: &mut String, doc: &Bench) {
    let Some(rounds) = doc.config.rounds else {
        return;
    };
    // In the order of the results.
    let mut tallies: Vec<Tally> = Vec::new();
    for r in &doc.results {
        let round = r.round.unwrap_or(1);
        for t in &r.targets {
            let (config, target) = (r.configuration(), t.target.as_str());
            let i = match tallies
                .iter()
                .position(|x| x.config == config && x.target == target)
            {
                Some(i) => i,
                None => {
                    tallies.push(Tally {
                        config,
                        target,
                        met: Vec::new(),
                        not: Vec::new(),
                    });
                    tallies.len() - 1
                }
            };
            let tally = &mut tallies[i];
            if t.met {
                tally.met.push(round);
            } else {
                tally.not.push(round);
            }
        }
    }
    if tallies.is_empty() {
        return;
    }
    let _ = writeln!(s, "\ntargets over the {rounds} rounds:");
    for t in tallies {
        let measured = t.met.len() + t.not.len();
        let of = if measured < rounds as usize {
            format!(" ({} not measured)", rounds as usize - measured)
        } else {
            String::new()
        };
        let not: Vec<String> = t.not.iter().map(u32::to_string).collect();
        let not = match not.len() {
            0 => String::new(),
            1 => format!(": not in round {}", not[0]),
            _ => format!(": not in rounds {}", not.join(", ")),
        };
        let _ = writeln!(
            s,
            "  [met in {} of {measured}{of}] {} ({}){not}",
            t.met.len(),
            t.target,
            t.config
        );
    }
}

/// The readable table.
pub fn table(doc: &Bench) -> String {
    let mut s = String::new();
    let m = &doc.machine;
    let _ = writeln!(
        s,
        "\nswarm bench on {} ({} cores, kernel {}, load {} -> {}{})",
        m.cpu_model,
        m.cores,
        m.kernel,
        m.loadavg_start,
        m.loadavg_end,
        match doc.config.realtime_scheduling.as_deref() {
            Some("fifo") => ", SCHED_FIFO",
            _ => "",
        },
    );
    floors(&mut s, doc);
    latencies(&mut s, doc);
    hops(&mut s, doc);
    cpu(&mut s, doc);
    links(&mut s, doc);
    machine(&mut s, doc);
    late(&mut s, doc);
    missed(&mut s, doc);
    for r in &doc.failed {
        let _ = writeln!(s, "FAILED {}: {}", r.label, r.error);
    }
    targets(&mut s, doc);
    over_rounds(&mut s, doc);
    s
}

/// One figure of a result, as compared with a baseline.
type Figure = fn(&BenchResult) -> f64;

/// The change of every configuration against the same configuration in `old`.
pub fn compare(doc: &Bench, old: &Bench) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nchange against the baseline (new vs old; + is slower for latency)"
    );
    let pct = |new: f64, old: f64| {
        if old > 0.0 && new.is_finite() {
            format!("{:+.1}%", 100.0 * (new - old) / old)
        } else {
            "-".into()
        }
    };
    let mut matched = 0;
    for r in &doc.results {
        let Some(o) = old.results.iter().find(|o| o.same_config(r)) else {
            continue;
        };
        matched += 1;
        let mut line = format!(
            "  n={:<4} {:<8} {:<7} {:<9}",
            agents_col(r),
            r.mode,
            r.wait,
            r.placement
        );
        let figures: [(&str, Figure); 5] = [
            ("p50", |r| r.tick_p50_us),
            ("p99", |r| r.tick_p99_us),
            ("p99.9", |r| r.tick_p999_us),
            ("max", |r| r.tick_max_us),
            ("ticks/s", |r| r.ticks_per_s),
        ];
        for (name, get) in figures {
            let (n, o) = (get(r), get(o));
            let _ = write!(line, "  {name} {} -> {} ({})", us(o), us(n), pct(n, o));
        }
        let _ = write!(
            line,
            "  misses {} -> {}",
            o.deadline_misses, r.deadline_misses
        );
        let _ = writeln!(s, "{line}");
    }
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    for (name, n, o) in [
        (
            "IPC block rtt p50",
            doc.floors.ipc_rtt_block_p50_us,
            old.floors.ipc_rtt_block_p50_us,
        ),
        (
            "IPC spin rtt p50",
            doc.floors.ipc_rtt_spin_p50_us,
            old.floors.ipc_rtt_spin_p50_us,
        ),
    ] {
        let (n, o) = (nan(n), nan(o));
        let _ = writeln!(s, "  floor {name}: {o:.1} -> {n:.1} us ({})", pct(n, o));
    }
    if matched == 0 {
        let _ = writeln!(s, "  (no configuration of this run is in the baseline)");
    }
    s
}

/// The figures' file names in the output folder: percentiles against n, distributions.
pub const PLOTS: [&str; 2] = ["tick_latency_vs_n.png", "latency_distribution.png"];

/// Write the percentile and distribution figures; returns their paths.
pub fn plots(doc: &Bench, out: &Path) -> Result<Vec<PathBuf>> {
    let mut series: Vec<PercentileSeries> = Vec::new();
    let mut dists = Vec::new();
    for r in &doc.results {
        let per = match r.agents_per_process {
            0 | 1 => String::new(),
            k => format!(" k{k}"),
        };
        let round = r.round.map_or(String::new(), |k| format!(" r{k}"));
        let label = format!("{} {} {}{per}{round}", r.mode, r.wait, r.placement);
        let point = (
            r.agents as f64,
            r.tick_p50_us,
            r.tick_p99_us,
            r.tick_p999_us,
        );
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push(point),
            None => series.push(PercentileSeries {
                label: label.clone(),
                points: vec![point],
            }),
        }
        dists.push(Distribution {
            label: format!("n={} {label}", agents_col(r)),
            curve: r.distribution.iter().map(|p| (p[0], p[1])).collect(),
        });
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let compute: Vec<(f64, f64)> = doc
        .floors
        .compute_tick_us
        .iter()
        .map(|(&n, &v)| (n as f64, v))
        .collect();
    // The bound with the first placement's block floor (the default wait).
    let block_oneway = doc.floors.ipc_rtt_block_p50_us.unwrap_or(f64::NAN) / 2.0;
    let bound: Vec<(f64, f64)> = compute
        .iter()
        .map(|&(n, c)| (n, c + 1.5 * n * block_oneway))
        .collect();
    let a = plot_percentiles(&out.join(PLOTS[0]), &series, &compute, &bound)?;
    let b = plot_distribution(&out.join(PLOTS[1]), &dists)?;
    Ok(vec![a, b])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorded() -> Bench {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/bench/bench.json");
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    }

    #[test]
    fn the_table_shows_every_configuration_and_target() {
        let b = recorded();
        let t = table(&b);
        assert!(
            t.contains("compute (in-process sim)  n=6     5.4 us/tick"),
            "{t}"
        );
        assert!(
            t.contains("   6 lockstep block   default       6669 "),
            "{t}"
        );
        let targets: usize = b.results.iter().map(|r| r.targets.len()).sum();
        assert_eq!(
            t.matches("  [met] ").count() + t.matches("  [NOT MET] ").count(),
            targets
        );
        // Lockstep has no start jitter; realtime does.
        assert_eq!(t.matches("   - |").count(), 9, "{t}");
    }

    #[test]
    fn the_probe_steal_and_memory_are_shown_where_measured() {
        let mut b = recorded();
        assert!(!table(&b).contains("machine probe"), "an old file has none");
        b.floors.timer_wake_p50_us = Some(12.25);
        b.floors.timer_wake_p99_us = Some(80.0);
        b.floors.timer_wake_max_us = Some(1270.0);
        let r = b.results.iter_mut().find(|r| r.mode == "realtime").unwrap();
        r.probe = Some(contract::bench::ProbeStats {
            threads: 2,
            wakes: 1900,
            p50_us: 9.5,
            p99_us: 61.0,
            max_us: 1500.0,
            stalls: 1,
            fifo_priority: Some(90),
            cpu_per_wake_us: Some(41.5),
        });
        r.steal_percent = Some(4.5);
        r.misses_unexplained = Some(1);
        r.misses_without_half_stall = Some(0);
        r.pss_kb = Some(contract::bench::PssKb {
            world: 10240,
            navigator: 5120,
            agents_total: 30720,
            agent_processes: 6,
        });
        r.late_commands = Some(contract::bench::LateCommands {
            all: contract::bench::PassedCounts {
                start: 0,
                deliver: 7,
                compute: 2,
                ret: 1,
            },
            unexplained: contract::bench::PassedCounts {
                start: 0,
                deliver: 0,
                compute: 1,
                ret: 1,
            },
        });
        r.missed_ticks = Some(contract::bench::MissedTicks {
            all: contract::bench::StartCounts {
                overran: 1,
                woke_late: 3,
                on_time: 5,
            },
            unexplained: contract::bench::StartCounts {
                overran: 1,
                woke_late: 0,
                on_time: 0,
            },
        });
        r.unexplained_ticks = vec![contract::bench::UnexplainedTick {
            tick: 1610,
            probe_worst_us: vec![812.5, 45.0],
        }];
        let misses = r.deadline_misses;
        let t = table(&b);
        assert!(
            t.contains("unexplained ticks, the probe's latest wake-up per thread near each (us; CPU by CPU): 1610: 812.5/45.0"),
            "{t}"
        );
        assert!(
            t.contains("                          1/3/5 |                   1/0/0"),
            "{t}"
        );
        assert!(
            t.contains("                          0/7/2/1 |                       0/0/1/1"),
            "{t}"
        );
        assert!(
            t.contains("timer wake-up (machine probe, every realtime configuration)  p50   12.2 us  p99   80.0 us  max   1270 us"),
            "{t}"
        );
        let row = format!(
            "      9.5/61.0/1500      1   90     41.5 |   4.50 | {misses:>6}       1        0 |    10.0     5.0    30.0    45.0"
        );
        assert!(t.contains(&row), "{row}\n{t}");
    }

    /// `recorded()`'s first two configurations measured in three rounds, the first's
    /// second target not met in round 2, the second configuration not measured in round 3.
    fn in_rounds() -> Bench {
        let mut b = recorded();
        let two: Vec<_> = b.results[..2].to_vec();
        b.results.clear();
        for round in 1..=3u32 {
            for r in &two {
                if round == 3 && r.label == two[1].label {
                    continue;
                }
                let mut r = r.clone();
                r.label = format!("{}-r{round}", r.label);
                r.round = Some(round);
                for t in &mut r.targets {
                    t.met = true;
                }
                if round == 2 && r.label.starts_with(&two[0].label) {
                    r.targets[1].met = false;
                }
                b.results.push(r);
            }
        }
        b.config.rounds = Some(3);
        b
    }

    #[test]
    fn each_target_is_counted_over_the_rounds_that_measured_it() {
        let b = in_rounds();
        let t = table(&b);
        let over = t
            .split("targets over the 3 rounds:\n")
            .nth(1)
            .expect("the block");
        let lines: Vec<&str> = over.lines().take(4).collect();
        assert_eq!(
            lines,
            [
                "  [met in 3 of 3] lockstep n=6: >= 25000 ticks/s (n6-lockstep-block-default)",
                "  [met in 2 of 3] lockstep n=6: p50 <= compute + 1.5 n one-way IPC \
                 (n6-lockstep-block-default): not in round 2",
                "  [met in 2 of 2 (1 not measured)] lockstep n=6: >= 25000 ticks/s \
                 (n6-lockstep-spin-default)",
                "  [met in 2 of 2 (1 not measured)] lockstep n=6: p50 <= compute + 1.5 n \
                 one-way IPC (n6-lockstep-spin-default)",
            ]
        );
        assert!(
            !table(&recorded()).contains("targets over"),
            "no rounds, no block"
        );
    }

    #[test]
    fn a_round_is_compared_with_the_same_round_and_a_single_run_as_round_one() {
        let b = in_rounds();
        let single = recorded();
        let c = compare(&b, &single);
        // Round 1 of both configurations matches the file without rounds; 2 and 3 do not.
        assert_eq!(c.matches("  n=6    lockstep").count(), 2, "{c}");
        assert_eq!(
            compare(&b, &b).matches("  n=6    lockstep").count(),
            b.results.len()
        );
        assert_eq!(b.results[2].configuration(), "n6-lockstep-block-default");
    }

    #[test]
    fn a_comparison_with_itself_matches_every_configuration_unchanged() {
        let b = recorded();
        let c = compare(&b, &b);
        assert_eq!(c.matches("(+0.0%)").count(), b.results.len() * 5 + 2, "{c}");
        assert!(!c.contains("no configuration of this run is in the baseline"));
        let mut other = b.clone();
        other.results.iter_mut().for_each(|r| r.rate_hz = 100.0);
        assert!(compare(&b, &other).contains("no configuration of this run is in the baseline"));
    }
}
