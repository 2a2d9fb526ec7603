//! The control law of eq. 10: potential (eq. 14), formation (eq. 17) and navigation
//! (eq. 18) terms, and the zero-order-hold integrator. A plain function of the
//! agent's own state, its neighbours, the reference and the parameters.

use crate::potential::{adjacency, phi, ControlParams};
use crate::Vec3;

/// A neighbour as an agent perceives it (Assumption 1): relative to itself. `repr(C)`:
/// laid out as the wire's neighbour records (an id, 4 unused bytes, two `[f64; 3]`), so an
/// agent process reads its neighbours in place in the world's sample.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Neighbour {
    pub id: u32,
    /// `x_j - x_i`
    pub rel_x: Vec3,
    /// `v_j - v_i`
    pub rel_v: Vec3,
}

/// The virtual navigator's state at one instant (eq. 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefState {
    pub x: Vec3,
    pub v: Vec3,
    pub f: Vec3,
}

/// The three terms of the control, kept apart for inspection and tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlTerms {
    pub potential: Vec3,
    pub formation: Vec3,
    pub navigation: Vec3,
}

impl ControlTerms {
    /// `u_i = u_po + u_fo + u_tr` (eq. 10).
    pub fn total(&self) -> Vec3 {
        self.potential + self.formation + self.navigation
    }
}

/// The control terms of agent `i`; their sum `.total()` is its control `u_i` (eq. 10). `neighbours` must be in ascending id order and
/// hold exactly the agents with `d < R`, so every caller sums in the same order.
pub fn control_terms(
    i: usize,
    x_i: Vec3,
    v_i: Vec3,
    neighbours: &[Neighbour],
    offsets: &[Vec3],
    r: &RefState,
    p: &ControlParams,
) -> ControlTerms {
    let p_i = offsets[i];
    let e_i = x_i - p_i;
    let mut u_po = Vec3::zeros();
    let mut u_fo = Vec3::zeros();
    for n in neighbours {
        let d = n.rel_x.norm();
        let a_ij = adjacency(d, p);
        if a_ij == 0.0 {
            continue;
        }
        // eq. (14): -a_ij phi(d) (x_i - x_j)/d, with x_i - x_j = -rel_x.
        if p.potential && d > 0.0 {
            u_po += n.rel_x * (a_ij * phi(d, p) / d);
        }
        // eq. (17): e_i - e_j = (x_i - p_i) - (x_j - p_j) = -rel_x - p_i + p_j.
        let de = -n.rel_x - p_i + offsets[n.id as usize];
        u_fo -= de * (p.k1 * a_ij) - n.rel_v * (p.k2 * a_ij);
    }
    // eq. (18)
    let u_tr = -(e_i - r.x) - (v_i - r.v) + r.f;
    ControlTerms {
        potential: u_po,
        formation: u_fo,
        navigation: u_tr,
    }
}

/// The exact step of a double integrator under a command held for `dt` (zero-order hold).
pub fn step(x: &mut Vec3, v: &mut Vec3, u: Vec3, dt: f64) {
    *x += *v * dt + u * (dt * dt / 2.0);
    *v += u * dt;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_agents_at_spacing_on_the_navigator_get_only_the_feedforward() {
        let p = ControlParams::paper();
        let a = p.a();
        let offsets = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(a, 0.0, 0.0)];
        let r = RefState {
            x: Vec3::new(2.0, 1.0, 0.0),
            v: Vec3::new(1.0, -0.5, 0.0),
            f: Vec3::new(0.1, 0.3, 0.0),
        };
        let x0 = r.x + offsets[0];
        let x1 = r.x + offsets[1];
        let n0 = [Neighbour {
            id: 1,
            rel_x: x1 - x0,
            rel_v: Vec3::zeros(),
        }];
        let n1 = [Neighbour {
            id: 0,
            rel_x: x0 - x1,
            rel_v: Vec3::zeros(),
        }];
        let u0 = control_terms(0, x0, r.v, &n0, &offsets, &r, &p);
        let u1 = control_terms(1, x1, r.v, &n1, &offsets, &r, &p);
        for u in [u0, u1] {
            assert!(u.potential.norm() < 1e-15, "{:?}", u.potential);
            assert!(u.formation.norm() < 1e-15, "{:?}", u.formation);
            assert!((u.total() - r.f).norm() < 1e-15, "{:?}", u.total());
        }
    }

    #[test]
    fn potential_forces_are_equal_and_opposite() {
        let p = ControlParams::paper();
        let offsets = [Vec3::zeros(), Vec3::zeros()];
        let r = RefState {
            x: Vec3::zeros(),
            v: Vec3::zeros(),
            f: Vec3::zeros(),
        };
        let x0 = Vec3::new(0.0, 0.0, 0.0);
        let x1 = Vec3::new(4.0, 5.0, 0.0);
        let t0 = control_terms(
            0,
            x0,
            Vec3::zeros(),
            &[Neighbour {
                id: 1,
                rel_x: x1 - x0,
                rel_v: Vec3::zeros(),
            }],
            &offsets,
            &r,
            &p,
        );
        let t1 = control_terms(
            1,
            x1,
            Vec3::zeros(),
            &[Neighbour {
                id: 0,
                rel_x: x0 - x1,
                rel_v: Vec3::zeros(),
            }],
            &offsets,
            &r,
            &p,
        );
        assert!((t0.potential + t1.potential).norm() < 1e-15);
        // d = sqrt(41) ~ 6.4 < a: repulsion pushes agent 0 away from agent 1.
        assert!(t0.potential.dot(&(x1 - x0)) < 0.0);
    }

    #[test]
    fn step_is_exact_for_constant_acceleration() {
        let mut x = Vec3::new(1.0, 2.0, 3.0);
        let mut v = Vec3::new(0.5, 0.0, -1.0);
        let u = Vec3::new(2.0, -4.0, 0.0);
        step(&mut x, &mut v, u, 0.5);
        assert_eq!(x, Vec3::new(1.0 + 0.25 + 0.25, 2.0 - 0.5, 3.0 - 0.5));
        assert_eq!(v, Vec3::new(1.5, -2.0, -1.0));
    }
}
