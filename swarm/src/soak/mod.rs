//! `swarm soak`: the swarm in realtime for a long time while faults are injected on a
//! seeded schedule ([`plan`], [`inject`]); every fault goes to `events.jsonl` as it
//! happens, and at the end the run folder is checked ([`analyse`], [`check`]) and the
//! verdict written to `soak.json` ([`report`]).

pub mod analyse;
pub mod check;
pub mod inject;
pub mod plan;
pub mod report;
pub mod sample;

use crate::finish::finish;
use anyhow::Result;
use contract::soak::SoakReport;
use launch::{supervise, LaunchConfig, Mode};
use plan::{ChaosSpec, PlanParams};
use shared::scenario::Scenario;
use std::collections::BTreeMap;
use std::time::Instant;

/// Seconds before the first fault, and given to each fault to recover before the next.
pub const WARMUP_S: f64 = 3.0;
pub const SETTLE_S: f64 = 2.0;

/// A checked soak, ready to start.
pub struct Settings {
    pub scenario: Scenario,
    /// The `--chaos` spec as given, and parsed.
    pub chaos: String,
    pub spec: ChaosSpec,
    pub seed: u64,
    pub duration: f64,
    pub stall_for: f64,
    pub slow_for: f64,
    pub link_down_for: f64,
    /// The run's launch (its folder holds the scenario already).
    pub launch: LaunchConfig,
    /// Show a progress line on stderr.
    pub show_progress: bool,
}

/// Run the soak to its end; returns the report (also in `soak.json`) and the run's exit
/// code (0, 1 if a process failed the run, 130 if interrupted).
pub fn run(st: Settings) -> Result<(SoakReport, u8)> {
    let s = &st.scenario;
    let out = st.launch.out.clone();
    let plan = plan::plan(
        &st.spec,
        &PlanParams {
            duration: st.duration,
            agents: s.n(),
            hosts: st.launch.agents.hosts.as_ref().map_or(1, |h| h.count()),
            external: st.launch.external.clone(),
            seed: st.seed,
            stall_for: st.stall_for,
            slow_for: st.slow_for,
            link_down_for: st.link_down_for,
            warmup: WARMUP_S,
            settle: SETTLE_S,
        },
    );
    // The plan first, so a soak killed half-way still says what it was going to do.
    report::write_plan(&out, &st, &plan)?;
    let mut planned: BTreeMap<String, u64> = BTreeMap::new();
    for f in &plan {
        *planned.entry(f.kind.name().into()).or_default() += 1;
    }
    eprintln!(
        "swarm: soak {} for {} s at {:.0} Hz, {} fault(s) planned (seed {}), run folder {}",
        s.name,
        st.duration,
        1.0 / s.dt,
        plan.len(),
        st.seed,
        out.display()
    );
    let mut cfg = st.launch.clone();
    // The agents' injected compute delay: three ticks, so every command is late.
    cfg.agents.slow_us = Some(((3.0 * s.dt * 1e6).round() as u64).max(1000));
    let run_id = cfg.run_id.clone();
    let mut inj = inject::Injector::new(
        plan,
        s.dt,
        s.ticks,
        st.duration,
        &out,
        run_id.clone(),
        st.show_progress,
    );
    let started = Instant::now();
    let o = supervise(cfg, &mut inj, None)?;
    let (mut summary, code) = finish(&o, &out, s, Mode::Realtime, 1)?;
    if summary.realtime_scheduling.is_none() {
        // The world wrote no summary (killed): the launcher's steal time over the soak,
        // and the scheduling it gave the processes.
        let rt = st.launch.rt;
        summary.steal_percent = summary.steal_percent.or(o.steal_percent);
        summary.realtime_scheduling = Some(if rt.is_some() { "fifo" } else { "none" }.into());
        summary.rt_priorities = rt.map(|p| p.priorities);
        summary.memory_locked = rt.map(|p| p.mlock);
        world::record::write_summary(&out, &summary)?;
    }
    let stop_s = inj
        .seen
        .world_killed
        .map(|(t, _)| o.all_stopped.duration_since(t).as_secs_f64());
    let ev = check::Evidence {
        settings: &st,
        seen: &inj.seen,
        summary: &summary,
        interrupted: code == crate::exit::INTERRUPTED,
        run_id: &run_id,
        planned: &planned,
        stop_s,
        started,
    };
    let report = check::judge(&ev);
    report::write_report(&out, &report)?;
    Ok((report, code))
}
