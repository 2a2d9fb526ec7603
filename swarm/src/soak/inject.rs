//! The soak's supervisor: injects the planned faults as the run goes (signals to the
//! target process, each logged to `events.jsonl` first), restarts what it killed, samples
//! resources, shows a progress line, and keeps what it saw for the check.

use super::plan::{FaultKind, Planned};
use super::sample::Samples;
use super::{SETTLE_S, WARMUP_S};
use crate::progress::Progress;
use contract::events::Event;
use contract::progress::Progress as WorldProgress;
use contract::run_folder::EVENTS_FILE;
use launch::procfs::catches;
use launch::{Ended, Role, RunId, Supervisor, Swarm};
use nix::sys::signal::Signal;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;
use transport::time::mono_ns;

/// What the launcher saw during the soak: the check's evidence besides the run folder.
#[derive(Debug, Default)]
pub struct Seen {
    /// Faults injected, by kind.
    pub injected: BTreeMap<String, u64>,
    /// Faults that could not be injected, and why.
    pub skipped: Vec<String>,
    /// Failed writes to events.jsonl.
    pub write_errors: u64,
    pub unplanned_exits: Vec<String>,
    pub restart_errors: Vec<String>,
    /// When the world was killed, and the tick it was at.
    pub world_killed: Option<(Instant, u64)>,
    /// The last progress reports' arrival times and ticks (at most 16).
    pub progress_ticks: Vec<(Instant, u64)>,
    pub last_progress: Option<WorldProgress>,
    pub samples: Samples,
}

/// Appends the launcher's events to events.jsonl.
struct EventLog {
    path: PathBuf,
    file: Option<std::fs::File>,
}

impl EventLog {
    /// Append one whole line with a single `write()` (O_APPEND: the world appends its
    /// own lines to the same file, never over ours). Returns false on an error.
    fn append(&mut self, e: &Event) -> bool {
        if self.file.is_none() {
            match std::fs::OpenOptions::new().append(true).open(&self.path) {
                Ok(f) => self.file = Some(f),
                Err(err) => {
                    tracing::error!("opening {}: {err}", self.path.display());
                    return false;
                }
            }
        }
        let line = e.to_json() + "\n";
        let f = self.file.as_mut().expect("opened above");
        if let Err(err) = f.write_all(line.as_bytes()) {
            tracing::error!("writing {}: {err}", self.path.display());
            return false;
        }
        true
    }
}

/// Injects the faults of a plan into a running swarm.
pub struct Injector {
    plan: Vec<Planned>,
    next: usize,
    dt_ns: u64,
    dt: f64,
    /// CLOCK_MONOTONIC ns of tick 0 (from the world's first progress report).
    start_ns: Option<u64>,
    events: EventLog,
    /// A stall, slow phase or link kept down in progress: (plan index, ends at run
    /// second, pid).
    holding: Option<(usize, f64, u32)>,
    /// Pids killed on purpose.
    killed: BTreeSet<u32>,
    corrupted: BTreeMap<u32, u32>,
    /// Run second of the last injection.
    last_injected: Option<f64>,
    duration: f64,
    run_id: RunId,
    display: Option<Progress>,
    total_ticks: u64,
    pub seen: Seen,
}

impl Injector {
    /// The injector of `plan` for a run of `duration` s at `dt`; `show`: a progress line.
    pub fn new(
        plan: Vec<Planned>,
        dt: f64,
        ticks: u64,
        duration: f64,
        out: &std::path::Path,
        run_id: RunId,
        show: bool,
    ) -> Self {
        Injector {
            plan,
            next: 0,
            dt_ns: (dt * 1e9).round() as u64,
            dt,
            start_ns: None,
            events: EventLog {
                path: out.join(EVENTS_FILE),
                file: None,
            },
            holding: None,
            killed: BTreeSet::new(),
            corrupted: BTreeMap::new(),
            last_injected: None,
            duration,
            run_id,
            display: show.then(|| Progress::new("soak")),
            total_ticks: ticks,
            seen: Seen::default(),
        }
    }

    fn run_s(&self) -> Option<f64> {
        let s = self.start_ns?;
        Some(mono_ns().saturating_sub(s) as f64 / 1e9)
    }

    fn tick_now(&self) -> u64 {
        self.start_ns
            .map_or(0, |s| mono_ns().saturating_sub(s) / self.dt_ns.max(1))
    }

    fn log(&mut self, e: Event) {
        if !self.events.append(&e) {
            self.seen.write_errors += 1;
        }
    }

    fn fault_event(&mut self, kind: FaultKind, target: String, detail: String) {
        let tick = self.tick_now();
        tracing::warn!(fault = kind.name(), %target, %detail, tick, "fault injected");
        self.log(Event::Fault {
            tick,
            t: tick as f64 * self.dt,
            fault: kind.name().into(),
            target,
            detail,
        });
    }

