//! The running processes of one run: starting them all, restarting one whose process
//! ended, signalling, reaping (with CPU accounting), and `processes.json`.

use crate::config::LaunchConfig;
use crate::progress::ProgressFeed;
use crate::reap::{try_reap, Cpu};
use crate::role::Role;
use crate::spawn::spawn;
use anyhow::{anyhow, Context, Result};
use contract::progress::Progress;
use contract::run_folder::{IOX2_CONFIG_FILE, PROCESSES_FILE};
use contract::summary::ProcessInfo;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

/// One process of the run.
#[derive(Debug, Clone)]
pub struct Proc {
    pub role: Role,
    pub pid: u32,
    /// Set once it has been reaped.
    pub status: Option<ExitStatus>,
}

/// A process that ended.
#[derive(Debug, Clone, Copy)]
pub struct Ended {
    pub role: Role,
    pub pid: u32,
    pub status: ExitStatus,
}

/// The processes of one run.
pub struct Swarm {
    pub cfg: LaunchConfig,
    procs: Vec<Proc>,
    history: Vec<ProcessInfo>,
    progress: Option<ProgressFeed>,
    cpu: Cpu,
}

impl Swarm {
    /// Start world, navigator and every agent but the external ones; on an error, stop
    /// what started.
    pub fn start(cfg: LaunchConfig) -> Result<Self> {
        let mut s = Swarm {
            cfg,
            procs: Vec::new(),
            history: Vec::new(),
            progress: None,
            cpu: Cpu::default(),
        };
        // The world first; the others once its services exist, so that they open them
        // at once instead of retrying (hundreds of retrying processes starve the world
        // that creates them), and so that a world that cannot start (a run id in use)
        // takes nobody else with it. External agents are started by someone else.
        // The viewer right after the world: it serves at once and follows from the start.
        s.write_iox2_config()?;
        // With hosts, every host's link before the agents: host h's link creates the
        // services of its domain, which its agents open.
        let viewer = s.cfg.viewer.map(|_| Role::Viewer);
        let links = s
            .cfg
            .agents
            .hosts
            .as_ref()
            .map_or(Vec::new(), |h| h.links_here());
        let hosts = s.cfg.agent_processes();
        let (world, navigator) = match s.cfg.starts_world() {
            true => (Some(Role::World), Some(Role::Navigator)),
            false => (None, None),
        };
        let roles = world
            .into_iter()
            .chain(viewer)
            .chain(navigator)
            .chain(links.into_iter().map(Role::Link))
            .chain(hosts.iter().map(|r| Role::Agent(*r.start())));
        for role in roles {
            let started = s.spawn_one(role).and_then(|_| match role {
                Role::World => s.wait_for_world(),
                _ => Ok(()),
            });
            if let Err(e) = started {
                s.stop(true);
                return Err(e);
            }
        }
        s.write_processes()?;
        Ok(s)
    }

    /// Wait until the world reports its services (within the start timeout).
    fn wait_for_world(&mut self) -> Result<()> {
        let limit = self.cfg.start_timeout;
        let ready = self.wait_until(limit, |s| {
            s.progress.as_ref().is_some_and(ProgressFeed::ready)
                || s.pid_of(Role::World).is_none()
                || transport::signals::stop_requested()
        });
        if let Some(p) = self
            .procs
            .iter()
            .find(|p| p.role == Role::World && p.status.is_some())
        {
            let status = p.status.expect("reaped");
            anyhow::bail!(
                "the world {} before it had created the run's services (see {})",
                crate::describe(status),
                crate::spawn::command_line(&self.cfg, Role::World)
                    .log
                    .display()
            );
        }
        if transport::signals::stop_requested() {
            anyhow::bail!("stopped by a signal while the world was starting");
        }
        anyhow::ensure!(
            ready,
            "the world did not create the run's services within {:.0} s",
            limit.as_secs_f64()
        );
        Ok(())
    }

    fn spawn_one(&mut self, role: Role) -> Result<u32> {
        let sp = spawn(&self.cfg, role)?;
        if let Some(out) = sp.stdout {
            self.progress = Some(ProgressFeed::new(out));
        }
        tracing::info!(role = role.label(), pid = sp.pid, "started");
        self.history.push(ProcessInfo {
            role: role.name().into(),
            id: role.id(),
            pid: sp.pid,
        });
        self.procs.push(Proc {
            role,
            pid: sp.pid,
            status: None,
        });
        Ok(sp.pid)
    }

