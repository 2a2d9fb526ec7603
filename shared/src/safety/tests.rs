//! Tests of the safety filter and its solver.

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
    let feasible =
        |u: &Vec3| u.norm() <= a * (1.0 + 1e-12) && hs.iter().all(|h| h.violation(*u) <= 1e-9 * a);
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
    // Without a filter configured, safe_control passes the nominal command through.
    let v = Vec3::new(0.5, 0.0, 0.0);
    assert_eq!(
        safe_control(u_nom, 0, v, &nbrs, None),
        Filtered::unfiltered(u_nom)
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
