//! Scenario files: the serde `ScenarioFile` as written in TOML, and the validated
//! `Scenario` it becomes, so that invalid states cannot travel further.

use crate::formation::{self, Shape};
use crate::potential::{Barrier, ControlParams};
use crate::safety::{CbfParams, SafetyMode};
use crate::trajectory::Trajectory;
use crate::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A scenario file as written (TOML). Every section but `[formation]` and
/// `[initial]` has the paper's values as defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    #[serde(default = "d_dims")]
    pub dimensions: i64,
    #[serde(default)]
    pub agent: AgentSection,
    #[serde(default)]
    pub control: ControlSection,
    pub formation: FormationSection,
    #[serde(default)]
    pub navigator: NavigatorSection,
    pub initial: InitialSection,
    #[serde(default)]
    pub run: RunSection,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSection {
    #[serde(default = "d_r_in")]
    pub body_radius: f64,
    #[serde(default = "d_r_out")]
    pub avoidance_radius: f64,
    #[serde(default = "d_r_sense")]
    pub sensing_radius: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlSection {
    #[serde(default = "d_k")]
    pub k: f64,
    #[serde(default = "d_h")]
    pub bump_h: f64,
    #[serde(default = "d_one")]
    pub formation_gain: f64,
    #[serde(default = "d_one")]
    pub damping_gain: f64,
    #[serde(default = "d_true")]
    pub potential: bool,
    #[serde(default)]
    pub barrier: Barrier,
    #[serde(default = "d_margin")]
    pub contact_margin: f64,
    /// `"none"` (the paper as written) or `"cbf"` (the safety filter).
    #[serde(default)]
    pub safety: SafetyMode,
    /// `a_max` (m/s^2): the filter's bound on every command.
    #[serde(default = "d_max_accel")]
    pub max_accel: f64,
    /// `D_s` (m); default `2 r_in + (r_out - r_in)/8`, written out once resolved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety_distance: Option<f64>,
    /// `gamma` of the barrier condition `dh/dt >= -gamma h^3` (s/m^2).
    #[serde(default = "d_gamma")]
    pub safety_gamma: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<Shape>,
    /// Unit distance of the shape; default `r_in + r_out` (eq. 15).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spacing: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offsets: Option<Vec<Vec<f64>>>,
}

/// The navigator's trajectory kind and its parameters (only the ones it uses).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavigatorSection {
    #[serde(default = "d_traj")]
    pub trajectory: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub climb_rate: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<Vec<f64>>,
}

/// Initial state: explicit positions, or `count` agents placed at random in a box;
/// explicit velocities, or uniform in `[-velocity_box, velocity_box]^m` from `seed`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub positions: Option<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<i64>,
    /// Side of the (square or cubic) placement box, centred on `box_center`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_size: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub box_center: Option<Vec<f64>>,
    /// Smallest distance between two placed agents; default `r_in + r_out`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_separation: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocities: Option<Vec<Vec<f64>>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_box: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    #[serde(default = "d_dt")]
    pub dt: f64,
    #[serde(default = "d_duration")]
    pub duration: f64,
    /// Record every K-th tick in the output files (the first and last always).
    #[serde(default = "d_one_i")]
    pub record_every: i64,
}

fn d_dims() -> i64 {
    2
}
fn d_r_in() -> f64 {
    3.0
}
fn d_r_out() -> f64 {
    5.0
}
fn d_r_sense() -> f64 {
    10.0
}
fn d_k() -> f64 {
    0.02
}
fn d_h() -> f64 {
    0.9
}
fn d_one() -> f64 {
    1.0
}
fn d_one_i() -> i64 {
    1
}
fn d_true() -> bool {
    true
}
fn d_margin() -> f64 {
    0.001
}
fn d_max_accel() -> f64 {
    20.0
}
fn d_gamma() -> f64 {
    0.003
}
fn d_traj() -> String {
    "paper-sine".into()
}
fn d_dt() -> f64 {
    0.01
}
fn d_duration() -> f64 {
    100.0
}

