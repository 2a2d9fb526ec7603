//! `swarm soak`: the swarm in realtime mode for a long time while faults are injected
//! on a seeded schedule; every fault goes to `events.jsonl` as it happens, and at the
//! end the run folder is checked (ticks, recoveries, memory, shared-memory files) and
//! the verdict written to `soak.json`.

use crate::chaos::{self, ChaosSpec, FaultKind, PlanParams, Planned};
use crate::cli::SoakArgs;
use crate::cmd_run::{execute, prepare_out, Supervisor};
use crate::progress::Progress;
use crate::soak_check::{self, Analysis};
use crate::{exit, load, CmdResult, Failure};
use anyhow::anyhow;
use contract::events::Event;
use launch::{progress_field, LaunchConfig, Placement, Role, Swarm};
use nix::sys::signal::Signal;
use serde::Serialize;
use shared::scenario::Scenario;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use transport::time::mono_ns;

/// Seconds before the first fault, and given to each fault to recover before the next.
const WARMUP_S: f64 = 3.0;
const SETTLE_S: f64 = 2.0;
/// How often memory and /dev/shm are sampled.
const SAMPLE_EVERY: Duration = Duration::from_secs(5);

/// Resident memory of each role (kB); `agent` is the largest agent.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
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

fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

/// Whether process `pid` has a handler installed for signal `sig` (`SigCgt` in
/// /proc/PID/status). A freshly restarted agent has none for a moment, and SIGUSR1/2
/// would then kill it instead of injecting a fault.
fn catches(pid: u32, sig: Signal) -> bool {
    let Ok(s) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return false;
    };
    s.lines()
        .find_map(|l| l.strip_prefix("SigCgt:"))
        .and_then(|m| u64::from_str_radix(m.trim(), 16).ok())
        .is_some_and(|mask| mask & (1u64 << (sig as i32 - 1)) != 0)
}

fn sample_rss(swarm: &Swarm) -> Rss {
    let of = |r: Role| swarm.pid_of(r).and_then(rss_kb).unwrap_or(0);
    Rss {
        world: of(Role::World),
        navigator: of(Role::Navigator),
        agent: (0..swarm.cfg.n as u32)
            .map(|i| of(Role::Agent(i)))
            .max()
            .unwrap_or(0),
        launcher: rss_kb(std::process::id()).unwrap_or(0),
    }
}

/// Faults injected as the run goes, and what the launcher saw.
struct Soak {
    plan: Vec<Planned>,
    next: usize,
    dt_ns: u64,
    dt: f64,
    start_ns: Option<u64>,
    events_path: PathBuf,
    events: Option<std::fs::File>,
    write_errors: u64,
    /// A stall or slow phase in progress: (plan index, ends at run second, pid).
    holding: Option<(usize, f64, u32)>,
    /// Pids we killed on purpose.
    killed: BTreeSet<u32>,
    corrupted: BTreeMap<u32, u32>,
    injected: BTreeMap<String, u64>,
    skipped: Vec<String>,
    unplanned_exits: Vec<String>,
    restart_errors: Vec<String>,
    world_killed: Option<(Instant, u64)>,
    last_progress: Option<(Instant, u64)>,
    progress_ticks: Vec<(Instant, u64)>,
    progress: Progress,
    total_ticks: u64,
    show: bool,
    line: String,
    rss_start: Option<Rss>,
    rss_end: Option<Rss>,
    shm_start: Option<usize>,
    shm_running_end: Option<usize>,
    last_sample: Option<Instant>,
    /// Run second of the last injection.
    last_injected: Option<f64>,
    duration: f64,
    run_id: String,
}

impl Soak {
    fn run_s(&self) -> Option<f64> {
        let s = self.start_ns?;
        Some(mono_ns().saturating_sub(s) as f64 / 1e9)
    }

    fn tick_now(&self) -> u64 {
        self.start_ns
            .map_or(0, |s| mono_ns().saturating_sub(s) / self.dt_ns.max(1))
    }

