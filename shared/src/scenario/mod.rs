//! Scenario files: the serde `ScenarioFile` as written in TOML, and the validated
//! `Scenario` it becomes, so that invalid states cannot travel further.
//!
//! `file` holds the serde structs, `text` the TOML text in and out (overrides, error
//! lines, the resolved file), `validate` the checks that turn a file into a `Scenario`,
//! `navigator` the trajectory section, `builtins` the scenarios embedded in the binary,
//! `grow` swarms of any size for measurement.

mod builtins;
mod file;
pub mod grow;
mod navigator;
mod text;
mod validate;

pub use builtins::{builtin, BUILTINS};
pub use file::{
    AgentSection, ControlSection, FormationSection, InitialSection, NavigatorSection, RunSection,
    ScenarioFile,
};

use crate::potential::ControlParams;
use crate::safety::CbfParams;
use crate::trajectory::Trajectory;
use crate::Vec3;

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
    pub fn n(&self) -> usize {
        self.positions.len()
    }

    /// The time of tick `k`: the same expression in every process.
    pub fn time(&self, tick: u64) -> f64 {
        tick as f64 * self.dt
    }
}

#[cfg(test)]
mod tests;
