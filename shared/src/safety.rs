//! The safety filter: a decentralised control-barrier-function filter for double
//! integrators (Wang, Ames, Egerstedt, IEEE T-RO 2017) between the paper's control law
//! and the actuators, and its exact solver. Each agent, from its own perception only
//! (its velocity; each neighbour's id, relative position and velocity), takes the command
//! nearest the nominal one that keeps every neighbour pair able to stop before the safety
//! distance, within its acceleration bound `a_max`.
//!
//! Pair `(i, j)`, `dp = x_i - x_j`, `dv = v_i - v_j`, `d = |dp|`, `n = dp / d`, braking
//! authority `A = a_i + a_j = 2 a_max`, safety distance `D_s`:
//!
//! ```text
//! h_ij = sqrt(2 A (d - D_s)) + dp.dv / d
//! dh/dt >= -gamma h^3   <=>   -dp.(u_i - u_j) <= b_ij
//! b_ij = gamma h^3 d + |dv|^2 - (dp.dv)^2/d^2 + A (dp.dv) / sqrt(2 A (d - D_s))
//! ```
//!
//! Agent `i`'s row is the half-space `n.u_i >= c = -s b_ij / d`: share `s = 1/2` of an
//! allowance (`b >= 0`) and, where it can, the whole (`s = 1`) of a required braking
//! (`b < 0`). A speed row keeps `|v_i| <= v_max`, so that pairs meet at the sensing radius
//! with `h >= 0`. The rows and `|u| <= a_max` go to an incremental exact solver (RVO2's
//! linear programs with the projection objective: 2-D on lines, 3-D on planes), with a
//! least-violation fallback when they have no common point. `docs/safety.md` derives it
//! and gives the measurements behind the defaults.

use crate::control::{control, Neighbour, RefState};
use crate::potential::ControlParams;
use crate::Vec3;
use serde::{Deserialize, Serialize};

/// The scenario key `control.safety`: which layer sits between control law and actuators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SafetyMode {
    /// The paper as written: the nominal command goes out unchanged.
    #[default]
    None,
    /// The barrier-certificate filter of this module.
    Cbf,
}

/// The filter's parameters (already validated: finite, `> 0`, `2 r_in <= D_s < R`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CbfParams {
    /// `a_max`: every agent's acceleration bound, m/s^2.
    pub max_accel: f64,
    /// `D_s`: the distance every pair must be able to stop before, m.
    pub distance: f64,
    /// `gamma` of `dh/dt >= -gamma h^3`, s/m^2.
    pub gamma: f64,
    /// `v_max = sqrt(a_max (R - D_s)) / 2`, m/s: the speed row's bound (see
    /// [`CbfParams::new`]).
    pub max_speed: f64,
}

impl CbfParams {
    /// The filter for acceleration bound `max_accel`, safety distance `distance` and
    /// `gamma`, with the speed bound that sensing radius `r_sense` implies: a pair closing
    /// head-on at `2 v_max` when it first sees itself (`d = R`) can stop before `D_s`
    /// with the braking of one agent alone, in half the room it has
    /// (`(2 v_max)^2 / (2 a_max) = (R - D_s) / 2`): it enters with `h_ij > 0` even if
    /// the other agent does nothing or is busy with other neighbours.
    pub fn new(max_accel: f64, distance: f64, gamma: f64, r_sense: f64) -> Self {
        Self {
            max_accel,
            distance,
            gamma,
            max_speed: (max_accel * (r_sense - distance)).max(0.0).sqrt() / 2.0,
        }
    }

    /// The pair's braking authority `A = a_i + a_j` (every agent has the same `a_max`).
    pub fn authority(&self) -> f64 {
        2.0 * self.max_accel
    }

    /// `h_ij` of a pair from its relative position and velocity (either sign convention:
    /// `h` is even in `(dp, dv)`). `None` where `d <= D_s`: the pair is already inside the
    /// safety distance, where `h` is undefined.
    pub fn barrier(&self, dp: Vec3, dv: Vec3) -> Option<f64> {
        let d = dp.norm();
        let gap = d - self.distance;
        if gap <= 0.0 {
            return None;
        }
        Some((2.0 * self.authority() * gap).sqrt() + dp.dot(&dv) / d)
    }
}

/// What the filter did in one call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered {
    /// The command sent to the actuators: `|u| <= a_max`, finite.
    pub u: Vec3,
    /// `|u - u_nominal|`.
    pub correction: f64,
    /// Constraints that bind (or, when infeasible, are violated) at `u`.
    pub active: u32,
    /// No command within `a_max` met every constraint: `u` is the fallback.
    pub infeasible: bool,
}

