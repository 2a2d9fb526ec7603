//! The safety filter's tuning experiment: one scenario over many seeds with `--set`-style
//! overrides; counts contacts, convergence, standoffs and infeasible solves. It runs its
//! own copy of the simulator's tick (sensing filter, `safe_control` per agent,
//! zero-order-hold step) so it can see the filter's reports.
//!
//! ```text
//! cargo run --release -p swarm-shared --example safety_sweep -- \
//!     SCENARIO SEEDS [--stall K] [key=value ...]
//! ```
//! SCENARIO is a built-in name or a TOML file; SEEDS is `K` or `A..B` (`initial.seed`
//! set per run); `--stall K` makes agent K ignore its command and brake to a hover
//! (a stalled neighbour that does not do its share).

use shared::control::step;
use shared::neighbours::Perception;
use shared::safety::safe_control;
use shared::scenario::{builtin, Scenario};
use shared::Vec3;
use std::collections::BTreeSet;

/// What one run measured.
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

fn run(s: &Scenario, stall: Option<usize>) -> Run {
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
            for nb in p.lists[i].iter().filter(|nb| nb.id as usize > i) {
                let d = nb.rel_x.norm();
                out.min_distance = out.min_distance.min(d);
                let pair = (i, nb.id as usize);
                if d > contact {
                    touching.remove(&pair);
                } else if touching.insert(pair) {
                    out.contacts += 1;
                }
            }
            let (l, o, q) = (&p.lists[i], &s.offsets, &s.params);
            let f = safe_control(i, x[i], v[i], l, o, &r, q, s.safety.as_ref());
            infeasible |= f.infeasible;
            out.max_u = out.max_u.max(f.u.norm());
            out.max_correction = out.max_correction.max(f.correction);
            out.max_speed = out.max_speed.max(v[i].norm());
            u[i] = f.u;
            if stall == Some(i) {
                let b = -v[i] * 2.0;
                u[i] = if b.norm() > 20.0 {
                    b * (20.0 / b.norm())
                } else {
                    b
                };
            }
        }
        out.infeasible_ticks += infeasible as u64;
        if tick == s.ticks {
            for i in 0..n {
                let e = (x[i] - s.offsets[i] - r.x).norm();
                out.formation_error = out.formation_error.max(e);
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
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut stall = None;
    if let Some(k) = args.iter().position(|a| a == "--stall") {
        stall = Some(args[k + 1].parse::<usize>().expect("--stall K"));
        args.drain(k..k + 2);
    }
    let [name, seeds, sets @ ..] = args.as_slice() else {
        eprintln!("usage: safety_sweep SCENARIO SEEDS [--stall K] [key=value ...]");
        std::process::exit(2);
    };
    let file;
    let text = match builtin(name) {
        Some(t) => t,
        None => {
            file = std::fs::read_to_string(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            &file
        }
    };
    let (a, b) = match seeds.split_once("..") {
        Some((a, b)) => (a.parse::<u64>().unwrap(), b.parse::<u64>().unwrap()),
        None => {
            let k = seeds.parse::<u64>().unwrap();
            (k, k + 1)
        }
    };
    let (mut runs, mut refused, mut with_contact, mut contacts) = (0u64, 0u64, 0u64, 0u64);
    let (mut converged, mut standoffs, mut infeasible_runs) = (0u64, 0u64, 0u64);
    let mut min_d = f64::INFINITY;
    let (mut max_u, mut max_corr, mut max_speed) = (0.0f64, 0.0f64, 0.0f64);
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
        let r = run(&s, stall);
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
            println!(
                "seed {seed}: formation error {:.4} m, velocity error {:.4} m/s{}",
                r.formation_error,
                r.velocity_error,
                if standoff { " (standoff)" } else { "" }
            );
        }
        if r.contacts > 0 {
            println!(
                "seed {seed}: {} contacts, d_min {:.4} m",
                r.contacts, r.min_distance
            );
        }
    }
    println!(
        "{name} seeds {a}..{b} {sets:?}{}: runs {runs}, refused {refused}, \
         runs with contact {with_contact} ({contacts} contacts), converged {converged}, \
         standoffs {standoffs}, runs with an infeasible tick {infeasible_runs}, \
         d_min {min_d:.4} m, max |u| {max_u:.4}, max correction {max_corr:.4}, \
         max speed {max_speed:.3} m/s",
        stall.map(|k| format!(" stall {k}")).unwrap_or_default()
    );
}