    /// Start a new process for a role whose process has ended; returns its pid.
    pub fn restart(&mut self, role: Role) -> Result<u32> {
        self.procs
            .retain(|p| !(p.role == role && p.status.is_some()));
        let pid = self.spawn_one(role)?;
        self.write_processes()?;
        Ok(pid)
    }

    /// `processes.json`: every process that took part, written as soon as it is known.
    pub fn write_processes(&self) -> Result<()> {
        let p = self.cfg.out.join(PROCESSES_FILE);
        let tmp = self.cfg.out.join(format!(".{PROCESSES_FILE}.tmp"));
        std::fs::write(&tmp, serde_json::to_string_pretty(&self.history)?)
            .context("writing processes.json")?;
        std::fs::rename(&tmp, &p).context("writing processes.json")?;
        Ok(())
    }

    /// `config/iceoryx2.toml`: the run's iceoryx2 config, the one its processes use, where
    /// iceoryx2's own tools find it when started in the run folder.
    fn write_iox2_config(&self) -> Result<()> {
        let p = self.cfg.out.join(IOX2_CONFIG_FILE);
        let text = transport::node::run_config_toml(self.cfg.run_id.as_str())?;
        if let Some(dir) = p.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    }

    /// Every process that took part, in start order.
    pub fn history(&self) -> &[ProcessInfo] {
        &self.history
    }

    /// CPU seconds of the processes reaped so far.
    pub fn cpu(&self) -> Cpu {
        self.cpu
    }

    /// The pid of `role`'s running process.
    pub fn pid_of(&self, role: Role) -> Option<u32> {
        self.running().find(|p| p.role == role).map(|p| p.pid)
    }

    fn running(&self) -> impl Iterator<Item = &Proc> {
        self.procs.iter().filter(|p| p.status.is_none())
    }

    /// How many processes are still running.
    pub fn alive(&self) -> usize {
        self.running().count()
    }

    /// Reap what has ended; returns the processes that ended since the last call.
    pub fn reap(&mut self) -> Vec<Ended> {
        let mut ended = Vec::new();
        for p in self.procs.iter_mut().filter(|p| p.status.is_none()) {
            if let Some((status, cpu)) = try_reap(p.pid) {
                p.status = Some(status);
                self.cpu.add(p.role, cpu);
                ended.push(Ended {
                    role: p.role,
                    pid: p.pid,
                    status,
                });
            }
        }
        ended
    }

    /// Send `sig` to `role`'s running process.
    pub fn signal(&self, role: Role, sig: Signal) -> Result<()> {
        let pid = self
            .pid_of(role)
            .ok_or_else(|| anyhow!("{} is not running", role.label()))?;
        kill(Pid::from_raw(pid as i32), sig)
            .with_context(|| format!("sending {} to {}", sig.as_str(), role.label()))
    }

    /// Send `sig` to every running process.
    pub fn signal_all(&self, sig: Signal) {
        for p in self.running() {
            let _ = kill(Pid::from_raw(p.pid as i32), sig);
        }
    }

    /// The running processes: role and pid.
    pub fn running_roles(&self) -> Vec<(Role, u32)> {
        self.running().map(|p| (p.role, p.pid)).collect()
    }

    /// The running processes, for messages.
    pub fn running_labels(&self) -> Vec<(String, u32)> {
        self.running().map(|p| (p.role.label(), p.pid)).collect()
    }

    /// Wait up to `limit` for `done` to hold, reaping meanwhile; returns whether it did.
    pub fn wait_until(&mut self, limit: Duration, done: impl Fn(&Swarm) -> bool) -> bool {
        let start = Instant::now();
        loop {
            self.reap();
            if done(self) {
                return true;
            }
            if start.elapsed() >= limit {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The world's newest progress report since the last call, if any.
    pub fn poll_progress(&self) -> Option<Progress> {
        self.progress.as_ref()?.newest()
    }
}

impl Drop for Swarm {
    fn drop(&mut self) {
        if self.alive() > 0 {
            self.stop(true);
        }
    }
}