impl Default for AgentSection {
    fn default() -> Self {
        Self {
            body_radius: d_r_in(),
            avoidance_radius: d_r_out(),
            sensing_radius: d_r_sense(),
        }
    }
}
impl Default for ControlSection {
    fn default() -> Self {
        Self {
            k: d_k(),
            bump_h: d_h(),
            formation_gain: 1.0,
            damping_gain: 1.0,
            potential: true,
            barrier: Barrier::Clamp,
            contact_margin: d_margin(),
            safety: SafetyMode::None,
            max_accel: d_max_accel(),
            safety_distance: None,
            safety_gamma: d_gamma(),
        }
    }
}
impl Default for NavigatorSection {
    fn default() -> Self {
        Self {
            trajectory: d_traj(),
            start: None,
            velocity: None,
            center: None,
            radius: None,
            period: None,
            climb_rate: None,
            size: None,
            position: None,
        }
    }
}
impl Default for RunSection {
    fn default() -> Self {
        Self {
            dt: d_dt(),
            duration: d_duration(),
            record_every: 1,
        }
    }
}

/// A validated scenario: every invariant of docs/model.md (Parameters) holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: Option<String>,
    pub dimensions: usize,
    pub params: ControlParams,
    /// The safety filter, when `control.safety = "cbf"`.
    pub safety: Option<CbfParams>,
    pub offsets: Vec<Vec3>,
    pub trajectory: Trajectory,
    pub positions: Vec<Vec3>,
    pub velocities: Vec<Vec3>,
    pub dt: f64,
    pub duration: f64,
    /// `duration / dt`: ticks 0..=ticks are recorded, `ticks` steps are taken.
    pub ticks: u64,
    pub record_every: u64,
    /// The file it came from, with drawn values made explicit.
    file: ScenarioFile,
}

/// A scenario that cannot be used, with the key (and line, where known) to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default(), key.as_ref().map(|k| format!("`{k}`: ")).unwrap_or_default())]
pub struct ScenarioError {
    pub key: Option<String>,
    pub line: Option<usize>,
    pub message: String,
}

impl ScenarioError {
    fn at(key: &str, message: impl Into<String>) -> Self {
        Self {
            key: Some(key.to_string()),
            line: None,
            message: message.into(),
        }
    }
}

type R<T> = Result<T, ScenarioError>;

impl Scenario {
    /// Parse and validate TOML text, with `overrides` (`key=value`, TOML values,
    /// bare words taken as strings) applied first.
    pub fn parse(src: &str, overrides: &[String]) -> R<Scenario> {
        let mut table: toml::Table = toml::from_str(src).map_err(|e| toml_error(&e, src))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let text = if overrides.is_empty() {
            src.to_string()
        } else {
            table.to_string()
        };
        let file: ScenarioFile = toml::from_str(&text).map_err(|e| toml_error(&e, &text))?;
        Scenario::from_file(file).map_err(|mut e| {
            if let Some(k) = &e.key {
                e.line = locate(&text, k);
            }
            e
        })
    }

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

    pub fn n(&self) -> usize {
        self.positions.len()
    }

    /// The scenario as TOML with every drawn value written out: parsing it gives
    /// back this scenario exactly.
    pub fn resolved_toml(&self) -> String {
        toml::to_string(&self.file).expect("a ScenarioFile always serialises")
    }

    /// The time of tick `k`: the same expression in every process.
    pub fn time(&self, tick: u64) -> f64 {
        tick as f64 * self.dt
    }

    /// A copy with another duration (validated like the file's).
    pub fn with_duration(&self, duration: f64) -> R<Scenario> {
        let mut file = self.file.clone();
        file.run.duration = duration;
        Scenario::from_file(file)
    }
}

fn finite(key: &str, v: f64) -> R<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::at(
            key,
            format!("must be a finite number, not {v}"),
        ))
    }
}

