//! The soak's verdict: every invariant checked against the run folder's analysis and
//! what the launcher saw (ticks, faults and their recoveries, resources), gathered into
//! the `soak.json` report.

use super::analyse::{analyse, Analysis};
use super::inject::Seen;
use super::plan::FaultKind;
use super::sample::rss_grew;
use super::Settings;
use contract::soak::{Check, SoakReport};
use contract::summary::Summary;
use launch::procfs::alive;
use launch::RunId;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// What the verdict is drawn from besides the run folder.
pub struct Evidence<'a> {
    pub settings: &'a Settings,
    pub seen: &'a Seen,
    /// The run's summary as the launcher completed it.
    pub summary: &'a Summary,
    /// Stopped by SIGINT/SIGTERM: the checks cover the part that ran.
    pub interrupted: bool,
    pub run_id: &'a RunId,
    /// Faults planned, by kind.
    pub planned: &'a BTreeMap<String, u64>,
    /// Seconds from the world's kill to the last process reaped.
    pub stop_s: Option<f64>,
    pub started: Instant,
}

impl Evidence<'_> {
    fn world_killed(&self) -> bool {
        self.seen.world_killed.is_some()
    }
}

fn check(checks: &mut Vec<Check>, name: &str, ok: bool, detail: String) {
    checks.push(Check {
        name: name.into(),
        ok,
        detail,
    });
}

/// How many ticks the log must hold.
struct Expected {
    /// Ticks the world had to run (tick 0 included).
    ticks: u64,
    /// Recorded ticks the log must hold.
    records: u64,
}

/// Ticks: each recorded tick once, none missing, up to the end (or the world's kill).
fn tick_checks(ev: &Evidence<'_>, an: &Analysis, checks: &mut Vec<Check>) -> Expected {
    let s = &ev.settings.scenario;
    let every = s.record_every.max(1);
    let (ticks, last_needed) = match ev.seen.world_killed {
        Some((at, tick)) => {
            // The world flushes at least once a second: everything it finished more than
            // a second before its kill must be on disk.
            let seen = ev
                .seen
                .progress_ticks
                .iter()
                .rev()
                .find(|(t, _)| at.duration_since(*t) >= Duration::from_secs(1))
                .map(|p| p.1);
            (tick + 1, seen)
        }
        None if ev.interrupted => (s.ticks + 1, None),
        None => (s.ticks + 1, Some(s.ticks)),
    };
    // A run cut short must hold every recorded tick up to its last one (checked as
    // "missing"); a complete run every recorded tick of the scenario.
    let records = if ev.interrupted || ev.world_killed() {
        an.records as u64
    } else {
        (0..=s.ticks)
            .filter(|k| k % every == 0 || *k == s.ticks)
            .count() as u64
    };
    let last = an.last_tick.unwrap_or(0);
    check(
        checks,
        "every recorded tick present once",
        an.duplicated_ticks.is_empty()
            && an.missing_ticks.is_empty()
            && an.first_tick == Some(0)
            && an.records as u64 == records,
        format!(
            "{} recorded of {records} expected (every {} tick(s)), {} duplicated, {} missing{}",
            an.records,
            s.record_every,
            an.duplicated_ticks.len(),
            an.missing_ticks.len(),
            an.missing_ticks
                .first()
                .map_or(String::new(), |t| format!(", first missing {t}"))
        ),
    );
    if let Some(need) = last_needed {
        check(
            checks,
            "log reaches the last tick",
            last + every > need,
            format!("last recorded tick {last}, needed {need}"),
        );
    }
    Expected { ticks, records }
}

/// The log itself: complete trajectory rows, readable lines, finite state.
fn log_checks(n: usize, an: &Analysis, checks: &mut Vec<Check>) {
    check(
        checks,
        "trajectory complete",
        an.trajectory_bad_ticks.is_empty() && an.trajectory_rows > 0,
        format!(
            "{} rows, {} tick(s) without {n} rows",
            an.trajectory_rows,
            an.trajectory_bad_ticks.len()
        ),
    );
    check(
        checks,
        "log readable",
        an.unreadable_lines.is_empty(),
        match an.unreadable_lines.first() {
            None => format!("torn last line dropped in: {:?}", an.torn_last_lines),
            Some(first) => format!(
                "{} unreadable line(s), first: {first}",
                an.unreadable_lines.len()
            ),
        },
    );
    check(
        checks,
        "no non-finite value reached the state",
        an.non_finite_values == 0,
        format!(
            "{} non-finite value(s) in trajectory.csv; {} non-finite command(s) rejected",
            an.non_finite_values, an.rejected_non_finite
        ),
    );
}

/// How the faults were recovered.
struct Recovery {
    /// Faults recovered, by kind (the world's kill counted by [`world_kill_check`]).
    recovered: BTreeMap<String, u64>,
    /// Faults in the log, by kind.
    logged: BTreeMap<String, u64>,
    worst_s: f64,
    worst: Option<String>,
    mean_s: f64,
    not_recovered: Vec<String>,
}

