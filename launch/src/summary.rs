//! The run's `summary.json` as the launcher finds it after the run: the world's, or one
//! made from what is on disk when the world wrote none.

use contract::run_folder::{METRICS, SUMMARY_FILE};
use contract::summary::Summary;
use shared::scenario::Scenario;
use std::path::Path;

/// Read the world's `summary.json`, or make one for a run whose world wrote none.
pub fn read_summary(dir: &Path, scenario: &Scenario, mode: &str) -> Summary {
    if let Some(s) = std::fs::read_to_string(dir.join(SUMMARY_FILE))
        .ok()
        .and_then(|t| serde_json::from_str::<Summary>(&t).ok())
    {
        return s;
    }
    // The world died: say what we know, nothing we don't.
    let ticks = std::fs::read_to_string(METRICS.path(dir))
        .map(|t| {
            t.lines()
                .skip(1)
                .filter(|l| l.split(',').count() == METRICS.width())
                .count() as u64
        })
        .unwrap_or(0);
    let mut s = Summary::new(scenario, mode);
    s.ticks_completed = ticks;
    s.min_distance = f64::NAN;
    s
}
