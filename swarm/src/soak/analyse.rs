//! The soak's end-of-run check of a run folder: reads `metrics.csv`, `trajectory.csv`
//! and `events.jsonl` (tolerating one torn last line each, as after a SIGKILL), checks
//! that every recorded tick is there exactly once, that no non-finite value reached the
//! state, and works out from the events when each injected fault was recovered.

use super::plan::FaultKind;
use contract::events::Event;
use contract::run_folder::{EVENTS_FILE, METRICS, TRAJECTORY};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Calls `f` on every whole line of a file (streamed: an hour of trajectory is large)
/// and returns whether a torn last line (no newline, as after a SIGKILL) was dropped.
fn each_line(path: &Path, mut f: impl FnMut(&str)) -> std::io::Result<bool> {
    use std::io::BufRead;
    let mut r = std::io::BufReader::with_capacity(1 << 16, std::fs::File::open(path)?);
    let mut buf = Vec::with_capacity(256);
    loop {
        buf.clear();
        if r.read_until(b'\n', &mut buf)? == 0 {
            return Ok(false);
        }
        if buf.last() != Some(&b'\n') {
            return Ok(true);
        }
        buf.pop();
        f(&String::from_utf8_lossy(&buf));
    }
}

/// One injected fault as the log tells it.
#[derive(Debug, Clone)]
pub struct FaultRecord {
    pub kind: FaultKind,
    pub agent: Option<u32>,
    /// Tick of the injection.
    pub tick: u64,
    /// Tick the fault ended (stall resumed, slow phase off); the injection tick otherwise.
    pub end_tick: Option<u64>,
    /// Tick from which the swarm was whole again, if it was.
    pub recovered_tick: Option<u64>,
}

/// What the run folder says.
#[derive(Debug, Default)]
pub struct Analysis {
    pub records: usize,
    /// Smallest `min_distance` of the recorded ticks.
    pub min_distance: f64,
    pub first_tick: Option<u64>,
    pub last_tick: Option<u64>,
    pub duplicated_ticks: Vec<u64>,
    pub missing_ticks: Vec<u64>,
    /// Ticks of trajectory.csv whose row count is not n.
    pub trajectory_bad_ticks: Vec<u64>,
    pub trajectory_rows: usize,
    pub non_finite_values: usize,
    /// Lines that did not parse, not counting a torn last line.
    pub unreadable_lines: Vec<String>,
    pub torn_last_lines: Vec<String>,
    pub deadline_misses: u64,
    pub rejected_commands: u64,
    pub rejected_non_finite: u64,
    pub contacts: u64,
    pub agents_lost: u64,
    pub agents_recovered: u64,
    /// Agents lost at the end of the log.
    pub still_lost: Vec<u32>,
    pub process_exits: u64,
    pub process_starts: u64,
    pub faults: Vec<FaultRecord>,
    pub interrupted: Option<String>,
}

impl Analysis {
    fn note(&mut self, file: &str, r: std::io::Result<bool>) {
        match r {
            Ok(true) => self.torn_last_lines.push(file.into()),
            Ok(false) => {}
            Err(e) => self.unreadable_lines.push(format!("{file}: {e}")),
        }
    }
}

fn parse_target(t: &str) -> Option<u32> {
    t.strip_prefix("agent ")?.parse().ok()
}

/// Read and check `dir`. `ticks` is the scenario's last tick, `record_every` the
/// recording stride, `window` how many ticks after a fault its effect may start.
pub fn analyse(dir: &Path, n: usize, ticks: u64, record_every: u64, window: u64) -> Analysis {
    let mut a = Analysis {
        min_distance: f64::INFINITY,
        ..Analysis::default()
    };
    read_metrics(dir, ticks, record_every.max(1), &mut a);
    read_trajectory(dir, n, &mut a);
    let (bad, raw_faults) = read_events(dir, n, &mut a);
    pair_faults(&mut a, raw_faults);
    let end_of_log = a
        .last_tick
        .unwrap_or(0)
        .max(if a.interrupted.is_none() { ticks } else { 0 });
    find_recoveries(&mut a, &bad, window, end_of_log);
    a
}

/// metrics.csv: one line per recorded tick.
fn read_metrics(dir: &Path, ticks: u64, record_every: u64, a: &mut Analysis) {
    let (columns, min_col) = (METRICS.width(), METRICS.column("min_distance").unwrap_or(2));
    let mut seen = BTreeSet::new();
    let mut header = true;
    let r = each_line(&METRICS.path(dir), |line| {
        if std::mem::take(&mut header) {
            return;
        }
        let cols: Vec<&str> = line.split(',').collect();
        let tick = cols.first().and_then(|c| c.parse::<u64>().ok());
        match (tick, cols.len()) {
            (Some(t), c) if c == columns => {
                if !seen.insert(t) {
                    a.duplicated_ticks.push(t);
                }
                if let Ok(d) = cols[min_col].parse::<f64>() {
                    a.min_distance = a.min_distance.min(d);
                }
                a.records += 1;
            }
            _ => a.unreadable_lines.push(format!("{}: {line}", METRICS.name)),
        }
    });
    a.note(METRICS.name, r);
    a.first_tick = seen.first().copied();
    a.last_tick = seen.last().copied();
    if let Some(last) = a.last_tick {
        a.missing_ticks = (0..=last)
            .filter(|&k| k % record_every == 0 || k == ticks)
            .filter(|k| !seen.contains(k))
            .collect();
    }
}