/// Every fault in the log, and when the swarm was whole again after it.
fn recovery(an: &Analysis, dt: f64) -> Recovery {
    let mut r = Recovery {
        recovered: BTreeMap::new(),
        logged: BTreeMap::new(),
        worst_s: 0.0,
        worst: None,
        mean_s: 0.0,
        not_recovered: Vec::new(),
    };
    let (mut sum, mut count) = (0.0, 0u64);
    for f in &an.faults {
        *r.logged.entry(f.kind.name().into()).or_default() += 1;
        if f.kind == FaultKind::KillWorld {
            continue;
        }
        let agent = f.agent.map_or(String::new(), |i| format!("agent {i} "));
        match (f.end_tick, f.recovered_tick) {
            (Some(end), Some(whole)) => {
                *r.recovered.entry(f.kind.name().into()).or_default() += 1;
                let secs = whole.saturating_sub(end) as f64 * dt;
                sum += secs;
                count += 1;
                if secs >= r.worst_s {
                    r.worst_s = secs;
                    r.worst = Some(format!(
                        "{} {}at tick {}: whole again at tick {whole}",
                        f.kind, agent, f.tick
                    ));
                }
            }
            _ => r
                .not_recovered
                .push(format!("{} {agent}at tick {}", f.kind, f.tick)),
        }
    }
    if count > 0 {
        r.mean_s = sum / count as f64;
    }
    r
}

/// Faults: every injection logged and recovered, no unplanned death, counts agree.
fn fault_checks(ev: &Evidence<'_>, an: &Analysis, rec: &Recovery, checks: &mut Vec<Check>) {
    let seen = ev.seen;
    let cut_short = ev.interrupted || ev.world_killed();
    let mut detail = format!(
        "planned {:?}, injected {:?}, logged {:?}",
        ev.planned, seen.injected, rec.logged
    );
    if !seen.skipped.is_empty() {
        detail += &format!(", skipped: {}", seen.skipped.join("; "));
    }
    if seen.write_errors > 0 {
        detail += &format!(", {} event write error(s)", seen.write_errors);
    }
    check(
        checks,
        "every fault injected as planned and logged",
        seen.skipped.is_empty()
            && seen.write_errors == 0
            && (cut_short || seen.injected == *ev.planned)
            && rec.logged == seen.injected,
        detail,
    );
    check(
        checks,
        "every fault recovered",
        rec.not_recovered.is_empty() && rec.recovered == seen.injected,
        if rec.not_recovered.is_empty() {
            format!("recovered {:?}", rec.recovered)
        } else {
            format!("not recovered: {}", rec.not_recovered.join("; "))
        },
    );
    check(
        checks,
        "no agent left on the failsafe",
        an.still_lost.is_empty(),
        format!(
            "failsafe engaged {} time(s), released {}; still lost: {:?}",
            an.agents_lost, an.agents_recovered, an.still_lost
        ),
    );
    let deaths = [seen.unplanned_exits.clone(), seen.restart_errors.clone()].concat();
    check(
        checks,
        "no process died unplanned",
        deaths.is_empty(),
        if deaths.is_empty() {
            format!("{} restart(s), all of injected kills", an.process_starts)
        } else {
            deaths.join("; ")
        },
    );
    let sm = ev.summary;
    if let (Some(w), false) = (sm.deadline_misses, cut_short) {
        check(
            checks,
            "events match the world's counts",
            w == an.deadline_misses && sm.rejected_commands == Some(an.rejected_commands),
            format!(
                "deadline misses: world {w}, log {}; rejected: world {:?}, log {}",
                an.deadline_misses, sm.rejected_commands, an.rejected_commands
            ),
        );
    }
}

/// What was left after the run.
struct Left {
    processes: usize,
    shm_files: usize,
}

/// The processes and /dev/shm files of the run still there after it.
fn leftovers(ev: &Evidence<'_>) -> Left {
    Left {
        processes: ev
            .summary
            .processes
            .iter()
            .flatten()
            .filter(|p| alive(p.pid))
            .count(),
        shm_files: transport::clean::shm_files_of_run(ev.run_id.as_str()).len(),
    }
}

/// The world's kill is recovered when the rest stopped cleanly and nothing was left.
fn world_kill_check(ev: &Evidence<'_>, left: &Left, rec: &mut Recovery, checks: &mut Vec<Check>) {
    if !ev.world_killed() {
        return;
    }
    let clean = left.processes == 0 && left.shm_files == 0;
    check(
        checks,
        "world kill: the rest stopped cleanly",
        clean,
        format!(
            "stopped in {:.2} s, {} process(es) and {} /dev/shm file(s) left",
            ev.stop_s.unwrap_or(0.0),
            left.processes,
            left.shm_files
        ),
    );
    if clean {
        *rec.recovered.entry("kill-world".into()).or_default() += 1;
    }
}

