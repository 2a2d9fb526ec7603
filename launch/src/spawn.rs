//! Starting one process of a run: its binary (next to the launcher), its command line
//! (the options every child takes, then its role's own), its log file, and a parent-death
//! signal so that no child outlives a killed launcher.

use crate::config::LaunchConfig;
use crate::hosts::range_text;
use crate::role::Role;
use anyhow::{anyhow, bail, Context, Result};
use contract::run_folder::LOGS_DIR;
use nix::sys::signal::Signal;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{ChildStdout, Command, Stdio};

/// Where the process binaries are: next to this executable.
pub fn binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the swarm executable")?;
    let dir = exe
        .parent()
        .ok_or_else(|| anyhow!("swarm executable has no folder"))?;
    let p = dir.join(name);
    if !p.exists() {
        let build = match name {
            "swarm-link" => {
                "the link is built with the zenoh feature: cargo build --release --features zenoh"
            }
            _ => "build the whole workspace: cargo build --release",
        };
        bail!("{} not found next to {} ({build})", name, exe.display());
    }
    Ok(p)
}

/// What starts the process of one role.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandLine {
    pub binary: &'static str,
    pub args: Vec<String>,
    /// Where its log (and its stderr) goes.
    pub log: PathBuf,
}

fn push(a: &mut Vec<String>, flag: &str, value: impl ToString) {
    a.push(flag.into());
    a.push(value.to_string());
}

/// The command line of `role`'s process (see `launch::child::CommonArgs` for the
/// options every child takes).
pub fn command_line(cfg: &LaunchConfig, role: Role) -> CommandLine {
    let logs = cfg.out.join(LOGS_DIR);
    let p = &cfg.placement;
    let (binary, cpus, log) = match role {
        Role::World => ("swarm-world", &p.world, logs.join("world.log")),
        Role::Navigator => ("swarm-navigator", &p.navigator, logs.join("navigator.log")),
        Role::Agent(i) => (
            "swarm-agent",
            &p.agents,
            logs.join(format!("agent-{i}.log")),
        ),
        // Off the world's CPU when the placement gives it one of its own.
        Role::Viewer => ("swarm-viewer", &p.agents, logs.join("viewer.log")),
        Role::Link(h) => ("swarm-link", &p.agents, logs.join(format!("link-{h}.log"))),
    };
    let mut a = Vec::new();
    push(&mut a, "--scenario", cfg.scenario_file.display());
    push(&mut a, "--run-id", &cfg.run_id);
    push(&mut a, "--wait", cfg.wait);
    push(&mut a, "--start-timeout", cfg.start_timeout.as_secs_f64());
    if let Some(c) = cpus {
        push(&mut a, "--cpus", c);
    }
    if let Some(l) = &cfg.log_level {
        push(&mut a, "--log-level", l);
    }
    if let Some(rt) = &cfg.rt {
        let p = &rt.priorities;
        let priority = match role {
            Role::World => Some(p.world),
            Role::Navigator => Some(p.navigator),
            // A link carries far agents' ticks: their priority.
            Role::Agent(_) | Role::Link(_) => Some(p.agents),
            // Off the tick path: the normal scheduler.
            Role::Viewer => None,
        };
        if let Some(prio) = priority {
            push(&mut a, "--rt-priority", prio);
            if rt.mlock {
                a.push("--mlock".into());
            }
        }
    }
    match role {
        Role::World => {
            let w = &cfg.world;
            push(&mut a, "--out", cfg.out.display());
            push(&mut a, "--mode", cfg.mode);
            a.push("--progress".into());
            push(&mut a, "--watchdog", w.watchdog_s);
            push(&mut a, "--brake-tau", w.brake_tau_s);
            if let Some(b) = &w.bench {
                push(&mut a, "--bench", b.display());
            }
            let groups: Vec<String> = cfg.world_groups().iter().map(range_text).collect();
            if !groups.is_empty() {
                push(&mut a, "--groups", groups.join(","));
            }
            if !cfg.external.is_empty() {
                let ids: Vec<String> = cfg.external.iter().map(u32::to_string).collect();
                push(&mut a, "--external", ids.join(","));
            }
            if cfg.viewer.is_some() {
                a.push("--state".into());
            }
        }
        Role::Navigator => {}
        Role::Agent(i) => {
            if cfg.domain_of(i) != 0 {
                push(&mut a, "--domain", cfg.domain_of(i));
            }
            let hosted = cfg.hosted(i);
            if hosted.end() > hosted.start() {
                push(
                    &mut a,
                    "--ids",
                    format!("{}-{}", hosted.start(), hosted.end()),
                );
            } else {
                push(&mut a, "--id", i);
            }
            for &(_, us) in cfg.agents.delay_us.iter().filter(|d| hosted.contains(&d.0)) {
                push(&mut a, "--delay-us", us);
            }
            if let Some(us) = cfg.agents.slow_us {
                push(&mut a, "--slow-us", us);
            }
        }
        Role::Viewer => {
            push(&mut a, "--out", cfg.out.display());
            if let Some(v) = &cfg.viewer {
                push(&mut a, "--addr", v.addr);
            }
        }
        Role::Link(h) => {
            push(&mut a, "--host", h);
            if let Some(hosts) = &cfg.agents.hosts {
                if h == 0 {
                    push(&mut a, "--listen", &hosts.endpoint);
                    push(
                        &mut a,
                        "--latency-out",
                        cfg.out
                            .join(contract::run_folder::LINK_LATENCY_FILE)
                            .display(),
                    );
                    push(&mut a, "--remote", hosts.remote_ranges());
                } else {
                    push(&mut a, "--connect", &hosts.endpoint);
                    let mine = &hosts.agents[h as usize];
                    push(&mut a, "--agents", range_text(mine));
                    let groups: Vec<String> = cfg
                        .agent_processes()
                        .iter()
                        .filter(|r| r.end() > r.start() && mine.contains(r.start()))
                        .map(range_text)
                        .collect();
                    if !groups.is_empty() {
                        push(&mut a, "--groups", groups.join(","));
                    }
                }
            }
        }
    }
    // The world writes its own log in the run folder (it knows --out).
    if role != Role::World {
        push(&mut a, "--log-file", log.display());
    }
    CommandLine {
        binary,
        args: a,
        log,
    }
}

