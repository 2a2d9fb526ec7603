//! Micro-benchmarks (divan) of the Laplacian's rank and `lambda2`: the dense
//! eigen-decomposition against the sparse method (components + Lanczos), on a connected
//! jittered triangular lattice and on the disconnected random placement a large
//! `lattice-50` run starts from. The dense/sparse cut-off `DENSE_MAX_N` comes from here.
//! Run: `cargo bench -p shared --bench spectrum`.

use divan::{black_box, Bencher};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use shared::metrics::{laplacian_spectrum_dense, laplacian_spectrum_sparse};
use shared::neighbours::for_each_pair_within;
use shared::potential::ControlParams;
use shared::scenario::grow;
use shared::Vec3;

fn main() {
    divan::main();
}

const SMALL: [usize; 7] = [16, 32, 48, 64, 100, 128, 384];
const LARGE: [usize; 2] = [1000, 2000];

/// A triangular lattice of `n` agents at spacing 8 (about sqrt(n) rows), each moved by up
/// to 0.5 m so the bump weights vary: one component, like a formed swarm.
fn lattice(n: usize) -> Vec<(usize, usize, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let cols = (n as f64).sqrt().ceil() as usize;
    let x: Vec<Vec3> = (0..n)
        .map(|k| {
            let (r, c) = ((k / cols) as f64, (k % cols) as f64);
            let jitter = Vec3::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                0.0,
            );
            Vec3::new(8.0 * c + 4.0 * (r % 2.0), 8.0 * r * 3f64.sqrt() / 2.0, 0.0) + jitter
        })
        .collect();
    pairs(&x)
}

/// `n` agents uniformly in a square at the density of `lattice-50` with 1000 agents in a
/// 400 m box: hundreds of small components.
fn scattered(n: usize) -> Vec<(usize, usize, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let side = 400.0 * (n as f64 / 1000.0).sqrt();
    pairs(&grow::scatter(&mut rng, n, side))
}

fn pairs(x: &[Vec3]) -> Vec<(usize, usize, f64)> {
    let mut v = Vec::new();
    for_each_pair_within(x, ControlParams::paper().r_sense, |i, j, d| {
        v.push((i, j, d))
    });
    v
}

#[divan::bench(args = SMALL)]
fn dense_connected(bencher: Bencher, n: usize) {
    let (pairs, p) = (lattice(n), ControlParams::paper());
    bencher.bench_local(|| laplacian_spectrum_dense(black_box(&pairs), n, &p));
}

/// About a second per call at n = 1000: three samples.
#[divan::bench(args = [1000], sample_count = 3, sample_size = 1)]
fn dense_connected_large(bencher: Bencher, n: usize) {
    let (pairs, p) = (lattice(n), ControlParams::paper());
    bencher.bench_local(|| laplacian_spectrum_dense(black_box(&pairs), n, &p));
}

#[divan::bench(args = SMALL.iter().chain(&LARGE))]
fn sparse_connected(bencher: Bencher, n: usize) {
    let (pairs, p) = (lattice(n), ControlParams::paper());
    assert_eq!(laplacian_spectrum_sparse(&pairs, n, &p).0, n - 1);
    bencher.bench_local(|| laplacian_spectrum_sparse(black_box(&pairs), n, &p));
}

#[divan::bench(args = SMALL)]
fn dense_scattered(bencher: Bencher, n: usize) {
    let (pairs, p) = (scattered(n), ControlParams::paper());
    bencher.bench_local(|| laplacian_spectrum_dense(black_box(&pairs), n, &p));
}

#[divan::bench(args = [1000], sample_count = 3, sample_size = 1)]
fn dense_scattered_large(bencher: Bencher, n: usize) {
    let (pairs, p) = (scattered(n), ControlParams::paper());
    bencher.bench_local(|| laplacian_spectrum_dense(black_box(&pairs), n, &p));
}

#[divan::bench(args = SMALL.iter().chain(&LARGE))]
fn sparse_scattered(bencher: Bencher, n: usize) {
    let (pairs, p) = (scattered(n), ControlParams::paper());
    bencher.bench_local(|| laplacian_spectrum_sparse(black_box(&pairs), n, &p));
}