/// Resources: memory stayed bounded, no process or /dev/shm file was left.
fn resource_checks(ev: &Evidence<'_>, left: &Left, checks: &mut Vec<Check>) {
    let sm = &ev.seen.samples;
    let (start, end) = (
        sm.rss_start.clone().unwrap_or_default(),
        sm.rss_end.clone().unwrap_or_default(),
    );
    let grew: Vec<String> = [
        ("world", start.world, end.world),
        ("navigator", start.navigator, end.navigator),
        ("agent", start.agent, end.agent),
        ("launcher", start.launcher, end.launcher),
    ]
    .iter()
    .filter(|(_, a, b)| rss_grew(*a, *b))
    .map(|(r, a, b)| format!("{r} {a} -> {b} kB"))
    .collect();
    check(
        checks,
        "memory bounded",
        grew.is_empty() && sm.rss_start.is_some(),
        if grew.is_empty() {
            format!("start {start}, end {end} (kB)")
        } else {
            format!("grew: {}", grew.join(", "))
        },
    );
    let (shm_start, shm_running_end) = (sm.shm_start.unwrap_or(0), sm.shm_running_end.unwrap_or(0));
    let (shm_end, processes) = (left.shm_files, left.processes);
    check(
        checks,
        "no shared-memory files left behind",
        shm_end == 0 && shm_running_end <= shm_start && processes == 0,
        format!(
            "/dev/shm files of the run: {shm_start} at start, {shm_running_end} before the end, {shm_end} after; {processes} process(es) left"
        ),
    );
}

/// The world's minimum over every tick (its summary, else its last progress report),
/// and never above the minimum of the recorded ticks.
fn min_distance(ev: &Evidence<'_>, recorded: f64) -> f64 {
    let world = if ev.summary.min_distance.is_finite() {
        ev.summary.min_distance
    } else {
        ev.seen
            .last_progress
            .and_then(|p| p.min_distance)
            .unwrap_or(f64::INFINITY)
    };
    world.min(recorded)
}

/// Check the soak's run folder and what was seen; the report of `soak.json`.
pub fn judge(ev: &Evidence<'_>) -> SoakReport {
    let st = ev.settings;
    let s = &st.scenario;
    let n = s.n();
    let window = (0.1 / s.dt).ceil() as u64 + transport::services::REFERENCE_LEAD + 3;
    let an = analyse(&st.launch.out, n, s.ticks, s.record_every, window);
    let mut checks = Vec::new();
    let expected = tick_checks(ev, &an, &mut checks);
    log_checks(n, &an, &mut checks);
    let mut rec = recovery(&an, s.dt);
    let left = leftovers(ev);
    world_kill_check(ev, &left, &mut rec, &mut checks);
    fault_checks(ev, &an, &rec, &mut checks);
    resource_checks(ev, &left, &mut checks);
    let seen = ev.seen;
    let mut faults_recovered = rec.recovered.clone();
    for k in seen.injected.keys() {
        faults_recovered.entry(k.clone()).or_insert(0);
    }
    let sm = &seen.samples;
    SoakReport {
        ok: checks.iter().all(|c| c.ok) && !ev.interrupted,
        scenario: s.name.clone(),
        seed: st.seed,
        chaos: st.chaos.clone(),
        duration_s: st.duration,
        rate_hz: 1.0 / s.dt,
        agents: n,
        wall_s: ev.started.elapsed().as_secs_f64(),
        run_id: ev.run_id.to_string(),
        ticks_expected: expected.ticks,
        record_every: s.record_every,
        records_expected: expected.records,
        ticks_recorded: an.records as u64,
        ticks_duplicated: an.duplicated_ticks.len() as u64,
        ticks_missing: an.missing_ticks.len() as u64,
        faults_planned: ev.planned.clone(),
        faults_injected: seen.injected.clone(),
        faults_recovered,
        worst_recovery_s: rec.worst_s,
        worst_recovery: rec.worst.clone(),
        mean_recovery_s: rec.mean_s,
        deadline_misses: an.deadline_misses,
        rejected_commands: an.rejected_commands,
        non_finite_in_state: an.non_finite_values as u64,
        contacts: an.contacts,
        min_distance: min_distance(ev, an.min_distance),
        failsafe_engaged: an.agents_lost,
        failsafe_released: an.agents_recovered,
        process_restarts: an.process_starts,
        unplanned_exits: seen.unplanned_exits.clone(),
        rss_start_kb: sm.rss_start.clone().unwrap_or_default(),
        rss_end_kb: sm.rss_end.clone().unwrap_or_default(),
        shm_files_start: sm.shm_start.unwrap_or(0),
        shm_files_running_end: sm.shm_running_end.unwrap_or(0),
        shm_files_end: left.shm_files,
        interrupted: ev.interrupted,
        world_killed: ev.world_killed(),
        world_kill_stop_s: ev.stop_s,
        checks,
        out: st.launch.out.clone(),
    }
}