    /// Whether the target of fault `idx` can take it now (a restarted agent must have
    /// installed its fault handlers first).
    fn ready(&self, swarm: &Swarm, idx: usize) -> bool {
        let f = &self.plan[idx];
        let sig = match f.kind {
            FaultKind::SlowAgent => Signal::SIGUSR2,
            FaultKind::CorruptCommand => Signal::SIGUSR1,
            _ => return true,
        };
        swarm
            .pid_of(Role::Agent(f.agent.unwrap_or(0)))
            .is_some_and(|pid| catches(pid, sig))
    }

    /// The signal and the logged detail of fault `f` on process `pid`.
    fn signal_of(&mut self, f: &Planned, pid: u32) -> (Signal, String) {
        match f.kind {
            FaultKind::KillLink if f.hold > 0.0 => (
                Signal::SIGKILL,
                format!(
                    "begin: SIGKILL pid {pid}; started again after {:.2} s",
                    f.hold
                ),
            ),
            FaultKind::KillAgent
            | FaultKind::KillNavigator
            | FaultKind::KillLink
            | FaultKind::KillWorld => (Signal::SIGKILL, format!("SIGKILL pid {pid}")),
            FaultKind::StallAgent => (
                Signal::SIGSTOP,
                format!("begin: SIGSTOP pid {pid} for {:.2} s", f.hold),
            ),
            FaultKind::SlowAgent => (
                Signal::SIGUSR2,
                format!(
                    "begin: SIGUSR2 pid {pid}: compute delay on for {:.2} s",
                    f.hold
                ),
            ),
            FaultKind::CorruptCommand => {
                let k = self.corrupted.entry(pid).or_insert(0);
                let value = ["NaN", "inf", "1e300"][(*k % 3) as usize];
                *k += 1;
                (
                    Signal::SIGUSR1,
                    format!("SIGUSR1 pid {pid}: next command {value}"),
                )
            }
        }
    }

    fn inject(&mut self, swarm: &mut Swarm, idx: usize) {
        let f = self.plan[idx].clone();
        let Some(role) = target(&f) else {
            return;
        };
        let Some(pid) = swarm.pid_of(role) else {
            self.seen.skipped.push(format!(
                "{} at {:.1} s: {} not running",
                f.kind,
                f.at,
                role.label()
            ));
            return;
        };
        let (sig, detail) = self.signal_of(&f, pid);
        // Logged before the signal: a killed world cannot lose its own kill.
        self.fault_event(f.kind, role.label(), detail);
        if f.kind == FaultKind::KillWorld {
            self.seen.world_killed = Some((Instant::now(), self.tick_now()));
        }
        if matches!(
            f.kind,
            FaultKind::KillAgent | FaultKind::KillNavigator | FaultKind::KillLink
        ) {
            self.killed.insert(pid);
        }
        if let Err(e) = swarm.signal(role, sig) {
            self.seen
                .skipped
                .push(format!("{} at {:.1} s: {e:#}", f.kind, f.at));
            return;
        }
        *self.seen.injected.entry(f.kind.name().into()).or_default() += 1;
        self.last_injected = self.run_s();
        if matches!(f.kind, FaultKind::StallAgent | FaultKind::SlowAgent)
            || (f.kind == FaultKind::KillLink && f.hold > 0.0)
        {
            let now = self.run_s().unwrap_or(f.at);
            self.holding = Some((idx, now + f.hold, pid));
        }
    }

    /// End a stall (SIGCONT), a slow phase (SIGUSR2 again) or a link's absence (a new
    /// link started).
    fn release(&mut self, swarm: &mut Swarm) {
        let Some((idx, until, pid)) = self.holding.take() else {
            return;
        };
        let f = self.plan[idx].clone();
        let Some(role) = target(&f) else {
            return;
        };
        if f.kind == FaultKind::KillLink {
            if swarm.pid_of(role) == Some(pid) {
                // Killed but not reaped yet: its end comes first (on_exit).
                self.holding = Some((idx, until, pid));
            } else {
                self.start_again(swarm, role, Some(f.kind));
            }
            return;
        }
        if swarm.pid_of(role) != Some(pid) {
            return; // it died meanwhile; its successor starts normal
        }
        let (sig, what) = if f.kind == FaultKind::StallAgent {
            (Signal::SIGCONT, "SIGCONT")
        } else {
            (Signal::SIGUSR2, "SIGUSR2: compute delay off")
        };
        self.fault_event(f.kind, role.label(), format!("end: {what} pid {pid}"));
        if let Err(e) = swarm.signal(role, sig) {
            self.seen.skipped.push(format!("ending {}: {e:#}", f.kind));
        }
    }

    /// Inject the next fault once it is due (waiting up to 30 s for a restarted target
    /// to be ready; then anyway, and the check reports it).
    fn inject_due(&mut self, swarm: &mut Swarm, now: f64) {
        if self.holding.is_some() || self.seen.world_killed.is_some() {
            return;
        }
        let Some(f) = self.plan.get(self.next) else {
            return;
        };
        let late = now - f.at;
        let idx = self.next;
        if late >= 0.0 && (self.ready(swarm, idx) || late > 30.0) {
            self.next += 1;
            self.inject(swarm, idx);
        }
    }