/// trajectory.csv: n lines per recorded tick, every value finite.
fn read_trajectory(dir: &Path, n: usize, a: &mut Analysis) {
    let (columns, first_value) = (TRAJECTORY.width(), TRAJECTORY.column("x").unwrap_or(3));
    // Rows per tick, streamed: (tick, rows) of the tick being read.
    let mut current: Option<(u64, usize)> = None;
    let mut bad_ticks = Vec::new();
    let mut header = true;
    let r = each_line(&TRAJECTORY.path(dir), |line| {
        if std::mem::take(&mut header) {
            return;
        }
        let cols: Vec<&str> = line.split(',').collect();
        let tick = cols.first().and_then(|c| c.parse::<u64>().ok());
        let (Some(t), true) = (tick, cols.len() == columns) else {
            a.unreadable_lines
                .push(format!("{}: {line}", TRAJECTORY.name));
            return;
        };
        match &mut current {
            Some((ct, c)) if *ct == t => *c += 1,
            _ => {
                if let Some((ct, c)) = current {
                    if c != n {
                        bad_ticks.push(ct);
                    }
                }
                current = Some((t, 1));
            }
        }
        a.trajectory_rows += 1;
        a.non_finite_values += cols[first_value..]
            .iter()
            .filter(|c| !c.parse::<f64>().is_ok_and(f64::is_finite))
            .count();
    });
    // The last tick may be cut short by a SIGKILL between two flushes: not counted.
    a.trajectory_bad_ticks = bad_ticks;
    a.note(TRAJECTORY.name, r);
}

/// A `fault` event of the launcher: (tick, fault, target, detail).
type RawFault = (u64, String, String, String);

/// events.jsonl: the world's events and the launcher's faults, in any order. Returns the
/// ticks each agent was late or rejected (its bad ticks) and the fault events.
fn read_events(dir: &Path, n: usize, a: &mut Analysis) -> (Vec<BTreeSet<u64>>, Vec<RawFault>) {
    let mut bad: Vec<BTreeSet<u64>> = vec![BTreeSet::new(); n];
    let mut lost_state: Vec<(u64, bool)> = vec![(0, false); n];
    let mut lost_changes: Vec<(u64, u32, bool)> = Vec::new();
    let mut raw_faults: Vec<RawFault> = Vec::new();
    let r = each_line(&dir.join(EVENTS_FILE), |line| {
        let e: Event = match serde_json::from_str(line) {
            Ok(e) => e,
            Err(_) => {
                a.unreadable_lines.push(format!("{EVENTS_FILE}: {line}"));
                return;
            }
        };
        match e {
            Event::DeadlineMiss { tick, agent, .. } => {
                a.deadline_misses += 1;
                if let Some(b) = bad.get_mut(agent as usize) {
                    b.insert(tick);
                }
            }
            Event::RejectedCommand {
                tick,
                agent,
                reason,
                ..
            } => {
                a.rejected_commands += 1;
                if reason.starts_with("non-finite") {
                    a.rejected_non_finite += 1;
                }
                if let Some(b) = bad.get_mut(agent as usize) {
                    b.insert(tick);
                }
            }
            Event::Contact { .. } => a.contacts += 1,
            Event::AgentLost { tick, agent, .. } => {
                a.agents_lost += 1;
                lost_changes.push((tick, agent, true));
            }
            Event::AgentRecovered { tick, agent, .. } => {
                a.agents_recovered += 1;
                lost_changes.push((tick, agent, false));
            }
            Event::ProcessExit { .. } => a.process_exits += 1,
            Event::ProcessStart { .. } => a.process_starts += 1,
            Event::Fault {
                tick,
                fault,
                target,
                detail,
                ..
            } => raw_faults.push((tick, fault, target, detail)),
            Event::Interrupted { reason, .. } => a.interrupted = Some(reason),
            // A skipped tick's misses are its deadline_miss events, counted above.
            Event::ConnectivityLost { .. }
            | Event::ConnectivityRegained { .. }
            | Event::SafetyInfeasible { .. }
            | Event::TickSkipped { .. } => {}
        }
    });
    a.note(EVENTS_FILE, r);
    lost_changes.sort();
    for (tick, agent, lost) in lost_changes {
        if let Some(s) = lost_state.get_mut(agent as usize) {
            *s = (tick, lost);
        }
    }
    a.still_lost = lost_state
        .iter()
        .enumerate()
        .filter(|(_, s)| s.1)
        .map(|(i, _)| i as u32)
        .collect();
    (bad, raw_faults)
}

