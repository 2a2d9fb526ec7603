//! `swarm bench`: arguments -> checked settings -> the benchmark (`crate::bench`) ->
//! `bench.json`, the plots, the table and the change against a baseline.

use crate::bench::{self, report, Settings};
use crate::cli::values::Seconds;
use crate::cli::{BenchArgs, BenchPlacement};
use crate::{exit, load, CmdResult, Failure};
use anyhow::{anyhow, Context};
use contract::bench::{to_sorted_json, Bench, BENCH_FILE};
use launch::{Placement, PlacementKind, RunId};
use transport::wait::Wait;

/// `--rate`: a tick rate in Hz, > 0 and at most `max`.
pub fn check_rate(r: f64, max: f64) -> Result<f64, Failure> {
    if r.is_finite() && r > 0.0 && r <= max {
        return Ok(r);
    }
    Err(Failure::bad_input(anyhow!(
        "--rate {r}: must be a tick rate in Hz, > 0 and <= {max}"
    )))
}

/// `--baseline`: an earlier bench.json.
fn baseline(p: &std::path::Path) -> Result<Bench, Failure> {
    let bad = |m: String| Failure::bad_input(anyhow!("--baseline {}: {m}", p.display()));
    let text = std::fs::read_to_string(p).map_err(|e| bad(e.to_string()))?;
    serde_json::from_str(&text).map_err(|e| bad(format!("not a bench.json: {e}")))
}

fn settings(a: &BenchArgs) -> Result<(Settings, Option<Bench>), Failure> {
    let bad = |m: String| Failure::bad_input(anyhow!(m));
    let q = a.quick;
    let rate_hz = check_rate(a.rate, 100_000.0)?;
    let ticks = match (a.ticks, a.duration) {
        (Some(t), _) => t,
        (None, Some(Seconds(d))) => (d * rate_hz).round() as u64,
        (None, None) if q => 1000,
        (None, None) => (3.0 * rate_hz).round() as u64,
    };
    if !(20..=100_000_000).contains(&ticks) {
        return Err(bad(format!(
            "--ticks: {ticks} ticks is outside 20..=100000000 (--duration x --rate)"
        )));
    }
    let default_agents: &[u64] = if q { &[6, 24] } else { &[6, 24, 96] };
    let default_waits: &[Wait] = if q {
        &[Wait::Block, Wait::Spin]
    } else {
        &[
            Wait::Block,
            Wait::Spin,
            Wait::Hybrid {
                spin: transport::wait::HYBRID_SPIN,
            },
        ]
    };
    let placements = a
        .placement
        .iter()
        .map(|&k| placement(k).map_err(|e| bad(format!("--placement: {e:#}"))))
        .collect::<Result<Vec<_>, _>>()?;
    if a.placement.contains(&BenchPlacement::Remote) && !a.external.is_empty() {
        return Err(bad(
            "--placement remote and --external together are not supported (an external agent joins host 0's domain)".into(),
        ));
    }
    let agents: Vec<usize> = a
        .agents
        .as_deref()
        .unwrap_or(default_agents)
        .iter()
        .map(|&n| n as usize)
        .collect();
    // Every configuration must have the external agents.
    let fewest = agents.iter().copied().min().unwrap_or(0);
    let external = crate::launching::external_agents(&a.external, fewest)?;
    let agent_delays = crate::launching::agent_delays(&a.agent_delay, fewest)?;
    let scenarios = agents
        .iter()
        .map(|&n| Ok((n, bench::measure::bench_scenario(n, rate_hz, ticks)?)))
        .collect::<Result<_, Failure>>()?;
    let waits = a.wait.clone().unwrap_or_else(|| {
        // Under --rt, spin is no choice (launch::rt::check_waits).
        let rt_ok = |w: &&Wait| !a.rt || **w != Wait::Spin;
        default_waits.iter().filter(rt_ok).copied().collect()
    });
    let rt = launch::rt::plan(a.rt, &waits).map_err(bad)?;
    let mut per_process: Vec<usize> = a.agents_per_process.iter().map(|&k| k as usize).collect();
    per_process.sort_unstable();
    per_process.dedup();
    let st = Settings {
        agents,
        per_process,
        scenarios,
        modes: a.modes.clone(),
        waits,
        placements,
        rate_hz,
        ticks,
        quick: q,
        out: a
            .out
            .clone()
            .unwrap_or_else(|| load::default_out("bench", "swarm")),
        run_id: a.run_id.clone().unwrap_or_else(RunId::fresh),
        round_trips: if q { 3000 } else { 20_000 },
        external,
        agent_delays,
        rt,
        steer_kernel_threads: !a.leave_kernel_threads,
        rounds: a.repeat,
    };
    if st.runs() >= 10_000 {
        return Err(bad(format!(
            "{} configurations: at most 9999 (--agents x --agents-per-process x --modes x --wait x --placement x --repeat)",
            st.runs()
        )));
    }
    let base = a.baseline.as_deref().map(baseline).transpose()?;
    Ok((st, base))
}

