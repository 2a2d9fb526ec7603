//! The scenario file as written in TOML: its serde sections and their defaults.

use crate::formation::Shape;
use crate::potential::Barrier;
use crate::safety::SafetyMode;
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
