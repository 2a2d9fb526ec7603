//! The parsed contents of a finished run folder.
//!
//! Owns [`RunData`] and [`read_run`]: the one place that knows the run folder's
//! file names, columns and tolerances. `scenario.toml` and `trajectory.csv` are
//! required; `reference.csv`, `metrics.csv` and `events.jsonl` may be missing
//! (a run killed early), in which case their tables are empty and a warning
//! says so. `summary.json` is not read.

mod read;

use read::{
    read_events, read_metrics, read_reference, read_safety, read_scenario, read_trajectory,
};
use std::path::{Path, PathBuf};

use crate::error::ReadError;

// The run folder's names, as the world's writer uses them (`contract::run_folder`).
pub use contract::run_folder::{EVENTS_FILE, SCENARIO_FILE};
/// Trajectory file name inside a run folder.
pub const TRAJECTORY_FILE: &str = contract::run_folder::TRAJECTORY.name;
/// Navigator reference file name inside a run folder.
pub const REFERENCE_FILE: &str = contract::run_folder::REFERENCE.name;
/// Per-tick metrics file name inside a run folder.
pub const METRICS_FILE: &str = contract::run_folder::METRICS.name;
/// The safety filter's per-tick figures (only with `control.safety = "cbf"`).
pub const SAFETY_FILE: &str = contract::run_folder::SAFETY.name;

/// The scenario parameters the figures and the log need.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// 2 or 3.
    pub dimensions: usize,
    /// Body radius `r_in` (m); contact at `d <= 2 r_in`.
    pub body_radius: f64,
    /// Avoidance radius `r_out` (m), if the file has it.
    pub avoidance_radius: Option<f64>,
    /// Sensing radius `R` (m).
    pub sensing_radius: f64,
    /// Formation offsets `p_i*` (z = 0 for 2-D offsets); empty if absent.
    pub offsets: Vec<[f64; 3]>,
    /// Tick length (s), if the file has it.
    pub dt: Option<f64>,
    /// The file's text, kept for the MCAP metadata.
    pub text: String,
}

impl Scenario {
    /// Contact distance `c = 2 r_in`.
    pub fn contact_distance(&self) -> f64 {
        2.0 * self.body_radius
    }

    /// Formation spacing `a = r_in + r_out`, if `r_out` is known.
    pub fn spacing(&self) -> Option<f64> {
        self.avoidance_radius.map(|r| r + self.body_radius)
    }
}

/// Agent states, one row per agent per recorded tick; index `k * agents + i`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Number of agents `n`.
    pub agents: usize,
    /// Recorded tick numbers, strictly ascending.
    pub ticks: Vec<u64>,
    /// Time (s) of each recorded tick.
    pub t: Vec<f64>,
    /// Positions.
    pub x: Vec<[f64; 3]>,
    /// Velocities.
    pub v: Vec<[f64; 3]>,
    /// Control inputs.
    pub u: Vec<[f64; 3]>,
}

impl Trajectory {
    /// Number of recorded ticks.
    pub fn len(&self) -> usize {
        self.ticks.len()
    }

    /// True when no tick was recorded.
    pub fn is_empty(&self) -> bool {
        self.ticks.is_empty()
    }

    /// Position of agent `i` at recorded tick index `k`.
    pub fn pos(&self, k: usize, i: usize) -> [f64; 3] {
        self.x[k * self.agents + i]
    }

    /// Velocity of agent `i` at recorded tick index `k`.
    pub fn vel(&self, k: usize, i: usize) -> [f64; 3] {
        self.v[k * self.agents + i]
    }

    /// Control input of agent `i` at recorded tick index `k`.
    pub fn control(&self, k: usize, i: usize) -> [f64; 3] {
        self.u[k * self.agents + i]
    }
}

