//! Figures and a Foxglove log from a finished run folder, and (with the
//! `live` feature) a Foxglove WebSocket server for a run going on.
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
//! an RGB buffer using the embedded DejaVu Sans font; [`scene`] turns one
//! moment of a run into Foxglove's well-known messages; [`run_log`] (also
//! reachable as [`mcap_log`]) writes the log through the Foxglove SDK; `live`
//! (feature `live`) serves the same messages over the Foxglove WebSocket
//! protocol. No module needs a system library, a font installed on the
//! machine or a display.

mod csv;
mod decimate;
pub mod error;
#[cfg(feature = "live")]
pub mod live;
pub mod plot;
pub mod run;
pub mod run_log;
pub mod scene;

/// The run log under the name `swarm plot` uses.
pub use run_log as mcap_log;

pub use error::ReadError;
pub use plot::{plot_run, plot_sweep};
pub use run::{read_run, Event, Metrics, Reference, RunData, Scenario, Trajectory};
pub use run_log::write_mcap;
