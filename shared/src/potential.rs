//! The scalar functions of the paper: bump (eq. 7), adjacency (eq. 8), action
//! function `phi` (eq. 11) and its closed-form potential `psi` (eq. 12).

use serde::{Deserialize, Serialize};

/// What `phi` does where the paper leaves it undefined (`d <= 2 r_in`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Barrier {
    /// For `d <= c + margin` use `phi(c + margin)`: the strongest repulsion.
    #[default]
    Clamp,
    /// The paper as written: `phi = 0` outside `(c, R]`.
    Paper,
}

/// The parameters of the control law (already validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlParams {
    /// Body radius `r_in`.
    pub r_in: f64,
    /// Avoidance radius `r_out`.
    pub r_out: f64,
    /// Sensing radius `R`.
    pub r_sense: f64,
    /// Potential coefficient `k`.
    pub k: f64,
    /// Bump parameter `h` in (0,1).
    pub h: f64,
    /// Formation gain `k1`.
    pub k1: f64,
    /// Damping gain `k2`.
    pub k2: f64,
    /// Include the potential term `u_po` (false: the paper's Section 4.2 ablation).
    pub potential: bool,
    pub barrier: Barrier,
    pub contact_margin: f64,
}

impl ControlParams {
    /// `a = r_in + r_out`: the potential's minimum and the formation spacing (eq. 15).
    pub fn a(&self) -> f64 {
        self.r_in + self.r_out
    }

    /// `c = 2 r_in`: the contact distance.
    pub fn c(&self) -> f64 {
        2.0 * self.r_in
    }

    /// The paper's Section 4 values with `h = 0.9`.
    pub fn paper() -> Self {
        Self {
            r_in: 3.0,
            r_out: 5.0,
            r_sense: 10.0,
            k: 0.02,
            h: 0.9,
            k1: 1.0,
            k2: 1.0,
            potential: true,
            barrier: Barrier::Clamp,
            contact_margin: 0.001,
        }
    }
}

/// Bump function (eq. 7).
pub fn bump(z: f64, h: f64) -> f64 {
    if (0.0..h).contains(&z) {
        1.0
    } else if (h..=1.0).contains(&z) {
        0.5 * (1.0 + (std::f64::consts::PI * (z - h) / (1.0 - h)).cos())
    } else {
        0.0
    }
}

/// Adjacency weight `a_ij = zeta(d / R)` (eq. 8).
pub fn adjacency(d: f64, p: &ControlParams) -> f64 {
    bump(d / p.r_sense, p.h)
}

/// The raw action function of eq. 11 on `(c, R]`, zero beyond `R`.
fn phi_raw(s: f64, p: &ControlParams) -> f64 {
    if s > p.r_sense {
        0.0
    } else {
        -p.k * (s - p.a()) * (s - p.r_sense) / (s - p.c())
    }
}

/// Action function `phi` (eq. 11) with the barrier policy applied where `d <= c`.
pub fn phi(s: f64, p: &ControlParams) -> f64 {
    match p.barrier {
        Barrier::Clamp => phi_raw(s.max(p.c() + p.contact_margin), p),
        Barrier::Paper => {
            if s <= p.c() {
                0.0
            } else {
                phi_raw(s, p)
            }
        }
    }
}

/// Closed form of `psi(s) = integral_a^s phi` (eq. 12); `psi(R)` beyond `R`.
/// Under `Paper` it is `+inf` for `s <= c`; under `Clamp` it continues linearly
/// below `c + margin` with slope `phi(c + margin)`, matching the clamped force.
pub fn psi(s: f64, p: &ControlParams) -> f64 {
    let (a, c, r) = (p.a(), p.c(), p.r_sense);
    let closed = |s: f64| {
        -p.k * ((s * s - a * a) / 2.0
            + (c - a - r) * (s - a)
            + (c - a) * (c - r) * ((s - c) / (a - c)).ln())
    };
    if s > r {
        return closed(r);
    }
    match p.barrier {
        Barrier::Paper if s <= c => f64::INFINITY,
        Barrier::Paper => closed(s),
        Barrier::Clamp => {
            let s0 = c + p.contact_margin;
            if s < s0 {
                closed(s0) + phi_raw(s0, p) * (s - s0)
            } else {
                closed(s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn paper_exact() -> ControlParams {
        ControlParams {
            barrier: Barrier::Paper,
            ..ControlParams::paper()
        }
    }

    #[test]
    fn phi_vanishes_at_a_and_r() {
        let p = paper_exact();
        assert_eq!(phi(8.0, &p), 0.0);
        assert_eq!(phi(10.0, &p), 0.0);
        assert_eq!(phi(10.5, &p), 0.0);
        assert_eq!(psi(8.0, &p), 0.0);
    }

    #[test]
    fn phi_repels_inside_a_and_attracts_beyond() {
        let p = paper_exact();
        for s in [6.01, 6.5, 7.0, 7.99] {
            assert!(phi(s, &p) < 0.0, "phi({s}) = {}", phi(s, &p));
        }
        for s in [8.01, 9.0, 9.99] {
            assert!(phi(s, &p) > 0.0, "phi({s}) = {}", phi(s, &p));
        }
        // The potential has its minimum at a and grows towards contact.
        assert!(psi(7.0, &p) > 0.0 && psi(9.0, &p) > 0.0);
        assert!(psi(6.0001, &p) > psi(7.0, &p));
        assert_eq!(psi(6.0, &p), f64::INFINITY);
    }

    #[test]
    fn clamp_uses_strongest_repulsion_inside_the_margin() {
        let p = ControlParams::paper();
        let edge = phi(6.001, &p);
        assert!(edge < -1.0, "{edge}");
        assert_eq!(phi(6.0, &p), edge);
        assert_eq!(phi(3.0, &p), edge);
        assert!(psi(5.0, &p).is_finite() && psi(5.0, &p) > psi(6.001, &p));
    }

    #[test]
    fn bump_is_continuous_at_h_and_one() {
        let h = 0.9;
        let eps = 1e-12;
        assert_eq!(bump(h - eps, h), 1.0);
        assert!((bump(h, h) - 1.0).abs() < 1e-15);
        assert!((bump(h + eps, h) - 1.0).abs() < 1e-9);
        assert!(bump(1.0, h).abs() < 1e-15);
        assert!(bump(1.0 - eps, h).abs() < 1e-9);
        assert_eq!(bump(1.0 + eps, h), 0.0);
        assert!((bump(0.95, h) - 0.5).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn psi_derivative_is_phi(s in 6.05f64..9.99) {
            let p = paper_exact();
            let hstep = 1e-6;
            let numeric = (psi(s + hstep, &p) - psi(s - hstep, &p)) / (2.0 * hstep);
            let exact = phi(s, &p);
            prop_assert!((numeric - exact).abs() < 1e-6 * (1.0 + exact.abs()), "s={} numeric={} phi={}", s, numeric, exact);
        }

        #[test]
        fn bump_stays_in_unit_interval(z in -1.0f64..2.0, h in 0.01f64..0.99) {
            let b = bump(z, h);
            prop_assert!((0.0..=1.0).contains(&b));
        }
    }
}
