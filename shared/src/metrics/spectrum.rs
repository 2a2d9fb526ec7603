//! Rank and algebraic connectivity (`lambda2`) of the weighted Laplacian `L = D - A`:
//! from every eigenvalue of the dense matrix up to [`DENSE_MAX_N`] agents; above it,
//! sparsely, for swarms too large for a dense eigen-decomposition (O(edges) per tick
//! instead of O(n^3)):
//!
//! * Rank. `L` has one zero eigenvalue per connected component of the graph of edges
//!   with `a_ij > 0`, so its rank is `n - components`, except that a counted rank only
//!   takes eigenvalues above [`RANK_EPS`], and a component joined by a near-zero weight
//!   (a pair at `d` just under `R`) has a nonzero eigenvalue below it. So each component
//!   gets a certified lower bound on its second eigenvalue (see [`lambda2_lower_bounds`]);
//!   where the bound clears `2 RANK_EPS`, every one of its `m - 1` nonzero eigenvalues
//!   counts, as the dense count would; where it does not (rare: a bridge of weight
//!   below about 1e-6), that component's eigenvalues are counted densely.
//! * `lambda2` is 0 for a disconnected graph. For a connected one it is the smallest
//!   eigenvalue of `L` on the complement of the constant vector, by Lanczos with that
//!   vector projected out at every step ([`lanczos_lambda2`]). It stops once the
//!   residual of the smallest Ritz pair is below `LAMBDA2_RTOL * theta + LAMBDA2_ATOL *
//!   ||L||`; the residual bounds the distance from the Ritz value to an eigenvalue, so
//!   that is the accuracy of the result. Should it not converge within `2 n + 50`
//!   steps (long chains), the dense decomposition answers instead.