/// Pair each `begin:` of a stall or slow phase with its `end:`.
fn pair_faults(a: &mut Analysis, mut raw_faults: Vec<RawFault>) {
    raw_faults.sort_by_key(|f| f.0);
    let mut open: BTreeMap<(FaultKind, Option<u32>), usize> = BTreeMap::new();
    for (tick, fault, target, detail) in raw_faults {
        let Some(kind) = FaultKind::parse(&fault) else {
            continue;
        };
        let agent = parse_target(&target);
        if detail.starts_with("end:") {
            if let Some(i) = open.remove(&(kind, agent)) {
                a.faults[i].end_tick = Some(tick);
            }
            continue;
        }
        // A fault held for a while (a stall, a slow phase, a link kept down) logs its
        // `begin:` and its `end:`.
        let held = detail.starts_with("begin:");
        if held {
            open.insert((kind, agent), a.faults.len());
        }
        a.faults.push(FaultRecord {
            kind,
            agent,
            tick,
            end_tick: (!held).then_some(tick),
            recovered_tick: None,
        });
    }
}

/// When the swarm was whole again after each fault (`bad`: each agent's bad ticks).
fn find_recoveries(a: &mut Analysis, bad: &[BTreeSet<u64>], window: u64, end_of_log: u64) {
    let n = bad.len();
    let any_bad: BTreeSet<u64> = bad.iter().flatten().copied().collect();
    for f in &mut a.faults {
        let Some(from) = f.end_tick else { continue };
        f.recovered_tick = match f.kind {
            FaultKind::KillWorld => None,
            // The navigator feeds every agent, a link every agent of its host: the swarm
            // is whole again when no agent is bad.
            FaultKind::KillNavigator | FaultKind::KillLink => {
                recovered(&any_bad, from, window, end_of_log)
            }
            FaultKind::CorruptCommand => {
                let b = &bad[f.agent.unwrap_or(0) as usize % n.max(1)];
                // The corrupt command must have been seen (and rejected) after the signal.
                b.range(from..=from + window.max(100))
                    .next()
                    .and_then(|&r| recovered(b, r, 0, end_of_log))
            }
            _ => {
                let b = &bad[f.agent.unwrap_or(0) as usize % n.max(1)];
                recovered(b, from, window, end_of_log)
            }
        };
    }
}

/// The first tick after the run of bad ticks that starts within `window` ticks of
/// `from` (or `from` itself if none does), if the log goes on past it.
fn recovered(bad: &BTreeSet<u64>, from: u64, window: u64, end: u64) -> Option<u64> {
    let mut t = match bad.range(from..=from + window).next() {
        Some(&b) => b,
        None => from,
    };
    while bad.contains(&t) {
        t += 1;
    }
    (t <= end).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovery_is_the_end_of_the_bad_run_near_the_fault() {
        let bad: BTreeSet<u64> = [5, 12, 13, 14, 30].into_iter().collect();
        // The run 12..=14 starts within 5 ticks of 10: whole again at 15.
        assert_eq!(recovered(&bad, 10, 5, 100), Some(15));
        // Nothing bad near 20: whole at once; the later miss at 30 is not this fault's.
        assert_eq!(recovered(&bad, 20, 5, 100), Some(20));
        // Still bad at the end of the log: not recovered.
        assert_eq!(recovered(&bad, 28, 5, 30), None);
    }

    #[test]
    fn a_torn_last_line_is_dropped_and_an_inner_one_is_reported() {
        let d = tempfile_dir();
        let header = contract::run_folder::METRICS_HEADER;
        std::fs::write(
            d.join("metrics.csv"),
            format!("{header}\n0,0,8,5,1,0,0,1\n1,0.01,8,5,1,0,0,1\n2,0.02,8"),
        )
        .unwrap();
        std::fs::write(
            d.join("events.jsonl"),
            "{\"kind\":\"deadline_miss\",\"tick\":1,\"t\":0.01,\"agent\":0}\n{\"kind\":\"dead",
        )
        .unwrap();
        let a = analyse(&d, 1, 10, 1, 5);
        assert_eq!(a.records, 2);
        assert_eq!(a.last_tick, Some(1));
        assert!(a.missing_ticks.is_empty());
        assert_eq!(a.deadline_misses, 1);
        assert_eq!(a.torn_last_lines, vec!["metrics.csv", "events.jsonl"]);
        // trajectory.csv is absent: that is reported, not a panic.
        assert_eq!(a.unreadable_lines.len(), 1, "{:?}", a.unreadable_lines);
        std::fs::write(
            d.join("metrics.csv"),
            format!("{header}\n0,0,8,5,1,0,0,1\ngarbage\n0,0,8,5,1,0,0,1\n3,0.03,8,5,1,0,0,1\n"),
        )
        .unwrap();
        let a = analyse(&d, 1, 10, 1, 5);
        assert_eq!(a.duplicated_ticks, vec![0]);
        assert_eq!(a.missing_ticks, vec![1, 2]);
        assert!(a.unreadable_lines.iter().any(|l| l.contains("garbage")));
        std::fs::remove_dir_all(&d).unwrap();
    }

    fn tempfile_dir() -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!(
            "soak-check-{}-{}",
            std::process::id(),
            transport::time::mono_ns()
        ));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
