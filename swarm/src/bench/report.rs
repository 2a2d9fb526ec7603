//! What `swarm bench` shows of its `bench.json`: the stdout table (every figure with
//! its floors and the targets met / not met), the change against a baseline run, and
//! the two PNG figures (percentiles against n, latency distribution).

use anyhow::Result;
use serde_json::Value;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use viz::plot::bench::{plot_distribution, plot_percentiles, Distribution, PercentileSeries};

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn us(v: &Value) -> String {
    let x = f(v);
    if x.is_nan() {
        "-".into()
    } else if x >= 1000.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.1}")
    }
}

/// The readable table.
pub fn table(doc: &Value) -> String {
    let mut s = String::new();
    let m = &doc["machine"];
    let _ = writeln!(
        s,
        "\nswarm bench on {} ({} cores, kernel {}, load {} -> {})",
        m["cpu_model"].as_str().unwrap_or("?"),
        m["cores"],
        m["kernel"].as_str().unwrap_or("?"),
        m["loadavg_start"].as_str().unwrap_or("?"),
        m["loadavg_end"].as_str().unwrap_or("?"),
    );
    let fl = &doc["floors"];
    let _ = writeln!(s, "\nfloors (measured in this run):");
    if let Some(c) = fl["compute_tick_us"].as_object() {
        for (n, v) in c {
            let _ = writeln!(s, "  compute (in-process sim)  n={n:<5} {} us/tick", us(v));
        }
    }
    for i in fl["ipc"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "  IPC round trip  {:<7} {:<9} p50 {:>6} us  p99 {:>6} us  p99.9 {:>6} us  max {:>6} us",
            i["wait"].as_str().unwrap_or("?"),
            i["placement"].as_str().unwrap_or("?"),
            us(&i["rtt_p50_us"]),
            us(&i["rtt_p99_us"]),
            us(&i["rtt_p999_us"]),
            us(&i["rtt_max_us"]),
        );
    }
    let _ = writeln!(
        s,
        "\ntick latency (us; lockstep from the first perception, realtime from the scheduled start)"
    );
    let _ = writeln!(
        s,
        "{:>4} {:<8} {:<7} {:<9} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} | {:>7} {:>7} {:>7} {:>7}",
        "n", "mode", "wait", "placement", "ticks/s", "p50", "p90", "p99", "p99.9", "max", "miss",
        "compute", "x comp", "x ipc", "x bound"
    );
    let results = doc["results"].as_array().cloned().unwrap_or_default();
    for r in &results {
        let _ = writeln!(
            s,
            "{:>4} {:<8} {:<7} {:<9} {:>8.0} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} | {:>7} {:>7.1} {:>7.2} {:>7.2}",
            r["agents"].as_u64().unwrap_or(0),
            r["mode"].as_str().unwrap_or("?"),
            r["wait"].as_str().unwrap_or("?"),
            r["placement"].as_str().unwrap_or("?"),
            f(&r["ticks_per_s"]),
            us(&r["tick_p50_us"]),
            us(&r["tick_p90_us"]),
            us(&r["tick_p99_us"]),
            us(&r["tick_p999_us"]),
            us(&r["tick_max_us"]),
            r["deadline_misses"].as_u64().unwrap_or(0),
            us(&r["floor"]["compute_tick_us"]),
            f(&r["ratio"]["to_compute"]),
            f(&r["ratio"]["to_ipc_one_way"]),
            f(&r["ratio"]["to_bound"]),
        );
    }
    let _ = writeln!(
        s,
        "\nhops p50/p99 (us), realtime start jitter, CPU seconds per role"
    );
    let _ = writeln!(
        s,
        "{:>4} {:<8} {:<7} {:<9} {:>13} {:>13} {:>13} {:>13} | {:>6} {:>6} {:>7} {:>7}",
        "n",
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
    for r in &results {
        let pair = |h: &Value| {
            if h.is_null() {
                "-".to_string()
            } else {
                format!("{}/{}", us(&h["p50_us"]), us(&h["p99_us"]))
            }
        };
        let c = &r["cpu_s"];
        let _ = writeln!(
            s,
            "{:>4} {:<8} {:<7} {:<9} {:>13} {:>13} {:>13} {:>13} | {:>6.2} {:>6.2} {:>7.2} {:>7.2}",
            r["agents"].as_u64().unwrap_or(0),
            r["mode"].as_str().unwrap_or("?"),
            r["wait"].as_str().unwrap_or("?"),
            r["placement"].as_str().unwrap_or("?"),
            pair(&r["hops"]["deliver"]),
            pair(&r["hops"]["compute"]),
            pair(&r["hops"]["return"]),
            pair(&r["jitter"]),
            f(&c["world"]),
            f(&c["navigator"]),
            f(&c["agents_total"]),
            f(&r["wall_s"]),
        );
    }
    for r in doc["failed"].as_array().into_iter().flatten() {
        let _ = writeln!(
            s,
            "FAILED {}: {}",
            r["label"].as_str().unwrap_or("?"),
            r["error"].as_str().unwrap_or("?")
        );
    }
    let _ = writeln!(s, "\ntargets:");
    let mut any = false;
    for r in &results {
        for t in r["targets"].as_array().into_iter().flatten() {
            any = true;
            let _ = writeln!(
                s,
                "  [{}] {} ({} {} {}): {}",
                if t["met"].as_bool() == Some(true) {
                    "met"
                } else {
                    "NOT MET"
                },
                t["target"].as_str().unwrap_or("?"),
                r["mode"].as_str().unwrap_or("?"),
                r["wait"].as_str().unwrap_or("?"),
                r["placement"].as_str().unwrap_or("?"),
                t["detail"].as_str().unwrap_or(""),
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
    s
}

fn key(r: &Value) -> String {
    format!(
        "{} {} {} {} {}",
        r["agents"], r["mode"], r["wait"], r["placement"], r["rate_hz"]
    )
}

/// The change of every configuration against the same configuration in `old`.
pub fn compare(doc: &Value, old: &Value) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\nchange against the baseline (new vs old; + is slower for latency)"
    );
    let old_results = old["results"].as_array().cloned().unwrap_or_default();
    let pct = |new: f64, old: f64| {
        if old > 0.0 && new.is_finite() {
            format!("{:+.1}%", 100.0 * (new - old) / old)
        } else {
            "-".into()
        }
    };
    let mut matched = 0;
    for r in doc["results"].as_array().into_iter().flatten() {
        let Some(o) = old_results.iter().find(|o| key(o) == key(r)) else {
            continue;
        };
        matched += 1;
        let mut line = format!(
            "  n={:<4} {:<8} {:<7} {:<9}",
            r["agents"].as_u64().unwrap_or(0),
            r["mode"].as_str().unwrap_or("?"),
            r["wait"].as_str().unwrap_or("?"),
            r["placement"].as_str().unwrap_or("?")
        );
        for (k, name) in [
            ("tick_p50_us", "p50"),
            ("tick_p99_us", "p99"),
            ("tick_p999_us", "p99.9"),
            ("tick_max_us", "max"),
            ("ticks_per_s", "ticks/s"),
        ] {
            let _ = write!(
                line,
                "  {name} {} -> {} ({})",
                us(&o[k]),
                us(&r[k]),
                pct(f(&r[k]), f(&o[k]))
            );
        }
        let _ = write!(
            line,
            "  misses {} -> {}",
            o["deadline_misses"], r["deadline_misses"]
        );
        let _ = writeln!(s, "{line}");
    }
    for (k, name) in [
        ("ipc_rtt_block_p50_us", "IPC block rtt p50"),
        ("ipc_rtt_spin_p50_us", "IPC spin rtt p50"),
    ] {
        let (n, o) = (f(&doc["floors"][k]), f(&old["floors"][k]));
        let _ = writeln!(s, "  floor {name}: {o:.1} -> {n:.1} us ({})", pct(n, o));
    }
    if matched == 0 {
        let _ = writeln!(s, "  (no configuration of this run is in the baseline)");
    }
    s
}

/// Write the percentile and distribution figures; returns their paths.
pub fn plots(doc: &Value, out: &Path) -> Result<Vec<PathBuf>> {
    let results = doc["results"].as_array().cloned().unwrap_or_default();
    let mut series: Vec<PercentileSeries> = Vec::new();
    let mut dists = Vec::new();
    for r in &results {
        let label = format!(
            "{} {} {}",
            r["mode"].as_str().unwrap_or("?"),
            r["wait"].as_str().unwrap_or("?"),
            r["placement"].as_str().unwrap_or("?")
        );
        let point = (
            f(&r["agents"]),
            f(&r["tick_p50_us"]),
            f(&r["tick_p99_us"]),
            f(&r["tick_p999_us"]),
        );
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push(point),
            None => series.push(PercentileSeries {
                label: label.clone(),
                points: vec![point],
            }),
        }
        let curve: Vec<(f64, f64)> = r["distribution"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
            .collect();
        dists.push(Distribution {
            label: format!("n={} {label}", r["agents"]),
            curve,
        });
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let compute: Vec<(f64, f64)> = doc["floors"]["compute_tick_us"]
        .as_object()
        .into_iter()
        .flatten()
        .filter_map(|(n, v)| Some((n.parse::<f64>().ok()?, v.as_f64()?)))
        .collect();
    let mut compute = compute;
    compute.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The bound with the first placement's block floor (the default wait).
    let block_oneway = f(&doc["floors"]["ipc_rtt_block_p50_us"]) / 2.0;
    let bound: Vec<(f64, f64)> = compute
        .iter()
        .map(|&(n, c)| (n, c + 1.5 * n * block_oneway))
        .collect();
    let a = plot_percentiles(
        &out.join("tick_latency_vs_n.png"),
        &series,
        &compute,
        &bound,
    )?;
    let b = plot_distribution(&out.join("latency_distribution.png"), &dists)?;
    Ok(vec![a, b])
}