    /// Append one whole line to events.jsonl with a single `write()` (O_APPEND: the
    /// world appends its own lines to the same file, never over ours).
    fn log(&mut self, e: Event) {
        if self.events.is_none() {
            match std::fs::OpenOptions::new()
                .append(true)
                .open(&self.events_path)
            {
                Ok(f) => self.events = Some(f),
                Err(e) => {
                    self.write_errors += 1;
                    tracing::error!("opening {}: {e}", self.events_path.display());
                    return;
                }
            }
        }
        let line = e.to_json() + "\n";
        if let Some(f) = &mut self.events {
            if let Err(e) = f.write_all(line.as_bytes()) {
                self.write_errors += 1;
                tracing::error!("writing {}: {e}", self.events_path.display());
            }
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
        match swarm.pid_of(Role::Agent(f.agent.unwrap_or(0))) {
            Some(pid) => catches(pid, sig),
            None => false,
        }
    }

    fn inject(&mut self, swarm: &mut Swarm, idx: usize) {
        let f = self.plan[idx].clone();
        let role = match (f.kind, f.agent) {
            (FaultKind::KillNavigator, _) => Role::Navigator,
            (FaultKind::KillWorld, _) => Role::World,
            (_, Some(i)) => Role::Agent(i),
            (_, None) => return,
        };
        let Some(pid) = swarm.pid_of(role) else {
            self.skipped.push(format!(
                "{} at {:.1} s: {} not running",
                f.kind,
                f.at,
                role.label()
            ));
            return;
        };
        let target = role.label();
        let (sig, detail) = match f.kind {
            FaultKind::KillAgent | FaultKind::KillNavigator | FaultKind::KillWorld => {
                (Signal::SIGKILL, format!("SIGKILL pid {pid}"))
            }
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
        };
        // Logged before the signal: a killed world cannot lose its own kill.
        self.fault_event(f.kind, target.clone(), detail);
        if f.kind == FaultKind::KillWorld {
            self.world_killed = Some((Instant::now(), self.tick_now()));
        }
        if matches!(f.kind, FaultKind::KillAgent | FaultKind::KillNavigator) {
            self.killed.insert(pid);
        }
        if let Err(e) = swarm.signal(role, sig) {
            self.skipped
                .push(format!("{} at {:.1} s: {e:#}", f.kind, f.at));
            return;
        }
        *self.injected.entry(f.kind.name().into()).or_default() += 1;
        self.last_injected = self.run_s();
        if matches!(f.kind, FaultKind::StallAgent | FaultKind::SlowAgent) {
            let now = self.run_s().unwrap_or(f.at);
            self.holding = Some((idx, now + f.hold, pid));
        }
    }

    /// End a stall (SIGCONT) or a slow phase (SIGUSR2 again).
    fn release(&mut self, swarm: &mut Swarm) {
        let Some((idx, _, pid)) = self.holding.take() else {
            return;
        };
        let f = self.plan[idx].clone();
        let role = Role::Agent(f.agent.unwrap_or(0));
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
            self.skipped.push(format!("ending {}: {e:#}", f.kind));
        }
    }

    fn sample(&mut self, swarm: &Swarm, first: bool) {
        let rss = sample_rss(swarm);
        let shm = transport::clean::shm_files_of_run(&self.run_id).len();
        if first {
            self.rss_start = Some(rss.clone());
            self.shm_start = Some(shm);
        }
        self.rss_end = Some(rss);
        self.shm_running_end = Some(shm);
        self.last_sample = Some(Instant::now());
    }
}

impl Supervisor for Soak {
    fn on_progress(&mut self, line: &str) {
        if self.start_ns.is_none() {
            self.start_ns = progress_field(line, "start_ns").and_then(|v| v.parse().ok());
        }
        if let Some(t) = progress_field(line, "tick").and_then(|v| v.parse().ok()) {
            let now = Instant::now();
            self.last_progress = Some((now, t));
            self.progress_ticks.push((now, t));
            if self.progress_ticks.len() > 16 {
                self.progress_ticks.remove(0);
            }
        }
        self.line = line.to_string();
    }

