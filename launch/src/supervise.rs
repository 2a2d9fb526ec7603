//! The supervision loop of a run: start the processes, watch them until the world ends
//! (or a process dies, a signal arrives, a time limit passes, or the supervisor asks to
//! stop), run the stop sequence, remove the run's shared-memory files. A [`Supervisor`]
//! adds what a command needs on top: progress display, restarts, fault injection.

use crate::config::LaunchConfig;
use crate::external::ExternalWatch;
use crate::reap::Cpu;
use crate::role::{describe_with_log, Role};
use crate::swarm::{Ended, Swarm};
use anyhow::{Context, Result};
use contract::progress::Progress;
use contract::summary::ProcessInfo;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

/// How often the loop looks at the processes.
const ROUND: Duration = Duration::from_millis(10);

/// What a command adds to the supervision of its run. Every method has a default that
/// does nothing.
pub trait Supervisor {
    /// Called every round while the world runs; `Some(reason)` stops the run as failed.
    fn round(&mut self, _swarm: &mut Swarm) -> Option<String> {
        None
    }
    /// A process other than the world ended unexpectedly (`what` says how); return true
    /// if the supervisor handled it (restarted it), false to stop the run as failed.
    fn on_exit(&mut self, _swarm: &mut Swarm, _ended: &Ended, _what: &str) -> bool {
        false
    }
    /// The world's newest progress report.
    fn on_progress(&mut self, _p: &Progress) {}
    /// The run is ending (any reason), before the processes are stopped.
    fn on_stop(&mut self, _swarm: &mut Swarm) {}
}

/// A supervisor that adds nothing.
pub struct Unsupervised;

impl Supervisor for Unsupervised {}

/// How a supervised run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ending {
    /// The world completed the run.
    Complete,
    /// A process died, a time limit passed or the supervisor stopped it: why.
    Failed(String),
    /// The launcher received this signal (SIGINT or SIGTERM).
    Signalled(i32),
}

impl Ending {
    /// Why the run stopped early, if it did.
    pub fn reason(&self) -> Option<String> {
        match self {
            Ending::Complete => None,
            Ending::Failed(f) => Some(f.clone()),
            Ending::Signalled(s) => Some(format!("stopped by {}", transport::signals::name(*s))),
        }
    }
}

/// The outcome of one supervised run.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub ending: Ending,
    /// Every process that took part.
    pub processes: Vec<ProcessInfo>,
    /// CPU seconds per role.
    pub cpu: Cpu,
    pub started: Instant,
    /// When the last process of the run was reaped.
    pub all_stopped: Instant,
    /// The host's steal time from the start to `all_stopped`, percent of all CPU time.
    pub steal_percent: Option<f64>,
    /// The kernel threads kept off the swarm's CPUs during the run (`None`: not done).
    pub kernel_threads_moved: Option<Vec<String>>,
    /// The processes' placement (`default`, `split`, `one-core`), `auto` resolved.
    pub placement: String,
}

/// The CPUs every role of `cfg` is pinned to, when that leaves one of the online CPUs
/// free (`one-core` on two or more).
fn swarm_cpus(cfg: &LaunchConfig) -> Option<Vec<usize>> {
    let online = std::fs::read_to_string("/sys/devices/system/cpu/online")
        .ok()
        .and_then(|s| transport::time::parse_cpus(s.trim()).ok())
        .or_else(|| transport::time::allowed_cpus().ok())?;
    let p = &cfg.placement;
    let roles = [
        p.world.as_deref(),
        p.navigator.as_deref(),
        p.agents.as_deref(),
    ];
    crate::kthreads::swarm_cpus(&roles, &online)
}

/// Keep the kernel's movable threads off `cpus`, a realtime run's own, where `cfg` asks
/// for it; says so (or why not) in a line on stderr.
fn steer_kernel_threads(cfg: &LaunchConfig, cpus: &[usize]) -> Option<crate::kthreads::Steering> {
    if cfg.mode != crate::Mode::Realtime || !cfg.steer_kernel_threads {
        return None;
    }
    let s = crate::kthreads::steer(cpus);
    eprintln!("{}", s.line(cpus));
    Some(s)
}

