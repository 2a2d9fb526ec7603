//! The soak's files and its printed report: `chaos-plan.json` (written before the run),
//! `soak.json` (the verdict) and the text a person reads.

use super::plan::Planned;
use super::Settings;
use anyhow::{Context, Result};
use contract::soak::{ChaosPlan, PlannedFault, SoakReport, CHAOS_PLAN_FILE, SOAK_FILE};
use std::collections::BTreeMap;
use std::path::Path;

fn write_json(path: &Path, text: String) -> Result<()> {
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// `chaos-plan.json`: the faults the soak is going to inject.
pub fn write_plan(out: &Path, st: &Settings, plan: &[Planned]) -> Result<()> {
    let doc = ChaosPlan {
        chaos: st.chaos.clone(),
        duration_s: st.duration,
        faults: plan
            .iter()
            .map(|f| PlannedFault {
                agent: f.agent,
                host: f.host,
                at_s: f.at,
                fault: f.kind.name().into(),
                hold_s: f.hold,
            })
            .collect(),
        seed: st.seed,
    };
    write_json(
        &out.join(CHAOS_PLAN_FILE),
        serde_json::to_string_pretty(&doc)?,
    )
}

/// `soak.json`.
pub fn write_report(out: &Path, r: &SoakReport) -> Result<()> {
    write_json(&out.join(SOAK_FILE), serde_json::to_string_pretty(r)?)
}

/// The report for a person.
pub fn human(r: &SoakReport) -> String {
    let mut s = String::new();
    let map = |m: &BTreeMap<String, u64>| {
        if m.is_empty() {
            "none".to_string()
        } else {
            m.iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    s += &format!(
        "soak {} [{}]: {} agents, {:.0} Hz, {} s (seed {}, chaos `{}`), wall {:.1} s\n",
        r.scenario,
        if r.interrupted {
            "interrupted"
        } else if r.ok {
            "ok"
        } else {
            "FAILED"
        },
        r.agents,
        r.rate_hz,
        r.duration_s,
        r.seed,
        r.chaos,
        r.wall_s
    );
    s += &format!(
        "  ticks          {} expected, {} of {} recorded (every {}), {} duplicated, {} missing\n",
        r.ticks_expected,
        r.ticks_recorded,
        r.records_expected,
        r.record_every,
        r.ticks_duplicated,
        r.ticks_missing
    );
    s += &format!("  faults         injected: {}\n", map(&r.faults_injected));
    s += &format!("                 recovered: {}\n", map(&r.faults_recovered));
    s += &format!(
        "  recovery       worst {:.2} s{}, mean {:.2} s\n",
        r.worst_recovery_s,
        r.worst_recovery
            .as_ref()
            .map_or(String::new(), |w| format!(" ({w})")),
        r.mean_recovery_s
    );
    s += &format!(
        "  deadline misses {}   rejected commands {}   failsafe {}/{} (engaged/released)\n",
        r.deadline_misses, r.rejected_commands, r.failsafe_engaged, r.failsafe_released
    );
    s += &format!(
        "  contacts       {}   min distance {:.4} m   restarts {}\n",
        r.contacts, r.min_distance, r.process_restarts
    );
    s += &format!(
        "  memory (kB)    world {} -> {}, navigator {} -> {}, agent {} -> {}, launcher {} -> {}\n",
        r.rss_start_kb.world,
        r.rss_end_kb.world,
        r.rss_start_kb.navigator,
        r.rss_end_kb.navigator,
        r.rss_start_kb.agent,
        r.rss_end_kb.agent,
        r.rss_start_kb.launcher,
        r.rss_end_kb.launcher
    );
    s += &format!(
        "  /dev/shm files {} at start, {} before the end, {} after\n",
        r.shm_files_start, r.shm_files_running_end, r.shm_files_end
    );
    if r.world_killed {
        s += &format!(
            "  world killed   the launcher stopped the rest in {:.2} s; the run folder keeps everything written up to the kill\n",
            r.world_kill_stop_s.unwrap_or(0.0)
        );
    }
    for c in &r.checks {
        s += &format!(
            "  [{}] {}: {}\n",
            if c.ok { "ok" } else { "FAIL" },
            c.name,
            c.detail
        );
    }
    s += &format!("  report         {}", r.out.join(SOAK_FILE).display());
    s
}
