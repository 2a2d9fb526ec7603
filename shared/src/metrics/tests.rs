//! Tests of the run metrics and the Laplacian spectrum, dense against sparse.

use super::*;

#[test]
fn a_path_of_three_has_rank_two_and_positive_lambda2() {
    let p = ControlParams::paper();
    let pairs = [(0, 1, 8.0), (1, 2, 8.0)];
    let (rank, l2) = laplacian_spectrum(&pairs, 3, &p);
    assert_eq!(rank, 2);
    // Unit weights (8/10 < h): the path P3 has eigenvalues 0, 1, 3.
    assert!((l2 - 1.0).abs() < 1e-12, "{l2}");
    assert!(is_connected(&pairs, 3));
    let (rank, l2) = laplacian_spectrum(&pairs[..1], 3, &p);
    assert_eq!((rank, l2), (1, 0.0));
    assert!(!is_connected(&pairs[..1], 3));
}

/// The distance at which the bump weight `a_ij` is `a` (0 < a <= 1).
fn distance_for_weight(a: f64, p: &ControlParams) -> f64 {
    let z = p.h + (1.0 - p.h) * (2.0 * a - 1.0).acos() / std::f64::consts::PI;
    z * p.r_sense
}

/// `|got - want|` within the sparse method's tolerance, plus the dense method's own
/// rounding (as much again in units of `||L||`).
fn assert_lambda2_close(got: f64, want: f64, norm: f64, what: &str) {
    let tol = LAMBDA2_RTOL * want.abs() + 2.0 * LAMBDA2_ATOL * norm;
    assert!(
        (got - want).abs() <= tol,
        "{what}: {got} vs {want} (tol {tol})"
    );
}

fn norm_of(pairs: &[(usize, usize, f64)], n: usize, p: &ControlParams) -> f64 {
    let edges: Vec<_> = pairs
        .iter()
        .map(|&(i, j, d)| (i, j, adjacency(d, p)))
        .collect();
    spectrum::Laplacian::new(&edges, n).norm_bound()
}

#[test]
fn sparse_spectrum_of_paths_cycles_and_complete_graphs_is_exact() {
    let p = ControlParams::paper();
    let pi = std::f64::consts::PI;
    // Weight 1 (d / R < h) and weight 1/2 (d / R = (1 + h) / 2).
    for (d, w) in [(8.0, 1.0), (distance_for_weight(0.5, &p), 0.5)] {
        assert!((adjacency(d, &p) - w).abs() < 1e-12);
        for n in [65usize, 100, 257] {
            let path: Vec<_> = (0..n - 1).map(|i| (i, i + 1, d)).collect();
            let mut cycle = path.clone();
            cycle.push((0, n - 1, d));
            let want_path = w * (2.0 - 2.0 * (pi / n as f64).cos());
            let want_cycle = w * (2.0 - 2.0 * (2.0 * pi / n as f64).cos());
            for (pairs, want, what) in [(path, want_path, "path"), (cycle, want_cycle, "cycle")] {
                let (rank, l2) = laplacian_spectrum(&pairs, n, &p);
                assert_eq!(rank, n - 1, "{what} {n}");
                assert_lambda2_close(l2, want, 4.0 * w, &format!("{what} {n}"));
                // Lanczos itself, not the dense fallback, got there.
                let edges: Vec<_> = pairs.iter().map(|&(i, j, _)| (i, j, w)).collect();
                let (got, steps) = spectrum::lanczos_steps(&spectrum::Laplacian::new(&edges, n));
                assert!(steps <= 2 * n + 50, "{what} {n}: {steps} steps");
                assert_lambda2_close(got.expect("converged"), want, 4.0 * w, what);
            }
        }
        // K_n: every nonzero eigenvalue is n w.
        let n = 80;
        let complete: Vec<_> = (0..n)
            .flat_map(|i| (i + 1..n).map(move |j| (i, j, d)))
            .collect();
        let (rank, l2) = laplacian_spectrum(&complete, n, &p);
        assert_eq!(rank, n - 1);
        assert_lambda2_close(l2, n as f64 * w, 2.0 * (n - 1) as f64 * w, "complete");
    }
}

/// Random geometric graphs with bump weights, some connected and some not.
fn random_graph(
    rng: &mut rand_chacha::ChaCha8Rng,
    p: &ControlParams,
) -> (Vec<(usize, usize, f64)>, usize) {
    use rand::Rng;
    let n = rng.random_range(2..160);
    // Side from dense (connected) to sparse (many components).
    let side = p.r_sense * (n as f64).sqrt() * rng.random_range(0.3..1.6);
    let x = crate::scenario::grow::scatter(rng, n, side);
    let mut pairs = Vec::new();
    crate::neighbours::for_each_pair_within(&x, p.r_sense, |i, j, d| pairs.push((i, j, d)));
    (pairs, n)
}

#[test]
fn sparse_and_dense_agree_on_random_bump_weighted_graphs() {
    use rand::SeedableRng;
    let p = ControlParams::paper();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let (mut connected, mut disconnected) = (0, 0);
    for trial in 0..300 {
        let (pairs, n) = random_graph(&mut rng, &p);
        let dense = laplacian_spectrum_dense(&pairs, n, &p);
        let sparse = laplacian_spectrum_sparse(&pairs, n, &p);
        assert_eq!(sparse.0, dense.0, "trial {trial}: rank, n = {n}");
        if dense.0 == n - 1 {
            connected += 1;
            assert_lambda2_close(sparse.1, dense.1, norm_of(&pairs, n, &p), "random");
        } else {
            disconnected += 1;
            assert_eq!(sparse.1, 0.0);
            assert!(dense.1 < 1e-12, "trial {trial}: {}", dense.1);
        }
    }
    assert!(
        connected > 50 && disconnected > 50,
        "{connected} / {disconnected}"
    );
}

