//! The checks that turn a `ScenarioFile` into a valid `Scenario`, drawing random
//! placements and velocities, and making the file explicit.

use super::navigator::parse_trajectory;
use super::{FormationSection, InitialSection, Scenario, ScenarioError, ScenarioFile, R};
use crate::formation::{self, Shape};
use crate::potential::ControlParams;
use crate::safety::{CbfParams, SafetyMode};
use crate::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

impl Scenario {
    /// Validate a `ScenarioFile`, drawing random placements and velocities.
    pub fn from_file(mut file: ScenarioFile) -> R<Scenario> {
        let dims = match file.dimensions {
            2 => 2,
            3 => 3,
            d => {
                return Err(ScenarioError::at(
                    "dimensions",
                    format!("must be 2 or 3, not {d}"),
                ))
            }
        };
        if file.name.trim().is_empty() {
            return Err(ScenarioError::at("name", "must not be empty"));
        }
        let a = &file.agent;
        finite("agent.body_radius", a.body_radius)?;
        finite("agent.avoidance_radius", a.avoidance_radius)?;
        finite("agent.sensing_radius", a.sensing_radius)?;
        if a.body_radius <= 0.0 {
            return Err(ScenarioError::at(
                "agent.body_radius",
                format!("must be > 0, not {}", a.body_radius),
            ));
        }
        if a.body_radius >= a.avoidance_radius {
            return Err(ScenarioError::at(
                "agent.body_radius",
                format!(
                    "r_in = {} must be smaller than avoidance_radius r_out = {}",
                    a.body_radius, a.avoidance_radius
                ),
            ));
        }
        if a.body_radius + a.avoidance_radius >= a.sensing_radius {
            return Err(ScenarioError::at(
                "agent.sensing_radius",
                format!(
                    "R = {} must exceed r_in + r_out = {} (the potential's minimum must lie inside the sensing radius)",
                    a.sensing_radius,
                    a.body_radius + a.avoidance_radius
                ),
            ));
        }
        let c = &file.control;
        for (k, v) in [
            ("control.k", c.k),
            ("control.bump_h", c.bump_h),
            ("control.formation_gain", c.formation_gain),
            ("control.damping_gain", c.damping_gain),
            ("control.contact_margin", c.contact_margin),
        ] {
            finite(k, v)?;
        }
        if c.k <= 0.0 {
            return Err(ScenarioError::at(
                "control.k",
                format!("must be > 0, not {}", c.k),
            ));
        }
        if !(c.bump_h > 0.0 && c.bump_h < 1.0) {
            return Err(ScenarioError::at(
                "control.bump_h",
                format!("must lie in (0, 1), not {}", c.bump_h),
            ));
        }
        if c.formation_gain < 0.0 || c.damping_gain < 0.0 {
            return Err(ScenarioError::at(
                "control.formation_gain",
                "gains must be >= 0",
            ));
        }
        if c.contact_margin <= 0.0 || c.contact_margin >= a.avoidance_radius - a.body_radius {
            return Err(ScenarioError::at(
                "control.contact_margin",
                format!(
                    "must lie in (0, r_out - r_in = {}), not {}",
                    a.avoidance_radius - a.body_radius,
                    c.contact_margin
                ),
            ));
        }
        let params = ControlParams {
            r_in: a.body_radius,
            r_out: a.avoidance_radius,
            r_sense: a.sensing_radius,
            k: c.k,
            h: c.bump_h,
            k1: c.formation_gain,
            k2: c.damping_gain,
            potential: c.potential,
            barrier: c.barrier,
            contact_margin: c.contact_margin,
        };
        let safety_distance = c
            .safety_distance
            .unwrap_or(2.0 * a.body_radius + (a.avoidance_radius - a.body_radius) / 8.0);
        let cbf = CbfParams::new(
            c.max_accel,
            safety_distance,
            c.safety_gamma,
            a.sensing_radius,
        );
        validate_cbf(&cbf, &params)?;
        let safety = (c.safety == SafetyMode::Cbf).then_some(cbf);
        file.control.safety_distance = Some(safety_distance);

        let r = &file.run;
        finite("run.dt", r.dt)?;
        finite("run.duration", r.duration)?;
        if r.dt <= 0.0 {
            return Err(ScenarioError::at(
                "run.dt",
                format!("must be > 0, not {}", r.dt),
            ));
        }
        if r.duration < 0.0 {
            return Err(ScenarioError::at(
                "run.duration",
                format!("must be >= 0, not {}", r.duration),
            ));
        }
        let ticks_f = (r.duration / r.dt).round();
        if (ticks_f * r.dt - r.duration).abs() > 1e-9 * r.duration.max(1.0) {
            return Err(ScenarioError::at(
                "run.duration",
                format!("must be a whole number of dt = {} steps", r.dt),
            ));
        }
        if ticks_f > 1e12 {
            return Err(ScenarioError::at("run.duration", "more than 1e12 ticks"));
        }
        if r.record_every < 1 {
            return Err(ScenarioError::at(
                "run.record_every",
                format!("must be >= 1, not {}", r.record_every),
            ));
        }

        let trajectory = parse_trajectory(&file.navigator, dims)?;
        if dims == 2 && !trajectory.is_planar() {
            return Err(ScenarioError::at(
                "navigator",
                "leaves the x-y plane in a 2-D scenario",
            ));
        }

        // Positions: explicit or placed at random.
        let positions = match (&file.initial.positions, file.initial.count) {
            (Some(_), Some(_)) => {
                return Err(ScenarioError::at(
                    "initial.count",
                    "give either `positions` or `count`, not both",
                ))
            }
            (Some(p), None) => vectors("initial.positions", p, dims)?,
            (None, Some(n)) => place_random(&file.initial, n, dims, &params)?,
            (None, None) => {
                return Err(ScenarioError::at(
                    "initial.positions",
                    "missing: give `positions` or `count` with `box_size`",
                ))
            }
        };
        let n = positions.len();
        if n == 0 {
            return Err(ScenarioError::at(
                "initial.positions",
                "needs at least one agent",
            ));
        }
        if n > 100_000 {
            return Err(ScenarioError::at(
                "initial.positions",
                format!("{n} agents: at most 100000"),
            ));
        }
        let contact = 2.0 * params.r_in;
        if let Some((i, j, d)) = closest_pair_below(&positions, contact, params.r_sense) {
            return Err(ScenarioError::at(
                "initial.positions",
                format!(
                    "agents {i} and {j} start {d} apart, within 2 r_in = {contact} of each other"
                ),
            ));
        }

        // Velocities: explicit or drawn.
        let velocities = match (&file.initial.velocities, file.initial.velocity_box) {
            (Some(_), Some(_)) => {
                return Err(ScenarioError::at(
                    "initial.velocity_box",
                    "give either `velocities` or `velocity_box`, not both",
                ))
            }
            (Some(v), None) => vectors("initial.velocities", v, dims)?,
            (None, Some(b)) => {
                finite("initial.velocity_box", b)?;
                if b < 0.0 {
                    return Err(ScenarioError::at("initial.velocity_box", "must be >= 0"));
                }
                let seed = file.initial.seed.unwrap_or(1);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                (0..n)
                    .map(|_| {
                        let mut v = Vec3::zeros();
                        for c in v.iter_mut().take(dims) {
                            *c = if b > 0.0 {
                                rng.random_range(-b..=b)
                            } else {
                                0.0
                            };
                        }
                        v
                    })
                    .collect()
            }
            (None, None) => vec![Vec3::zeros(); n],
        };
        if velocities.len() != n {
            return Err(ScenarioError::at(
                "initial.velocities",
                format!(
                    "{} velocities for {n} agents (from initial.positions)",
                    velocities.len()
                ),
            ));
        }
        if let Some(cbf) = &safety {
            unsavable_pair(&positions, &velocities, cbf, params.r_sense)?;
        }

        // Formation.
        let spacing = file.formation.spacing.unwrap_or(params.a());
        finite("formation.spacing", spacing)?;
        if spacing <= 0.0 {
            return Err(ScenarioError::at("formation.spacing", "must be > 0"));
        }
        let offsets = match (&file.formation.shape, &file.formation.offsets) {
            (Some(_), Some(_)) => {
                return Err(ScenarioError::at(
                    "formation.offsets",
                    "give either `shape` or `offsets`, not both",
                ))
            }
            (Some(shape), None) => formation::offsets(*shape, n, spacing, dims)
                .map_err(|e| ScenarioError::at("formation.shape", e.to_string()))?,
            (None, Some(o)) => {
                let o = vectors("formation.offsets", o, dims)?;
                if o.len() != n {
                    return Err(ScenarioError::at(
                        "formation.offsets",
                        format!("{} offsets for {n} agents", o.len()),
                    ));
                }
                o
            }
            (None, None) => {
                return Err(ScenarioError::at(
                    "formation.shape",
                    format!(
                        "missing: give `shape` (one of {}) or `offsets`",
                        Shape::ALL.join(", ")
                    ),
                ))
            }
        };

        // Make the file explicit so the run can be repeated exactly.
        file.formation = FormationSection {
            shape: None,
            spacing: None,
            offsets: Some(to_rows(&offsets, dims)),
        };
        file.initial = InitialSection {
            positions: Some(to_rows(&positions, dims)),
            velocities: Some(to_rows(&velocities, dims)),
            ..Default::default()
        };
        Ok(Scenario {
            name: file.name.clone(),
            description: file.description.clone(),
            dimensions: dims,
            params,
            safety,
            offsets,
            trajectory,
            positions,
            velocities,
            dt: r.dt,
            duration: r.duration,
            ticks: ticks_f as u64,
            record_every: r.record_every as u64,
            file,
        })
    }
}