fn vector(key: &str, v: &[f64], dims: usize) -> R<Vec3> {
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

fn parse_trajectory(n: &NavigatorSection, dims: usize) -> R<Trajectory> {
    let vec_or = |key: &str, v: &Option<Vec<f64>>, default: Vec3| -> R<Vec3> {
        match v {
            Some(v) => vector(&format!("navigator.{key}"), v, dims),
            None => Ok(default),
        }
    };
    let num = |key: &str, v: Option<f64>| -> R<f64> {
        let v = v.ok_or_else(|| {
            ScenarioError::at(
                &format!("navigator.{key}"),
                format!("missing for trajectory `{}`", n.trajectory),
            )
        })?;
        finite(&format!("navigator.{key}"), v)?;
        Ok(v)
    };
    let unused = |allowed: &[&str]| -> R<()> {
        let given = [
            ("start", n.start.is_some()),
            ("velocity", n.velocity.is_some()),
            ("center", n.center.is_some()),
            ("radius", n.radius.is_some()),
            ("period", n.period.is_some()),
            ("climb_rate", n.climb_rate.is_some()),
            ("size", n.size.is_some()),
            ("position", n.position.is_some()),
        ];
        for (k, g) in given {
            if g && !allowed.contains(&k) {
                return Err(ScenarioError::at(
                    &format!("navigator.{k}"),
                    format!(
                        "not a parameter of trajectory `{}` (it takes: {})",
                        n.trajectory,
                        if allowed.is_empty() {
                            "none".to_string()
                        } else {
                            allowed.join(", ")
                        }
                    ),
                ));
            }
        }
        Ok(())
    };
    let positive = |key: &str, v: f64| -> R<f64> {
        if v > 0.0 {
            Ok(v)
        } else {
            Err(ScenarioError::at(
                &format!("navigator.{key}"),
                format!("must be > 0, not {v}"),
            ))
        }
    };
    Ok(match n.trajectory.as_str() {
        "paper-sine" => {
            unused(&[])?;
            Trajectory::PaperSine
        }
        "line" => {
            unused(&["start", "velocity"])?;
            Trajectory::Line {
                start: vec_or("start", &n.start, Vec3::zeros())?,
                velocity: vec_or("velocity", &n.velocity, Vec3::new(1.0, 0.0, 0.0))?,
            }
        }
        "circle" => {
            unused(&["center", "radius", "period", "climb_rate"])?;
            Trajectory::Circle {
                center: vec_or("center", &n.center, Vec3::zeros())?,
                radius: positive("radius", num("radius", n.radius)?)?,
                period: positive("period", num("period", n.period)?)?,
                climb_rate: match n.climb_rate {
                    Some(c) => num("climb_rate", Some(c))?,
                    None => 0.0,
                },
            }
        }
        "figure-eight" => {
            unused(&["center", "size", "period"])?;
            Trajectory::FigureEight {
                center: vec_or("center", &n.center, Vec3::zeros())?,
                size: positive("size", num("size", n.size)?)?,
                period: positive("period", num("period", n.period)?)?,
            }
        }
        "hover" => {
            unused(&["position"])?;
            Trajectory::Hover { position: vec_or("position", &n.position, Vec3::zeros())? }
        }
        other => {
            return Err(ScenarioError::at(
                "navigator.trajectory",
                format!("unknown trajectory `{other}` (one of paper-sine, line, circle, figure-eight, hover)"),
            ))
        }
    })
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

fn toml_error(e: &toml::de::Error, src: &str) -> ScenarioError {
    let start = e.span().map(|s| s.start.min(src.len()));
    ScenarioError {
        key: start.and_then(|at| key_at(src, at)),
        line: start.map(|at| src[..at].matches('\n').count() + 1),
        message: e.message().trim().to_string(),
    }
}

/// The dotted key (`table.key`) of the `key = value` line holding byte `at`, if it is one.
fn key_at(src: &str, at: usize) -> Option<String> {
    let line_start = src[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = src[line_start..].lines().next().unwrap_or("");
    let (key, _) = line.split_once('=')?;
    let key = key.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') {
        return None;
    }
    let table = src[..line_start].lines().rev().find_map(|l| {
        let l = l.trim();
        (l.starts_with('[') && !l.starts_with("[["))
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    });
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// Apply `a.b=value` to the table; the value is TOML, or a bare string.
fn apply_override(table: &mut toml::Table, o: &str) -> R<()> {
    let (key, value) = o.split_once('=').ok_or_else(|| ScenarioError {
        key: None,
        line: None,
        message: format!("--set `{o}`: expected key=value"),
    })?;
    let (key, value) = (key.trim(), value.trim());
    let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ScenarioError {
            key: None,
            line: None,
            message: format!("--set `{o}`: bad key `{key}`"),
        });
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| ScenarioError::at(key, format!("--set: `{p}` is not a table")))?;
    }
    let last = parts[parts.len() - 1];
    // Setting one of two mutually exclusive keys replaces the other.
    for (a, b) in [
        ("positions", "count"),
        ("velocities", "velocity_box"),
        ("shape", "offsets"),
    ] {
        if last == a {
            t.remove(b);
        } else if last == b {
            t.remove(a);
        }
    }
    t.insert(last.to_string(), parsed);
    Ok(())
}

