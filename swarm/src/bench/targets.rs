//! The performance targets `swarm bench` states, and whether a measured configuration
//! met them (printed as met / not met; docs/performance.md explains them).

use contract::bench::{BenchResult, CpuPerAgentTick, Target};

fn target(name: impl Into<String>, met: bool, detail: String) -> Target {
    Target {
        target: name.into(),
        met,
        detail,
    }
}

/// The targets stated for `r`'s configuration (none for most).
pub fn targets(r: &BenchResult, rate: f64, ticks: u64) -> Vec<Target> {
    let n = r.agents;
    let mut t = Vec::new();
    let (p50, p99, bound) = (r.tick_p50_us, r.tick_p99_us, r.floor.bound_us);
    match r.mode.as_str() {
        "lockstep" => {
            if n == 6 {
                let tps = r.ticks_per_s;
                t.push(target(
                    "lockstep n=6: >= 25000 ticks/s",
                    tps >= 25_000.0,
                    format!("{tps:.0} ticks/s"),
                ));
            }
            if [6, 24, 96].contains(&n) {
                t.push(target(
                    format!("lockstep n={n}: p50 <= compute + 1.5 n one-way IPC"),
                    p50 <= bound,
                    format!("p50 {p50:.1} us vs bound {bound:.1} us"),
                ));
            }
        }
        "realtime" => {
            if n == 6 && (rate - 1000.0).abs() < 1e-9 {
                let misses = r.deadline_misses;
                let secs = ticks as f64 / rate;
                let long_enough = secs >= 60.0;
                t.push(target(
                    "realtime 1 kHz n=6 60 s: 0 misses, p99 < 200 us",
                    misses == 0 && p99 < 200.0 && long_enough,
                    format!(
                        "{misses} misses, p99 {p99:.1} us over {secs:.0} s{}",
                        if long_enough {
                            ""
                        } else {
                            " (needs --duration 60)"
                        }
                    ),
                ));
                if let (Some(probe), Some(unexplained)) = (&r.probe, r.misses_unexplained) {
                    t.push(machine_target(r, probe.p99_us, unexplained, secs));
                }
            }
            // Spinning burns the CPU it waits with by design: the target is for the others.
            if let (Some(c), false) = (&r.cpu_per_agent_tick, r.wait == "spin") {
                t.push(target(
                    "realtime: CPU per agent-tick <= 3x the compute floor",
                    c.to_floor <= 3.0,
                    format!(
                        "{:.2} us per agent-tick vs floor {:.3} us: {:.1}x{}",
                        c.all_us,
                        c.floor_us,
                        c.to_floor,
                        cpu_caveats(c)
                    ),
                ));
            }
            if n == 384 && (rate - 100.0).abs() < 1e-9 {
                let pct = 100.0 * r.deadline_miss_rate;
                t.push(target(
                    "realtime 100 Hz n=384: miss rate < 0.1 %",
                    pct < 0.1,
                    format!("{pct:.3} % of ticks missed"),
                ));
            }
        }
        _ => {}
    }
    t
}

/// The 1 kHz target against the machine probe of the same run: tick p99 within 100 us
/// and start jitter p99 within 20 us of the probe's p99, no miss the probe does not
/// explain, and on a quiet host (probe p99 < 100 us) tick p99 < 200 us.
/// Passes of the floor before and after a configuration further apart than this (the
/// larger over the smaller, less one) say the host's speed moved while it ran.
const FLOOR_PASSES_APART: f64 = 0.2;

/// What the CPU target's figure needs beside it: the paced floor's ratio, and a warning
/// when the floor passes before and after disagree (the ratio then rests on a host
/// whose speed moved: the swarm's CPU was measured between two different machines).
fn cpu_caveats(c: &CpuPerAgentTick) -> String {
    let mut s = String::new();
    if let Some(x) = c.to_paced_floor {
        s += &format!(" ({x:.1}x the paced floor)");
    }
    if let (Some(b), Some(a)) = (c.floor_before_us, c.floor_after_us) {
        let apart = b.max(a) / b.min(a) - 1.0;
        if apart > FLOOR_PASSES_APART {
            s += &format!(
                "; the floor passes before and after were {:.0} % apart ({b:.3} / {a:.3} us): \
                 the host's speed moved, the ratio is uncertain",
                100.0 * apart
            );
        }
    }
    s
}

