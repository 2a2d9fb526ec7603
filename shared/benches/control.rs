//! Micro-benchmarks (divan): the control law per agent against its neighbour count,
//! and the sensing filter (neighbour lists) for n from 6 to 10,000.
//! Run: `cargo bench -p shared --bench control`.

use divan::{black_box, Bencher};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared::control::{control, Neighbour, RefState};
use shared::neighbours::Perception;
use shared::scenario::{builtin, Scenario};
use shared::Vec3;

fn main() {
    divan::main();
}

fn scenario(n: usize) -> Scenario {
    let box_size = (13.0 * (n as f64).sqrt()).max(30.0);
    let sets = vec![
        format!("initial.count={n}"),
        format!("initial.box_size={box_size:?}"),
        "run.duration=1.0".to_string(),
    ];
    Scenario::parse(builtin("lattice-50").expect("built-in"), &sets).expect("valid scenario")
}

/// Positions at the lattice's density (about 6 neighbours each), zero velocities.
fn swarm(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let side = 13.0 * (n as f64).sqrt();
    let x = (0..n)
        .map(|_| {
            Vec3::new(
                rng.random_range(0.0..side),
                rng.random_range(0.0..side),
                0.0,
            )
        })
        .collect();
    (x, vec![Vec3::zeros(); n])
}

#[divan::bench(args = [0, 1, 2, 4, 6, 8, 16, 32])]
fn control_law_per_agent(bencher: Bencher, k: usize) {
    let s = scenario(2);
    let mut rng = ChaCha8Rng::seed_from_u64(k as u64);
    // Neighbours between the avoidance radius and R, so every term is active.
    let nbrs: Vec<Neighbour> = (0..k)
        .map(|j| {
            let d = rng.random_range(s.params.a()..s.params.r_sense);
            let th = rng.random_range(0.0..std::f64::consts::TAU);
            Neighbour {
                id: j as u32 + 1,
                rel_x: Vec3::new(d * th.cos(), d * th.sin(), 0.0),
                rel_v: Vec3::new(0.1, -0.2, 0.0),
            }
        })
        .collect();
    let offsets = vec![Vec3::new(1.0, 2.0, 0.0); k + 1];
    let r = RefState {
        x: Vec3::new(1.0, 0.0, 0.0),
        v: Vec3::new(1.0, -2.0, 0.0),
        f: Vec3::zeros(),
    };
    bencher.bench_local(|| {
        control(
            0,
            black_box(Vec3::new(0.5, 0.5, 0.0)),
            black_box(Vec3::zeros()),
            black_box(&nbrs),
            &offsets,
            &r,
            &s.params,
        )
    });
}

#[divan::bench(args = [6, 24, 96, 384, 1536, 10_000])]
fn neighbour_filter(bencher: Bencher, n: usize) {
    let (x, v) = swarm(n);
    let mut p = Perception::default();
    bencher.bench_local(|| p.update(black_box(&x), black_box(&v), 10.0));
}
