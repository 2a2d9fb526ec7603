//! `swarm run`: the multi-process swarm. Starts world, navigator and n agents,
//! supervises them, stops them on a signal or a death, cleans up, reports.

use crate::cli::RunArgs;
use crate::progress::Progress;
use crate::{exit, load, CmdResult, Failure};
use anyhow::{anyhow, Context, Result};
use contract::summary::Summary;
use launch::{describe, progress_field, read_summary, LaunchConfig, Placement, Role, Swarm};
use shared::scenario::Scenario;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What to do when an agent process ends before the run does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnAgentExit {
    /// Stop the run (non-zero exit).
    Stop,
    /// Start a new agent process, which rejoins from the world's state.
    Restart,
}

/// The outcome of one supervised run.
pub struct RunOutcome {
    pub summary: Summary,
    pub code: u8,
    /// Why the run failed or stopped early, if it did.
    pub failure: Option<String>,
    pub out: PathBuf,
    /// When the last process of the run was reaped.
    pub all_stopped: Instant,
}

/// Called every supervision round (soak fault injection); may stop the run with a reason.
pub trait Supervisor {
    fn round(&mut self, _swarm: &mut Swarm, _tick: Option<u64>) -> Option<String> {
        None
    }
    /// A process ended unexpectedly; return true if the supervisor handled it (restarted).
    fn on_exit(&mut self, _swarm: &mut Swarm, _role: Role, _pid: u32, _status: &str) -> bool {
        false
    }
    /// The world's newest `progress ...` line.
    fn on_progress(&mut self, _line: &str) {}
    /// The run is ending (any reason), before the processes are stopped.
    fn on_stop(&mut self, _swarm: &mut Swarm) {}
}

pub struct Plain {
    pub on_agent_exit: OnAgentExit,
}

impl Supervisor for Plain {
    fn on_exit(&mut self, swarm: &mut Swarm, role: Role, _pid: u32, _status: &str) -> bool {
        if self.on_agent_exit == OnAgentExit::Restart && matches!(role, Role::Agent(_)) {
            match swarm.restart(role) {
                Ok(pid) => {
                    tracing::warn!(role = role.label(), pid, "restarted");
                    return true;
                }
                Err(e) => tracing::error!("restarting {}: {e:#}", role.label()),
            }
        }
        false
    }
}

