//! `swarm-agent`: an agent process, hosting one agent (`--id I`) or several (`--ids A-B`).
//! Each agent waits for its perception (which carries the tick's reference), computes
//! `u_i` with the shared control law and publishes its command. Several agents on the
//! world's host read one group perception a tick; alone, or behind a far host's link,
//! each agent reads its own.

mod agent;
mod faults;

use agent::{Agent, Faults, Group, Shared};
use anyhow::{Context, Result};
use clap::Parser;
use launch::child::CommonArgs;
use std::ops::RangeInclusive;
use std::process::ExitCode;
use std::time::Duration;
use transport::port;
use transport::services::{self, Open, Sizing};
use transport::time::mono_ns;
use transport::wait::{Waited, Waiter};

/// An agent process of a swarm run: one agent (`--id`) or a range of them (`--ids`),
/// each with its own deadline on the process's iceoryx2 node; the process is woken once
/// a tick and, on the world's host, reads its agents' perceptions in one sample (the
/// world must be told with `--groups`). Normally started by `swarm run`; to
/// start it by hand, give the same --run-id, --scenario and --wait as the world.
///
/// Faults for tests and soaks (to the whole process): SIGUSR1 corrupts the next command
/// (NaN, then +inf, then 1e300, in turn); SIGUSR2 toggles a compute delay of --slow-us.
/// Exit codes: 0 the world ended the run; 1 error; 2 bad arguments; 130 SIGINT/SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "swarm-agent", version)]
struct Args {
    /// This agent's id, 0..n-1.
    #[arg(long, required_unless_present = "ids", conflicts_with = "ids")]
    id: Option<u32>,
    /// The agents this process hosts, a range of ids A-B.
    #[arg(long, value_name = "A-B", value_parser = parse_ids)]
    ids: Option<RangeInclusive<u32>>,
    #[command(flatten)]
    common: CommonArgs,
    /// Sleep this many microseconds before each command (test-only: makes the agent slow).
    #[arg(long, default_value_t = 0)]
    delay_us: u64,
    /// The compute delay that SIGUSR2 toggles on and off (microseconds).
    #[arg(long, default_value_t = 20_000)]
    slow_us: u64,
}

fn parse_ids(s: &str) -> Result<RangeInclusive<u32>, String> {
    let (a, b) = s.split_once('-').unwrap_or((s, s));
    match (a.trim().parse::<u32>(), b.trim().parse::<u32>()) {
        (Ok(a), Ok(b)) if a <= b => Ok(a..=b),
        _ => Err(format!("`{s}` is not a range of agent ids A-B with A <= B")),
    }
}

impl Args {
    fn ids(&self) -> RangeInclusive<u32> {
        match (&self.ids, self.id) {
            (Some(r), _) => r.clone(),
            (None, Some(i)) => i..=i,
            (None, None) => unreachable!("clap requires --id or --ids"),
        }
    }

    fn label(&self) -> String {
        let r = self.ids();
        if r.start() == r.end() {
            format!("agent {}", r.start())
        } else {
            format!("agents {}-{}", r.start(), r.end())
        }
    }
}

fn run(a: &Args) -> Result<u8> {
    let c = a.common.start(None)?;
    let sc = &c.scenario;
    let n = sc.n();
    let ids = a.ids();
    anyhow::ensure!(
        (*ids.end() as usize) < n,
        "--id/--ids {}-{} is out of range: the scenario has {n} agents (0..{})",
        ids.start(),
        ids.end(),
        n - 1
    );
    faults::install();
    let who = a.label();
    let first = *ids.start();
    // One node for the process, named for its first agent (`agent-<id>`).
    // Several agents on the world's host (domain 0) read their group's perception and
    // send their commands in one sample a tick; far hosts' links forward each agent's own.
    let grouped = ids.end() > ids.start() && a.common.domain == 0;
    let k = ids.clone().count();
    let shared = Shared::open(
        &c.run_id,
        &format!("agent-{first}"),
        n,
        c.start_timeout,
        grouped.then_some(k),
    )?;
    let mut group = if grouped {
        Some(Group::open(&shared, ids.clone())?)
    } else {
        None
    };
    let mut agents = Vec::with_capacity(ids.clone().count());
    for id in ids.clone() {
        agents.push(match group {
            Some(_) => Agent::in_group(id),
            None => Agent::open(&shared, id)?,
        });
    }
    // The process is woken on its first agent's event; it wakes the world once a tick.
    let (names, node, t) = (shared.names(), shared.node(), c.start_timeout);
    let sz = Sizing::new(n);
    let wake_service = services::retry(t, || {
        services::event(node, &names.agent_wake(first), sz, false, Open)
    })
    .with_context(|| format!("{who}: opening the wake-up service"))?;
    let world_wake_service = services::retry(t, || {
        services::event(node, &names.world_wake(), sz, true, Open)
    })
    .with_context(|| format!("{who}: opening the world wake-up service"))?;
    let listener =
        port::listener(&wake_service).with_context(|| format!("{who}: a wake-up listener"))?;
    let world_wake = port::notifier(&world_wake_service)
        .with_context(|| format!("{who}: a world wake-up notifier"))?;
    let waiter = Waiter::new(c.wait, listener);
    let notify = c.wait.needs_notify();
    let perception = if group.is_some() { "group" } else { "own" };
    tracing::info!(agents = %who, wait = %c.wait, perception, "connected");

    let mut gone_once = false;
    let mut commands = Vec::with_capacity(k);
    loop {
        // Wait for new perceptions (they carry the tick's reference) or the stop.
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            let stop = shared.stop_requested()?;
            let pending = match group.as_mut() {
                Some(g) => g.receive()?,
                None => {
                    for ag in agents.iter_mut() {
                        ag.receive()?;
                    }
                    agents.iter().any(Agent::has_pending)
                }
            };
            Ok((stop || pending).then_some(stop))
        })?;
        match got {
            Waited::Got(true) => break,
            Waited::Got(false) => {}
            Waited::Stopped => return Ok(130),
            Waited::Timeout => {
                // Gone at two looks a second apart: a far host's link that is being
                // started again has no clock publisher for a moment.
                if shared.world_alive() {
                    gone_once = false;
                } else if std::mem::replace(&mut gone_once, true) {
                    anyhow::bail!("{who}: the world is gone (no clock publisher)");
                }
                continue;
            }
        }
        commands.clear();
        let delay = Duration::from_micros(a.delay_us + if faults::slow() { a.slow_us } else { 0 });
        // Asked only for an agent that answers: a corruption goes into a command.
        let fault = || Faults {
            delay,
            corrupt: faults::take_corruption(),
        };
        match group.as_mut() {
            Some(g) => g.answer(&mut agents, sc, fault, &mut commands),
            None => {
                for ag in agents.iter_mut().filter(|ag| ag.has_pending()) {
                    commands.extend(ag.answer(sc, fault()));
                }
            }
        }
        shared
            .send(&commands)
            .with_context(|| format!("{who}: sending"))?;
        let sent = !commands.is_empty();
        if sent && notify {
            let _ = world_wake.notify();
        }
    }
    for ag in &agents {
        tracing::info!(
            agent = ag.id,
            commands = ag.commands,
            rejected = ag.rejected,
            "run over"
        );
    }
    Ok(0)
}

fn main() -> ExitCode {
    let a = Args::parse();
    transport::exit::exit_code(&format!("swarm-agent {}", a.ids().start()), run(&a))
}