pub(super) fn finite(key: &str, v: f64) -> R<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::at(
            key,
            format!("must be a finite number, not {v}"),
        ))
    }
}

pub(super) fn vector(key: &str, v: &[f64], dims: usize) -> R<Vec3> {
    if v.len() != dims {
        return Err(ScenarioError::at(
            key,
            format!(
                "{:?} has {} components; this scenario has dimensions = {dims}",
                v,
                v.len()
            ),
        ));
    }
    let mut out = Vec3::zeros();
    for (o, x) in out.iter_mut().zip(v) {
        finite(key, *x)?;
        *o = *x;
    }
    Ok(out)
}

fn vectors(key: &str, rows: &[Vec<f64>], dims: usize) -> R<Vec<Vec3>> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            vector(key, r, dims).map_err(|e| ScenarioError {
                message: format!("entry {i}: {}", e.message),
                ..e
            })
        })
        .collect()
}

fn to_rows(v: &[Vec3], dims: usize) -> Vec<Vec<f64>> {
    v.iter()
        .map(|p| p.iter().take(dims).copied().collect())
        .collect()
}

fn place_random(init: &InitialSection, n: i64, dims: usize, p: &ControlParams) -> R<Vec<Vec3>> {
    if n < 1 {
        return Err(ScenarioError::at(
            "initial.count",
            format!("must be >= 1, not {n}"),
        ));
    }
    let n = n as usize;
    let side = init
        .box_size
        .ok_or_else(|| ScenarioError::at("initial.box_size", "missing: needed with `count`"))?;
    finite("initial.box_size", side)?;
    if side <= 0.0 {
        return Err(ScenarioError::at("initial.box_size", "must be > 0"));
    }
    let center = match &init.box_center {
        Some(c) => vector("initial.box_center", c, dims)?,
        None => Vec3::zeros(),
    };
    let sep = init.min_separation.unwrap_or(p.a());
    finite("initial.min_separation", sep)?;
    if sep <= 2.0 * p.r_in {
        return Err(ScenarioError::at(
            "initial.min_separation",
            format!("must exceed 2 r_in = {}", 2.0 * p.r_in),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(init.seed.unwrap_or(1) ^ 0x005e_ed0f_b0c5);
    let mut placed: Vec<Vec3> = Vec::with_capacity(n);
    let mut grid = crate::neighbours::Grid::new(sep);
    let budget = 1000 * n + 10_000;
    let mut tries = 0;
    while placed.len() < n {
        tries += 1;
        if tries > budget {
            return Err(ScenarioError::at(
                "initial.box_size",
                format!("could only place {} of {n} agents {sep} apart in a box of side {side}; enlarge the box", placed.len()),
            ));
        }
        let mut q = center;
        for c in q.iter_mut().take(dims) {
            *c += rng.random_range(-side / 2.0..=side / 2.0);
        }
        if grid.any_within(&placed, q, sep) {
            continue;
        }
        grid.insert(placed.len(), q);
        placed.push(q);
    }
    Ok(placed)
}

fn validate_cbf(s: &CbfParams, p: &ControlParams) -> R<()> {
    for (k, v) in [
        ("control.max_accel", s.max_accel),
        ("control.safety_distance", s.distance),
        ("control.safety_gamma", s.gamma),
    ] {
        finite(k, v)?;
        if v <= 0.0 {
            return Err(ScenarioError::at(k, format!("must be > 0, not {v}")));
        }
    }
    if s.distance < p.c() || s.distance >= p.r_sense {
        return Err(ScenarioError::at(
            "control.safety_distance",
            format!(
                "must lie in [2 r_in, R) = [{}, {}), not {}",
                p.c(),
                p.r_sense,
                s.distance
            ),
        ));
    }
    Ok(())
}

/// With the filter on, refuse a start that no admissible command can save: a pair within
/// R with `h_ij < 0` (or already inside `D_s`), the worst one named.
fn unsavable_pair(x: &[Vec3], v: &[Vec3], s: &CbfParams, r_sense: f64) -> R<()> {
    let mut worst: Option<(usize, usize, f64, Option<f64>)> = None;
    crate::neighbours::for_each_pair_within(x, r_sense, |i, j, d| {
        let h = s.barrier(x[i] - x[j], v[i] - v[j]);
        let bad = h.is_none_or(|h| h < 0.0);
        let score = h.unwrap_or(f64::NEG_INFINITY);
        if bad && worst.is_none_or(|w| score < w.3.unwrap_or(f64::NEG_INFINITY)) {
            worst = Some((i, j, d, h));
        }
    });
    match worst {
        None => Ok(()),
        Some((i, j, d, None)) => Err(ScenarioError::at(
            "initial.positions",
            format!(
                "agents {i} and {j} start {d} apart, inside safety_distance D_s = {} (safety = \"cbf\")",
                s.distance
            ),
        )),
        Some((i, j, d, Some(h))) => Err(ScenarioError::at(
            "initial.velocities",
            format!(
                "agents {i} and {j} start {d} apart closing at {:.3} m/s: h_ij = {h:.3} < 0, no command within max_accel = {} can keep them D_s = {} apart (safety = \"cbf\")",
                -(x[i] - x[j]).dot(&(v[i] - v[j])) / d,
                s.max_accel,
                s.distance
            ),
        )),
    }
}

fn closest_pair_below(pos: &[Vec3], limit: f64, cell: f64) -> Option<(usize, usize, f64)> {
    let mut worst: Option<(usize, usize, f64)> = None;
    crate::neighbours::for_each_pair_within(pos, cell.max(limit), |i, j, d| {
        if d <= limit && worst.is_none_or(|w| d < w.2) {
            worst = Some((i, j, d));
        }
    });
    worst
}
