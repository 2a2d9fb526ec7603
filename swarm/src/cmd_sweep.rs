//! `swarm sweep`: many independent velocity draws in parallel; the paper's
//! no-collision claim measured as a contact rate and a `d_min` distribution.

use crate::cli::SweepArgs;
use crate::progress::Progress;
use crate::{exit, load, CmdResult, Failure};
use anyhow::{anyhow, Context};
use serde::Serialize;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use transport::signals;
use world::record::NullSink;

/// One draw's outcome.
#[derive(Debug, Clone, Serialize)]
pub struct Draw {
    pub seed: u64,
    pub min_distance: f64,
    pub min_distance_time: f64,
    pub collisions: u64,
    pub final_formation_error: f64,
    pub final_velocity_error: f64,
    pub final_laplacian_rank: usize,
}

#[derive(Debug, Serialize)]
struct SweepReport {
    scenario: String,
    seeds: u64,
    first_seed: u64,
    contact_distance: f64,
    draws_with_contact: u64,
    contact_rate: f64,
    /// 95 % Wilson score interval of the contact rate.
    contact_rate_ci95: [f64; 2],
    d_min: Quantiles,
    converged: u64,
    wall_seconds: f64,
    draws: Vec<Draw>,
}

#[derive(Debug, Serialize)]
struct Quantiles {
    min: f64,
    p05: f64,
    p25: f64,
    p50: f64,
    p75: f64,
    p95: f64,
    max: f64,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let idx = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (idx.floor() as usize, idx.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (idx - lo as f64)
}

fn wilson(k: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (k, n, z) = (k as f64, n as f64, 1.96f64);
    let p = k / n;
    let den = 1.0 + z * z / n;
    let mid = (p + z * z / (2.0 * n)) / den;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / den;
    [(mid - half).max(0.0), (mid + half).min(1.0)]
}

pub fn sweep(a: &SweepArgs) -> CmdResult {
    if a.seeds == 0 {
        return Err(Failure::bad_input(anyhow!("--seeds must be >= 1")));
    }
    let base = load::load(&a.scenario)?;
    let (text, _) = load::scenario_text(&a.scenario.scenario)?;
    let probe: toml::Table = toml::from_str(&text).unwrap_or_default();
    let explicit = probe
        .get("initial")
        .and_then(|i| i.get("velocities"))
        .is_some()
        && !a
            .scenario
            .set
            .iter()
            .any(|s| s.starts_with("initial.velocity_box"));
    if explicit {
        return Err(Failure::bad_input(anyhow!(
            "scenario `{}` gives explicit initial velocities; a sweep draws them: add --set initial.velocity_box=2.0",
            a.scenario.scenario
        )));
    }
    let mut sets = a.scenario.set.clone();
    if let Some(crate::cli::values::Seconds(d)) = a.scenario.duration {
        sets.push(format!("run.duration={d:?}"));
    }
    // Validate every seed's scenario before starting work.
    let scenarios: Vec<_> = (a.first_seed..a.first_seed + a.seeds)
        .map(|seed| {
            let mut s = sets.clone();
            s.push(format!("initial.seed={seed}"));
            load::parse(&a.scenario.scenario, &s).map(|sc| (seed, sc))
        })
        .collect::<Result<_, _>>()?;
    let jobs = a
        .jobs
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .max(1);
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("sweep", &base.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    signals::install();
    let start = Instant::now();
    let next = AtomicU64::new(0);
    let done = AtomicU64::new(0);
    let results = Mutex::new(Vec::with_capacity(scenarios.len()));
    let progress = Mutex::new(Progress::new("sweep"));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                if signals::received().is_some() {
                    break;
                }
                let k = next.fetch_add(1, Ordering::SeqCst) as usize;
                let Some((seed, s)) = scenarios.get(k) else {
                    break;
                };
                let sum = world::sim::simulate(s, &mut NullSink).summary(s, "sim");
                let d = Draw {
                    seed: *seed,
                    min_distance: sum.min_distance,
                    min_distance_time: sum.min_distance_time,
                    collisions: sum.collisions,
                    final_formation_error: sum.final_formation_error,
                    final_velocity_error: sum.final_velocity_error,
                    final_laplacian_rank: sum.final_laplacian_rank,
                };
                results.lock().unwrap_or_else(|e| e.into_inner()).push(d);
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                progress
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .update(n, a.seeds, "");
            });
        }
    });
    progress.lock().unwrap_or_else(|e| e.into_inner()).finish();
    let mut draws = results.into_inner().unwrap_or_else(|e| e.into_inner());
    draws.sort_by_key(|d| d.seed);
    let c = base.params.c();
    let n = draws.len() as u64;
    let with_contact = draws.iter().filter(|d| d.collisions > 0).count() as u64;
    let mut dm: Vec<f64> = draws.iter().map(|d| d.min_distance).collect();
    dm.sort_by(f64::total_cmp);
    let converged = draws
        .iter()
        .filter(|d| d.final_formation_error < 1e-2)
        .count() as u64;
    let report = SweepReport {
        scenario: base.name.clone(),
        seeds: n,
        first_seed: a.first_seed,
        contact_distance: c,
        draws_with_contact: with_contact,
        contact_rate: if n > 0 {
            with_contact as f64 / n as f64
        } else {
            0.0
        },
        contact_rate_ci95: wilson(with_contact, n),
        d_min: Quantiles {
            min: quantile(&dm, 0.0),
            p05: quantile(&dm, 0.05),
            p25: quantile(&dm, 0.25),
            p50: quantile(&dm, 0.5),
            p75: quantile(&dm, 0.75),
            p95: quantile(&dm, 0.95),
            max: quantile(&dm, 1.0),
        },
        converged,
        wall_seconds: start.elapsed().as_secs_f64(),
        draws,
    };
    let mut csv = String::from("seed,min_distance,min_distance_time,collisions,final_formation_error,final_velocity_error,final_laplacian_rank\n");
    for d in &report.draws {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            d.seed,
            d.min_distance,
            d.min_distance_time,
            d.collisions,
            d.final_formation_error,
            d.final_velocity_error,
            d.final_laplacian_rank
        );
    }
    std::fs::write(out.join("sweep.csv"), csv).context("writing sweep.csv")?;
    std::fs::write(
        out.join("sweep.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )
    .context("writing sweep.json")?;
    // The sweep's figure; the numbers above are already on disk if it fails.
    let d_min: Vec<f64> = report.draws.iter().map(|d| d.min_distance).collect();
    let contacts: Vec<bool> = report.draws.iter().map(|d| d.collisions > 0).collect();
    let figure = if d_min.is_empty() {
        Err(anyhow!("no draw finished"))
    } else {
        viz::plot_sweep(&out.join("sweep.png"), &d_min, &contacts, c)
    };
    let q = &report.d_min;
    println!(
        "{}: {} draws, velocities uniform in the scenario's velocity box, seeds {}..{}",
        report.scenario,
        n,
        a.first_seed,
        a.first_seed + a.seeds - 1
    );
    println!(
        "  contact (d <= 2 r_in = {c}): {with_contact} of {n} draws = {:.1} % (95 % CI {:.1}-{:.1} %)",
        100.0 * report.contact_rate,
        100.0 * report.contact_rate_ci95[0],
        100.0 * report.contact_rate_ci95[1]
    );
    println!(
        "  d_min: min {:.3}  p5 {:.3}  p25 {:.3}  median {:.3}  p75 {:.3}  p95 {:.3}  max {:.3}",
        q.min, q.p05, q.p25, q.p50, q.p75, q.p95, q.max
    );
    println!("  converged (formation error < 1e-2): {converged} of {n}");
    println!(
        "  {:.1} s on {jobs} threads; results in {}",
        report.wall_seconds,
        out.display()
    );
    let code = match figure {
        Ok(p) => {
            println!("  figure: {}", p.display());
            exit::OK
        }
        Err(e) => {
            eprintln!("swarm: warning: the sweep's figure failed: {e:#}");
            exit::FAILED
        }
    };
    if n < a.seeds {
        println!("  INTERRUPTED after {n} of {} draws", a.seeds);
        return Ok(exit::INTERRUPTED);
    }
    Ok(code)
}
