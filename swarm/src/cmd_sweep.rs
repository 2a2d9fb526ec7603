//! `swarm sweep`: many independent velocity draws in parallel; the paper's
//! no-collision claim measured as a contact rate and a `d_min` distribution, with the
//! convergence rate and time, standoffs, and (`--compare-safety`) the safety filter on and
//! off over the same seeds side by side.

use crate::cli::SweepArgs;
use crate::progress::Progress;
use crate::{exit, load, CmdResult, Failure};
use anyhow::{anyhow, Context};
use contract::events::Event;
use contract::run_folder::TickRecord;
use serde::Serialize;
use shared::scenario::Scenario;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use transport::signals;
use world::record::RunSink;

/// A draw has converged when its final formation error is below this, m.
pub const CONVERGED: f64 = 1e-2;
/// A draw that has not converged but whose final velocity error is below this (m/s) has
/// come to rest in the navigator's frame: a standoff (deadlock).
pub const AT_REST: f64 = 1e-2;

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
    /// From this recorded time on, the formation error stayed below [`CONVERGED`]; `None`
    /// when the draw did not converge.
    pub convergence_time: Option<f64>,
    /// Not converged and at rest: a standoff.
    pub standoff: bool,
    /// The largest commanded `|u|` of any agent at any recorded tick, m/s^2.
    pub max_command: f64,
    /// With the safety filter: ticks with an infeasible solve.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub infeasible_ticks: Option<u64>,
}

/// The figures of one arm: every seed run one way.
#[derive(Debug, Serialize)]
struct Arm {
    /// `control.safety` of the arm: `"none"` or `"cbf"`.
    safety: String,
    draws_with_contact: u64,
    contact_rate: f64,
    /// 95 % Wilson score interval of the contact rate.
    contact_rate_ci95: [f64; 2],
    d_min: Quantiles,
    converged: u64,
    convergence_rate: f64,
    /// 95 % Wilson score interval of the convergence rate.
    convergence_rate_ci95: [f64; 2],
    /// Over the converged draws (absent when none converged).
    #[serde(skip_serializing_if = "Option::is_none")]
    convergence_time: Option<Quantiles>,
    standoffs: u64,
    /// With the safety filter: draws with at least one infeasible tick.
    #[serde(skip_serializing_if = "Option::is_none")]
    draws_with_infeasible: Option<u64>,
    max_command: f64,
    draws: Vec<Draw>,
}

#[derive(Debug, Serialize)]
struct SweepReport {
    scenario: String,
    seeds: u64,
    first_seed: u64,
    contact_distance: f64,
    /// `--stall`: the agent that brakes to a hover instead of following its control law.
    #[serde(skip_serializing_if = "Option::is_none")]
    stalled_agent: Option<usize>,
    #[serde(flatten)]
    arm: Arm,
    /// `--compare-safety`: the same seeds with `control.safety = "none"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    compared: Option<Arm>,
    wall_seconds: f64,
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

impl Quantiles {
    fn of(mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        Quantiles {
            min: quantile(&v, 0.0),
            p05: quantile(&v, 0.05),
            p25: quantile(&v, 0.25),
            p50: quantile(&v, 0.5),
            p75: quantile(&v, 0.75),
            p95: quantile(&v, 0.95),
            max: quantile(&v, 1.0),
        }
    }