/// A started process.
pub struct Spawned {
    pub pid: u32,
    /// The world's stdout (its progress reports); `None` for the others.
    pub stdout: Option<ChildStdout>,
}

/// Start the process of `role`; its stderr is appended to its log file.
pub fn spawn(cfg: &LaunchConfig, role: Role) -> Result<Spawned> {
    let cl = command_line(cfg, role);
    let logs = cfg.out.join(LOGS_DIR);
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let bin = binary(cl.binary)?;
    let errlog = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&cl.log)
        .with_context(|| format!("opening {}", cl.log.display()))?;
    let mut cmd = Command::new(&bin);
    cmd.args(&cl.args).stdin(Stdio::null()).stderr(errlog);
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
    // The child is reaped by pid (`crate::reap`), not through `Child`.
    Ok(Spawned {
        pid: child.id(),
        stdout: child.stdout.take(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{AgentOptions, Mode, WorldOptions};
    use crate::placement::{Placement, PlacementKind};
    use crate::run_id::RunId;
    use std::time::Duration;

    fn cfg() -> LaunchConfig {
        LaunchConfig {
            run_id: RunId::parse("t-1").unwrap(),
            scenario_file: "/r/scenario.toml".into(),
            out: "/r".into(),
            n: 3,
            mode: Mode::Realtime,
            wait: transport::wait::Wait::Block,
            placement: Placement::for_cores(PlacementKind::Split, 4).unwrap(),
            log_level: None,
            start_timeout: Duration::from_secs(60),
            world: WorldOptions {
                bench: Some("/r/b".into()),
                ..WorldOptions::default()
            },
            agents: AgentOptions {
                delay_us: vec![(1, 500)],
                slow_us: Some(3000),
                per_process: 1,
                hosts: None,
            },
            external: Vec::new(),
            viewer: None,
            rt: None,
            steer_kernel_threads: false,
        }
    }

    #[test]
    fn each_role_gets_the_common_options_and_its_own() {
        let c = cfg();
        let w = command_line(&c, Role::World);
        assert_eq!(w.binary, "swarm-world");
        assert_eq!(
            w.args.join(" "),
            "--scenario /r/scenario.toml --run-id t-1 --wait block --start-timeout 60 \
             --cpus 0 --out /r --mode realtime --progress --watchdog 1 --brake-tau 1 --bench /r/b"
        );
        assert_eq!(w.log, PathBuf::from("/r/logs/world.log"));
        let a1 = command_line(&c, Role::Agent(1)).args.join(" ");
        assert!(a1.contains("--cpus 1-3 ") && a1.contains("--id 1 --delay-us 500 --slow-us 3000"));
        assert!(a1.ends_with("--log-file /r/logs/agent-1.log"), "{a1}");
        let a2 = command_line(&c, Role::Agent(2)).args.join(" ");
        assert!(!a2.contains("--delay-us"), "{a2}");
        let nav = command_line(&c, Role::Navigator);
        assert_eq!(nav.binary, "swarm-navigator");
        assert!(!nav.args.contains(&"--id".to_string()));
    }

    #[test]
    fn a_viewer_follows_the_run_folder_and_makes_the_world_publish_its_state() {
        let mut c = cfg();
        assert!(!command_line(&c, Role::World)
            .args
            .contains(&"--state".into()));
        c.viewer = Some(crate::config::ViewerOptions {
            addr: "127.0.0.1:9001".parse().unwrap(),
        });
        let w = command_line(&c, Role::World).args.join(" ");
        assert!(w.ends_with("--bench /r/b --state"), "{w}");
        let v = command_line(&c, Role::Viewer);
        assert_eq!(v.binary, "swarm-viewer");
        assert_eq!(
            v.args.join(" "),
            "--scenario /r/scenario.toml --run-id t-1 --wait block --start-timeout 60 \
             --cpus 1-3 --out /r --addr 127.0.0.1:9001 --log-file /r/logs/viewer.log"
        );
        assert_eq!(v.log, PathBuf::from("/r/logs/viewer.log"));
    }

    #[test]
    fn with_rt_each_tick_role_gets_its_priority_and_the_viewer_none() {
        let mut c = cfg();
        c.rt = Some(crate::rt::RtPlan {
            priorities: transport::rt::PRIORITIES,
            mlock: true,
        });
        c.viewer = Some(crate::config::ViewerOptions {
            addr: "127.0.0.1:9001".parse().unwrap(),
        });
        let has =
            |c: &LaunchConfig, role, s: &str| command_line(c, role).args.join(" ").contains(s);
        assert!(has(
            &c,
            Role::World,
            " --cpus 0 --rt-priority 80 --mlock --out /r"
        ));
        assert!(has(&c, Role::Agent(1), " --rt-priority 70 --mlock "));
        assert!(has(&c, Role::Navigator, " --rt-priority 60 --mlock "));
        assert!(!has(&c, Role::Viewer, "--rt-priority") && !has(&c, Role::Viewer, "--mlock"));
        c.rt = Some(crate::rt::RtPlan {
            priorities: transport::rt::PRIORITIES,
            mlock: false,
        });
        assert!(has(&c, Role::World, " --rt-priority 80 --out "));
    }

    #[test]
    fn agents_shared_by_a_process_are_named_to_it_and_to_the_world() {
        let mut c = cfg();
        c.n = 7;
        c.agents.per_process = 3;
        assert_eq!(c.agent_processes(), [0..=2, 3..=5, 6..=6]);
        let w = command_line(&c, Role::World).args.join(" ");
        assert!(w.ends_with("--groups 0-2,3-5"), "{w}");
        let a0 = command_line(&c, Role::Agent(0)).args.join(" ");
        assert!(a0.contains("--ids 0-2 --delay-us 500"), "{a0}");
        let a6 = command_line(&c, Role::Agent(6)).args.join(" ");
        assert!(a6.contains("--id 6 ") && !a6.contains("--ids"), "{a6}");
    }

    #[test]
    fn with_hosts_far_agents_take_their_domain_and_each_host_has_its_link() {
        let mut c = cfg();
        c.n = 6;
        c.agents.delay_us.clear();
        c.agents.per_process = 2;
        c.agents.hosts = Some(crate::hosts::Hosts::split(6, 2, "tcp/127.0.0.1:7447").unwrap());
        let w = command_line(&c, Role::World).args.join(" ");
        assert!(w.ends_with("--groups 0-1,3-5"), "{w}");
        assert!(!w.contains("--domain"), "{w}");
        let a0 = command_line(&c, Role::Agent(0)).args.join(" ");
        assert!(!a0.contains("--domain") && a0.contains("--ids 0-1"), "{a0}");
        let a3 = command_line(&c, Role::Agent(3)).args.join(" ");
        assert!(a3.contains("--domain 1 --ids 3-4"), "{a3}");
        let home = command_line(&c, Role::Link(0));
        assert_eq!(home.binary, "swarm-link");
        assert!(home.args.join(" ").contains(
            "--host 0 --listen tcp/127.0.0.1:7447 --latency-out /r/link-latency.json --remote 3-5 --log-file /r/logs/link-0.log"
        ));
        let far = command_line(&c, Role::Link(1)).args.join(" ");
        assert!(
            far.contains("--host 1 --connect tcp/127.0.0.1:7447 --agents 3-5 --groups 3-4 "),
            "{far}"
        );
    }
}