/// The processes' placement of `k` on this machine; `remote` needs the link's binaries
/// (the build with `--features zenoh`), looked for before anything starts.
fn placement(k: BenchPlacement) -> anyhow::Result<Placement> {
    let cpus = |k| Placement::new(k);
    match k {
        BenchPlacement::Default => cpus(PlacementKind::Default),
        BenchPlacement::Split => cpus(PlacementKind::Split),
        BenchPlacement::OneCore => cpus(PlacementKind::OneCore),
        BenchPlacement::Remote => {
            launch::spawn::binary("swarm-link")?;
            launch::spawn::binary("swarm-zenoh-floor")?;
            Ok(Placement {
                name: bench::REMOTE.into(),
                ..cpus(PlacementKind::Default)?
            })
        }
    }
}

/// The output folder, made and checked before the first floor: a file the run writes at
/// its end whose path a folder holds, or a folder it may not write in, would cost the
/// whole run.
fn check_out(out: &std::path::Path) -> Result<(), Failure> {
    let bad = |m: String| Failure::bad_input(anyhow!("--out {}: {m}", out.display()));
    std::fs::create_dir_all(out).map_err(|e| bad(format!("cannot make the folder: {e}")))?;
    for f in std::iter::once(BENCH_FILE).chain(report::PLOTS) {
        if out.join(f).is_dir() {
            return Err(bad(format!(
                "{f} there is a folder; the run writes a file of that name"
            )));
        }
    }
    for d in ["hlog", "runs"] {
        let p = out.join(d);
        if p.exists() && !p.is_dir() {
            return Err(bad(format!(
                "{d} there is a file; the run writes a folder of that name"
            )));
        }
    }
    let probe = out.join(".swarm-bench-can-write");
    std::fs::write(&probe, b"").map_err(|e| bad(format!("cannot write in it: {e}")))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

pub fn bench(a: &BenchArgs) -> CmdResult {
    let (st, base) = settings(a)?;
    check_out(&st.out)?;
    transport::signals::install();
    eprintln!(
        "swarm bench: {} configuration(s){}, {} ticks each at {} Hz, out {}",
        st.configurations(),
        if st.rounds > 1 {
            format!(" x {} rounds", st.rounds)
        } else {
            String::new()
        },
        st.ticks,
        st.rate_hz,
        st.out.display()
    );
    let Some(doc) = bench::run(&st)? else {
        eprintln!("swarm bench: stopped by a signal while measuring the floors; nothing written");
        return Ok(exit::INTERRUPTED);
    };
    let path = st.out.join(BENCH_FILE);
    std::fs::write(&path, to_sorted_json(&doc)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let plots = if doc.results.is_empty() {
        Vec::new()
    } else {
        report::plots(&doc, &st.out)?
    };
    print!("{}", report::table(&doc));
    if let Some(b) = &base {
        print!("{}", report::compare(&doc, b));
    }
    println!("  bench.json     {}", path.display());
    for p in plots {
        println!("  plot           {}", p.display());
    }
    println!("  histograms     {}", st.out.join("hlog").display());
    if !doc.failed.is_empty() {
        eprintln!(
            "swarm bench: {} configuration(s) failed (see `failed` in bench.json)",
            doc.failed.len()
        );
    }
    if !doc.not_run.is_empty() {
        return Ok(exit::INTERRUPTED);
    }
    if !doc.failed.is_empty() {
        return Ok(exit::FAILED);
    }
    Ok(exit::OK)
}