/// The 1-based line where `path` (`table.key` or `key`) is set in `src`, if found.
fn locate(src: &str, path: &str) -> Option<usize> {
    let (table, key) = match path.rsplit_once('.') {
        Some((t, k)) => (t, k),
        None => ("", path),
    };
    let mut current = String::new();
    let mut table_line = None;
    for (i, line) in src.lines().enumerate() {
        let l = line.trim();
        if let Some(h) = l.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
            current = h.trim().to_string();
            if current == path {
                table_line = Some(i + 1);
            }
            continue;
        }
        if current == table {
            if let Some(rest) = l.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return Some(i + 1);
                }
            }
        }
    }
    table_line
}

/// Built-in scenarios, embedded in the binary: (name, TOML text).
pub const BUILTINS: &[(&str, &str)] = &[
    (
        "paper-triangle",
        include_str!("../scenarios/paper-triangle.toml"),
    ),
    (
        "paper-hexagon",
        include_str!("../scenarios/paper-hexagon.toml"),
    ),
    (
        "paper-hexagon-no-potential",
        include_str!("../scenarios/paper-hexagon-no-potential.toml"),
    ),
    (
        "octahedron-helix",
        include_str!("../scenarios/octahedron-helix.toml"),
    ),
    (
        "cube-figure-eight",
        include_str!("../scenarios/cube-figure-eight.toml"),
    ),
    (
        "paper-hexagon-safe",
        include_str!("../scenarios/paper-hexagon-safe.toml"),
    ),
    ("lattice-50", include_str!("../scenarios/lattice-50.toml")),
    (
        "lattice-1000-safe",
        include_str!("../scenarios/lattice-1000-safe.toml"),
    ),
    ("soak-circle", include_str!("../scenarios/soak-circle.toml")),
];