fn machine_target(r: &BenchResult, probe_p99: f64, unexplained: u64, secs: f64) -> Target {
    let p99 = r.tick_p99_us;
    let jitter = r.jitter.as_ref().map_or(f64::NAN, |j| j.p99_us);
    let quiet = probe_p99 < 100.0;
    let long_enough = secs >= 60.0;
    let met = long_enough
        && p99 <= probe_p99 + 100.0
        && jitter <= probe_p99 + 20.0
        && unexplained == 0
        && (!quiet || p99 < 200.0);
    target(
        "realtime 1 kHz n=6 60 s: p99 <= probe p99 + 100 us, jitter p99 <= probe p99 + 20 us, \
         0 unexplained misses",
        met,
        format!(
            "p99 {p99:.1} us, jitter p99 {jitter:.1} us, probe p99 {probe_p99:.1} us{}, \
             {unexplained} unexplained of {} misses over {secs:.0} s{}",
            if quiet {
                " (quiet host: p99 < 200 us)"
            } else {
                ""
            },
            r.deadline_misses,
            if long_enough {
                ""
            } else {
                " (needs --duration 60)"
            }
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::bench::Bench;

    #[test]
    fn the_recorded_benchmarks_targets_are_recomputed_exactly() {
        let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/bench");
        let mut checked = 0;
        for f in [
            "bench.json",
            "realtime-60s.json",
            "realtime-384-100hz.json",
            "probe/quick.json",
            "probe/realtime-60s.json",
            "probe/realtime-60s-rt.json",
        ] {
            let text = std::fs::read_to_string(docs.join(f)).unwrap();
            let b: Bench = serde_json::from_str(&text).unwrap();
            for r in &b.results {
                assert_eq!(
                    targets(r, b.config.rate_hz, b.config.ticks),
                    r.targets,
                    "{f} {}",
                    r.label
                );
                checked += r.targets.len();
            }
        }
        assert!(checked >= 14, "{checked}");
    }

    #[test]
    fn the_cpu_figure_gives_the_paced_floor_and_warns_when_the_floor_passes_disagree() {
        let mut c = CpuPerAgentTick {
            ticks: 900,
            all_us: 0.9,
            world_us: 0.6,
            agents_us: 0.3,
            floor_us: 0.3,
            floor_before_us: Some(0.29),
            floor_after_us: Some(0.31),
            to_floor: 3.0,
            floor_paced_us: Some(0.45),
            to_paced_floor: Some(2.0),
            runs_per_tick: None,
            world_runs_per_tick: None,
            wakes_us: None,
        };
        assert_eq!(cpu_caveats(&c), " (2.0x the paced floor)");
        // 0.250 and 0.350: 40 % apart.
        (c.floor_before_us, c.floor_after_us) = (Some(0.25), Some(0.35));
        assert_eq!(
            cpu_caveats(&c),
            " (2.0x the paced floor); the floor passes before and after were 40 % apart \
             (0.250 / 0.350 us): the host's speed moved, the ratio is uncertain"
        );
        // Files from before either field: nothing added.
        (c.floor_before_us, c.to_paced_floor) = (None, None);
        assert_eq!(cpu_caveats(&c), "");
    }

    #[test]
    fn the_machine_target_compares_with_the_probe_of_the_same_run() {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../docs/bench/realtime-60s.json"),
        )
        .unwrap();
        let b: Bench = serde_json::from_str(&text).unwrap();
        let mut r = b
            .results
            .into_iter()
            .find(|r| r.agents == 6 && r.jitter.is_some())
            .unwrap();
        r.tick_p99_us = 250.0;
        r.jitter.as_mut().unwrap().p99_us = 160.0;
        r.probe = Some(contract::bench::ProbeStats {
            threads: 2,
            wakes: 60_000,
            p50_us: 50.0,
            p99_us: 150.0,
            max_us: 2000.0,
            stalls: 3,
            fifo_priority: None,
            cpu_per_wake_us: None,
        });
        r.misses_unexplained = Some(0);
        let t = machine_target(&r, 150.0, 0, 60.0);
        assert!(t.met, "{t:?}");
        assert_eq!(
            t.detail,
            format!(
                "p99 250.0 us, jitter p99 160.0 us, probe p99 150.0 us, 0 unexplained of {} misses over 60 s",
                r.deadline_misses
            )
        );
        assert!(
            !machine_target(&r, 150.0, 1, 60.0).met,
            "an unexplained miss"
        );
        assert!(
            !machine_target(&r, 140.0, 0, 60.0).met,
            "jitter beyond probe + 20"
        );
        assert!(!machine_target(&r, 150.0, 0, 20.0).met, "too short");
        // A quiet host: p99 must also be below 200 us.
        r.jitter.as_mut().unwrap().p99_us = 50.0;
        let q = machine_target(&r, 90.0, 0, 60.0);
        assert!(
            !q.met && q.detail.contains("(quiet host: p99 < 200 us)"),
            "{q:?}"
        );
        r.tick_p99_us = 180.0;
        assert!(machine_target(&r, 90.0, 0, 60.0).met);
        assert_eq!(targets(&r, 1000.0, 60_000).len(), 2);
    }
}