impl Filtered {
    /// The nominal command, unfiltered (`safety = "none"`).
    pub fn unfiltered(u: Vec3) -> Self {
        Self {
            u,
            correction: 0.0,
            active: 0,
            infeasible: false,
        }
    }
}

/// The command of agent `i`: the control law of eq. 10, then the safety filter when one
/// is configured. The agent processes and the in-process simulator both call this, so
/// they agree bit for bit; with `safety = None` the result is `control(...)` unchanged.
#[allow(clippy::too_many_arguments)]
pub fn safe_control(
    i: usize,
    x_i: Vec3,
    v_i: Vec3,
    neighbours: &[Neighbour],
    offsets: &[Vec3],
    r: &RefState,
    p: &ControlParams,
    safety: Option<&CbfParams>,
) -> Filtered {
    let u_nom = control(i, x_i, v_i, neighbours, offsets, r, p);
    match safety {
        None => Filtered::unfiltered(u_nom),
        Some(s) => filter(i as u32, v_i, neighbours, u_nom, s),
    }
}

/// Half-space `n.u >= c` with `|n| = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Half {
    n: Vec3,
    c: f64,
}

impl Half {
    const ZERO: Half = Half {
        n: Vec3::new(0.0, 0.0, 0.0),
        c: 0.0,
    };

    /// How far `u` falls short of the constraint (`> 0`: violated).
    #[inline]
    fn violation(&self, u: Vec3) -> f64 {
        self.c - self.n.dot(&u)
    }
}

/// Constraints held on the stack; more neighbours than this spill to the heap.
const STACK: usize = 48;
/// Two normals whose sine (or a line's slope against a constraint) is below this are parallel.
const PARALLEL: f64 = 1e-12;
/// Feasibility tolerance of a parallel pair, in units of `a_max`.
const SLACK: f64 = 1e-12;
/// A line or plane this close (relative, squared) to touching the ball touches it.
const TANGENT: f64 = 1e-12;
/// The keep-right tie-break: the share of a row's cut of the nominal command that is
/// turned a quarter to the right and added to the target.
pub const KEEP_RIGHT: f64 = 0.25;
/// A distance below this (m) counts as coincident agents.
const COINCIDENT: f64 = 1e-9;
/// `c` is capped here (m/s^2): far beyond any `a_max`, and keeps every number finite.
const C_CAP: f64 = 1e12;

/// The half-space of agent `id` for one neighbour, or `None` where no command within the
/// disc can violate it (or the neighbour's data are not finite).
#[inline]
fn constraint(id: u32, nb: &Neighbour, p: &CbfParams) -> Option<Half> {
    if !(nb.rel_x.iter().all(|x| x.is_finite()) && nb.rel_v.iter().all(|x| x.is_finite())) {
        return None;
    }
    let a = p.max_accel;
    let big_a = p.authority();
    let dp = -nb.rel_x;
    let dv = -nb.rel_v;
    let d = dp.norm();
    let gap = d - p.distance;
    if d < COINCIDENT || gap <= 0.0 {
        // Inside the safety distance h is undefined: push apart with the agent's whole
        // authority. Coincident agents split along their relative velocity, or along x
        // by id when they do not move apart either; both choices mirror for the other agent.
        let n = if d >= COINCIDENT {
            dp / d
        } else if dv.norm() > 0.0 {
            dv / dv.norm()
        } else if id < nb.id {
            Vec3::new(-1.0, 0.0, 0.0)
        } else {
            Vec3::new(1.0, 0.0, 0.0)
        };
        return Some(Half { n, c: a });
    }
    let n = dp / d;
    let rate = n.dot(&dv); // d(d)/dt
    let sq = (2.0 * big_a * gap).sqrt();
    let h = sq + rate;
    let perp2 = (dv.norm_squared() - rate * rate).max(0.0);
    // b / d, then agent i's share a_i / A.
    let b_over_d = p.gamma * h * h * h + perp2 / d + big_a * rate / sq;
    let c = -(a / big_a) * b_over_d;
    if c <= -a {
        return None;
    }
    Some(Half { n, c: c.min(C_CAP) })
}

