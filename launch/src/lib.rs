//! Starting, supervising and stopping the processes of one multi-process run:
//! world, navigator and one agent per process. Shared by `run`, `bench` and `soak`.

pub mod child;

use anyhow::{anyhow, bail, Context, Result};
use contract::summary::{ProcessInfo, Summary};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// Which process of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    World,
    Navigator,
    Agent(u32),
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::World => "world",
            Role::Navigator => "navigator",
            Role::Agent(_) => "agent",
        }
    }
    pub fn id(self) -> Option<u32> {
        match self {
            Role::Agent(i) => Some(i),
            _ => None,
        }
    }
    pub fn label(self) -> String {
        match self {
            Role::Agent(i) => format!("agent {i}"),
            r => r.name().to_string(),
        }
    }
}

/// "exited with code 3" / "killed by SIGKILL".
pub fn describe(status: ExitStatus) -> String {
    if let Some(c) = status.code() {
        format!("exited with code {c}")
    } else if let Some(s) = status.signal() {
        format!("killed by {}", transport::signals::name(s))
    } else {
        "ended".into()
    }
}

/// Where the process binaries are: next to this executable.
pub fn binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the swarm executable")?;
    let dir = exe
        .parent()
        .ok_or_else(|| anyhow!("swarm executable has no folder"))?;
    let p = dir.join(name);
    if !p.exists() {
        bail!(
            "{} not found next to {} (build the whole workspace: cargo build --release)",
            name,
            exe.display()
        );
    }
    Ok(p)
}

/// CPU placement of the processes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Placement {
    pub name: String,
    pub world: Option<String>,
    pub navigator: Option<String>,
    pub agents: Option<String>,
}

impl Placement {
    /// `default` (the kernel decides), `split` (world and navigator on CPU 0, agents on
    /// the others), `one-core` (everything on CPU 0).
    pub fn parse(s: &str) -> Result<Self> {
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let p = |w: Option<&str>, n: Option<&str>, a: Option<&str>| Placement {
            name: s.to_string(),
            world: w.map(String::from),
            navigator: n.map(String::from),
            agents: a.map(String::from),
        };
        Ok(match s {
            "default" => p(None, None, None),
            "one-core" => p(Some("0"), Some("0"), Some("0")),
            "split" => {
                if cores < 2 {
                    bail!("placement `split` needs 2 or more CPUs; this machine has {cores}");
                }
                let rest = if cores == 2 {
                    "1".to_string()
                } else {
                    format!("1-{}", cores - 1)
                };
                Placement {
                    name: s.into(),
                    world: Some("0".into()),
                    navigator: Some("0".into()),
                    agents: Some(rest),
                }
            }
            o => bail!("unknown placement `{o}` (default, split, one-core)"),
        })
    }
}

/// How to start the processes of a run.
#[derive(Debug, Clone)]
pub struct LaunchConfig {
    pub run_id: String,
    pub scenario_file: PathBuf,
    pub out: PathBuf,
    pub n: usize,
    pub mode: String,
    pub wait: String,
    pub placement: Placement,
    pub log_level: Option<String>,
    pub start_timeout: f64,
    /// Extra world arguments (watchdog, ...).
    pub world_args: Vec<String>,
    /// Extra arguments per agent (test delays, ...).
    pub agent_args: Vec<(u32, Vec<String>)>,
}

pub struct Proc {
    pub role: Role,
    pub child: Child,
    pub pid: u32,
    pub status: Option<ExitStatus>,
}

/// The running processes of one run.
pub struct Swarm {
    pub cfg: LaunchConfig,
    pub procs: Vec<Proc>,
    pub history: Vec<ProcessInfo>,
    pub progress: Option<Receiver<String>>,
}

fn common_args(cfg: &LaunchConfig, cpus: &Option<String>) -> Vec<String> {
    let mut a = vec![
        "--scenario".into(),
        cfg.scenario_file.display().to_string(),
        "--run-id".into(),
        cfg.run_id.clone(),
        "--wait".into(),
        cfg.wait.clone(),
        "--start-timeout".into(),
        cfg.start_timeout.to_string(),
    ];
    if let Some(c) = cpus {
        a.push("--cpus".into());
        a.push(c.clone());
    }
    if let Some(l) = &cfg.log_level {
        a.push("--log-level".into());
        a.push(l.clone());
    }
    a
}