    fn round(&mut self, swarm: &mut Swarm, _tick: Option<u64>) -> Option<String> {
        let now = self.run_s()?;
        if let Some((_, until, _)) = self.holding {
            if now >= until {
                self.release(swarm);
            }
        }
        if self.holding.is_none() && self.world_killed.is_none() {
            if let Some(f) = self.plan.get(self.next) {
                let late = now - f.at;
                let idx = self.next;
                // Wait (up to 30 s) for a restarted target to be ready; then inject anyway
                // and let the check report it.
                if late >= 0.0 && (self.ready(swarm, idx) || late > 30.0) {
                    self.next += 1;
                    self.inject(swarm, idx);
                }
            }
        }
        // Memory and /dev/shm: first after the warm-up, then every few seconds while the
        // swarm is whole (the last sample before the end is the "end" figure).
        // Not while a fault is fresh: a restart in progress briefly has a process fewer
        // (or a dead node's files not yet removed), which is not what we measure.
        let quiet = self.holding.is_none()
            && self
                .last_injected
                .is_none_or(|t| now - t >= SETTLE_S * 0.75);
        if self.world_killed.is_none() && now < self.duration - 0.5 && quiet {
            let due = self.last_sample.is_none_or(|t| t.elapsed() >= SAMPLE_EVERY);
            if (self.rss_start.is_none() && now >= WARMUP_S.min(self.duration / 2.0))
                || (self.rss_start.is_some() && due)
            {
                let first = self.rss_start.is_none();
                self.sample(swarm, first);
            }
        }
        if self.show {
            let f = |k| progress_field(&self.line, k).unwrap_or("?").to_string();
            let injected: u64 = self.injected.values().sum();
            let extra = format!(
                "ticks {} misses {} rejected {} faults {injected} min_d {} contacts {}",
                f("tick"),
                f("misses"),
                f("rejected"),
                f("min_distance"),
                f("contacts")
            );
            let done = self.last_progress.map_or(0, |p| p.1);
            self.progress.update(done, self.total_ticks, &extra);
        }
        None
    }

    fn on_exit(&mut self, swarm: &mut Swarm, role: Role, pid: u32, status: &str) -> bool {
        let tick = self.tick_now();
        self.log(Event::ProcessExit {
            tick,
            t: tick as f64 * self.dt,
            role: role.name().into(),
            id: role.id(),
            pid,
            status: status.into(),
        });
        if !self.killed.remove(&pid) {
            self.unplanned_exits.push(format!(
                "{} (pid {pid}) {status} at tick {tick}",
                role.label()
            ));
        }
        if role == Role::World || self.world_killed.is_some() {
            return false;
        }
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
                true
            }
            Err(e) => {
                self.restart_errors
                    .push(format!("restarting {}: {e:#}", role.label()));
                false
            }
        }
    }

    fn on_stop(&mut self, swarm: &mut Swarm) {
        // Never leave a stopped agent behind: it could not even take a SIGTERM.
        self.release(swarm);
        self.progress.finish();
    }
}

/// One named invariant and whether it held.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub name: String,
    pub ok: bool,
    pub detail: String,
}

/// `soak.json`.
#[derive(Debug, Serialize)]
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

fn dur_arg(name: &str, v: &str) -> Result<f64, Failure> {
    chaos::parse_duration(v).map_err(|e| Failure::bad_input(anyhow!("{name}: {e}")))
}

/// Memory may settle in (page cache of the iceoryx2 segments, buffers) but not keep
/// growing: the end may exceed the start by a quarter or 8 MB, whichever is more.
fn rss_grew(start: u64, end: u64) -> bool {
    end > start + (start / 4).max(8 * 1024)
}