/// What to optimise: the point nearest to `p`, or the farthest along a unit direction.
#[derive(Debug, Clone, Copy)]
enum Objective {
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
fn solve(planar: bool, hs: &[Half], a: f64, obj: Objective) -> Result<Vec3, (usize, Vec3)> {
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
fn least_violation(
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

/// The speed row `v_i.u <= gamma_v (v_max^2 - |v_i|^2) / 2` (a barrier on
/// `v_max^2 - |v_i|^2` with `gamma_v = 2 a_max / v_max`), or `None` where no command
/// within the disc can violate it.
#[inline]
fn speed_row(v: Vec3, p: &CbfParams) -> Option<Half> {
    let s = v.norm();
    if !(s > 0.0 && s.is_finite() && p.max_speed > 0.0) {
        return None;
    }
    let gamma_v = 2.0 * p.max_accel / p.max_speed;
    let c = -gamma_v * (p.max_speed * p.max_speed - s * s) / (2.0 * s);
    (c > -p.max_accel).then(|| Half {
        n: -v / s,
        c: c.min(C_CAP),
    })
}

/// Filter the nominal command `u_nom` of agent `id` (velocity `v_i`) against its
/// `neighbours` (any order; ascending id keeps the rounding identical across callers).
///
/// The objective is the distance to a target: `u_nom`, plus, for every neighbour row that
/// `u_nom` violates, [`KEEP_RIGHT`] times that violation a quarter turn to the right of
/// the way to the neighbour (the tie-break that resolves symmetric standoffs; the target
/// is `u_nom` itself whenever `u_nom` meets every row). The answer is the first of these
/// that has a solution within `a_max`, each the exact minimiser of `|u - target|^2`:
/// 1. every neighbour row with the agent taking the whole of each pair's required
///    braking (rows with `c > 0`: share 1 instead of 1/2), and the speed row;
/// 2. every neighbour row with the half-and-half split, and the speed row;
/// 3. the split neighbour rows, the speed row relaxed by the least violation they allow;
/// 4. the command that minimises the neighbour rows' largest violation (the most
///    threatening neighbour gets the agent's whole authority); every neighbour row is
///    relaxed by that least violation (+ `1e-9 a_max`) and 2, else 3, is solved again.
///
/// `infeasible` reports 3 and 4. Always `|u| <= a_max` and `u` finite: a non-finite
/// `u_nom` counts as zero and neighbours with non-finite data are skipped.
pub fn filter(
    id: u32,
    v_i: Vec3,
    neighbours: &[Neighbour],
    u_nom: Vec3,
    p: &CbfParams,
) -> Filtered {
    let a = p.max_accel;
    let u_nom = if u_nom.iter().all(|x| x.is_finite()) {
        u_nom
    } else {
        Vec3::zeros()
    };
    let planar = u_nom.z == 0.0
        && v_i.z == 0.0
        && neighbours
            .iter()
            .all(|nb| nb.rel_x.z == 0.0 && nb.rel_v.z == 0.0);
    let rows = neighbours.len() + 1;
    let mut stack = [Half::ZERO; STACK];
    let mut heap = Vec::new();
    let store: &mut [Half] = if rows <= STACK {
        &mut stack[..rows]
    } else {
        heap.resize(rows, Half::ZERO);
        &mut heap[..]
    };
    let mut m = 0;
    for nb in neighbours {
        if let Some(h) = constraint(id, nb, p) {
            store[m] = h;
            m += 1;
        }
    }
    let pairs = m;
    if let Some(h) = speed_row(v_i, p) {
        store[m] = h;
        m += 1;
    }
    let hs = &mut store[..m];
    let mut target = u_nom;
    for h in &hs[..pairs] {
        let cut = h.violation(u_nom);
        if cut > 0.0 {
            target += right_of(h.n) * (KEEP_RIGHT * cut);
        }
    }
    let nearest = Objective::Nearest(target);
    let tol = 1e-9 * a;
    let active = |hs: &[Half], u: Vec3| hs.iter().filter(|h| h.violation(u) >= -tol).count() as u32;
    let report = |u: Vec3, active: u32, infeasible: bool| Filtered {
        u,
        correction: (u - u_nom).norm(),
        active,
        infeasible,
    };

    // 1. Whole braking share. Doubling and halving are exact: the rows come back bit for bit.
    scale_braking(&mut hs[..pairs], 2.0);
    if let Ok(u) = solve(planar, hs, a, nearest) {
        let u = within(u, a, planar);
        let n = active(hs, u);
        scale_braking(&mut hs[..pairs], 0.5);
        return report(u, n, false);
    }
    scale_braking(&mut hs[..pairs], 0.5);
    // 2. and 3.
    let (u, infeasible) = match solve(planar, hs, a, nearest) {
        Ok(u) => (u, false),
        Err((k, u0)) if k >= pairs => (soften_speed(planar, hs, pairs, a, target, u0), true),
        Err((k, u0)) => {
            // 4.
            let mut scratch_stack = [Half::ZERO; STACK];
            let mut scratch_heap = Vec::new();
            let scratch: &mut [Half] = if pairs <= STACK {
                &mut scratch_stack[..pairs]
            } else {
                scratch_heap.resize(pairs, Half::ZERO);
                &mut scratch_heap[..]
            };
            let (u_mm, worst) = least_violation(planar, &hs[..pairs], k, u0, a, scratch);
            let relax = worst + 1e-9 * a;
            for h in hs[..pairs].iter_mut() {
                h.c -= relax;
            }
            let u = match solve(planar, hs, a, nearest) {
                Ok(u) => u,
                Err((k, u0)) if k >= pairs => soften_speed(planar, hs, pairs, a, target, u0),
                // Rounding only: the least-violation command meets the relaxed rows.
                Err(_) => u_mm,
            };
            for h in hs[..pairs].iter_mut() {
                h.c += relax;
            }
            (u, true)
        }
    };
    let u = within(u, a, planar);
    report(u, active(hs, u), infeasible)
}

/// The unit vector a quarter turn to the right of `-n` (the way to the neighbour):
/// `z x n`, or `x x n` when `n` is vertical.
fn right_of(n: Vec3) -> Vec3 {
    let r = Vec3::z().cross(&n);
    let len = r.norm();
    if len > 1e-9 {
        r / len
    } else {
        let r = Vec3::x().cross(&n);
        r / r.norm()
    }
}

/// Multiply `c` of every row that demands braking (`c > 0`) by `f`.
fn scale_braking(hs: &mut [Half], f: f64) {
    for h in hs {
        if h.c > 0.0 {
            h.c *= f;
        }
    }
}

/// `hs[..pairs]` are met by `u_pairs` (their optimum) but not together with the speed row
/// `hs[pairs]`: relax the speed row by the least violation the pair rows allow, and
/// return the nearest command to `u_nom` under the pair rows and the relaxed speed row.
fn soften_speed(
    planar: bool,
    hs: &mut [Half],
    pairs: usize,
    a: f64,
    u_nom: Vec3,
    u_pairs: Vec3,
) -> Vec3 {
    if hs.len() <= pairs {
        return u_pairs;
    }
    let sp = hs[pairs];
    let best = solve(planar, &hs[..pairs], a, Objective::Along(sp.n)).unwrap_or(u_pairs);
    let relax = sp.violation(best).max(0.0) + 1e-9 * a;
    hs[pairs].c -= relax;
    let u = solve(planar, hs, a, Objective::Nearest(u_nom)).unwrap_or(best);
    hs[pairs].c = sp.c;
    u
}

/// `u` scaled into `|u| <= a` as the caller computes the norm (rounding included), zero
/// if it is not finite; a planar problem's `z` is `+0.0` (the solver may leave `-0.0`).
fn within(mut u: Vec3, a: f64, planar: bool) -> Vec3 {
    if !u.iter().all(|x| x.is_finite()) {
        return Vec3::zeros();
    }
    if planar {
        u.z = 0.0;
    }
    let n = u.norm();
    if n > a {
        u *= a / n;
        while u.norm() > a {
            u *= 1.0 - 4.0 * f64::EPSILON;
        }
    }
    u
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use proptest::prelude::*;

    fn params() -> CbfParams {
        CbfParams::new(20.0, 6.25, 0.003, 10.0)
    }

    fn unit(x: f64, y: f64, z: f64) -> Vec3 {
        Vec3::new(x, y, z).normalize()
    }

    fn nb(id: u32, rel_x: Vec3, rel_v: Vec3) -> Neighbour {
        Neighbour { id, rel_x, rel_v }
    }

    /// Every candidate optimum of `min |u - p|^2` over the rows and the ball (each active
    /// set of at most `dims` independent rows, with the sphere active or not); the nearest
    /// feasible one. Exhaustive, so exact up to the feasibility tolerance.
    fn brute_nearest(hs: &[Half], a: f64, p: Vec3, dims: usize) -> Option<Vec3> {
        let feasible = |u: &Vec3| {
            u.norm() <= a * (1.0 + 1e-12) && hs.iter().all(|h| h.violation(*u) <= 1e-9 * a)
        };
        let mut cands = vec![if p.norm() > a { p * (a / p.norm()) } else { p }];
        let m = hs.len();
        for mask in 1u32..(1 << m) {
            let set: Vec<usize> = (0..m).filter(|k| mask & (1 << k) != 0).collect();
            if set.len() > dims {
                continue;
            }
            let nm = DMatrix::from_fn(set.len(), dims, |r, c| hs[set[r]].n[c]);
            let cv = DVector::from_fn(set.len(), |r, _| hs[set[r]].c);
            let Some(gram_inv) = (&nm * nm.transpose()).try_inverse() else {
                continue;
            };
            if (&nm * nm.transpose()).determinant().abs() < 1e-12 {
                continue;
            }
            let pv = DVector::from_fn(dims, |r, _| p[r]);
            let q0 = nm.transpose() * &gram_inv * &cv;
            let pa = &pv - nm.transpose() * &gram_inv * (&nm * &pv - &cv);
            let to3 = |v: &DVector<f64>| {
                let mut o = Vec3::zeros();
                for r in 0..dims {
                    o[r] = v[r];
                }
                o
            };
            cands.push(to3(&pa));
            let rho2 = a * a - q0.norm_squared();
            let w = &pa - &q0;
            if set.len() < dims && rho2 >= 0.0 && w.norm() > 1e-12 {
                cands.push(to3(&(&q0 + &w * (rho2.sqrt() / w.norm()))));
            }
        }
        cands
            .into_iter()
            .filter(feasible)
            .min_by(|x, y| (x - p).norm().total_cmp(&(y - p).norm()))
    }

    /// Rows through a common point `u_star` inside the ball: always feasible.
    fn feasible_rows(dims: usize) -> impl Strategy<Value = (Vec<Half>, Vec3, f64)> {
        let a = 20.0;
        let comp = move |x: f64| if dims == 2 { 0.0 } else { x };
        (
            prop::collection::vec(
                (
                    (-1.0f64..1.0),
                    (-1.0f64..1.0),
                    (-1.0f64..1.0),
                    (0.0f64..20.0),
                ),
                1..6,
            ),
            ((-1.0f64..1.0), (-1.0f64..1.0), (-1.0f64..1.0)),
            ((-60.0f64..60.0), (-60.0f64..60.0), (-60.0f64..60.0)),
        )
            .prop_filter_map("degenerate normal", move |(rows, s, p)| {
                let u_star = Vec3::new(s.0, s.1, comp(s.2)) * (0.9 * a / 3f64.sqrt());
                let mut hs = Vec::new();
                for (x, y, z, slack) in rows {
                    let n = Vec3::new(x, y, comp(z));
                    if n.norm() < 0.1 {
                        return None;
                    }
                    let n = n.normalize();
                    hs.push(Half {
                        n,
                        c: n.dot(&u_star) - slack,
                    });
                }
                Some((hs, Vec3::new(p.0, p.1, comp(p.2)), a))
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        #[test]
        fn planar_solver_is_the_exact_projection((hs, p, a) in feasible_rows(2)) {
            let u = solve(true, &hs, a, Objective::Nearest(p)).expect("feasible by construction");
            let want = brute_nearest(&hs, a, p, 2).expect("the brute force finds it");
            prop_assert!((u - want).norm() <= 1e-7 * a, "{u:?} vs {want:?}");
            prop_assert_eq!(u.z, 0.0);
        }

        #[test]
        fn spatial_solver_is_the_exact_projection((hs, p, a) in feasible_rows(3)) {
            let u = solve(false, &hs, a, Objective::Nearest(p)).expect("feasible by construction");
            let want = brute_nearest(&hs, a, p, 3).expect("the brute force finds it");
            prop_assert!((u - want).norm() <= 1e-7 * a, "{u:?} vs {want:?}");
        }

        #[test]
        fn spatial_solver_agrees_with_the_planar_one_on_planar_rows(
            rows in prop::collection::vec(((-1.0f64..1.0), (-1.0f64..1.0), (-25.0f64..25.0)), 1..8),
            p in ((-60.0f64..60.0), (-60.0f64..60.0)),
        ) {
            let hs: Vec<Half> = rows
                .iter()
                .filter(|r| r.0.hypot(r.1) > 0.1)
                .map(|r| Half { n: unit(r.0, r.1, 0.0), c: r.2 })
                .collect();
            let p = Vec3::new(p.0, p.1, 0.0);
            let a = 20.0;
            match (solve(true, &hs, a, Objective::Nearest(p)), solve(false, &hs, a, Objective::Nearest(p))) {
                (Ok(u2), Ok(u3)) => {
                    prop_assert!((u2 - u3).norm() <= 1e-9 * a, "{u2:?} vs {u3:?}");
                    prop_assert_eq!(u3.z, 0.0);
                }
                (Err((k2, _)), Err((k3, _))) => prop_assert_eq!(k2, k3),
                (r2, r3) => prop_assert!(false, "planar {r2:?}, spatial {r3:?}"),
            }
        }

        #[test]
        fn least_violation_is_the_minimax(
            planar in any::<bool>(),
            rows in prop::collection::vec(((-1.0f64..1.0), (-1.0f64..1.0), (-1.0f64..1.0), (-10.0f64..40.0)), 2..8),
        ) {
            let a = 20.0;
            let hs: Vec<Half> = rows
                .iter()
                .map(|r| (Vec3::new(r.0, r.1, if planar { 0.0 } else { r.2 }), r.3))
                .filter(|(n, _)| n.norm() > 0.1)
                .map(|(n, c)| Half { n: n.normalize(), c })
                .collect();
            if let Err((k, u0)) = solve(planar, &hs, a, Objective::Nearest(Vec3::zeros())) {
                let mut scratch = vec![Half::ZERO; hs.len()];
                let (u, t) = least_violation(planar, &hs, k, u0, a, &mut scratch);
                prop_assert!(t > 0.0);
                prop_assert!(u.norm() <= a * (1.0 + 1e-12));
                for h in &hs {
                    prop_assert!(h.violation(u) <= t + 1e-9 * a);
                }
                let shifted = |dt: f64| -> Vec<Half> {
                    hs.iter().map(|h| Half { n: h.n, c: h.c - dt }).collect()
                };
                // t is the least: a little more relaxation is feasible, a little less is not.
                prop_assert!(solve(planar, &shifted(t + 1e-6 * a), a, Objective::Nearest(Vec3::zeros())).is_ok());
                prop_assert!(solve(planar, &shifted(t - 1e-6 * a), a, Objective::Nearest(Vec3::zeros())).is_err());
            }
        }

        #[test]
        fn the_filter_meets_every_row_when_feasible_and_never_exceeds_a_max(
            planar in any::<bool>(),
            nbrs in prop::collection::vec(
                ((0.0f64..std::f64::consts::TAU), (-1.0f64..1.0), (5.0f64..10.0), (-8.0f64..8.0), (-8.0f64..8.0), (-8.0f64..8.0)),
                0..10,
            ),
            u_nom in ((-80.0f64..80.0), (-80.0f64..80.0), (-80.0f64..80.0)),
            v_i in ((-6.0f64..6.0), (-6.0f64..6.0), (-6.0f64..6.0)),
        ) {
            let p = params();
            let z = |x: f64| if planar { 0.0 } else { x };
            let nbrs: Vec<Neighbour> = nbrs
                .iter()
                .enumerate()
                .map(|(k, &(th, el, d, a, b, c))| {
                    let el = z(el);
                    let dir = Vec3::new(th.cos() * (1.0 - el * el).sqrt(), th.sin() * (1.0 - el * el).sqrt(), el);
                    nb(k as u32 + 1, dir * d, Vec3::new(a, b, z(c)))
                })
                .collect();
            let u_nom = Vec3::new(u_nom.0, u_nom.1, z(u_nom.2));
            let v_i = Vec3::new(v_i.0, v_i.1, z(v_i.2));
            let f = filter(0, v_i, &nbrs, u_nom, &p);
            prop_assert!(f.u.iter().all(|x| x.is_finite()));
            prop_assert!(f.u.norm() <= p.max_accel, "{}", f.u.norm());
            prop_assert!((f.correction - (f.u - u_nom).norm()).abs() == 0.0);
            if planar {
                prop_assert_eq!(f.u.z.to_bits(), 0);
            }
            if !f.infeasible {
                for n in &nbrs {
                    if let Some(h) = constraint(0, n, &p) {
                        prop_assert!(h.violation(f.u) <= 1e-9, "{h:?} at {:?}: {}", f.u, h.violation(f.u));
                    }
                }
                if let Some(h) = speed_row(v_i, &p) {
                    prop_assert!(h.violation(f.u) <= 1e-9, "speed row {h:?}");
                }
            }
            // Deterministic, and the neighbours' order only changes the rounding.
            prop_assert_eq!(f, filter(0, v_i, &nbrs, u_nom, &p));
            let mut rev = nbrs.clone();
            rev.reverse();
            let g = filter(0, v_i, &rev, u_nom, &p);
            if !f.infeasible && !g.infeasible {
                prop_assert!((f.u - g.u).norm() <= 1e-7 * p.max_accel, "{:?} vs {:?}", f.u, g.u);
            }
        }
    }

    #[test]
    fn rows_that_do_not_bind_leave_the_nominal_command_unchanged() {
        let p = params();
        // Two neighbours 9 m away, moving apart; slow agent; |u_nom| < a_max.
        let nbrs = [
            nb(1, Vec3::new(9.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0)),
            nb(2, Vec3::new(0.0, -9.0, 0.0), Vec3::new(0.0, -0.5, 0.0)),
        ];
        let u_nom = Vec3::new(3.0, -4.0, 0.0);
        let f = filter(0, Vec3::new(0.5, 0.0, 0.0), &nbrs, u_nom, &p);
        assert_eq!(f, Filtered::unfiltered(u_nom));
        // Without the filter, safe_control is the control law bit for bit.
        let cp = ControlParams::paper();
        let offsets = [
            Vec3::zeros(),
            Vec3::new(8.0, 0.0, 0.0),
            Vec3::new(0.0, -8.0, 0.0),
        ];
        let r = RefState {
            x: Vec3::new(1.0, 2.0, 0.0),
            v: Vec3::new(1.0, 0.0, 0.0),
            f: Vec3::zeros(),
        };
        let (x, v) = (Vec3::new(0.5, 0.5, 0.0), Vec3::new(0.2, -0.1, 0.0));
        let want = control(0, x, v, &nbrs, &offsets, &r, &cp);
        assert_eq!(
            safe_control(0, x, v, &nbrs, &offsets, &r, &cp, None),
            Filtered::unfiltered(want)
        );
    }

    #[test]
    fn a_binding_row_projects_onto_its_line() {
        let p = params();
        // Neighbour 7 m ahead on +x, closing at 3 m/s; nominal pushes straight at it.
        let nbrs = [nb(1, Vec3::new(7.0, 0.0, 0.0), Vec3::new(-3.0, 0.0, 0.0))];
        let u_nom = Vec3::new(5.0, 0.0, 0.0);
        let f = filter(0, Vec3::zeros(), &nbrs, u_nom, &p);
        // h = sqrt(80 * 0.75) - 3, b/d = gamma h^3 + A rate / sqrt(2 A gap), whole share.
        let sq = (80.0f64 * 0.75).sqrt();
        let h = sq - 3.0;
        let c = -(0.003 * h * h * h + 40.0 * (-3.0) / sq) / 2.0;
        assert!(c > 0.0, "{c}");
        // Whole braking share: n.u >= 2c with n = -x, and the keep-right target moves u
        // along the line by KEEP_RIGHT times the cut.
        let cut = c - (-u_nom.x);
        let want = Vec3::new(-2.0 * c, -KEEP_RIGHT * cut, 0.0);
        assert!((f.u - want).norm() < 1e-12, "{:?} vs {want:?}", f.u);
        assert_eq!((f.active, f.infeasible), (1, false));
        assert!((f.correction - (want - u_nom).norm()).abs() < 1e-12);
    }

    #[test]
    fn degenerate_inputs_stay_finite_and_bounded() {
        let p = params();
        let a = p.max_accel;
        let cases: Vec<(Vec3, Vec<Neighbour>)> = vec![
            // Inside D_s, closing.
            (
                Vec3::new(30.0, 0.0, 0.0),
                vec![nb(1, Vec3::new(6.1, 0.0, 0.0), Vec3::new(-1.0, 0.0, 0.0))],
            ),
            // Exactly at D_s, zero relative velocity.
            (
                Vec3::new(30.0, 0.0, 0.0),
                vec![nb(1, Vec3::new(6.25, 0.0, 0.0), Vec3::zeros())],
            ),
            // Coincident, at rest; coincident, moving; in contact.
            (
                Vec3::new(1.0, 2.0, 0.0),
                vec![nb(1, Vec3::zeros(), Vec3::zeros())],
            ),
            (
                Vec3::new(1.0, 2.0, 0.0),
                vec![nb(1, Vec3::zeros(), Vec3::new(0.0, 2.0, 0.0))],
            ),
            (
                Vec3::zeros(),
                vec![nb(1, Vec3::new(0.0, 1e-12, 0.0), Vec3::zeros())],
            ),
            // Squeezed from both sides inside D_s (no command can satisfy both).
            (
                Vec3::new(0.0, 50.0, 0.0),
                vec![
                    nb(1, Vec3::new(6.0, 0.0, 0.0), Vec3::new(-2.0, 0.0, 0.0)),
                    nb(2, Vec3::new(-6.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)),
                ],
            ),
            // Non-finite nominal and neighbour data.
            (
                Vec3::new(f64::NAN, 0.0, 0.0),
                vec![nb(1, Vec3::new(7.0, 0.0, 0.0), Vec3::zeros())],
            ),
            (
                Vec3::new(1.0, 0.0, 0.0),
                vec![nb(1, Vec3::new(f64::INFINITY, 0.0, 0.0), Vec3::zeros())],
            ),
            // Closing at an absurd speed.
            (
                Vec3::zeros(),
                vec![nb(1, Vec3::new(9.0, 0.0, 0.0), Vec3::new(-1e8, 0.0, 0.0))],
            ),
        ];
        for (u_nom, nbrs) in cases {
            let f = filter(0, Vec3::zeros(), &nbrs, u_nom, &p);
            assert!(
                f.u.iter().all(|x| x.is_finite()),
                "{u_nom:?} {nbrs:?}: {f:?}"
            );
            assert!(f.u.norm() <= a, "{f:?}");
            assert!(f.correction.is_finite(), "{f:?}");
        }
        // Inside D_s the agent pushes straight out with its whole authority.
        let f = filter(
            0,
            Vec3::zeros(),
            &[nb(1, Vec3::new(6.1, 0.0, 0.0), Vec3::zeros())],
            Vec3::zeros(),
            &p,
        );
        assert!((f.u - Vec3::new(-a, 0.0, 0.0)).norm() < 1e-9 * a, "{f:?}");
        // Coincident agents at rest split along x by id, mirror images of each other.
        let i = filter(
            3,
            Vec3::zeros(),
            &[nb(5, Vec3::zeros(), Vec3::zeros())],
            Vec3::zeros(),
            &p,
        );
        let j = filter(
            5,
            Vec3::zeros(),
            &[nb(3, Vec3::zeros(), Vec3::zeros())],
            Vec3::zeros(),
            &p,
        );
        assert!((i.u + j.u).norm() < 1e-9 && i.u.x < 0.0, "{i:?} {j:?}");
        // The unsaturated squeeze is reported.
        let squeeze = [
            nb(1, Vec3::new(6.0, 0.0, 0.0), Vec3::new(-2.0, 0.0, 0.0)),
            nb(2, Vec3::new(-6.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0)),
        ];
        assert!(filter(0, Vec3::zeros(), &squeeze, Vec3::zeros(), &p).infeasible);
    }

    #[test]
    fn more_neighbours_than_the_stack_holds_spill_to_the_heap() {
        let p = params();
        let nbrs: Vec<Neighbour> = (0..STACK as u32 + 12)
            .map(|k| {
                let th = k as f64 * 0.1;
                nb(
                    k + 1,
                    Vec3::new(7.0 * th.cos(), 7.0 * th.sin(), 0.5 * th.sin()),
                    -Vec3::new(th.cos(), th.sin(), 0.0),
                )
            })
            .collect();
        let f = filter(0, Vec3::zeros(), &nbrs, Vec3::new(10.0, 0.0, 0.0), &p);
        assert!(
            f.u.iter().all(|x| x.is_finite()) && f.u.norm() <= p.max_accel,
            "{f:?}"
        );
        assert!(f.active > 0);
    }

    /// Two filtered agents on a line, each with a nominal command straight at the other.
    fn head_on(v0: f64, d0: f64, cooperative: bool) -> f64 {
        let p = params();
        let dt = 0.01;
        let (mut x, mut v) = (
            [Vec3::zeros(), Vec3::new(d0, 0.0, 0.0)],
            [Vec3::new(v0, 0.0, 0.0), Vec3::new(-v0, 0.0, 0.0)],
        );
        let mut d_min = f64::INFINITY;
        for _ in 0..2000 {
            let d = (x[1] - x[0]).norm();
            d_min = d_min.min(d);
            let mut u = [Vec3::zeros(); 2];
            for i in 0..2 {
                let j = 1 - i;
                let toward = (x[j] - x[i]).normalize() * 100.0;
                let nbrs = [nb(j as u32, x[j] - x[i], v[j] - v[i])];
                u[i] = filter(i as u32, v[i], &nbrs, toward, &p).u;
            }
            if !cooperative {
                // Agent 1 does not filter: it brakes to a hover and stays there.
                let b = -v[1] * 2.0;
                u[1] = if b.norm() > p.max_accel {
                    b * (p.max_accel / b.norm())
                } else {
                    b
                };
            }
            for i in 0..2 {
                crate::control::step(&mut x[i], &mut v[i], u[i], dt);
            }
        }
        d_min
    }

    #[test]
    fn head_on_pairs_stop_before_the_safety_distance() {
        let p = params();
        // Both at the speed bound when they first see each other, nominal pushing through.
        let d = head_on(p.max_speed, 9.99, true);
        assert!(d > p.distance && d < p.distance + 0.5, "{d}");
    }

    #[test]
    fn a_pair_stays_clear_when_the_neighbour_does_not_do_its_share() {
        // What broke with the half-and-half split: the other agent ignores the filter (it
        // brakes to a hover), so this one has to do all of the pair's braking alone.
        let p = params();
        let d = head_on(p.max_speed, 9.99, false);
        assert!(d > p.distance, "{d}");
    }

    #[test]
    fn the_barrier_is_even_and_undefined_inside_the_safety_distance() {
        let p = params();
        let (dp, dv) = (Vec3::new(6.0, 8.0, 0.0), Vec3::new(-1.0, 0.5, 0.0));
        // d = 10, dp.dv / d = -0.2, A = 40.
        let h = p.barrier(dp, dv).unwrap();
        assert!((h - ((80.0f64 * 3.75).sqrt() - 0.2)).abs() < 1e-12, "{h}");
        assert_eq!(Some(h), p.barrier(-dp, -dv));
        assert_eq!(
            p.barrier(Vec3::new(8.0, 0.0, 0.0), Vec3::zeros()),
            Some((80.0f64 * 1.75).sqrt())
        );
        assert_eq!(p.barrier(Vec3::new(6.25, 0.0, 0.0), Vec3::zeros()), None);
        assert!((p.max_speed - (20.0f64 * 3.75).sqrt() / 2.0).abs() < 1e-15);
    }
}
