//! `swarm plot`: the PNG figures and `run.mcap` of a run folder, and
//! [`after_run`], which `sim`, `run` and `soak` call when their run is over.

use crate::cli::{FigureArgs, PlotArgs};
use crate::{exit, CmdResult, Failure};
use anyhow::anyhow;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What [`make`] wrote.
pub struct Made {
    pub figures: Vec<PathBuf>,
    pub mcap: Option<PathBuf>,
    /// Things tolerated while reading (torn last lines, missing optional files).
    pub warnings: Vec<String>,
    pub seconds: f64,
}

/// Reads the run folder once and writes its figures and, if `mcap`, `run.mcap`.
///
/// A folder that does not exist, is not a run folder or holds malformed data
/// is bad input (exit 2); failing to draw or write is a failure (exit 1).
pub fn make(dir: &Path, mcap: bool) -> Result<Made, Failure> {
    if !dir.is_dir() {
        return Err(Failure::bad_input(anyhow!(
            "run folder {} does not exist",
            dir.display()
        )));
    }
    let trajectory = dir.join(viz::run::TRAJECTORY_FILE);
    if !trajectory.is_file() {
        return Err(Failure::bad_input(anyhow!(
            "{} is not a run folder: it has no {}",
            dir.display(),
            viz::run::TRAJECTORY_FILE
        )));
    }
    let start = Instant::now();
    let run = viz::read_run(dir).map_err(|e| {
        if e.downcast_ref::<viz::ReadError>().is_some() {
            Failure::bad_input(e)
        } else {
            Failure::from(e)
        }
    })?;
    let figures = viz::plot::plot_run_data(&run, dir)?;
    let mcap = if mcap {
        let path = dir.join(viz::mcap_log::MCAP_FILE);
        viz::mcap_log::write_mcap_data(&run, &path)?;
        Some(path)
    } else {
        None
    };
    Ok(Made {
        figures,
        mcap,
        warnings: run.warnings,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// One line for the summary block: `6 PNG + run.mcap (1.2 s)`.
fn describe(m: &Made) -> String {
    format!(
        "{} PNG{} ({:.2} s)",
        m.figures.len(),
        if m.mcap.is_some() { " + run.mcap" } else { "" },
        m.seconds
    )
}

/// Writes the figures and `run.mcap` of a finished (or interrupted) run and
/// returns the exit code to end with.
///
/// `code` is the run's own exit code. A failure to plot is printed as a
/// warning (the run's data is untouched, `swarm plot OUT` retries); it turns
/// a successful run's 0 into 1, since figures were asked for and are missing,
/// and leaves any other code alone. With `json` the note goes to stderr so
/// that stdout stays one JSON document.
pub fn after_run(out: &Path, figures: FigureArgs, code: u8, json: bool) -> u8 {
    if figures.no_plots {
        return code;
    }
    let say = |line: &str| match json {
        true => eprintln!("{}", line.trim_start()),
        false => println!("{line}"),
    };
    if no_tick_completed(out) {
        // Nothing to draw; plotting would only fail on the empty tables.
        say("  figures        none (no tick completed)");
        return code;
    }
    match make(out, !figures.no_mcap) {
        Ok(m) => {
            for w in &m.warnings {
                eprintln!("swarm: warning: {w}");
            }
            say(&format!("  figures        {}", describe(&m)));
            code
        }
        Err(f) => {
            eprintln!(
                "swarm: warning: the run's data is in {} but its figures failed: {:#}\n\
                 swarm: retry with `swarm plot {}`",
                out.display(),
                f.error,
                out.display()
            );
            if code == exit::OK {
                exit::FAILED
            } else {
                code
            }
        }
    }
}

/// Whether the run folder's `summary.json` says that no tick completed (read as plain
/// JSON: such a summary has no distances, written as `null`).
fn no_tick_completed(out: &Path) -> bool {
    std::fs::read_to_string(out.join(contract::run_folder::SUMMARY_FILE))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|s| s["ticks_completed"].as_u64() == Some(0))
}

/// `swarm plot RUN_DIR [--no-mcap]`.
pub fn plot(a: &PlotArgs) -> CmdResult {
    let m = make(&a.run_dir, !a.no_mcap)?;
    for w in &m.warnings {
        eprintln!("swarm: warning: {w}");
    }
    for p in m.figures.iter().chain(m.mcap.iter()) {
        println!("{}", p.display());
    }
    eprintln!("swarm: {} in {}", describe(&m), a.run_dir.display());
    Ok(exit::OK)
}
