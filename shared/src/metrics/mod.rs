//! The figures every run reports (docs/model.md, Metrics): distances, the weighted
//! Laplacian's rank and algebraic connectivity (Lemma 1), tracking errors, energy (eq. 19).

use crate::control::RefState;
use crate::potential::{adjacency, psi, ControlParams};
use crate::Vec3;

pub mod spectrum;

pub use spectrum::{
    laplacian_spectrum, laplacian_spectrum_dense, laplacian_spectrum_sparse, DENSE_MAX_N,
    LAMBDA2_ATOL, LAMBDA2_RTOL,
};

/// Eigenvalues above this count towards the Laplacian's rank.
pub const RANK_EPS: f64 = 1e-9;

/// The metrics of one tick's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickMetrics {
    /// Smallest pairwise distance at this tick (infinite for one agent).
    pub min_distance: f64,
    pub laplacian_rank: usize,
    /// Second smallest eigenvalue of `L = D - A`; 0 for one agent.
    pub lambda2: f64,
    pub max_velocity_error: f64,
    pub max_formation_error: f64,
    pub energy: f64,
}

/// `max_i |v_i - v_r|`
pub fn velocity_error(v: &[Vec3], r: &RefState) -> f64 {
    v.iter().map(|vi| (vi - r.v).norm()).fold(0.0, f64::max)
}

/// `max_i |x_i - p_i* - x_r|`
pub fn formation_error(x: &[Vec3], offsets: &[Vec3], r: &RefState) -> f64 {
    x.iter()
        .zip(offsets)
        .map(|(xi, pi)| (xi - pi - r.x).norm())
        .fold(0.0, f64::max)
}

/// The Lyapunov function of eq. 19 (the `psi` terms only when the potential is on).
pub fn energy(
    x: &[Vec3],
    v: &[Vec3],
    offsets: &[Vec3],
    r: &RefState,
    pairs: &[(usize, usize, f64)],
    p: &ControlParams,
) -> f64 {
    let mut e = 0.0;
    for i in 0..x.len() {
        let ei = x[i] - offsets[i];
        e += 0.5 * ((v[i] - r.v).norm_squared() + (ei - r.x).norm_squared());
    }
    // Each unordered pair appears twice in the double sum of eq. 19.
    for &(i, j, d) in pairs {
        let a = adjacency(d, p);
        if p.potential {
            e += a * psi(d, p);
        }
        let de = (x[i] - offsets[i]) - (x[j] - offsets[j]);
        e += 0.5 * a * de.norm_squared();
    }
    e
}

/// Union-find connectivity of the graph of pairs within `R`.
pub fn is_connected(pairs: &[(usize, usize, f64)], n: usize) -> bool {
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut groups = n;
    for &(i, j, _) in pairs {
        let (a, b) = (find(&mut parent, i), find(&mut parent, j));
        if a != b {
            parent[a] = b;
            groups -= 1;
        }
    }
    groups <= 1
}

#[cfg(test)]
mod tests;
