//! `swarm-agent`: one agent process. Waits for its perception and the reference of
//! the same tick, computes `u_i` with the shared control law, publishes the command.

mod faults;

use anyhow::{anyhow, Result};
use clap::Parser;
use iceoryx2::prelude::PortFactory;
use shared::control::{Neighbour, RefState};
use shared::names::ServiceNames;
use shared::safety::safe_control;
use shared::wire::{Command, Reference};
use shared::Vec3;
use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::Duration;
use transport::cli::CommonArgs;
use transport::services::{self, Access, Sizing, REFERENCE_LEAD};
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
    let node = transport::node::create_node(&c.run_id, &format!("agent-{id}"))?;
    let t = c.start_timeout;
    let perception = services::retry("opening perception", t, || {
        services::perception(&node, &names, id, Access::Open)
    })?;
    let wake_service = services::retry("opening wake event", t, || {
        services::event(&node, &names.agent_wake(id), sz, false, Access::Open)
    })?;
    let commands = services::retry("opening commands", t, || {
        services::commands(&node, &names, sz, Access::Open)
    })?;
    let world_wake_service = services::retry("opening world wake event", t, || {
        services::event(&node, &names.world_wake(), sz, true, Access::Open)
    })?;
    let reference = services::retry("opening reference", t, || {
        services::reference(&node, &names, sz, Access::Open)
    })?;
    let clock_service = services::retry("opening clock", t, || {
        services::clock(&node, &names, sz, Access::Open)
    })?;
    let e =
        |what: &'static str| move |x: &dyn std::fmt::Debug| anyhow!("agent {id}: {what}: {x:?}");
    let perception_sub = perception
        .subscriber_builder()
        .create()
        .map_err(|x| e("perception subscriber")(&x))?;
    let listener = wake_service
        .listener_builder()
        .create()
        .map_err(|x| e("wake listener")(&x))?;
    let publisher = commands
        .publisher_builder()
        .create()
        .map_err(|x| e("command publisher")(&x))?;
    let world_wake = world_wake_service
        .notifier_builder()
        .create()
        .map_err(|x| e("world wake notifier")(&x))?;
    let reference_sub = reference
        .subscriber_builder()
        .history_request(REFERENCE_LEAD as usize + 4)
        .create()
        .map_err(|x| e("reference subscriber")(&x))?;
    let clock_sub = clock_service
        .subscriber_builder()
        .create()
        .map_err(|x| e("clock subscriber")(&x))?;
    let waiter = Waiter::new(c.wait, listener);
    let notify = c.wait.needs_notify();
    tracing::info!(agent = id, wait = %c.wait, "connected");

    let mut nbrs: Vec<Neighbour> = Vec::with_capacity(n);
    let mut refs: BTreeMap<u64, Reference> = BTreeMap::new();
    let mut last_tick: Option<u64> = None;
    let mut stats = Stats {
        commands: 0,
        rejected: 0,
    };
    let mut stop = false;
    loop {
        // Wait for the newest perception (or the world's stop).
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            while let Some(c) = clock_sub.receive().map_err(|x| anyhow!("clock: {x:?}"))? {
                if c.payload().stop != 0 {
                    stop = true;
                }
            }
            let mut newest = None;
            while let Some(s) = perception_sub.receive().map_err(|x| anyhow!("perception: {x:?}"))? {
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
        // The reference of the same tick (the navigator runs ahead; rarely a wait). If a
        // newer perception arrives first (the navigator was restarted and resumes at the
        // world's current tick), this tick is lost anyway: move on to the newer one.
        let mut pause = Duration::from_micros(20);
        let r = loop {
            while let Some(s) = reference_sub
                .receive()
                .map_err(|x| anyhow!("reference: {x:?}"))?
            {
                let r = *s.payload();
                if r.tick >= h.tick {
                    refs.insert(r.tick, r);
                }
            }
            if let Some(r) = refs.remove(&h.tick) {
                break Some(r);
            }
            // The navigator publishes in tick order: with a later reference here, this
            // tick's was lost (buffer overflow of a late agent); skip to a newer perception.
            if refs.keys().any(|&k| k > h.tick) {
                break None;
            }
            while let Some(c) = clock_sub.receive().map_err(|x| anyhow!("clock: {x:?}"))? {
                if c.payload().stop != 0 {
                    stop = true;
                }
            }
            if stop {
                break None;
            }
            if transport::signals::stop_requested() {
                return Ok(130);
            }
            if perception_sub
                .has_samples()
                .map_err(|x| anyhow!("perception: {x:?}"))?
            {
                tracing::warn!(
                    agent = id,
                    tick = h.tick,
                    "no reference for this tick; skipping to the newer perception"
                );
                break None;
            }
            std::thread::sleep(pause);
            // Back off: hundreds of processes polling every 20 us for a late reference
            // starve the navigator that would publish it.
            pause = (pause * 2).min(Duration::from_millis(1));
        };
        refs.retain(|&k, _| k > h.tick);
        let Some(r) = r else {
            if stop {
                break;
            }
            stats.rejected += 1;
            tracing::warn!(
                agent = id,
                tick = h.tick,
                "reference of this tick lost; tick skipped"
            );
            last_tick = Some(h.tick);
            continue;
        };
        let rs = RefState {
            x: Vec3::from(r.x),
            v: Vec3::from(r.v),
            f: Vec3::from(r.f),
        };
        let mut u = safe_control(
            id as usize,
            Vec3::from(h.x),
            Vec3::from(h.v),
            &nbrs,
            &sc.offsets,
            &rs,
            &sc.params,
            sc.safety.as_ref(),
        )
        .u;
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
            .map_err(|x| anyhow!("agent {id}: sending command: {x:?}"))?;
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