/// Start the run's processes, supervise them to the end, clean up, patch the summary.
pub fn execute(
    cfg: LaunchConfig,
    scenario: &Scenario,
    sup: &mut dyn Supervisor,
    show_progress: bool,
) -> Result<RunOutcome> {
    transport::signals::install();
    for r in transport::clean::clean_stale(Some(&cfg.run_id), Duration::from_secs(30)) {
        eprintln!("swarm: cleaned stale {r}");
    }
    let out = cfg.out.clone();
    let run_id = cfg.run_id.clone();
    let mode = cfg.mode.clone();
    let start = Instant::now();
    let mut swarm = Swarm::start(cfg)?;
    let mut progress = Progress::new(&format!("run [{mode}]"));
    let mut failure: Option<String> = None;
    let mut signalled: Option<i32> = None;
    let mut world_status = None;
    let mut last_tick: Option<u64> = None;
    loop {
        if let Some(line) = swarm.poll_progress() {
            sup.on_progress(&line);
            last_tick = progress_field(&line, "tick").and_then(|t| t.parse().ok());
            if show_progress {
                let extra = format!(
                    "misses {} min_d {} contacts {}",
                    progress_field(&line, "misses").unwrap_or("?"),
                    progress_field(&line, "min_distance").unwrap_or("?"),
                    progress_field(&line, "contacts").unwrap_or("?")
                );
                progress.update(last_tick.unwrap_or(0), scenario.ticks, &extra);
            }
        }
        for (role, pid, st) in swarm.reap() {
            let what = describe(st);
            if role == Role::World {
                world_status = Some(st);
                if !st.success() && failure.is_none() && signalled.is_none() {
                    failure = Some(format!("world (pid {pid}) {what}"));
                }
                continue;
            }
            if st.success() || world_status.is_some() || failure.is_some() || signalled.is_some() {
                continue; // ended with the run
            }
            tracing::warn!(role = role.label(), pid, status = %what, "process ended during the run");
            eprintln!(
                "{}swarm: {} (pid {pid}) {what}",
                if show_progress { "\n" } else { "" },
                role.label()
            );
            if !sup.on_exit(&mut swarm, role, pid, &what) {
                failure = Some(format!("{} (pid {pid}) {what}", role.label()));
            }
        }
        if world_status.is_some() {
            sup.on_stop(&mut swarm);
            break;
        }
        if let Some(reason) = sup.round(&mut swarm, last_tick) {
            failure.get_or_insert(reason);
        }
        if let Some(sig) = transport::signals::received() {
            signalled = Some(sig);
        }
        if failure.is_some() || signalled.is_some() {
            sup.on_stop(&mut swarm);
            // The world writes what it has and says it was interrupted.
            let _ = swarm.signal(Role::World, nix::sys::signal::Signal::SIGTERM);
            let deadline = Instant::now() + Duration::from_millis(1500);
            while Instant::now() < deadline && swarm.pid_of(Role::World).is_some() {
                swarm.reap();
                std::thread::sleep(Duration::from_millis(5));
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    progress.finish();
    // Peers see the world's stop and end by themselves; stragglers get SIGTERM, then SIGKILL.
    let grace = if failure.is_none() && signalled.is_none() {
        Duration::from_secs(2)
    } else {
        Duration::from_millis(300)
    };
    if !swarm.wait_all(grace) {
        swarm.stop_all(Duration::from_millis(1000));
    }
    let all_stopped = Instant::now();
    let history = swarm.history.clone();
    drop(swarm);
    let cleaned =
        transport::clean::clean_run(&run_id).with_context(|| format!("cleaning run {run_id}"))?;
    let left = transport::clean::shm_files_of_run(&run_id);
    if !left.is_empty() {
        eprintln!(
            "swarm: warning: {} shared-memory file(s) of run {run_id} remain in /dev/shm",
            left.len()
        );
    }
    tracing::info!(files = cleaned.files_removed, "cleaned");

    let mut summary = read_summary(&out, scenario, &mode);
    summary.processes = Some(history);
    if summary.wall_seconds == 0.0 {
        summary.wall_seconds = start.elapsed().as_secs_f64();
    }
    let code = if let Some(sig) = signalled {
        summary.interrupted = Some(true);
        summary.interrupt_reason.get_or_insert(format!(
            "launcher received {}",
            transport::signals::name(sig)
        ));
        exit::INTERRUPTED
    } else if let Some(f) = &failure {
        summary.interrupted = Some(true);
        summary.interrupt_reason = Some(f.clone());
        exit::FAILED
    } else {
        exit::OK
    };
    world::record::write_summary(&out, &summary)?;
    Ok(RunOutcome {
        summary,
        code,
        failure: failure
            .or(signalled.map(|s| format!("stopped by {}", transport::signals::name(s)))),
        out,
        all_stopped,
    })
}

/// Write the resolved scenario where every process reads it.
pub fn prepare_out(out: &Path, s: &Scenario) -> Result<PathBuf> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("creating run folder {}", out.display()))?;
    let p = out.join("scenario.toml");
    std::fs::write(&p, s.resolved_toml()).with_context(|| format!("writing {}", p.display()))?;
    Ok(p)
}

pub fn parse_agent_delays(v: &[String], n: usize) -> Result<Vec<(u32, Vec<String>)>, Failure> {
    v.iter()
        .map(|d| {
            let (id, us) = d.split_once(':').ok_or_else(|| {
                Failure::bad_input(anyhow!("--agent-delay `{d}`: expected ID:MICROSECONDS"))
            })?;
            let id: u32 = id
                .parse()
                .map_err(|_| Failure::bad_input(anyhow!("--agent-delay `{d}`: bad agent id")))?;
            let us: u64 = us.parse().map_err(|_| {
                Failure::bad_input(anyhow!("--agent-delay `{d}`: bad microseconds"))
            })?;
            if id as usize >= n {
                return Err(Failure::bad_input(anyhow!(
                    "--agent-delay `{d}`: the scenario has {n} agents"
                )));
            }
            Ok((id, vec!["--delay-us".to_string(), us.to_string()]))
        })
        .collect()
}

/// The `--run-id` given (checked), or a fresh one.
pub fn run_id_arg(given: Option<&str>) -> Result<String, Failure> {
    match given {
        Some(id) => {
            transport::node::check_run_id(id).map_err(Failure::bad_input)?;
            Ok(id.to_string())
        }
        None => Ok(transport::node::new_run_id()),
    }
}

/// `auto`: hybrid in lockstep (fastest on 2 cores), block in realtime (least CPU, fewest misses).
pub fn resolve_wait(wait: &str, mode: &str) -> String {
    match (wait, mode) {
        ("auto", "lockstep") => "hybrid".into(),
        ("auto", _) => "block".into(),
        (w, _) => w.into(),
    }
}

pub fn run(a: &RunArgs) -> CmdResult {
    let s = load::load(&a.scenario)?;
    let mode = match a.mode.as_str() {
        "lockstep" | "realtime" => a.mode.clone(),
        o => {
            return Err(Failure::bad_input(anyhow!(
                "--mode `{o}`: lockstep or realtime"
            )))
        }
    };
    let wait = resolve_wait(&a.wait, &mode);
    wait.parse::<transport::wait::Wait>()
        .map_err(|e| Failure::bad_input(anyhow!("--wait: {e}")))?;
    let placement = Placement::parse(&a.placement).map_err(Failure::bad_input)?;
    let on_agent_exit = match a.on_agent_exit.as_str() {
        "stop" => OnAgentExit::Stop,
        "restart" => OnAgentExit::Restart,
        o => {
            return Err(Failure::bad_input(anyhow!(
                "--on-agent-exit `{o}`: stop or restart"
            )))
        }
    };
    let run_id = run_id_arg(a.run_id.as_deref())?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("run", &s.name));
    let scenario_file = prepare_out(&out, &s)?;
    let cfg = LaunchConfig {
        run_id,
        scenario_file,
        out: out.clone(),
        n: s.n(),
        mode,
        wait,
        placement,
        log_level: a.log_level.clone(),
        start_timeout: a.start_timeout,
        world_args: vec!["--watchdog".into(), a.watchdog.to_string()],
        agent_args: parse_agent_delays(&a.agent_delay, s.n())?,
    };
    let o = execute(cfg, &s, &mut Plain { on_agent_exit }, !a.json)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&o.summary)?);
    } else {
        println!("{}", o.summary.human());
        println!(
            "  processes      {} (world, navigator, {} agents)",
            o.summary.processes.as_ref().map_or(0, Vec::len),
            s.n()
        );
        println!("  run folder     {}", o.out.display());
    }
    if let Some(f) = &o.failure {
        eprintln!("swarm: run stopped: {f}");
    }
    Ok(crate::cmd_plot::after_run(
        &o.out, a.figures, o.code, a.json,
    ))
}
