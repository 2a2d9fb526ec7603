//! Navigator trajectories with analytic `x_r, v_r, f_r` (eq. 2).

use crate::control::RefState;
use crate::Vec3;
use std::f64::consts::PI;

/// A reference trajectory of the virtual navigator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Trajectory {
    /// Section 4: `x_r = [t, -64 sin(t/8)/3]`.
    PaperSine,
    /// `x_r = start + velocity t`.
    Line { start: Vec3, velocity: Vec3 },
    /// `x_r = center + radius (cos wt, sin wt, 0) + (0, 0, climb_rate t)`, `w = 2 pi / period`.
    Circle {
        center: Vec3,
        radius: f64,
        period: f64,
        climb_rate: f64,
    },
    /// Lemniscate of Gerono: `center + size (sin wt, sin wt cos wt, 0)`.
    FigureEight {
        center: Vec3,
        size: f64,
        period: f64,
    },
    /// Stays at `position`.
    Hover { position: Vec3 },
}

impl Trajectory {
    /// The navigator's state at time `t`.
    pub fn eval(&self, t: f64) -> RefState {
        match *self {
            Trajectory::PaperSine => RefState {
                x: Vec3::new(t, -64.0 * (t / 8.0).sin() / 3.0, 0.0),
                v: Vec3::new(1.0, -(8.0 / 3.0) * (t / 8.0).cos(), 0.0),
                f: Vec3::new(0.0, (t / 8.0).sin() / 3.0, 0.0),
            },
            Trajectory::Line { start, velocity } => RefState {
                x: start + velocity * t,
                v: velocity,
                f: Vec3::zeros(),
            },
            Trajectory::Circle {
                center,
                radius,
                period,
                climb_rate,
            } => {
                let w = 2.0 * PI / period;
                let (s, c) = (w * t).sin_cos();
                RefState {
                    x: center + Vec3::new(radius * c, radius * s, climb_rate * t),
                    v: Vec3::new(-radius * w * s, radius * w * c, climb_rate),
                    f: Vec3::new(-radius * w * w * c, -radius * w * w * s, 0.0),
                }
            }
            Trajectory::FigureEight {
                center,
                size,
                period,
            } => {
                let w = 2.0 * PI / period;
                let (s, c) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * w * t).sin_cos();
                RefState {
                    x: center + Vec3::new(size * s, size * s2 / 2.0, 0.0),
                    v: Vec3::new(size * w * c, size * w * c2, 0.0),
                    f: Vec3::new(-size * w * w * s, -2.0 * size * w * w * s2, 0.0),
                }
            }
            Trajectory::Hover { position } => RefState {
                x: position,
                v: Vec3::zeros(),
                f: Vec3::zeros(),
            },
        }
    }

    /// Does the trajectory leave the x-y plane?
    pub fn is_planar(&self) -> bool {
        match *self {
            Trajectory::PaperSine | Trajectory::FigureEight { .. } => true,
            Trajectory::Line { start, velocity } => start.z == 0.0 && velocity.z == 0.0,
            Trajectory::Circle {
                center, climb_rate, ..
            } => center.z == 0.0 && climb_rate == 0.0,
            Trajectory::Hover { position } => position.z == 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(tr: Trajectory) {
        let h = 1e-5;
        for t in [0.0, 0.7, 3.1, 17.0, 55.5] {
            let (m, p, s) = (tr.eval(t - h), tr.eval(t + h), tr.eval(t));
            let v_num = (p.x - m.x) / (2.0 * h);
            let f_num = (p.v - m.v) / (2.0 * h);
            assert!(
                (v_num - s.v).norm() < 1e-6,
                "{tr:?} v at {t}: {v_num:?} vs {:?}",
                s.v
            );
            assert!(
                (f_num - s.f).norm() < 1e-6,
                "{tr:?} f at {t}: {f_num:?} vs {:?}",
                s.f
            );
        }
    }

    #[test]
    fn velocity_and_feedforward_are_the_derivatives() {
        check_derivatives(Trajectory::PaperSine);
        check_derivatives(Trajectory::Line {
            start: Vec3::new(1.0, 2.0, 3.0),
            velocity: Vec3::new(0.5, -1.0, 0.2),
        });
        check_derivatives(Trajectory::Circle {
            center: Vec3::new(1.0, 0.0, 0.0),
            radius: 30.0,
            period: 60.0,
            climb_rate: 0.1,
        });
        check_derivatives(Trajectory::FigureEight {
            center: Vec3::zeros(),
            size: 40.0,
            period: 80.0,
        });
        check_derivatives(Trajectory::Hover {
            position: Vec3::new(1.0, 1.0, 1.0),
        });
    }

    #[test]
    fn paper_sine_starts_where_the_spec_says() {
        let r = Trajectory::PaperSine.eval(0.0);
        assert_eq!(r.x, Vec3::zeros());
        assert_eq!(r.v, Vec3::new(1.0, -8.0 / 3.0, 0.0));
        let c = Trajectory::Circle {
            center: Vec3::zeros(),
            radius: 2.0,
            period: 10.0,
            climb_rate: 0.0,
        }
        .eval(0.0);
        assert_eq!(c.x, Vec3::new(2.0, 0.0, 0.0));
    }
}