#[test]
fn the_lambda2_lower_bound_holds_per_component() {
    use rand::SeedableRng;
    let p = ControlParams::paper();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
    for _ in 0..200 {
        let (pairs, n) = random_graph(&mut rng, &p);
        let edges: Vec<_> = pairs
            .iter()
            .map(|&(i, j, d)| (i, j, adjacency(d, &p)))
            .collect();
        let l = spectrum::Laplacian::new(&edges, n);
        let (comp, size) = l.components();
        let bounds = spectrum::lambda2_lower_bounds(&l, &comp, &size);
        for (k, (&m, &bound)) in size.iter().zip(&bounds).enumerate() {
            if m < 2 {
                assert_eq!(bound, f64::INFINITY);
                continue;
            }
            let nodes: Vec<usize> = (0..n).filter(|&i| comp[i] == k).collect();
            let ev = l.dense_eigenvalues(&nodes);
            assert!(ev[0].abs() < 1e-12 && ev[1] > 0.0, "{ev:?}");
            assert!(
                bound > 0.0 && bound <= ev[1] * (1.0 + 1e-12),
                "{bound} > {}",
                ev[1]
            );
        }
    }
}

/// A triangular lattice of `rows x cols` agents at spacing 8 (weight 1 to each of
/// up to 6 neighbours), its first node at `origin`.
fn lattice(rows: usize, cols: usize, origin: Vec3) -> Vec<Vec3> {
    (0..rows * cols)
        .map(|k| {
            let (r, c) = (k / cols, k % cols);
            let x = c as f64 * 8.0 + (r % 2) as f64 * 4.0;
            origin + Vec3::new(x, r as f64 * 8.0 * 3f64.sqrt() / 2.0, 0.0)
        })
        .collect()
}

#[test]
fn weights_that_vanish_near_r_give_the_dense_rank() {
    let p = ControlParams::paper();
    // Two 5 x 8 lattices (n = 80, the sparse path), then a bridge between them, or a
    // single node hanging on by one link, with weights from the bump near R. The
    // dense count drops the eigenvalue these tiny weights make once it is <= 1e-9.
    let a = lattice(5, 8, Vec3::zeros());
    let b = lattice(5, 8, Vec3::new(200.0, 0.0, 0.0));
    let mut base = Vec::new();
    for (block, offset) in [(&a, 0), (&b, 40)] {
        crate::neighbours::for_each_pair_within(block, p.r_sense, |i, j, d| {
            base.push((i + offset, j + offset, d))
        });
    }
    let (mut below, mut above) = (0, 0);
    for w in [
        1e-14, 1e-12, 1e-10, 5e-10, 1.5e-9, 3e-9, 1e-8, 5e-8, 1e-6, 1e-3,
    ] {
        let d = distance_for_weight(w, &p);
        assert!(d < p.r_sense);
        let w = adjacency(d, &p);
        // Bridge between agents 39 and 40: lambda2 ~ w (1/40 + 1/40) = w / 20.
        // Leaf: agent 80 hangs on agent 0 only: an eigenvalue ~ w (1 + 1/41), beside
        // the zero of the second lattice, a component of its own.
        let mut bridge = base.clone();
        bridge.push((39, 40, d));
        let mut leaf = base.clone();
        leaf.push((0, 80, d));
        for (pairs, n, components, near, what) in [
            (bridge, 80, 1, w / 20.0, "bridge"),
            (leaf, 81, 2, w, "leaf"),
        ] {
            let dense = laplacian_spectrum_dense(&pairs, n, &p);
            let sparse = laplacian_spectrum_sparse(&pairs, n, &p);
            assert_eq!(sparse.0, dense.0, "{what}, w = {w:e}");
            let edges: Vec<_> = pairs
                .iter()
                .map(|&(i, j, d)| (i, j, adjacency(d, &p)))
                .collect();
            let all: Vec<usize> = (0..n).collect();
            let ev = spectrum::Laplacian::new(&edges, n).dense_eigenvalues(&all);
            if components > 1 {
                assert_eq!(sparse.1, 0.0);
            } else {
                assert_lambda2_close(sparse.1, dense.1, 12.0, what);
            }
            // The smallest nonzero eigenvalue is the weak link's (once above rounding).
            let small = ev[components];
            if w >= 1e-10 {
                assert!(
                    (small / near - 1.0).abs() < 0.1,
                    "{what}: {small} for w = {w:e}"
                );
            }
            if small <= 0.5 * RANK_EPS {
                below += 1;
                assert_eq!(sparse.0, n - components - 1, "{what}, w = {w:e}");
            } else if small >= 2.0 * RANK_EPS {
                above += 1;
                assert_eq!(sparse.0, n - components, "{what}, w = {w:e}");
            }
        }
    }
    assert!(below >= 6 && above >= 6, "{below} below, {above} above");
}

#[test]
fn energy_is_zero_in_formation_on_the_navigator() {
    let p = ControlParams::paper();
    let offsets = [Vec3::zeros(), Vec3::new(8.0, 0.0, 0.0)];
    let r = RefState {
        x: Vec3::new(1.0, 2.0, 0.0),
        v: Vec3::new(1.0, 0.0, 0.0),
        f: Vec3::zeros(),
    };
    let x = [r.x + offsets[0], r.x + offsets[1]];
    let v = [r.v, r.v];
    let e = energy(&x, &v, &offsets, &r, &[(0, 1, 8.0)], &p);
    assert!(e.abs() < 1e-12, "{e}");
    assert_eq!(velocity_error(&v, &r), 0.0);
    assert!(formation_error(&x, &offsets, &r) < 1e-15);
}
