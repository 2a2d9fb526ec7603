//! Figures and a Foxglove log from a finished run folder.
//!
//! A run folder (written by the in-process simulator or by the multi-process
//! world) holds `scenario.toml`, `trajectory.csv`, `reference.csv`,
//! `metrics.csv`, `events.jsonl` and `summary.json`. This crate reads it
//! ([`read_run`]), draws the paper's Section 4 figures as PNG ([`plot_run`]),
//! writes `run.mcap` for Foxglove ([`write_mcap`]) and draws the result of a
//! sweep over random seeds ([`plot_sweep`]).
//!
//! Modules: [`run`] parses and checks the folder (with [`error::ReadError`]
//! naming file and line); `csv` holds the line rules (torn last line
//! tolerated); `decimate` thins long series; [`plot`] draws with plotters into
//! an RGB buffer using the embedded DejaVu Sans font; [`foxglove`] holds the
//! JSON Schemas; [`mcap_log`] writes the log. No module needs a system library,
//! a font installed on the machine or a display.

mod csv;
mod decimate;
pub mod error;
pub mod foxglove;
pub mod mcap_log;
pub mod plot;
pub mod run;

pub use error::ReadError;
pub use mcap_log::write_mcap;
pub use plot::{plot_run, plot_sweep};
pub use run::{read_run, Event, Metrics, Reference, RunData, Scenario, Trajectory};
