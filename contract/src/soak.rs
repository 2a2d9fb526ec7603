//! The soak's files: `chaos-plan.json` (the faults it is going to inject, written before
//! the run) and `soak.json` (the verdict: every invariant checked, with its figures).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The plan, written in the run folder before tick 0.
pub const CHAOS_PLAN_FILE: &str = "chaos-plan.json";
/// The verdict, written in the run folder at the end.
pub const SOAK_FILE: &str = "soak.json";

/// One planned fault of `chaos-plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannedFault {
    /// Agent id for agent faults.
    pub agent: Option<u32>,
    /// The far host of a `kill-link` (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<u32>,
    /// Seconds after tick 0.
    pub at_s: f64,
    /// The fault kind, e.g. `kill-agent`.
    pub fault: String,
    /// How long a stall, a slow phase or a link's absence lasts (seconds); 0 otherwise.
    pub hold_s: f64,
}

/// `chaos-plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChaosPlan {
    /// The `--chaos` spec as given.
    pub chaos: String,
    pub duration_s: f64,
    pub faults: Vec<PlannedFault>,
    pub seed: u64,
}

/// Resident memory of each role (kB); `agent` is the largest agent.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Rss {
    pub world: u64,
    pub navigator: u64,
    pub agent: u64,
    pub launcher: u64,
}

impl std::fmt::Display for Rss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "world {} navigator {} agent {} launcher {}",
            self.world, self.navigator, self.agent, self.launcher
        )
    }
}

/// One named invariant and whether it held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    pub name: String,
    pub ok: bool,
    pub detail: String,
}

/// `soak.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SoakReport {
    pub ok: bool,
    pub scenario: String,
    pub seed: u64,
    pub chaos: String,
    pub duration_s: f64,
    pub rate_hz: f64,
    pub agents: usize,
    pub wall_s: f64,
    pub run_id: String,
    /// Ticks the world had to run: duration * rate + 1 (tick 0 included), or up to the
    /// world's kill.
    pub ticks_expected: u64,
    pub record_every: u64,
    /// Recorded ticks the log must hold (every `record_every`-th of `ticks_expected`).
    pub records_expected: u64,
    /// Distinct recorded ticks in metrics.csv.
    pub ticks_recorded: u64,
    pub ticks_duplicated: u64,
    pub ticks_missing: u64,
    pub faults_planned: BTreeMap<String, u64>,
    pub faults_injected: BTreeMap<String, u64>,
    pub faults_recovered: BTreeMap<String, u64>,
    pub worst_recovery_s: f64,
    pub worst_recovery: Option<String>,
    pub mean_recovery_s: f64,
    pub deadline_misses: u64,
    pub rejected_commands: u64,
    pub non_finite_in_state: u64,
    pub contacts: u64,
    /// Written `null` when no tick was observed (infinite).
    #[serde(deserialize_with = "crate::bench::nan_if_null")]
    pub min_distance: f64,
    pub failsafe_engaged: u64,
    pub failsafe_released: u64,
    pub process_restarts: u64,
    pub unplanned_exits: Vec<String>,
    pub rss_start_kb: Rss,
    pub rss_end_kb: Rss,
    pub shm_files_start: usize,
    pub shm_files_running_end: usize,
    pub shm_files_end: usize,
    /// Stopped by SIGINT/SIGTERM: the checks cover the part that ran.
    pub interrupted: bool,
    pub world_killed: bool,
    pub world_kill_stop_s: Option<f64>,
    pub checks: Vec<Check>,
    pub out: PathBuf,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_is_written_with_its_keys_sorted_as_before() {
        let p = ChaosPlan {
            chaos: "all".into(),
            duration_s: 60.0,
            faults: vec![PlannedFault {
                agent: Some(2),
                host: None,
                at_s: 3.5,
                fault: "kill-agent".into(),
                hold_s: 0.0,
            }],
            seed: 1,
        };
        assert_eq!(
            serde_json::to_string(&p).unwrap(),
            r#"{"chaos":"all","duration_s":60.0,"faults":[{"agent":2,"at_s":3.5,"fault":"kill-agent","hold_s":0.0}],"seed":1}"#
        );
        let back: ChaosPlan = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }
}
