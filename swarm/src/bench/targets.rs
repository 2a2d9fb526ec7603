//! The performance targets `swarm bench` states, and whether a measured configuration
//! met them (printed as met / not met; docs/performance.md explains them).

use contract::bench::{BenchResult, Target};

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

#[cfg(test)]
mod tests {
    use super::*;
    use contract::bench::Bench;

    #[test]
    fn the_recorded_benchmarks_targets_are_recomputed_exactly() {
        let docs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/bench");
        let mut checked = 0;
        for f in ["bench.json", "realtime-60s.json", "realtime-384-100hz.json"] {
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
        assert!(checked >= 8, "{checked}");
    }
}