    /// Memory and /dev/shm: first after the warm-up, then every few seconds while the
    /// swarm is whole (the last sample before the end is the "end" figure). Not while a
    /// fault is fresh: a restart in progress briefly has a process fewer (or a dead
    /// node's files not yet removed), which is not what is measured.
    fn sample_due(&mut self, swarm: &Swarm, now: f64) {
        let quiet = self.holding.is_none()
            && self
                .last_injected
                .is_none_or(|t| now - t >= SETTLE_S * 0.75);
        let first_at = WARMUP_S.min(self.duration / 2.0);
        if self.seen.world_killed.is_none()
            && now < self.duration - 0.5
            && quiet
            && self.seen.samples.due(now, first_at)
        {
            self.seen.samples.take(swarm, &self.run_id);
        }
    }

    fn show(&mut self) {
        let Some(line) = &mut self.display else {
            return;
        };
        let injected: u64 = self.seen.injected.values().sum();
        let extra = match &self.seen.last_progress {
            Some(p) => format!(
                "ticks {} misses {} rejected {} faults {injected} min_d {} contacts {}",
                p.tick,
                p.misses,
                p.rejected,
                p.min_distance.map_or("?".into(), |d| format!("{d:.4}")),
                p.contacts
            ),
            None => format!("ticks ? misses ? rejected ? faults {injected} min_d ? contacts ?"),
        };
        let done = self.seen.progress_ticks.last().map_or(0, |p| p.1);
        line.update(done, self.total_ticks, &extra);
    }
}

impl Injector {
    /// Start a new process in `role`'s place and log it (`held`: the fault kept it down,
    /// whose end is logged too); false if it could not be started.
    fn start_again(&mut self, swarm: &mut Swarm, role: Role, held: Option<FaultKind>) -> bool {
        match swarm.restart(role) {
            Ok(new) => {
                let tick = self.tick_now();
                self.log(Event::ProcessStart {
                    tick,
                    t: tick as f64 * self.dt,
                    role: role.name().into(),
                    id: role.id(),
                    pid: new,
                });
                if let Some(kind) = held {
                    self.fault_event(kind, role.label(), format!("end: started as pid {new}"));
                }
                true
            }
            Err(err) => {
                self.seen
                    .restart_errors
                    .push(format!("restarting {}: {err:#}", role.label()));
                false
            }
        }
    }
}

/// The process fault `f` goes to.
fn target(f: &Planned) -> Option<Role> {
    match (f.kind, f.agent) {
        (FaultKind::KillNavigator, _) => Some(Role::Navigator),
        (FaultKind::KillLink, _) => Some(Role::Link(f.host.unwrap_or(1))),
        (FaultKind::KillWorld, _) => Some(Role::World),
        (_, Some(i)) => Some(Role::Agent(i)),
        (_, None) => None,
    }
}

impl Supervisor for Injector {
    fn on_progress(&mut self, p: &WorldProgress) {
        self.start_ns.get_or_insert(p.start_ns);
        let ticks = &mut self.seen.progress_ticks;
        ticks.push((Instant::now(), p.tick));
        if ticks.len() > 16 {
            ticks.remove(0);
        }
        self.seen.last_progress = Some(*p);
    }

    fn round(&mut self, swarm: &mut Swarm) -> Option<String> {
        let now = self.run_s()?;
        if self.holding.is_some_and(|(_, until, _)| now >= until) {
            self.release(swarm);
        }
        self.inject_due(swarm, now);
        self.sample_due(swarm, now);
        self.show();
        None
    }

    fn on_exit(&mut self, swarm: &mut Swarm, e: &Ended, what: &str) -> bool {
        eprintln!("swarm: {} (pid {}) {what}", e.role.label(), e.pid);
        let (role, pid, tick) = (e.role, e.pid, self.tick_now());
        self.log(Event::ProcessExit {
            tick,
            t: tick as f64 * self.dt,
            role: role.name().into(),
            id: role.id(),
            pid,
            status: what.into(),
        });
        if !self.killed.remove(&pid) {
            self.seen.unplanned_exits.push(format!(
                "{} (pid {pid}) {what} at tick {tick}",
                role.label()
            ));
        }
        if role == Role::World || self.seen.world_killed.is_some() {
            return false;
        }
        if let Some((idx, _, held)) = self.holding {
            if held == pid && self.plan[idx].kind == FaultKind::KillLink {
                return true; // kept down: started again by `release`
            }
        }
        self.start_again(swarm, role, None)
    }

    fn on_stop(&mut self, swarm: &mut Swarm) {
        // Never leave a stopped agent behind: it could not even take a SIGTERM. A link
        // kept down stays down: the run is ending.
        if self
            .holding
            .is_some_and(|(idx, _, _)| self.plan[idx].kind == FaultKind::KillLink)
        {
            self.holding = None;
        }
        self.release(swarm);
        if let Some(line) = &mut self.display {
            line.finish();
        }
    }
}
