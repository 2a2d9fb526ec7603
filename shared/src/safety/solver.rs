//! The filter's exact solver: the optimum of a target (nearest point, or farthest along a
//! direction) over `|u| <= a` and half-spaces added one at a time (RVO2's incremental
//! linear programs: 2-D on lines, 3-D on planes), and the least-violation fallback.

use crate::Vec3;

/// Half-space `n.u >= c` with `|n| = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Half {
    pub(super) n: Vec3,
    pub(super) c: f64,
}

impl Half {
    pub(super) const ZERO: Half = Half {
        n: Vec3::new(0.0, 0.0, 0.0),
        c: 0.0,
    };

    /// How far `u` falls short of the constraint (`> 0`: violated).
    #[inline]
    pub(super) fn violation(&self, u: Vec3) -> f64 {
        self.c - self.n.dot(&u)
    }
}

/// Two normals whose sine (or a line's slope against a constraint) is below this are parallel.
const PARALLEL: f64 = 1e-12;
/// Feasibility tolerance of a parallel pair, in units of `a_max`.
const SLACK: f64 = 1e-12;
/// A line or plane this close (relative, squared) to touching the ball touches it.
const TANGENT: f64 = 1e-12;

/// What to optimise: the point nearest to `p`, or the farthest along a unit direction.
#[derive(Debug, Clone, Copy)]
pub(super) enum Objective {
    Nearest(Vec3),
    Along(Vec3),
}

/// `|u| <= a` on the line `q + t d` (`|d| = 1`) and every half-space of `hs`: the optimum
/// of `obj` there, or `None` when that set is empty.
fn on_line(q: Vec3, d: Vec3, hs: &[Half], a: f64, obj: Objective) -> Option<Vec3> {
    let qd = q.dot(&d);
    let disc = qd * qd + a * a - q.norm_squared();
    if disc < -TANGENT * a * a {
        return None;
    }
    let root = disc.max(0.0).sqrt();
    let (mut lo, mut hi) = (-qd - root, -qd + root);
    for h in hs {
        let den = h.n.dot(&d);
        let num = h.c - h.n.dot(&q);
        if den.abs() <= PARALLEL {
            if num > SLACK * a {
                return None;
            }
            continue;
        }
        let t = num / den;
        if den > 0.0 {
            lo = lo.max(t);
        } else {
            hi = hi.min(t);
        }
        if lo > hi {
            return None;
        }
    }
    let t = match obj {
        Objective::Nearest(p) => (p - q).dot(&d).clamp(lo, hi),
        Objective::Along(dir) => {
            if dir.dot(&d) > 0.0 {
                hi
            } else {
                lo
            }
        }
    };
    Some(q + d * t)
}

/// The optimum of `obj` on the plane `n.u = c` of `hs[k]` within the ball and `hs[..k]`.
fn on_plane(hs: &[Half], k: usize, a: f64, obj: Objective) -> Option<Vec3> {
    let pl = hs[k];
    let rho2 = a * a - pl.c * pl.c;
    if rho2 < -TANGENT * a * a {
        return None;
    }
    let rho2 = rho2.max(0.0);
    let o = pl.n * pl.c;
    let w = match obj {
        Objective::Nearest(p) => {
            let w = p - pl.n * pl.n.dot(&p);
            let w2 = w.norm_squared();
            if w2 > rho2 {
                w * (rho2 / w2).sqrt()
            } else {
                w
            }
        }
        Objective::Along(dir) => {
            let w = dir - pl.n * pl.n.dot(&dir);
            let w2 = w.norm_squared();
            if w2 > PARALLEL * PARALLEL {
                w * (rho2 / w2).sqrt()
            } else {
                Vec3::zeros()
            }
        }
    };
    let mut u = o + w;
    for j in 0..k {
        let hj = hs[j];
        if hj.violation(u) <= 0.0 {
            continue;
        }
        let cr = pl.n.cross(&hj.n);
        let s2 = cr.norm_squared();
        if s2 <= PARALLEL * PARALLEL {
            // Parallel planes: the whole plane k violates j (beyond rounding): empty.
            if hj.violation(u) > SLACK * a {
                return None;
            }
            continue;
        }
        // The point of both planes nearest the origin: alpha n_k + beta n_j.
        let g = pl.n.dot(&hj.n);
        let alpha = (pl.c - g * hj.c) / s2;
        let beta = (hj.c - g * pl.c) / s2;
        let q = pl.n * alpha + hj.n * beta;
        u = on_line(q, cr / s2.sqrt(), &hs[..j], a, obj)?;
    }
    Some(u)
}

/// The optimum of `obj` on the boundary of `hs[k]`, within the ball and `hs[..k]`.
#[inline]
fn on_boundary(planar: bool, hs: &[Half], k: usize, a: f64, obj: Objective) -> Option<Vec3> {
    if planar {
        let h = hs[k];
        on_line(h.n * h.c, Vec3::new(-h.n.y, h.n.x, 0.0), &hs[..k], a, obj)
    } else {
        on_plane(hs, k, a, obj)
    }
}

/// The optimum of `obj` over `|u| <= a` and every half-space of `hs`, added one at a time
/// (if the optimum so far violates the next constraint, the new optimum lies on its
/// boundary). `Err((k, u))`: the constraints `hs[..=k]` have no common point in the ball;
/// `u` is the optimum of `hs[..k]`.
pub(super) fn solve(
    planar: bool,
    hs: &[Half],
    a: f64,
    obj: Objective,
) -> Result<Vec3, (usize, Vec3)> {
    let mut u = match obj {
        Objective::Nearest(p) => {
            let n2 = p.norm_squared();
            if n2 > a * a {
                p * (a / n2.sqrt())
            } else {
                p
            }
        }
        Objective::Along(dir) => dir * a,
    };
    for k in 0..hs.len() {
        if hs[k].violation(u) > 0.0 {
            match on_boundary(planar, hs, k, a, obj) {
                Some(v) => u = v,
                None => return Err((k, u)),
            }
        }
    }
    Ok(u)
}

/// The command in the ball that minimises the largest violation `max_k (c_k - n_k.u)`,
/// starting from `u`, the optimum of `hs[..begin]` (RVO2's fallback: each constraint
/// that is violated more than the worst so far becomes the objective, the others the
/// half-spaces `violation_j <= violation_k`). Returns the command and its largest violation.
pub(super) fn least_violation(
    planar: bool,
    hs: &[Half],
    begin: usize,
    mut u: Vec3,
    a: f64,
    scratch: &mut [Half],
) -> (Vec3, f64) {
    let mut worst = 0.0;
    for k in begin..hs.len() {
        let hk = hs[k];
        if hk.violation(u) <= worst {
            continue;
        }
        let mut m = 0;
        for hj in &hs[..k] {
            // c_j - n_j.u <= c_k - n_k.u  <=>  (n_j - n_k).u >= c_j - c_k
            let dn = hj.n - hk.n;
            let len = dn.norm();
            if len <= PARALLEL {
                continue;
            }
            scratch[m] = Half {
                n: dn / len,
                c: (hj.c - hk.c) / len,
            };
            m += 1;
        }
        // Failure here is rounding only: u itself is feasible for these half-spaces.
        if let Ok(v) = solve(planar, &scratch[..m], a, Objective::Along(hk.n)) {
            u = v;
        }
        worst = hk.violation(u);
    }
    (u, worst)
}