    fn line(&self) -> String {
        format!(
            "min {:.3}  p5 {:.3}  p25 {:.3}  median {:.3}  p75 {:.3}  p95 {:.3}  max {:.3}",
            self.min, self.p05, self.p25, self.p50, self.p75, self.p95, self.max
        )
    }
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

/// Watches one draw's recorded ticks: when the formation error last came below
/// [`CONVERGED`] for good, and the largest command.
#[derive(Debug, Default)]
struct DrawWatch {
    converged_since: Option<f64>,
    max_command: f64,
}

impl RunSink for DrawWatch {
    fn record(&mut self, r: &TickRecord<'_>) {
        for u in r.u {
            self.max_command = self.max_command.max(u.norm());
        }
        if r.metrics.max_formation_error < CONVERGED {
            self.converged_since.get_or_insert(r.t);
        } else {
            self.converged_since = None;
        }
    }
    fn event(&mut self, _: &Event) {}
}

/// Simulate one draw (with agent `stall` stalled, if any).
fn run_draw(seed: u64, s: &Scenario, stall: Option<usize>) -> Draw {
    let mut watch = DrawWatch::default();
    let sum = world::sim::simulate_with(s, &mut watch, stall).summary(s, "sim");
    let converged = sum.final_formation_error < CONVERGED;
    Draw {
        seed,
        min_distance: sum.min_distance,
        min_distance_time: sum.min_distance_time,
        collisions: sum.collisions,
        final_formation_error: sum.final_formation_error,
        final_velocity_error: sum.final_velocity_error,
        final_laplacian_rank: sum.final_laplacian_rank,
        convergence_time: if converged {
            watch.converged_since
        } else {
            None
        },
        standoff: !converged && sum.final_velocity_error < AT_REST,
        max_command: watch.max_command,
        infeasible_ticks: sum.infeasible_ticks,
    }
}

/// The figures of one arm's draws (sorted by seed).
fn arm(safety: &str, draws: Vec<Draw>) -> Arm {
    let n = draws.len() as u64;
    let with_contact = draws.iter().filter(|d| d.collisions > 0).count() as u64;
    let converged = draws
        .iter()
        .filter(|d| d.final_formation_error < CONVERGED)
        .count() as u64;
    let times: Vec<f64> = draws.iter().filter_map(|d| d.convergence_time).collect();
    let rate = |k: u64| if n > 0 { k as f64 / n as f64 } else { 0.0 };
    Arm {
        safety: safety.to_string(),
        draws_with_contact: with_contact,
        contact_rate: rate(with_contact),
        contact_rate_ci95: wilson(with_contact, n),
        d_min: Quantiles::of(draws.iter().map(|d| d.min_distance).collect()),
        converged,
        convergence_rate: rate(converged),
        convergence_rate_ci95: wilson(converged, n),
        convergence_time: (!times.is_empty()).then(|| Quantiles::of(times)),
        standoffs: draws.iter().filter(|d| d.standoff).count() as u64,
        draws_with_infeasible: (safety == "cbf").then(|| {
            draws
                .iter()
                .filter(|d| d.infeasible_ticks.unwrap_or(0) > 0)
                .count() as u64
        }),
        max_command: draws.iter().map(|d| d.max_command).fold(0.0, f64::max),
        draws,
    }
}

/// A person's lines for one arm.
fn print_arm(a: &Arm, c: f64) {
    let n = a.draws.len();
    println!("  [safety = \"{}\"]", a.safety);
    println!(
        "  contact (d <= 2 r_in = {c}): {} of {n} draws = {:.1} % (95 % CI {:.1}-{:.1} %)",
        a.draws_with_contact,
        100.0 * a.contact_rate,
        100.0 * a.contact_rate_ci95[0],
        100.0 * a.contact_rate_ci95[1]
    );
    println!("  d_min: {}", a.d_min.line());
    println!(
        "  converged (formation error < {CONVERGED:e} m): {} of {n} = {:.1} % (95 % CI {:.1}-{:.1} %); standoffs {}",
        a.converged,
        100.0 * a.convergence_rate,
        100.0 * a.convergence_rate_ci95[0],
        100.0 * a.convergence_rate_ci95[1],
        a.standoffs
    );
    if let Some(t) = &a.convergence_time {
        println!("  convergence time (s): {}", t.line());
    }
    if let Some(k) = a.draws_with_infeasible {
        println!("  draws with an infeasible solve: {k} of {n}");
    }
    println!("  max commanded |u|: {:.3} m/s^2", a.max_command);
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
    if let Some(k) = a.stall.filter(|&k| k >= base.n()) {
        return Err(Failure::bad_input(anyhow!(
            "--stall {k}: the scenario has agents 0..{}",
            base.n() - 1
        )));
    }
    // The arms: the scenario as given, or the filter on and off (the later `--set` wins).
    let arms: Vec<(&str, Option<&str>)> = if a.compare_safety {
        vec![
            ("cbf", Some("control.safety=cbf")),
            ("none", Some("control.safety=none")),
        ]
    } else {
        let label = if base.safety.is_some() { "cbf" } else { "none" };
        vec![(label, None)]
    };
    // Validate every seed's scenario of every arm before starting work.
    let mut scenarios = Vec::new();
    for (k, (_, extra)) in arms.iter().enumerate() {
        for seed in a.first_seed..a.first_seed + a.seeds {
            let mut s = sets.clone();
            s.extend(extra.map(String::from));
            s.push(format!("initial.seed={seed}"));
            scenarios.push((k, seed, load::parse(&a.scenario.scenario, &s)?));
        }
    }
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
    let total = scenarios.len() as u64;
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
                let Some((arm, seed, s)) = scenarios.get(k) else {
                    break;
                };
                let d = run_draw(*seed, s, a.stall);
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((*arm, d));
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                progress
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .update(n, total, "");
            });
        }
    });
    progress.lock().unwrap_or_else(|e| e.into_inner()).finish();
    let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results.sort_by_key(|(k, d)| (*k, d.seed));
    let c = base.params.c();
    let mut per_arm: Vec<Arm> = arms
        .iter()
        .enumerate()
        .map(|(k, (label, _))| {
            let draws = results
                .iter()
                .filter(|(a, _)| *a == k)
                .map(|(_, d)| d.clone())
                .collect();
            arm(label, draws)
        })
        .collect();
    let compared = (per_arm.len() > 1).then(|| per_arm.remove(1));
    let main = per_arm.remove(0);
    let n = main.draws.len() as u64;
    let finished = n + compared.as_ref().map_or(0, |a| a.draws.len() as u64);
    let report = SweepReport {
        scenario: base.name.clone(),
        seeds: n,
        first_seed: a.first_seed,
        contact_distance: c,
        stalled_agent: a.stall,
        arm: main,
        compared,
        wall_seconds: start.elapsed().as_secs_f64(),
    };
    let mut csv = String::from("seed,min_distance,min_distance_time,collisions,final_formation_error,final_velocity_error,final_laplacian_rank,safety,convergence_time,standoff,max_command\n");
    for arm in std::iter::once(&report.arm).chain(report.compared.as_ref()) {
        for d in &arm.draws {
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{}",
                d.seed,
                d.min_distance,
                d.min_distance_time,
                d.collisions,
                d.final_formation_error,
                d.final_velocity_error,
                d.final_laplacian_rank,
                arm.safety,
                d.convergence_time.map_or(String::new(), |t| t.to_string()),
                d.standoff,
                d.max_command
            );
        }
    }
    std::fs::write(out.join("sweep.csv"), csv).context("writing sweep.csv")?;
    std::fs::write(
        out.join("sweep.json"),
        serde_json::to_string_pretty(&report)? + "\n",
    )
    .context("writing sweep.json")?;
    // The sweep's figure; the numbers above are already on disk if it fails.
    let arms_data: Vec<(String, Vec<f64>, Vec<bool>)> = std::iter::once(&report.arm)
        .chain(report.compared.as_ref())
        .map(|a| {
            let label = if report.compared.is_some() {
                format!("safety = {}", a.safety)
            } else {
                String::new()
            };
            (
                label,
                a.draws.iter().map(|d| d.min_distance).collect(),
                a.draws.iter().map(|d| d.collisions > 0).collect(),
            )
        })
        .collect();
    let figure = if arms_data.iter().any(|(_, d, _)| d.is_empty()) {
        Err(anyhow!("no draw finished"))
    } else {
        let views: Vec<viz::plot::SweepArm<'_>> = arms_data
            .iter()
            .map(|(label, d_min, contacts)| viz::plot::SweepArm {
                label,
                d_min,
                contacts,
            })
            .collect();
        viz::plot::plot_sweep_arms(&out.join("sweep.png"), &views, c)
    };
    println!(
        "{}: {} draws, velocities uniform in the scenario's velocity box, seeds {}..{}{}",
        report.scenario,
        n,
        a.first_seed,
        a.first_seed + a.seeds - 1,
        a.stall
            .map(|k| format!(", agent {k} stalled"))
            .unwrap_or_default()
    );
    for arm in std::iter::once(&report.arm).chain(report.compared.as_ref()) {
        print_arm(arm, c);
    }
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
    if finished < total {
        println!("  INTERRUPTED after {finished} of {total} draws");
        return Ok(exit::INTERRUPTED);
    }
    Ok(code)
}