/// The navigator's `x_r, v_r, f_r` per recorded tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reference {
    /// Tick numbers, strictly ascending.
    pub ticks: Vec<u64>,
    /// Times (s).
    pub t: Vec<f64>,
    /// `x_r`.
    pub x: Vec<[f64; 3]>,
    /// `v_r`.
    pub v: Vec<[f64; 3]>,
    /// `f_r`.
    pub f: Vec<[f64; 3]>,
}

/// The safety filter's figures per recorded tick, from `safety.csv`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Safety {
    /// Tick numbers, strictly ascending.
    pub ticks: Vec<u64>,
    /// Times (s).
    pub t: Vec<f64>,
    /// Largest and mean `|u - u_nominal|` over the agents (m/s^2).
    pub max_correction: Vec<f64>,
    pub mean_correction: Vec<f64>,
    /// Constraints binding at the agents' commands, summed over the agents.
    pub active_constraints: Vec<u64>,
    /// Agents whose solve was infeasible.
    pub infeasible_agents: Vec<u64>,
}

/// The world's metrics per recorded tick (non-finite values are kept).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Metrics {
    /// Tick numbers, strictly ascending.
    pub ticks: Vec<u64>,
    /// Times (s).
    pub t: Vec<f64>,
    /// Smallest pairwise distance at that tick (m).
    pub min_distance: Vec<f64>,
    /// Rank of the weighted Laplacian.
    pub laplacian_rank: Vec<u32>,
    /// Algebraic connectivity.
    pub lambda2: Vec<f64>,
    /// `max_i |v_i - v_r|` (m/s).
    pub max_velocity_error: Vec<f64>,
    /// `max_i |x_i - p_i* - x_r|` (m).
    pub max_formation_error: Vec<f64>,
    /// `E` of eq. (19).
    pub energy: Vec<f64>,
}

/// One line of `events.jsonl`.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// `"contact"`, `"connectivity_lost"`, `"deadline_miss"`, ...
    pub kind: String,
    /// Tick of the event.
    pub tick: u64,
    /// Time of the event (s).
    pub t: f64,
    /// For a contact: the pair `(i, j)`.
    pub pair: Option<(usize, usize)>,
    /// For a contact: the distance (m).
    pub distance: Option<f64>,
    /// The whole object as written.
    pub json: serde_json::Map<String, serde_json::Value>,
}

/// Everything [`read_run`] parsed from a run folder.
#[derive(Debug, Clone, PartialEq)]
pub struct RunData {
    /// The run folder.
    pub dir: PathBuf,
    /// From `scenario.toml`.
    pub scenario: Scenario,
    /// From `trajectory.csv`.
    pub trajectory: Trajectory,
    /// From `reference.csv` (empty if missing).
    pub reference: Reference,
    /// From `metrics.csv` (empty if missing).
    pub metrics: Metrics,
    /// From `events.jsonl` (empty if missing), ordered by tick.
    pub events: Vec<Event>,
    /// From `safety.csv`; `None` when the run had no safety filter (no file).
    pub safety: Option<Safety>,
    /// Things tolerated while reading: torn last lines, missing optional files.
    pub warnings: Vec<String>,
}