/// The TOML text of a built-in scenario.
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTINS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_is_valid_and_its_resolution_round_trips() {
        for (name, text) in BUILTINS {
            let s = Scenario::parse(text, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(&s.name, name);
            let again = Scenario::parse(&s.resolved_toml(), &[]).unwrap();
            assert_eq!(again, s, "{name}");
        }
    }

    #[test]
    fn errors_name_the_key_and_line() {
        let src = builtin("paper-triangle")
            .unwrap()
            .replace("body_radius = 3.0", "body_radius = 5.5");
        let e = Scenario::parse(&src, &[]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("agent.body_radius"));
        let line = src.lines().position(|l| l.contains("body_radius")).unwrap() + 1;
        assert_eq!(e.line, Some(line));
        assert!(e.to_string().contains("must be smaller than"), "{e}");
    }

    #[test]
    fn overrides_apply_and_validate() {
        let src = builtin("paper-triangle").unwrap();
        let s = Scenario::parse(
            src,
            &["run.duration=2".into(), "control.barrier=paper".into()],
        )
        .unwrap();
        assert_eq!(s.ticks, 200);
        assert_eq!(s.params.barrier, Barrier::Paper);
        let e = Scenario::parse(src, &["run.dt=-1".into()]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("run.dt"));
    }

    #[test]
    fn safety_keys_default_to_the_paper_and_resolve_explicitly() {
        let src = builtin("paper-hexagon").unwrap();
        let s = Scenario::parse(src, &[]).unwrap();
        assert_eq!(s.safety, None);
        let cbf = Scenario::parse(src, &["control.safety=cbf".into()]).unwrap();
        let want = CbfParams::new(20.0, 6.25, 0.003, 10.0);
        assert_eq!(cbf.safety, Some(want));
        let text = cbf.resolved_toml();
        assert!(text.contains("safety = \"cbf\""), "{text}");
        assert!(text.contains("safety_distance = 6.25"), "{text}");
        assert_eq!(Scenario::parse(&text, &[]).unwrap(), cbf);
        // Explicit values survive the round trip as well.
        let custom = Scenario::parse(
            src,
            &[
                "control.safety=cbf".into(),
                "control.max_accel=12.5".into(),
                "control.safety_distance=6.1".into(),
                "control.safety_gamma=0.02".into(),
            ],
        )
        .unwrap();
        assert_eq!(custom.safety, Some(CbfParams::new(12.5, 6.1, 0.02, 10.0)));
        assert_eq!(
            Scenario::parse(&custom.resolved_toml(), &[]).unwrap(),
            custom
        );
    }

    #[test]
    fn bad_safety_keys_name_the_key_and_line() {
        let base = builtin("paper-triangle").unwrap();
        for (line, key, message) in [
            ("max_accel = -1.0", "control.max_accel", "must be > 0"),
            ("max_accel = nan", "control.max_accel", "finite"),
            ("safety_gamma = 0.0", "control.safety_gamma", "must be > 0"),
            (
                "safety_distance = 5.5",
                "control.safety_distance",
                "[2 r_in, R)",
            ),
            (
                "safety_distance = 10.0",
                "control.safety_distance",
                "[2 r_in, R)",
            ),
        ] {
            let src = base.replace(
                "contact_margin = 0.001",
                &format!("contact_margin = 0.001\n{line}"),
            );
            let e = Scenario::parse(&src, &[]).unwrap_err();
            assert_eq!(e.key.as_deref(), Some(key), "{line}: {e}");
            let want_line = src.lines().position(|l| l == line).unwrap() + 1;
            assert_eq!(e.line, Some(want_line), "{line}: {e}");
            assert!(e.to_string().contains(message), "{line}: {e}");
        }
        let src = base.replace(
            "contact_margin = 0.001",
            "contact_margin = 0.001\nsafety = \"maybe\"",
        );
        let e = Scenario::parse(&src, &[]).unwrap_err();
        assert!(e.to_string().contains("cbf"), "{e}");
    }

    #[test]
    fn the_filter_refuses_a_start_no_command_can_save() {
        let src = builtin("paper-hexagon").unwrap();
        // Agents 4 and 5 start 6.708 m apart; close them at 6 m/s each along their line.
        let dp = Vec3::new(10.0 - 7.0, 20.0 - 26.0, 0.0).normalize();
        let (v4, v5) = (-dp * 6.0, dp * 6.0);
        let vel = format!(
            "initial.velocities=[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [{}, {}], [{}, {}]]",
            v4.x, v4.y, v5.x, v5.y
        );
        // Without the filter the paper's scenario accepts it.
        assert!(Scenario::parse(src, std::slice::from_ref(&vel)).is_ok());
        let e = Scenario::parse(src, &[vel, "control.safety=cbf".into()]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("initial.velocities"), "{e}");
        assert!(e.to_string().contains("agents 4 and 5"), "{e}");
        assert!(e.to_string().contains("h_ij"), "{e}");
        // Inside D_s already.
        let e = Scenario::parse(
            src,
            &[
                "control.safety=cbf".into(),
                "control.safety_distance=6.8".into(),
            ],
        )
        .unwrap_err();
        assert_eq!(e.key.as_deref(), Some("initial.positions"), "{e}");
        assert!(e.to_string().contains("agents 4 and 5 start"), "{e}");
        // Every draw of the paper's scenarios is admissible with the defaults.
        for seed in 1..=200 {
            for name in ["paper-triangle", "paper-hexagon"] {
                let o = [
                    "control.safety=cbf".to_string(),
                    format!("initial.seed={seed}"),
                ];
                Scenario::parse(builtin(name).unwrap(), &o)
                    .unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
            }
        }
    }

    #[test]
    fn random_placement_keeps_its_separation() {
        let s = Scenario::parse(builtin("lattice-50").unwrap(), &[]).unwrap();
        assert_eq!(s.n(), 50);
        let mut min = f64::INFINITY;
        for i in 0..s.n() {
            for j in i + 1..s.n() {
                min = min.min((s.positions[i] - s.positions[j]).norm());
            }
        }
        assert!(min >= 8.0, "{min}");
    }
}
