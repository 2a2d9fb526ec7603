//! The safety filter's tuning experiment: runs a scenario over many seeds with `--set`
//! overrides and counts contacts, convergence, standoffs and infeasible solves.
//!
//! `cargo run --release -p swarm-shared --example safety_sweep -- SCENARIO SEEDS [key=value ...]`
//! (seeds `K` or `A..B`; every key=value is a scenario override, `initial.seed` set per run).

use shared::control::step;
use shared::neighbours::Perception;
use shared::safety::safe_control;
use shared::scenario::{builtin, Scenario};
use shared::Vec3;
use std::collections::BTreeSet;

struct Run {
    contacts: u64,
    min_distance: f64,
    formation_error: f64,
    velocity_error: f64,
    infeasible_ticks: u64,
    max_u: f64,
    max_correction: f64,
    max_speed: f64,
}

fn run(s: &Scenario) -> Run {
    let n = s.n();
    let mut x = s.positions.clone();
    let mut v = s.velocities.clone();
    let mut u = vec![Vec3::zeros(); n];
    let mut p = Perception::default();
    let contact = 2.0 * s.params.r_in;
    let mut touching = BTreeSet::new();
    let mut out = Run {
        contacts: 0,
        min_distance: f64::INFINITY,
        formation_error: 0.0,
        velocity_error: 0.0,
        infeasible_ticks: 0,
        max_u: 0.0,
        max_correction: 0.0,
        max_speed: 0.0,
    };
    for tick in 0..=s.ticks {
        let r = s.trajectory.eval(s.time(tick));
        p.update(&x, &v, s.params.r_sense);
        let mut infeasible = false;
        for i in 0..n {
            for nb in &p.lists[i] {
                let j = nb.id as usize;
                if j > i {
                    let d = nb.rel_x.norm();
                    out.min_distance = out.min_distance.min(d);
                    if d <= contact {
                        if touching.insert((i, j)) {
                            out.contacts += 1;
                        }
                    } else {
                        touching.remove(&(i, j));
                    }
                }
            }
            let f = safe_control(
                i,
                x[i],
                v[i],
                &p.lists[i],
                &s.offsets,
                &r,
                &s.params,
                s.safety.as_ref(),
            );
            infeasible |= f.infeasible;
            if f.infeasible && std::env::var("TRACE").is_ok() {
                let dmin = p.lists[i].iter().map(|nb| nb.rel_x.norm()).fold(f64::INFINITY, f64::min);
                println!("tick {tick} agent {i} |v| {:.3} nbrs {} dmin {dmin:.3} active {} corr {:.3} u {:?}", v[i].norm(), p.lists[i].len(), f.active, f.correction, f.u.as_slice());
            }
            out.max_u = out.max_u.max(f.u.norm());
            out.max_correction = out.max_correction.max(f.correction);
            out.max_speed = out.max_speed.max(v[i].norm());
            u[i] = f.u;
        }
        out.infeasible_ticks += infeasible as u64;
        if tick == s.ticks {
            for i in 0..n {
                out.formation_error = out
                    .formation_error
                    .max((x[i] - s.offsets[i] - r.x).norm());
                out.velocity_error = out.velocity_error.max((v[i] - r.v).norm());
            }
        } else {
            for i in 0..n {
                step(&mut x[i], &mut v[i], u[i], s.dt);
            }
        }
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (name, seeds, sets) = match args.as_slice() {
        [name, seeds, sets @ ..] => (name, seeds, sets),
        _ => {
            eprintln!("usage: safety_sweep SCENARIO SEEDS [key=value ...]");
            std::process::exit(2);
        }
    };
    let text = builtin(name).unwrap_or_else(|| panic!("no built-in scenario {name}"));
    let (a, b) = match seeds.split_once("..") {
        Some((a, b)) => (a.parse::<u64>().unwrap(), b.parse::<u64>().unwrap()),
        None => {
            let k = seeds.parse::<u64>().unwrap();
            (k, k + 1)
        }
    };
    let (mut runs, mut refused, mut with_contact, mut contacts) = (0u64, 0u64, 0u64, 0u64);
    let (mut converged, mut standoffs, mut infeasible_runs) = (0u64, 0u64, 0u64);
    let (mut min_d, mut max_u, mut max_corr, mut max_speed) = (f64::INFINITY, 0.0f64, 0.0f64, 0.0f64);
    let mut failures = Vec::new();
    for seed in a..b {
        let mut o: Vec<String> = sets.to_vec();
        o.push(format!("initial.seed={seed}"));
        let s = match Scenario::parse(text, &o) {
            Ok(s) => s,
            Err(e) => {
                refused += 1;
                println!("seed {seed}: refused: {e}");
                continue;
            }
        };
        let r = run(&s);
        runs += 1;
        contacts += r.contacts;
        with_contact += (r.contacts > 0) as u64;
        infeasible_runs += (r.infeasible_ticks > 0) as u64;
        min_d = min_d.min(r.min_distance);
        max_u = max_u.max(r.max_u);
        max_corr = max_corr.max(r.max_correction);
        max_speed = max_speed.max(r.max_speed);
        if r.formation_error < 1e-2 {
            converged += 1;
        } else {
            // A standoff: at rest in the navigator's frame, away from the formation.
            let standoff = r.velocity_error < 1e-2;
            standoffs += standoff as u64;
            failures.push(format!(
                "seed {seed}: formation error {:.4} m, velocity error {:.4} m/s{}",
                r.formation_error,
                r.velocity_error,
                if standoff { " (standoff)" } else { "" }
            ));
        }
        if std::env::var("PERSEED").is_ok() {
            println!("seed {seed}: d_min {:.4} max speed {:.3} infeasible ticks {} fe {:.2e}", r.min_distance, r.max_speed, r.infeasible_ticks, r.formation_error);
        }
        if r.contacts > 0 {
            failures.push(format!(
                "seed {seed}: {} contacts, d_min {:.4}",
                r.contacts, r.min_distance
            ));
        }
    }
    for f in &failures {
        println!("{f}");
    }
    println!(
        "{name} seeds {a}..{b} {sets:?}: runs {runs}, refused {refused}, runs with contact {with_contact} ({contacts} contacts), \
converged {converged}, standoffs {standoffs}, runs with an infeasible tick {infeasible_runs}, \
d_min {min_d:.4}, max |u| {max_u:.4}, max correction {max_corr:.4}, max speed {max_speed:.3}"
    );
}