impl RunData {
    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.trajectory.agents
    }

    /// Number of contact events.
    pub fn contacts(&self) -> usize {
        self.events.iter().filter(|e| e.kind == "contact").count()
    }

    /// Checks that the tables' columns have matching lengths, so code indexing
    /// them cannot go out of bounds. [`read_run`] always returns consistent
    /// data; this guards hand-built values passed to the `*_data` functions.
    pub fn check(&self) -> anyhow::Result<()> {
        let tr = &self.trajectory;
        let rows = tr.len() * tr.agents;
        anyhow::ensure!(
            !tr.is_empty() && tr.agents > 0,
            "{}: the run has no recorded tick",
            self.dir.display()
        );
        anyhow::ensure!(
            tr.t.len() == tr.len() && [tr.x.len(), tr.v.len(), tr.u.len()] == [rows; 3],
            "{}: trajectory columns have inconsistent lengths",
            self.dir.display()
        );
        let r = &self.reference;
        anyhow::ensure!(
            [r.t.len(), r.x.len(), r.v.len(), r.f.len()] == [r.ticks.len(); 4],
            "{}: reference columns have inconsistent lengths",
            self.dir.display()
        );
        let m = &self.metrics;
        let lens = [
            m.t.len(),
            m.min_distance.len(),
            m.laplacian_rank.len(),
            m.lambda2.len(),
            m.max_velocity_error.len(),
            m.max_formation_error.len(),
            m.energy.len(),
        ];
        anyhow::ensure!(
            lens == [m.ticks.len(); 7],
            "{}: metrics columns have inconsistent lengths",
            self.dir.display()
        );
        if let Some(s) = &self.safety {
            let lens = [
                s.t.len(),
                s.max_correction.len(),
                s.mean_correction.len(),
                s.active_constraints.len(),
                s.infeasible_agents.len(),
            ];
            anyhow::ensure!(
                lens == [s.ticks.len(); 5],
                "{}: safety columns have inconsistent lengths",
                self.dir.display()
            );
        }
        Ok(())
    }
}

/// Reads and checks a finished run folder.
///
/// Torn last lines (no final newline) are dropped and reported in
/// [`RunData::warnings`]; a malformed line anywhere else is an error naming
/// the file and line.
pub fn read_run(dir: &Path) -> anyhow::Result<RunData> {
    let mut warnings = Vec::new();
    let scenario = read_scenario(&dir.join(SCENARIO_FILE))?;
    let trajectory = read_trajectory(&dir.join(TRAJECTORY_FILE), &mut warnings)?;
    let reference = match optional(&dir.join(REFERENCE_FILE), &mut warnings)? {
        Some((path, bytes)) => read_reference(&path, &bytes, &mut warnings)?,
        None => Reference::default(),
    };
    let metrics = match optional(&dir.join(METRICS_FILE), &mut warnings)? {
        Some((path, bytes)) => read_metrics(&path, &bytes, &mut warnings)?,
        None => Metrics::default(),
    };
    let events = match optional(&dir.join(EVENTS_FILE), &mut warnings)? {
        Some((path, bytes)) => read_events(&path, &bytes, &mut warnings)?,
        None => Vec::new(),
    };
    // Absent without the filter: not worth a warning.
    let safety = match std::fs::read(dir.join(SAFETY_FILE)) {
        Ok(bytes) => Some(read_safety(&dir.join(SAFETY_FILE), &bytes, &mut warnings)?),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
        Err(source) => {
            return Err(ReadError::Io {
                path: dir.join(SAFETY_FILE),
                source,
            }
            .into())
        }
    };
    if !scenario.offsets.is_empty() && scenario.offsets.len() != trajectory.agents {
        warnings.push(format!(
            "{}: {} formation offsets for {} agents; offsets ignored",
            dir.join(SCENARIO_FILE).display(),
            scenario.offsets.len(),
            trajectory.agents
        ));
    }
    Ok(RunData {
        dir: dir.to_path_buf(),
        scenario,
        trajectory,
        reference,
        metrics,
        events,
        safety,
        warnings,
    })
}

fn optional(
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Option<(PathBuf, Vec<u8>)>, ReadError> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(Some((path.to_path_buf(), bytes))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            warnings.push(format!("{}: missing", path.display()));
            Ok(None)
        }
        Err(source) => Err(ReadError::Io {
            path: path.to_path_buf(),
            source,
        }),
    }
}

fn note_torn(path: &Path, torn: Option<usize>, warnings: &mut Vec<String>) {
    if let Some(line) = torn {
        warnings.push(format!(
            "{}:{line}: torn last line (no final newline) dropped",
            path.display()
        ));
    }
}

// ---------------------------------------------------------------- scenario