/// Start the run of `cfg`, supervise it to the end, stop everything and clean up.
/// `limit`: the run fails if it is still going after this long.
pub fn supervise(
    cfg: LaunchConfig,
    sup: &mut dyn Supervisor,
    limit: Option<Duration>,
) -> Result<Outcome> {
    transport::signals::install();
    let run_id = cfg.run_id.clone();
    for r in transport::clean::clean_stale(Some(run_id.as_str()), Duration::from_secs(30)) {
        eprintln!("swarm: cleaned stale {r}");
    }
    let started = Instant::now();
    let cpu_times = transport::steal::CpuTimes::read();
    let mut external = ExternalWatch::new(&cfg);
    if external.is_some() {
        eprint!("{}", crate::external::instructions(&cfg));
    }
    let cpus = swarm_cpus(&cfg);
    let steering = cpus.as_deref().and_then(|c| steer_kernel_threads(&cfg, c));
    let placement = cfg.placement.name.clone();
    let kernel_threads_moved = steering.as_ref().and_then(|s| s.names());
    // Before the start: the threads reading the children's output inherit it, and every
    // child pins itself to its role's CPUs.
    let aside = cpus.as_deref().and_then(crate::aside::step_aside);
    let mut swarm = Swarm::start(cfg)?;
    let mut w = Watch::default();
    loop {
        if let Some(p) = swarm.poll_progress() {
            sup.on_progress(&p);
            w.last_progress = Some(p);
        }
        for e in swarm.reap() {
            w.ended(&mut swarm, sup, &e);
        }
        if w.world.is_none() {
            if let Some(reason) = sup.round(&mut swarm) {
                w.fail(reason);
            }
            if let Some(reason) = external.as_mut().and_then(ExternalWatch::round) {
                w.fail(reason);
            }
            if let Some(l) = limit.filter(|l| started.elapsed() > *l) {
                w.fail(format!(
                    "still running after {:.0} s (world's last progress: {})",
                    l.as_secs_f64(),
                    w.last_progress
                        .map_or("none".into(), |p| format!("tick {} of {}", p.tick, p.ticks))
                ));
            }
            if let Some(sig) = transport::signals::received() {
                w.signalled.get_or_insert(sig);
            }
        }
        if w.world.is_some() || w.failure.is_some() || w.signalled.is_some() {
            sup.on_stop(&mut swarm);
            break;
        }
        std::thread::sleep(ROUND);
    }
    // A world that gave up waiting for its peers before any tick: if an external agent
    // never connected, that is why (the world's own timer may run out first).
    if let (Some(f), None) = (&w.failure, &w.last_progress) {
        let never = external.as_ref().and_then(ExternalWatch::never_seen);
        if let Some(never) = never.filter(|n| n != f) {
            w.failure = Some(format!("{never}; {f}"));
        }
    }
    let early = w.failure.is_some() || w.signalled.is_some();
    swarm.stop(early);
    // Whatever ended during the stop sequence is the run's end, not a failure.
    let all_stopped = Instant::now();
    let steal_percent = transport::steal::steal_percent_since(cpu_times);
    let processes = swarm.history().to_vec();
    let cpu = swarm.cpu();
    drop(swarm);
    drop(aside); // the launcher's thread too
    drop(steering); // the kernel's threads get their CPUs back
    drop(external); // its node is the launcher's only part of the run
    let cleaned = transport::clean::clean_run(run_id.as_str())
        .with_context(|| format!("cleaning run {run_id}"))?;
    tracing::info!(files = cleaned.files_removed, "cleaned");
    let left = transport::clean::shm_files_of_run(run_id.as_str());
    if !left.is_empty() {
        eprintln!(
            "swarm: warning: {} shared-memory file(s) of run {run_id} remain in /dev/shm",
            left.len()
        );
    }
    let ending = match (w.signalled, w.failure) {
        (Some(sig), _) => Ending::Signalled(sig),
        (None, Some(f)) => Ending::Failed(f),
        (None, None) => Ending::Complete,
    };
    Ok(Outcome {
        ending,
        processes,
        cpu,
        started,
        all_stopped,
        steal_percent,
        kernel_threads_moved,
        placement,
    })
}

/// What the loop has seen so far.
#[derive(Default)]
struct Watch {
    world: Option<ExitStatus>,
    failure: Option<String>,
    signalled: Option<i32>,
    last_progress: Option<Progress>,
}

impl Watch {
    fn fail(&mut self, reason: String) {
        self.failure.get_or_insert(reason);
    }

    fn stopping(&self) -> bool {
        self.world.is_some() || self.failure.is_some() || self.signalled.is_some()
    }

    /// A process ended: the world (on a far host: its link) ends the run; another one is
    /// the supervisor's to handle unless the run is ending anyway.
    fn ended(&mut self, swarm: &mut Swarm, sup: &mut dyn Supervisor, e: &Ended) {
        let log = crate::spawn::command_line(&swarm.cfg, e.role).log;
        let what = describe_with_log(e.status, &log);
        if e.role == swarm.cfg.main_role() {
            if !e.status.success() && self.failure.is_none() && self.signalled.is_none() {
                self.failure = Some(format!("{} (pid {}) {what}", e.role.label(), e.pid));
            }
            self.world = Some(e.status);
            return;
        }
        if e.status.success() || self.stopping() {
            return; // ended with the run
        }
        if e.role == Role::Viewer {
            // Watching is not part of the run: it goes on without its viewer.
            tracing::warn!(pid = e.pid, status = %what, "viewer ended; the run goes on");
            eprintln!(
                "swarm: viewer (pid {}) {what}; the run goes on without it (see {})",
                e.pid,
                log.display()
            );
            return;
        }
        tracing::warn!(role = e.role.label(), pid = e.pid, status = %what, "process ended during the run");
        if !sup.on_exit(swarm, e, &what) {
            self.fail(format!("{} (pid {}) {what}", e.role.label(), e.pid));
        }
    }
}