pub fn soak(a: &SoakArgs) -> CmdResult {
    let duration = dur_arg("--duration", &a.duration)?;
    if duration <= 0.0 {
        return Err(Failure::bad_input(anyhow!("--duration must be > 0")));
    }
    let stall_for = dur_arg("--stall-for", &a.stall_for)?;
    let slow_for = dur_arg("--slow-for", &a.slow_for)?;
    let spec = ChaosSpec::parse(&a.chaos).map_err(Failure::bad_input)?;
    let mut sets = a.set.clone();
    sets.push(format!("run.duration={duration:?}"));
    if let Some(r) = a.rate {
        if !(r.is_finite() && r > 0.0 && r <= 10_000.0) {
            return Err(Failure::bad_input(anyhow!(
                "--rate {r}: must be a tick rate in Hz, > 0 and <= 10000"
            )));
        }
        sets.push(format!("run.dt={:?}", 1.0 / r));
    }
    if let Some(k) = a.record_every {
        sets.push(format!("run.record_every={k}"));
    }
    let s: Scenario = load::parse(&a.scenario, &sets)?;
    for (name, v) in [("--watchdog", a.watchdog), ("--brake-tau", a.brake_tau)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Failure::bad_input(anyhow!("{name} must be > 0, not {v}")));
        }
    }
    a.wait
        .parse::<transport::wait::Wait>()
        .map_err(Failure::bad_input)?;
    let placement = Placement::parse(&a.placement).map_err(Failure::bad_input)?;
    let run_id = crate::cmd_run::run_id_arg(a.run_id.as_deref())?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("soak", &s.name));
    let plan = chaos::plan(
        &spec,
        &PlanParams {
            duration,
            agents: s.n(),
            seed: a.seed,
            stall_for,
            slow_for,
            warmup: WARMUP_S,
            settle: SETTLE_S,
        },
    );
    let scenario_file = prepare_out(&out, &s)?;
    // The plan first, so a soak killed half-way still says what it was going to do.
    let plan_json: Vec<serde_json::Value> = plan
        .iter()
        .map(|f| {
            serde_json::json!({"at_s": f.at, "fault": f.kind.name(), "agent": f.agent, "hold_s": f.hold})
        })
        .collect();
    std::fs::write(
        out.join("chaos-plan.json"),
        serde_json::to_string_pretty(&serde_json::json!({
            "seed": a.seed, "chaos": a.chaos, "duration_s": duration, "faults": plan_json
        }))? + "\n",
    )?;
    // The agents' injected compute delay: three ticks, so every command is late.
    let slow_us = ((3.0 * s.dt * 1e6).round() as u64).max(1000);
    let cfg = LaunchConfig {
        run_id: run_id.clone(),
        scenario_file,
        out: out.clone(),
        n: s.n(),
        mode: "realtime".into(),
        wait: a.wait.clone(),
        placement,
        log_level: a.log_level.clone(),
        start_timeout: a.start_timeout,
        world_args: vec![
            "--watchdog".into(),
            a.watchdog.to_string(),
            "--brake-tau".into(),
            a.brake_tau.to_string(),
        ],
        agent_args: (0..s.n() as u32)
            .map(|i| (i, vec!["--slow-us".into(), slow_us.to_string()]))
            .collect(),
    };
    let mut planned: BTreeMap<String, u64> = BTreeMap::new();
    for f in &plan {
        *planned.entry(f.kind.name().into()).or_default() += 1;
    }
    eprintln!(
        "swarm: soak {} for {duration} s at {:.0} Hz, {} fault(s) planned (seed {}), run folder {}",
        s.name,
        1.0 / s.dt,
        plan.len(),
        a.seed,
        out.display()
    );
    let mut sup = Soak {
        plan,
        next: 0,
        dt_ns: (s.dt * 1e9).round() as u64,
        dt: s.dt,
        start_ns: None,
        events_path: out.join("events.jsonl"),
        events: None,
        write_errors: 0,
        holding: None,
        killed: BTreeSet::new(),
        corrupted: BTreeMap::new(),
        injected: BTreeMap::new(),
        skipped: Vec::new(),
        unplanned_exits: Vec::new(),
        restart_errors: Vec::new(),
        world_killed: None,
        last_progress: None,
        progress_ticks: Vec::new(),
        progress: Progress::new("soak"),
        total_ticks: s.ticks,
        show: !a.json,
        line: String::new(),
        rss_start: None,
        rss_end: None,
        shm_start: None,
        shm_running_end: None,
        last_sample: None,
        last_injected: None,
        duration,
        run_id: run_id.clone(),
    };
    let started = Instant::now();
    let outcome = execute(cfg, &s, &mut sup, false)?;
    let stop_s = sup
        .world_killed
        .map(|(t, _)| outcome.all_stopped.duration_since(t).as_secs_f64());
    let report = judge(a, &s, &sup, &outcome, &planned, duration, stop_s, started);
    let path = out.join("soak.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{}", human(&report));
    }
    let interrupted = outcome.code == exit::INTERRUPTED;
    if interrupted {
        eprintln!("swarm: soak interrupted; the report covers the run up to the signal");
    }
    let code = if interrupted {
        exit::INTERRUPTED
    } else if report.ok {
        exit::OK
    } else {
        exit::FAILED
    };
    Ok(crate::cmd_plot::after_run(&out, a.figures, code, a.json))
}

