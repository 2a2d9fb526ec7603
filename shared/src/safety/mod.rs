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
//! least-violation fallback when they have no common point. `docs/model.md` (Safety filter) derives it
//! and gives the measurements behind the defaults.

mod solver;

use crate::control::Neighbour;
use crate::Vec3;
use serde::{Deserialize, Serialize};
use solver::{least_violation, solve, Half, Objective};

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

/// The command of agent `i` from its control law's `u_nom` (`control_terms(..).total()`,
/// eq. 10): the safety filter when one is configured, else `u_nom` unchanged. The agent
/// processes and the in-process simulator both call this, so they agree bit for bit.
pub fn safe_control(
    u_nom: Vec3,
    i: usize,
    v_i: Vec3,
    neighbours: &[Neighbour],
    safety: Option<&CbfParams>,
) -> Filtered {
    match safety {
        None => Filtered::unfiltered(u_nom),
        Some(s) => filter(i as u32, v_i, neighbours, u_nom, s),
    }
}

/// Constraints held on the stack; more neighbours than this spill to the heap.
const STACK: usize = 48;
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
mod tests;
