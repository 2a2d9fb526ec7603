//! Micro-benchmarks (divan): the control law per agent against its neighbour count,
//! the sensing filter (neighbour lists) for n from 6 to 10,000, and the safety filter
//! per agent against its neighbour count (2-D and 3-D).
//! Run: `cargo bench -p shared --bench control`.

use divan::{black_box, Bencher};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared::control::{control_terms, Neighbour, RefState};
use shared::neighbours::Perception;
use shared::safety::{filter, CbfParams};
use shared::scenario::grow;
use shared::Vec3;

fn main() {
    divan::main();
}

/// Positions at the lattice's density (about 6 neighbours each), zero velocities.
fn swarm(n: usize) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let side = 13.0 * (n as f64).sqrt();
    (grow::scatter(&mut rng, n, side), vec![Vec3::zeros(); n])
}

#[divan::bench(args = [0, 1, 2, 4, 6, 8, 16, 32])]
fn control_law_per_agent(bencher: Bencher, k: usize) {
    let s = grow::lattice(2, 1.0);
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
        control_terms(
            0,
            black_box(Vec3::new(0.5, 0.5, 0.0)),
            black_box(Vec3::zeros()),
            black_box(&nbrs),
            &offsets,
            &r,
            &s.params,
        )
        .total()
    });
}

/// Neighbours between D_s + 0.3 m and R in random directions, closing or opening at up to
/// 3 m/s, and a nominal command of 30 m/s^2 (beyond a_max): several rows bind.
fn threatened(k: usize, dims: usize, seed: u64) -> (Vec<Neighbour>, Vec3) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dir = |rng: &mut ChaCha8Rng| loop {
        let mut v = Vec3::zeros();
        for c in v.iter_mut().take(dims) {
            *c = rng.random_range(-1.0..1.0);
        }
        if v.norm() > 0.1 && v.norm() <= 1.0 {
            break v.normalize();
        }
    };
    let nbrs = (0..k)
        .map(|j| Neighbour {
            id: j as u32 + 1,
            rel_x: dir(&mut rng) * rng.random_range(6.55..10.0),
            rel_v: dir(&mut rng) * rng.random_range(0.0..3.0),
        })
        .collect();
    (nbrs, dir(&mut rng) * 30.0)
}

#[divan::bench(args = [0, 2, 6, 20])]
fn safety_filter_per_agent(bencher: Bencher, k: usize) {
    let p = CbfParams::new(20.0, 6.25, 0.003, 10.0);
    let (nbrs, u_nom) = threatened(k, 2, 11 + k as u64);
    let v = Vec3::new(2.0, -1.0, 0.0);
    bencher.bench_local(|| filter(0, black_box(v), black_box(&nbrs), black_box(u_nom), &p));
}

#[divan::bench(args = [0, 2, 6, 20])]
fn safety_filter_per_agent_3d(bencher: Bencher, k: usize) {
    let p = CbfParams::new(20.0, 6.25, 0.003, 10.0);
    let (nbrs, u_nom) = threatened(k, 3, 11 + k as u64);
    let v = Vec3::new(2.0, -1.0, 0.5);
    bencher.bench_local(|| filter(0, black_box(v), black_box(&nbrs), black_box(u_nom), &p));
}

#[divan::bench(args = [6, 24, 96, 384, 1536, 10_000])]
fn neighbour_filter(bencher: Bencher, n: usize) {
    let (x, v) = swarm(n);
    let mut p = Perception::default();
    bencher.bench_local(|| p.update(black_box(&x), black_box(&v), 10.0));
}