impl Swarm {
    fn spawn_one(&mut self, role: Role) -> Result<()> {
        let cfg = &self.cfg;
        let logs = cfg.out.join("logs");
        std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
        let (bin, mut args, log) = match role {
            Role::World => {
                let mut a = common_args(cfg, &cfg.placement.world);
                a.extend([
                    "--out".into(),
                    cfg.out.display().to_string(),
                    "--mode".into(),
                    cfg.mode.clone(),
                    "--progress".into(),
                ]);
                a.extend(cfg.world_args.iter().cloned());
                (binary("swarm-world")?, a, logs.join("world.log"))
            }
            Role::Navigator => (
                binary("swarm-navigator")?,
                common_args(cfg, &cfg.placement.navigator),
                logs.join("navigator.log"),
            ),
            Role::Agent(i) => {
                let mut a = common_args(cfg, &cfg.placement.agents);
                a.extend(["--id".into(), i.to_string()]);
                for (id, extra) in &cfg.agent_args {
                    if *id == i {
                        a.extend(extra.iter().cloned());
                    }
                }
                (
                    binary("swarm-agent")?,
                    a,
                    logs.join(format!("agent-{i}.log")),
                )
            }
        };
        if role != Role::World {
            args.extend(["--log-file".into(), log.display().to_string()]);
        }
        let errlog = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .with_context(|| format!("opening {}", log.display()))?;
        let mut cmd = Command::new(&bin);
        cmd.args(&args).stdin(Stdio::null()).stderr(errlog);
        cmd.stdout(if role == Role::World {
            Stdio::piped()
        } else {
            Stdio::null()
        });
        // SAFETY: pre_exec runs in the forked child before exec; prctl is async-signal-safe.
        unsafe {
            cmd.pre_exec(|| {
                // If the launcher dies (even by SIGKILL), its children are told to stop.
                let _ = nix::sys::prctl::set_pdeathsig(Signal::SIGTERM);
                Ok(())
            });
        }
        let mut child = cmd
            .spawn()
            .with_context(|| format!("starting {} ({})", role.label(), bin.display()))?;
        let pid = child.id();
        if role == Role::World {
            if let Some(out) = child.stdout.take() {
                let (tx, rx) = channel();
                std::thread::spawn(move || {
                    for line in BufReader::new(out).lines().map_while(Result::ok) {
                        if tx.send(line).is_err() {
                            break;
                        }
                    }
                });
                self.progress = Some(rx);
            }
        }
        tracing::info!(role = role.label(), pid, "started");
        self.history.push(ProcessInfo {
            role: role.name().into(),
            id: role.id(),
            pid,
        });
        self.procs.push(Proc {
            role,
            child,
            pid,
            status: None,
        });
        Ok(())
    }

    /// Start world, navigator and every agent.
    pub fn start(cfg: LaunchConfig) -> Result<Self> {
        let mut s = Swarm {
            cfg,
            procs: Vec::new(),
            history: Vec::new(),
            progress: None,
        };
        let n = s.cfg.n;
        let r = (|| {
            s.spawn_one(Role::World)?;
            s.spawn_one(Role::Navigator)?;
            for i in 0..n as u32 {
                s.spawn_one(Role::Agent(i))?;
            }
            Ok::<_, anyhow::Error>(())
        })();
        if let Err(e) = r {
            s.stop_all(Duration::from_secs(2));
            return Err(e);
        }
        s.write_processes()?;
        Ok(s)
    }

    /// Start a new process for a role whose process has ended (soak restarts).
    pub fn restart(&mut self, role: Role) -> Result<u32> {
        self.procs
            .retain(|p| !(p.role == role && p.status.is_some()));
        self.spawn_one(role)?;
        self.write_processes()?;
        Ok(self.procs.last().map(|p| p.pid).unwrap_or(0))
    }

