//! The run's `summary.json` as the launcher finds it after the run: the world's, or one
//! made from what is on disk when the world wrote none.

use contract::run_folder::{Csv, METRICS, SAFETY, SUMMARY_FILE};
use contract::summary::Summary;
use shared::scenario::Scenario;
use std::path::Path;

/// The complete rows (as many fields as columns) of `csv` in `dir`, split; a torn last
/// line of a killed writer is left out.
fn complete_rows(dir: &Path, csv: Csv) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(csv.path(dir)).unwrap_or_default();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
        .filter(|f| f.len() == csv.width())
        .collect()
}

/// From `safety.csv`: the largest correction and the ticks with an infeasible agent, over
/// the recorded ticks (every tick with `run.record_every = 1`).
fn safety_totals(dir: &Path) -> (f64, u64) {
    let col = |name| SAFETY.column(name).expect("a safety.csv column");
    let (c, k) = (col("max_correction"), col("infeasible_agents"));
    let mut max = 0.0f64;
    let mut infeasible = 0;
    for r in complete_rows(dir, SAFETY) {
        if let Ok(v) = r[c].parse::<f64>() {
            if v.is_finite() {
                max = max.max(v);
            }
        }
        infeasible += u64::from(r[k].parse::<u64>().is_ok_and(|a| a > 0));
    }
    (max, infeasible)
}

/// Read the world's `summary.json`, or make one for a run whose world wrote none.
pub fn read_summary(dir: &Path, scenario: &Scenario, mode: &str) -> Summary {
    if let Some(s) = std::fs::read_to_string(dir.join(SUMMARY_FILE))
        .ok()
        .and_then(|t| serde_json::from_str::<Summary>(&t).ok())
    {
        return s;
    }
    // The world died: say what we know, nothing we don't.
    let mut s = Summary::new(scenario, mode);
    s.ticks_completed = complete_rows(dir, METRICS).len() as u64;
    s.min_distance = f64::NAN;
    if scenario.safety.is_some() {
        let (max, infeasible) = safety_totals(dir);
        s.safety = Some("cbf".into());
        s.max_correction = Some(max);
        s.infeasible_ticks = Some(infeasible);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_the_worlds_summary_the_safety_figures_come_from_safety_csv() {
        let dir = std::env::temp_dir().join(format!("launch-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let s = Scenario::parse(
            shared::scenario::builtin("paper-triangle").unwrap(),
            &["control.safety=\"cbf\"".to_string()],
        )
        .unwrap();
        std::fs::write(
            METRICS.path(&dir),
            format!(
                "{}\n0,0,7,5,1,0,0,1\n1,0.01,7,5,1,0,0,1\n2,0.02,7",
                METRICS.header
            ),
        )
        .unwrap();
        std::fs::write(
            SAFETY.path(&dir),
            format!(
                "{}\n0,0,0.5,0.1,2,0\n1,0.01,1.25,0.2,3,1\n2,0.02,0.75,0.1,1,2\n3,0.03,9",
                SAFETY.header
            ),
        )
        .unwrap();
        let sm = read_summary(&dir, &s, "realtime");
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(sm.ticks_completed, 2, "the torn last row is not counted");
        assert!(sm.min_distance.is_nan());
        assert_eq!(sm.safety.as_deref(), Some("cbf"));
        assert_eq!(sm.max_correction, Some(1.25));
        assert_eq!(sm.infeasible_ticks, Some(2));
        // Without the filter there are no safety fields.
        let plain =
            Scenario::parse(shared::scenario::builtin("paper-triangle").unwrap(), &[]).unwrap();
        let sm = read_summary(&dir, &plain, "realtime");
        assert_eq!((sm.safety, sm.max_correction), (None, None));
        assert_eq!(sm.ticks_completed, 0);
    }
}