use super::RANK_EPS;
use crate::potential::{adjacency, ControlParams};
use nalgebra::DMatrix;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Largest swarm whose spectrum is computed densely (every eigenvalue of the n x n
/// Laplacian, O(n^3)). Above it [`laplacian_spectrum`] works per connected component and
/// by Lanczos ([`laplacian_spectrum_sparse`]). Measured (`--bench spectrum`, fastest of
/// 100, connected lattice): dense 10 us against sparse 8 us at n = 16, 0.17 ms against
/// 0.07 ms at 64, 0.83 ms against 0.14 ms at 128, 0.75 s against 1.6 ms at 1000; on a
/// scattered swarm the sparse method is faster still. So speed alone would put the cut
/// lower; it sits at 64 because dense costs at most 0.17 ms there, and above every
/// built-in scenario (at most 50 agents), whose run folders thus keep the dense figures
/// to the last bit.
pub const DENSE_MAX_N: usize = 64;

/// Rank and `lambda2` of the weighted Laplacian with `a_ij` of eq. 8: densely up to
/// [`DENSE_MAX_N`] agents, by the sparse method above.
pub fn laplacian_spectrum(
    pairs: &[(usize, usize, f64)],
    n: usize,
    p: &ControlParams,
) -> (usize, f64) {
    if n <= DENSE_MAX_N {
        laplacian_spectrum_dense(pairs, n, p)
    } else {
        laplacian_spectrum_sparse(pairs, n, p)
    }
}

/// Rank and `lambda2` from every eigenvalue of the dense Laplacian.
pub fn laplacian_spectrum_dense(
    pairs: &[(usize, usize, f64)],
    n: usize,
    p: &ControlParams,
) -> (usize, f64) {
    if n < 2 {
        return (0, 0.0);
    }
    let mut l = DMatrix::<f64>::zeros(n, n);
    for &(i, j, d) in pairs {
        let a = adjacency(d, p);
        l[(i, j)] -= a;
        l[(j, i)] -= a;
        l[(i, i)] += a;
        l[(j, j)] += a;
    }
    let mut ev: Vec<f64> = l.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    let rank = ev.iter().filter(|&&e| e > RANK_EPS).count();
    (rank, ev[1].max(0.0))
}

/// Rank and `lambda2` of the same Laplacian without forming it: the rank per connected
/// component, `lambda2` by Lanczos when the graph is connected (0 when it is not).
/// Agrees with [`laplacian_spectrum_dense`]: the same rank, and `lambda2` within
/// [`LAMBDA2_RTOL`] and [`LAMBDA2_ATOL`] (see [the module docs](self) for how).
pub fn laplacian_spectrum_sparse(
    pairs: &[(usize, usize, f64)],
    n: usize,
    p: &ControlParams,
) -> (usize, f64) {
    let edges: Vec<(usize, usize, f64)> = pairs
        .iter()
        .map(|&(i, j, d)| (i, j, adjacency(d, p)))
        .collect();
    rank_and_lambda2(&edges, n)
}

/// Relative accuracy of the sparse `lambda2`: nine significant digits, far beyond what
/// a plot or a connectivity check reads, and reached in a few hundred Lanczos steps.
pub const LAMBDA2_RTOL: f64 = 1e-9;
/// Absolute accuracy of the sparse `lambda2`, in units of `||L||` (bounded by twice
/// the largest weighted degree): about 500 times the rounding error of the dense
/// decomposition, so it only matters for a nearly disconnected graph.
pub const LAMBDA2_ATOL: f64 = 1e-13;

/// A graph's Laplacian in compressed rows: the neighbours of `i` are
/// `col[start[i]..start[i + 1]]` with weights `w[..]`, and `deg[i]` is their sum.
#[derive(Debug, Clone)]
pub struct Laplacian {
    start: Vec<usize>,
    col: Vec<usize>,
    w: Vec<f64>,
    deg: Vec<f64>,
}

impl Laplacian {
    /// From undirected edges `(i, j, a_ij)` over nodes `0..n`; an edge with `a_ij <= 0`
    /// or `i == j` adds nothing (as in the dense matrix), a repeated one adds up.
    pub fn new(edges: &[(usize, usize, f64)], n: usize) -> Self {
        let kept = || edges.iter().filter(|&&(i, j, a)| i != j && a > 0.0);
        let mut start = vec![0usize; n + 1];
        for &(i, j, _) in kept() {
            start[i + 1] += 1;
            start[j + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start[..n].to_vec();
        let mut col = vec![0usize; start[n]];
        let mut w = vec![0.0; start[n]];
        let mut deg = vec![0.0; n];
        for &(i, j, a) in kept() {
            for (from, to) in [(i, j), (j, i)] {
                col[fill[from]] = to;
                w[fill[from]] = a;
                fill[from] += 1;
                deg[from] += a;
            }
        }
        Self { start, col, w, deg }
    }

    /// Number of nodes.
    pub fn n(&self) -> usize {
        self.deg.len()
    }

    /// `y = L x`; returns `x'y`, computed on the way.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) -> f64 {
        let mut xy = 0.0;
        for (i, yi) in y.iter_mut().enumerate() {
            let (lo, hi) = (self.start[i], self.start[i + 1]);
            let mut s = self.deg[i] * x[i];
            for (&j, &w) in self.col[lo..hi].iter().zip(&self.w[lo..hi]) {
                s -= w * x[j];
            }
            *yi = s;
            xy += x[i] * s;
        }
        xy
    }

    /// Gershgorin's bound on the spectral norm: twice the largest weighted degree.
    pub fn norm_bound(&self) -> f64 {
        2.0 * self.deg.iter().copied().fold(0.0, f64::max)
    }

    fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (lo, hi) = (self.start[i], self.start[i + 1]);
        self.col[lo..hi]
            .iter()
            .copied()
            .zip(self.w[lo..hi].iter().copied())
    }

    /// Connected components: `(comp, size)` with `comp[i]` the component of node
    /// `i`, numbered in the order of their smallest node.
    pub fn components(&self) -> (Vec<usize>, Vec<usize>) {
        let n = self.n();
        let mut comp = vec![usize::MAX; n];
        let mut size = Vec::new();
        let mut stack = Vec::new();
        for root in 0..n {
            if comp[root] != usize::MAX {
                continue;
            }
            let k = size.len();
            comp[root] = k;
            stack.push(root);
            let mut m = 0;
            while let Some(i) = stack.pop() {
                m += 1;
                for (j, _) in self.neighbours(i) {
                    if comp[j] == usize::MAX {
                        comp[j] = k;
                        stack.push(j);
                    }
                }
            }
            size.push(m);
        }
        (comp, size)
    }

    /// Every eigenvalue, ascending, of the Laplacian of the component made of `nodes`.
    pub fn dense_eigenvalues(&self, nodes: &[usize]) -> Vec<f64> {
        let mut local = vec![usize::MAX; self.n()];
        for (a, &i) in nodes.iter().enumerate() {
            local[i] = a;
        }
        let m = nodes.len();
        let mut l = DMatrix::<f64>::zeros(m, m);
        for (a, &i) in nodes.iter().enumerate() {
            for (j, w) in self.neighbours(i) {
                l[(a, local[j])] -= w;
                l[(a, a)] += w;
            }
        }
        let mut ev: Vec<f64> = l.symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        ev
    }
}

/// Rank (eigenvalues above [`RANK_EPS`]) and `lambda2` of the Laplacian of the
/// undirected edges `(i, j, a_ij)` over `n` nodes.
pub fn rank_and_lambda2(edges: &[(usize, usize, f64)], n: usize) -> (usize, f64) {
    if n < 2 {
        return (0, 0.0);
    }
    let l = Laplacian::new(edges, n);
    let (comp, size) = l.components();
    let bounds = lambda2_lower_bounds(&l, &comp, &size);
    let connected = size.len() == 1;
    let mut rank = 0;
    let mut lambda2 = None;
    for (k, (&m, &bound)) in size.iter().zip(&bounds).enumerate() {
        if bound >= 2.0 * RANK_EPS {
            rank += m - 1;
        } else {
            let nodes: Vec<usize> = (0..n).filter(|&i| comp[i] == k).collect();
            let ev = l.dense_eigenvalues(&nodes);
            rank += ev.iter().filter(|&&e| e > RANK_EPS).count();
            if connected {
                lambda2 = Some(ev[1].max(0.0));
            }
        }
    }
    let lambda2 = match lambda2 {
        _ if !connected => 0.0,
        Some(l2) => l2,
        None => lanczos_lambda2(&l).unwrap_or_else(|| {
            let all: Vec<usize> = (0..n).collect();
            l.dense_eigenvalues(&all)[1].max(0.0)
        }),
    };
    (rank, lambda2)
}

/// For each component, a number that its second smallest eigenvalue is certainly not
/// below (infinite for a single node, which has none).
///
/// For `f` orthogonal to the constant vector on a component of `m` nodes,
/// `m |f|^2 = sum over pairs (f_u - f_v)^2`. Route every pair along a spanning tree:
/// by Cauchy-Schwarz `(f_u - f_v)^2 <= R_uv * sum over the path of a_e (df_e)^2` with
/// `R_uv` the path's sum of `1 / a_e`, and a tree edge carries at most `m^2 / 4` pairs,
/// so `m |f|^2 <= R_max m^2 / 4 f'Lf`, i.e. `lambda2 >= 4 / (m R_max)`. With the tree of
/// shortest paths (lengths `1 / a_e`) from one root, `R_max <= 2 ecc`, the root's
/// largest distance: `lambda2 >= 2 / (m ecc)`.
pub fn lambda2_lower_bounds(l: &Laplacian, comp: &[usize], size: &[usize]) -> Vec<f64> {
    let n = l.n();
    let mut dist = vec![f64::INFINITY; n];
    let mut heap = BinaryHeap::new();
    let mut seen = vec![false; size.len()];
    for (i, &k) in comp.iter().enumerate() {
        if !seen[k] {
            seen[k] = true;
            dist[i] = 0.0;
            heap.push(Reverse((0u64, i)));
        }
    }
    // Dijkstra from every component's first node at once (the components are apart);
    // the bits of a non-negative f64 order like its value.
    while let Some(Reverse((bits, i))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[i] {
            continue;
        }
        for (j, w) in l.neighbours(i) {
            let dj = d + 1.0 / w;
            if dj < dist[j] {
                dist[j] = dj;
                heap.push(Reverse((dj.to_bits(), j)));
            }
        }
    }
    let mut ecc = vec![0.0f64; size.len()];
    for (i, &k) in comp.iter().enumerate() {
        ecc[k] = ecc[k].max(dist[i]);
    }
    size.iter()
        .zip(&ecc)
        .map(|(&m, &e)| {
            if m < 2 {
                f64::INFINITY
            } else {
                2.0 / (m as f64 * e)
            }
        })
        .collect()
}

/// `lambda2` of a connected graph's Laplacian by Lanczos on the complement of the
/// constant vector, to the accuracy of [`LAMBDA2_RTOL`] and [`LAMBDA2_ATOL`]; `None`
/// when that takes more than `2 n + 50` steps.
pub fn lanczos_lambda2(l: &Laplacian) -> Option<f64> {
    lanczos_steps(l).0
}

/// [`lanczos_lambda2`] and the number of Lanczos steps it took.
pub fn lanczos_steps(l: &Laplacian) -> (Option<f64>, usize) {
    let n = l.n();
    let norm = l.norm_bound();
    if n < 2 || norm == 0.0 {
        return (None, 0);
    }
    let max_steps = 2 * n + 50;
    let mut v = start_vector(n);
    let mut v_prev = vec![0.0; n];
    let mut w = vec![0.0; n];
    let mut alpha: Vec<f64> = Vec::new();
    let mut beta: Vec<f64> = Vec::new();
    let mut next_check = 8;
    let mut last_theta = None;
    let mut sum_v: f64 = v.iter().sum();
    // Four passes over the vectors per step, each doing what it can on the way.
    for step in 1..=max_steps {
        let a = l.apply(&v, &mut w);
        let b_prev = beta.last().copied().unwrap_or(0.0);
        let (mut sum_w, mut vw) = (0.0, 0.0);
        for ((wi, vi), pi) in w.iter_mut().zip(&v).zip(&v_prev) {
            *wi -= a * vi + b_prev * pi;
            sum_w += *wi;
            vw += vi * *wi;
        }
        // Rounding brings the constant vector (eigenvalue 0) back: take out the mean,
        // and (a second pass against v, which keeps neighbouring Lanczos vectors
        // orthogonal) `c v` with `c = v'(w - mean)`, in one sweep.
        let mean = sum_w / n as f64;
        let c = vw - mean * sum_v;
        let mut ww = 0.0;
        for (wi, vi) in w.iter_mut().zip(&v) {
            *wi -= mean + c * vi;
            ww += *wi * *wi;
        }
        alpha.push(a + c);
        let b = ww.sqrt();
        if step >= next_check || b <= LAMBDA2_ATOL * norm {
            // L V = V T + b v' e_k^T: the smallest Ritz pair's residual is b |s_k|.
            let theta = smallest_eigenvalue(&alpha, &beta, last_theta);
            last_theta = Some(theta);
            let residual = b * last_component(&alpha, &beta, theta);
            if residual <= LAMBDA2_RTOL * theta.abs() + LAMBDA2_ATOL * norm {
                return (Some(theta.max(0.0)), step);
            }
            next_check = step + (step / 8).max(8);
        }
        beta.push(b);
        std::mem::swap(&mut v_prev, &mut v);
        sum_v = 0.0;
        for (vi, wi) in v.iter_mut().zip(&w) {
            *vi = wi / b;
            sum_v += *vi;
        }
    }
    (None, max_steps)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn deflate(x: &mut [f64]) {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    x.iter_mut().for_each(|xi| *xi -= mean);
}

/// A fixed pseudo-random unit vector orthogonal to the constant vector (splitmix64),
/// so the result does not depend on anything but the graph.
fn start_vector(n: usize) -> Vec<f64> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut v: Vec<f64> = (0..n)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect();
    deflate(&mut v);
    let norm = dot(&v, &v).sqrt();
    v.iter_mut().for_each(|x| *x /= norm);
    v
}

/// Number of eigenvalues below `x` of the symmetric tridiagonal matrix with diagonal
/// `alpha` and off-diagonal `beta` (Sturm count: negative pivots of `T - x I = LDL^T`).
fn count_below(alpha: &[f64], beta: &[f64], x: f64, pivmin: f64) -> usize {
    let mut count = 0;
    let mut q = 1.0;
    for (i, &a) in alpha.iter().enumerate() {
        q = a
            - x
            - if i > 0 {
                beta[i - 1] * beta[i - 1] / q
            } else {
                0.0
            };
        if q.abs() < pivmin {
            q = -pivmin;
        }
        if q < 0.0 {
            count += 1;
        }
    }
    count
}

/// The smallest eigenvalue of a symmetric tridiagonal matrix by bisection, to a
/// relative 1e-14 (far inside [`LAMBDA2_RTOL`]). `near` (the previous Lanczos step's
/// value, which the new one does not exceed and is usually close to) narrows the
/// bracket first.
fn smallest_eigenvalue(alpha: &[f64], beta: &[f64], near: Option<f64>) -> f64 {
    let k = alpha.len();
    // Gershgorin below; any diagonal entry (a Rayleigh quotient) above.
    let mut lo = f64::INFINITY;
    let mut hi = f64::INFINITY;
    let mut big = 1.0f64;
    for i in 0..k {
        let left = if i > 0 { beta[i - 1].abs() } else { 0.0 };
        let right = if i + 1 < k { beta[i].abs() } else { 0.0 };
        lo = lo.min(alpha[i] - left - right);
        hi = hi.min(alpha[i]);
        big = big.max(right * right);
    }
    let pivmin = f64::MIN_POSITIVE * big;
    let below = |x: f64| count_below(alpha, beta, x, pivmin);
    if let Some(near) = near {
        let top = near + 4.0 * f64::EPSILON * near.abs() + pivmin;
        if top < hi && below(top) >= 1 {
            hi = top;
            // Widen downwards until the bracket holds no eigenvalue below it.
            let mut width = 1e-6 * hi.abs() + pivmin;
            while hi - width > lo && below(hi - width) >= 1 {
                width *= 16.0;
            }
            lo = lo.max(hi - width);
        }
    }
    while hi - lo > 1e-14 * hi.abs() + pivmin {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if below(mid) >= 1 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// `|s_k|`: the last component of the unit eigenvector of the tridiagonal matrix for its
/// eigenvalue `theta`, by two steps of inverse iteration.
fn last_component(alpha: &[f64], beta: &[f64], theta: f64) -> f64 {
    let k = alpha.len();
    if k == 1 {
        return 1.0;
    }
    let scale = alpha.iter().chain(beta).fold(0.0f64, |m, x| m.max(x.abs()));
    let mut y: Vec<f64> = (0..k).map(|i| 1.0 + (i % 7) as f64 / 7.0).collect();
    for _ in 0..2 {
        solve_shifted(alpha, beta, theta, scale * f64::EPSILON, &mut y);
        let norm = dot(&y, &y).sqrt();
        if !norm.is_finite() || norm == 0.0 {
            return 1.0;
        }
        y.iter_mut().for_each(|x| *x /= norm);
    }
    y[k - 1].abs()
}

/// Solves `(T - theta I) y = b` in place (`y` holds `b`) by Gaussian elimination with
/// partial pivoting, a zero pivot replaced by `tiny` (the matrix is nearly singular
/// on purpose).
fn solve_shifted(alpha: &[f64], beta: &[f64], theta: f64, tiny: f64, y: &mut [f64]) {
    let k = alpha.len();
    let mut d: Vec<f64> = alpha.iter().map(|a| a - theta).collect();
    let mut dl = beta.to_vec();
    let mut du = beta.to_vec();
    // dl[i] becomes the second superdiagonal of U when rows i and i + 1 swap.
    for i in 0..k - 1 {
        if d[i].abs() >= dl[i].abs() {
            if d[i] == 0.0 {
                d[i] = tiny;
            }
            let fact = dl[i] / d[i];
            d[i + 1] -= fact * du[i];
            y[i + 1] -= fact * y[i];
            dl[i] = 0.0;
        } else {
            let fact = d[i] / dl[i];
            d[i] = dl[i];
            let temp = d[i + 1];
            d[i + 1] = du[i] - fact * temp;
            if i + 2 < k {
                dl[i] = du[i + 1];
                du[i + 1] = -fact * dl[i];
            } else {
                dl[i] = 0.0;
            }
            du[i] = temp;
            let temp = y[i];
            y[i] = y[i + 1];
            y[i + 1] = temp - fact * y[i + 1];
        }
    }
    if d[k - 1] == 0.0 {
        d[k - 1] = tiny;
    }
    y[k - 1] /= d[k - 1];
    if k > 1 {
        y[k - 2] = (y[k - 2] - du[k - 2] * y[k - 1]) / d[k - 2];
    }
    for i in (0..k.saturating_sub(2)).rev() {
        y[i] = (y[i] - du[i] * y[i + 1] - dl[i] * y[i + 2]) / d[i];
    }
}