    /// `processes.json`: every process that took part, written as soon as it is known.
    pub fn write_processes(&self) -> Result<()> {
        let p = self.cfg.out.join("processes.json");
        let tmp = self.cfg.out.join(".processes.json.tmp");
        std::fs::write(&tmp, serde_json::to_string_pretty(&self.history)?)
            .context("writing processes.json")?;
        std::fs::rename(&tmp, &p).context("writing processes.json")?;
        Ok(())
    }

    pub fn pid_of(&self, role: Role) -> Option<u32> {
        self.procs
            .iter()
            .find(|p| p.role == role && p.status.is_none())
            .map(|p| p.pid)
    }

    /// Reap what has ended; returns the processes that ended since the last call.
    pub fn reap(&mut self) -> Vec<(Role, u32, ExitStatus)> {
        let mut ended = Vec::new();
        for p in &mut self.procs {
            if p.status.is_none() {
                if let Ok(Some(st)) = p.child.try_wait() {
                    p.status = Some(st);
                    ended.push((p.role, p.pid, st));
                }
            }
        }
        ended
    }

    pub fn alive(&self) -> usize {
        self.procs.iter().filter(|p| p.status.is_none()).count()
    }

    pub fn signal(&self, role: Role, sig: Signal) -> Result<()> {
        let pid = self
            .pid_of(role)
            .ok_or_else(|| anyhow!("{} is not running", role.label()))?;
        kill(Pid::from_raw(pid as i32), sig)
            .with_context(|| format!("sending {} to {}", sig.as_str(), role.label()))
    }

    /// SIGTERM everything still running (world first), then SIGKILL what remains after
    /// `grace`; reaps everything.
    pub fn stop_all(&mut self, grace: Duration) {
        for p in self.procs.iter().filter(|p| p.status.is_none()) {
            let _ = kill(Pid::from_raw(p.pid as i32), Signal::SIGTERM);
        }
        self.wait_all(grace);
        for p in self.procs.iter().filter(|p| p.status.is_none()) {
            tracing::warn!(
                role = p.role.label(),
                pid = p.pid,
                "did not stop on SIGTERM; killing"
            );
            let _ = kill(Pid::from_raw(p.pid as i32), Signal::SIGKILL);
        }
        self.wait_all(Duration::from_secs(5));
    }

    /// Wait up to `limit` for every process to end by itself.
    pub fn wait_all(&mut self, limit: Duration) -> bool {
        let start = Instant::now();
        loop {
            self.reap();
            if self.alive() == 0 {
                return true;
            }
            if start.elapsed() >= limit {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Newest progress line of the world, if any arrived.
    pub fn poll_progress(&self) -> Option<String> {
        let rx = self.progress.as_ref()?;
        let mut last = None;
        while let Ok(l) = rx.try_recv() {
            last = Some(l);
        }
        last
    }
}

impl Drop for Swarm {
    fn drop(&mut self) {
        if self.alive() > 0 {
            self.stop_all(Duration::from_secs(2));
        }
    }
}

/// One field of a world progress line (`contract::progress::Progress` as JSON), as text.
pub fn progress_field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    contract::progress::Progress::from_line(line)?;
    let at = line.find(&format!("\"{key}\":"))? + key.len() + 3;
    let rest = &line[at..];
    Some(&rest[..rest.find([',', '}'])?])
}

/// Read the world's `summary.json`, or make one for a run whose world wrote none.
pub fn read_summary(dir: &Path, scenario: &shared::scenario::Scenario, mode: &str) -> Summary {
    if let Some(s) = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Summary>(&t).ok())
    {
        return s;
    }
    // The world died: say what we know, nothing we don't.
    let ticks = std::fs::read_to_string(dir.join("metrics.csv"))
        .map(|t| {
            t.lines()
                .skip(1)
                .filter(|l| l.split(',').count() == 8)
                .count() as u64
        })
        .unwrap_or(0);
    let mut s = Summary::new(scenario, mode);
    s.ticks_completed = ticks;
    s.min_distance = f64::NAN;
    s
}
