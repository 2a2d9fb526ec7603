//! `swarm-agent`: one agent process. Waits for its perception (which carries the tick's
//! reference), computes `u_i` with the shared control law, publishes the command.

mod faults;

use anyhow::{Context, Result};
use clap::Parser;
use contract::names::ServiceNames;
use contract::wire::Command;
use iceoryx2::prelude::PortFactory;
use launch::child::CommonArgs;
use shared::control::{control, Neighbour, RefState};
use shared::Vec3;
use std::process::ExitCode;
use std::time::Duration;
use transport::port;
use transport::services::{self, Open, Sizing};
use transport::time::mono_ns;
use transport::wait::{Waited, Waiter};

/// One agent of a swarm run. Normally started by `swarm run`; to start it by hand, give
/// the same --run-id, --scenario and --wait as the world, and this agent's --id.
///
/// Faults for tests and soaks: SIGUSR1 corrupts the next command (NaN, then +inf, then
/// 1e300, in turn); SIGUSR2 toggles a compute delay of --slow-us.
/// Exit codes: 0 the world ended the run; 1 error; 2 bad arguments; 130 SIGINT/SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "swarm-agent", version)]
struct Args {
    /// This agent's id, 0..n-1.
    #[arg(long)]
    id: u32,
    #[command(flatten)]
    common: CommonArgs,
    /// Sleep this many microseconds before each command (test-only: makes the agent slow).
    #[arg(long, default_value_t = 0)]
    delay_us: u64,
    /// The compute delay that SIGUSR2 toggles on and off (microseconds).
    #[arg(long, default_value_t = 20_000)]
    slow_us: u64,
}

struct Stats {
    commands: u64,
    rejected: u64,
}

fn run(a: &Args) -> Result<i32> {
    let c = a.common.start(None)?;
    let sc = &c.scenario;
    let n = sc.n();
    anyhow::ensure!(
        (a.id as usize) < n,
        "--id {} is out of range: the scenario has {n} agents (0..{})",
        a.id,
        n - 1
    );
    faults::install();
    let id = a.id;
    let names = ServiceNames::new(&c.run_id);
    let sz = Sizing { agents: n };
    let node = transport::node::create_node(&c.run_id, &format!("agent-{id}"))
        .with_context(|| format!("agent {id}: starting iceoryx2"))?;
    let t = c.start_timeout;
    let opening = |what: &str| format!("agent {id}: opening the {what} service");
    let perception = services::retry(t, || services::perception(&node, &names, id, Open))
        .with_context(|| opening("perception"))?;
    let wake_service = services::retry(t, || {
        services::event(&node, &names.agent_wake(id), sz, false, Open)
    })
    .with_context(|| opening("wake-up"))?;
    let commands = services::retry(t, || services::commands(&node, &names, sz, Open))
        .with_context(|| opening("commands"))?;
    let world_wake_service = services::retry(t, || {
        services::event(&node, &names.world_wake(), sz, true, Open)
    })
    .with_context(|| opening("world wake-up"))?;
    let clock_service = services::retry(t, || services::clock(&node, &names, sz, Open))
        .with_context(|| opening("clock"))?;
    let port_on = |what: &str| format!("agent {id}: a port on the {what} service");
    let perception_sub = port::subscriber(&perception).with_context(|| port_on("perception"))?;
    let listener = port::listener(&wake_service).with_context(|| port_on("wake-up"))?;
    let publisher = port::publisher(&commands).with_context(|| port_on("commands"))?;
    let world_wake =
        port::notifier(&world_wake_service).with_context(|| port_on("world wake-up"))?;
    let clock_sub = port::subscriber(&clock_service).with_context(|| port_on("clock"))?;
    let waiter = Waiter::new(c.wait, listener);
    let notify = c.wait.needs_notify();
    tracing::info!(agent = id, wait = %c.wait, "connected");

    let mut nbrs: Vec<Neighbour> = Vec::with_capacity(n);
    let mut last_tick: Option<u64> = None;
    let mut stats = Stats {
        commands: 0,
        rejected: 0,
    };
    let mut stop = false;
    loop {
        // Wait for the newest perception (it carries the tick's reference) or the stop.
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            while let Some(c) = clock_sub.receive()? {
                if c.payload().stop != 0 {
                    stop = true;
                }
            }
            let mut newest = None;
            while let Some(s) = perception_sub.receive()? {
                let h = *s.user_header();
                if h.agent != id {
                    stats.rejected += 1;
                    tracing::warn!(agent = id, got = h.agent, tick = h.tick, "perception for another agent rejected");
                    continue;
                }
                if last_tick.is_some_and(|l| h.tick <= l) {
                    stats.rejected += 1;
                    tracing::warn!(agent = id, tick = h.tick, last = ?last_tick, "stale perception rejected");
                    continue;
                }
                nbrs.clear();
                let received = mono_ns();
                nbrs.extend(s.payload().iter().map(|p| Neighbour { id: p.id, rel_x: Vec3::from(p.rel_x), rel_v: Vec3::from(p.rel_v) }));
                newest = Some((h, received));
            }
            Ok(if newest.is_some() || stop { Some(newest) } else { None })
        })?;
        let (h, received) = match got {
            Waited::Got(Some(p)) => p,
            Waited::Got(None) => break,
            Waited::Stopped => return Ok(130),
            Waited::Timeout => {
                if clock_service.dynamic_config().number_of_publishers() == 0 {
                    anyhow::bail!("agent {id}: the world is gone (no clock publisher)");
                }
                continue;
            }
        };
        if stop {
            break;
        }
        let r = h.reference;
        let rs = RefState {
            x: Vec3::from(r.x),
            v: Vec3::from(r.v),
            f: Vec3::from(r.f),
        };
        let mut u = control(
            id as usize,
            Vec3::from(h.x),
            Vec3::from(h.v),
            &nbrs,
            &sc.offsets,
            &rs,
            &sc.params,
        );
        let delay = a.delay_us + if faults::slow() { a.slow_us } else { 0 };
        if delay > 0 {
            std::thread::sleep(Duration::from_micros(delay));
        }
        if let Some(bad) = faults::take_corruption() {
            tracing::warn!(
                agent = id,
                tick = h.tick,
                value = bad,
                "fault injection: corrupting this command"
            );
            u = Vec3::new(bad, bad, bad);
        }
        let sent_ns = mono_ns();
        publisher
            .send_copy(Command {
                tick: h.tick,
                agent: id,
                _reserved: 0,
                u: u.into(),
                perception_published_ns: h.published_ns,
                received_ns: received,
                sent_ns,
            })
            .with_context(|| format!("agent {id}: sending its command"))?;
        if notify {
            let _ = world_wake.notify();
        }
        stats.commands += 1;
        last_tick = Some(h.tick);
    }
    tracing::info!(
        agent = id,
        commands = stats.commands,
        rejected = stats.rejected,
        "run over"
    );
    Ok(0)
}

fn main() -> ExitCode {
    let a = Args::parse();
    match run(&a) {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("swarm-agent {}: error: {e:#}", a.id);
            ExitCode::from(1)
        }
    }
}