#[allow(clippy::too_many_arguments)]
fn judge(
    a: &SoakArgs,
    s: &Scenario,
    sup: &Soak,
    o: &crate::cmd_run::RunOutcome,
    planned: &BTreeMap<String, u64>,
    duration: f64,
    stop_s: Option<f64>,
    started: Instant,
) -> SoakReport {
    let n = s.n();
    let window = (0.1 / s.dt).ceil() as u64 + transport::services::REFERENCE_LEAD + 3;
    let an: Analysis = soak_check::analyse(&o.out, n, s.ticks, s.record_every, window);
    let mut checks: Vec<Check> = Vec::new();
    let mut check = |name: &str, ok: bool, detail: String| {
        checks.push(Check {
            name: name.into(),
            ok,
            detail,
        })
    };
    let interrupted = o.code == exit::INTERRUPTED;
    let world_killed = sup.world_killed.is_some();

    // Ticks: each recorded tick once, none missing, up to the end (or the world's kill).
    let (ticks_expected, last_needed) = match sup.world_killed {
        Some((at, tick)) => {
            // The world flushes at least once a second: everything it finished more than
            // a second before its kill must be on disk.
            let seen = sup
                .progress_ticks
                .iter()
                .rev()
                .find(|(t, _)| at.duration_since(*t) >= Duration::from_secs(1))
                .map(|p| p.1);
            (tick + 1, seen)
        }
        None if interrupted => (s.ticks + 1, None),
        None => (s.ticks + 1, Some(s.ticks)),
    };
    // A run cut short must hold every recorded tick up to its last one (checked as
    // "missing"); a complete run every recorded tick of the scenario.
    let records_expected = if interrupted || world_killed {
        an.records as u64
    } else {
        (0..=s.ticks)
            .filter(|k| k % s.record_every.max(1) == 0 || *k == s.ticks)
            .count() as u64
    };
    let last = an.last_tick.unwrap_or(0);
    check(
        "every recorded tick present once",
        an.duplicated_ticks.is_empty()
            && an.missing_ticks.is_empty()
            && an.first_tick == Some(0)
            && an.records as u64 == records_expected,
        format!(
            "{} recorded of {records_expected} expected (every {} tick(s)), {} duplicated, {} missing{}",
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
            "log reaches the last tick",
            last + s.record_every.max(1) > need,
            format!("last recorded tick {last}, needed {need}"),
        );
    }
    check(
        "trajectory complete",
        an.trajectory_bad_ticks.is_empty() && an.trajectory_rows > 0,
        format!(
            "{} rows, {} tick(s) without {n} rows",
            an.trajectory_rows,
            an.trajectory_bad_ticks.len()
        ),
    );
    check(
        "log readable",
        an.unreadable_lines.is_empty(),
        if an.unreadable_lines.is_empty() {
            format!("torn last line dropped in: {:?}", an.torn_last_lines)
        } else {
            format!(
                "{} unreadable line(s), first: {}",
                an.unreadable_lines.len(),
                an.unreadable_lines[0]
            )
        },
    );
    check(
        "no non-finite value reached the state",
        an.non_finite_values == 0,
        format!(
            "{} non-finite value(s) in trajectory.csv; {} non-finite command(s) rejected",
            an.non_finite_values, an.rejected_non_finite
        ),
    );

    // Faults: every injection logged and recovered.
    let mut recovered: BTreeMap<String, u64> = BTreeMap::new();
    let mut logged: BTreeMap<String, u64> = BTreeMap::new();
    let mut worst = (0.0f64, None::<String>);
    let mut sum = 0.0;
    let mut count = 0u64;
    let mut not_recovered = Vec::new();
    for f in &an.faults {
        *logged.entry(f.kind.name().into()).or_default() += 1;
        if f.kind == FaultKind::KillWorld {
            continue;
        }
        match (f.end_tick, f.recovered_tick) {
            (Some(end), Some(r)) => {
                *recovered.entry(f.kind.name().into()).or_default() += 1;
                let secs = r.saturating_sub(end) as f64 * s.dt;
                sum += secs;
                count += 1;
                if secs >= worst.0 {
                    worst = (
                        secs,
                        Some(format!(
                            "{} {} at tick {}: whole again at tick {r}",
                            f.kind,
                            f.agent.map_or(String::new(), |i| format!("agent {i}")),
                            f.tick
                        )),
                    );
                }
            }
            _ => not_recovered.push(format!(
                "{} {}at tick {}",
                f.kind,
                f.agent.map_or(String::new(), |i| format!("agent {i} ")),
                f.tick
            )),
        }
    }
    // The world's kill is recovered when the rest stopped cleanly and nothing was left.
    let processes_left: Vec<u32> = o
        .summary
        .processes
        .iter()
        .flatten()
        .map(|p| p.pid)
        .filter(|&p| transport::process::alive(p))
        .collect();
    let shm_end = transport::clean::shm_files_of_run(&sup.run_id).len();
    if world_killed {
        let clean = processes_left.is_empty() && shm_end == 0;
        check(
            "world kill: the rest stopped cleanly",
            clean,
            format!(
                "stopped in {:.2} s, {} process(es) and {shm_end} /dev/shm file(s) left",
                stop_s.unwrap_or(0.0),
                processes_left.len()
            ),
        );
        if clean {
            *recovered.entry("kill-world".into()).or_default() += 1;
        }
    }
    check(
        "every fault injected as planned and logged",
        sup.skipped.is_empty()
            && sup.write_errors == 0
            && (interrupted || world_killed || sup.injected == *planned)
            && logged == sup.injected,
        format!(
            "planned {planned:?}, injected {:?}, logged {logged:?}{}{}",
            sup.injected,
            if sup.skipped.is_empty() {
                String::new()
            } else {
                format!(", skipped: {}", sup.skipped.join("; "))
            },
            if sup.write_errors > 0 {
                format!(", {} event write error(s)", sup.write_errors)
            } else {
                String::new()
            }
        ),
    );
    check(
        "every fault recovered",
        not_recovered.is_empty() && recovered == sup.injected,
        if not_recovered.is_empty() {
            format!("recovered {recovered:?}")
        } else {
            format!("not recovered: {}", not_recovered.join("; "))
        },
    );
    check(
        "no agent left on the failsafe",
        an.still_lost.is_empty(),
        format!(
            "failsafe engaged {} time(s), released {}; still lost: {:?}",
            an.agents_lost, an.agents_recovered, an.still_lost
        ),
    );
    check(
        "no process died unplanned",
        sup.unplanned_exits.is_empty() && sup.restart_errors.is_empty(),
        if sup.unplanned_exits.is_empty() && sup.restart_errors.is_empty() {
            format!("{} restart(s), all of injected kills", an.process_starts)
        } else {
            [sup.unplanned_exits.clone(), sup.restart_errors.clone()]
                .concat()
                .join("; ")
        },
    );
    if let (Some(w), false) = (o.summary.deadline_misses, world_killed || interrupted) {
        check(
            "events match the world's counts",
            w == an.deadline_misses && o.summary.rejected_commands == Some(an.rejected_commands),
            format!(
                "deadline misses: world {w}, log {}; rejected: world {:?}, log {}",
                an.deadline_misses, o.summary.rejected_commands, an.rejected_commands
            ),
        );
    }

    // Resources.
    let rss_start = sup.rss_start.clone().unwrap_or_default();
    let rss_end = sup.rss_end.clone().unwrap_or_default();
    let grew: Vec<String> = [
        ("world", rss_start.world, rss_end.world),
        ("navigator", rss_start.navigator, rss_end.navigator),
        ("agent", rss_start.agent, rss_end.agent),
        ("launcher", rss_start.launcher, rss_end.launcher),
    ]
    .iter()
    .filter(|(_, a, b)| rss_grew(*a, *b))
    .map(|(r, a, b)| format!("{r} {a} -> {b} kB"))
    .collect();
    check(
        "memory bounded",
        grew.is_empty() && sup.rss_start.is_some(),
        if grew.is_empty() {
            format!("start {rss_start}, end {rss_end} (kB)")
        } else {
            format!("grew: {}", grew.join(", "))
        },
    );
    let shm_start = sup.shm_start.unwrap_or(0);
    let shm_running_end = sup.shm_running_end.unwrap_or(0);
    check(
        "no shared-memory files left behind",
        shm_end == 0 && shm_running_end <= shm_start && processes_left.is_empty(),
        format!(
            "/dev/shm files of the run: {shm_start} at start, {shm_running_end} before the end, {shm_end} after; {} process(es) left",
            processes_left.len()
        ),
    );
    let ok = checks.iter().all(|c| c.ok) && !interrupted;
    let mut faults_recovered = recovered;
    for k in sup.injected.keys() {
        faults_recovered.entry(k.clone()).or_insert(0);
    }
    SoakReport {
        ok,
        scenario: s.name.clone(),
        seed: a.seed,
        chaos: a.chaos.clone(),
        duration_s: duration,
        rate_hz: 1.0 / s.dt,
        agents: n,
        wall_s: started.elapsed().as_secs_f64(),
        run_id: sup.run_id.clone(),
        ticks_expected,
        record_every: s.record_every,
        records_expected,
        ticks_recorded: an.records as u64,
        ticks_duplicated: an.duplicated_ticks.len() as u64,
        ticks_missing: an.missing_ticks.len() as u64,
        faults_planned: planned.clone(),
        faults_injected: sup.injected.clone(),
        faults_recovered,
        worst_recovery_s: worst.0,
        worst_recovery: worst.1,
        mean_recovery_s: if count > 0 { sum / count as f64 } else { 0.0 },
        deadline_misses: an.deadline_misses,
        rejected_commands: an.rejected_commands,
        non_finite_in_state: an.non_finite_values as u64,
        contacts: an.contacts,
        min_distance: min_distance(o, &sup.line, an.min_distance),
        failsafe_engaged: an.agents_lost,
        failsafe_released: an.agents_recovered,
        process_restarts: an.process_starts,
        unplanned_exits: sup.unplanned_exits.clone(),
        rss_start_kb: rss_start,
        rss_end_kb: rss_end,
        shm_files_start: shm_start,
        shm_files_running_end: shm_running_end,
        shm_files_end: shm_end,
        interrupted,
        world_killed,
        world_kill_stop_s: stop_s,
        checks,
        out: o.out.clone(),
    }
}

/// The world's minimum over every tick (its summary, else its last progress line), and
/// never above the minimum of the recorded ticks.
fn min_distance(o: &crate::cmd_run::RunOutcome, line: &str, recorded: f64) -> f64 {
    let world = if o.summary.min_distance.is_finite() {
        o.summary.min_distance
    } else {
        progress_field(line, "min_distance")
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::INFINITY)
    };
    world.min(recorded)
}

fn human(r: &SoakReport) -> String {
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
    s += &format!("  report         {}", r.out.join("soak.json").display());
    s
}
