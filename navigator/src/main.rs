//! `swarm-navigator`: the virtual navigator (eq. 2). Follows the world's clock and
//! publishes the reference a few ticks ahead of it; the world forwards each tick's
//! reference to the agents in their perceptions.

use anyhow::{anyhow, Result};
use clap::Parser;
use contract::names::ServiceNames;
use contract::wire::Reference;
use iceoryx2::prelude::PortFactory;
use launch::child::CommonArgs;
use std::process::ExitCode;
use transport::services::{self, Access, Sizing, REFERENCE_LEAD};
use transport::time::mono_ns;
use transport::wait::{Waited, Waiter};

/// The navigator of a swarm run: publishes x_r, v_r, f_r of the scenario's trajectory for
/// each tick, a few ticks ahead of the world's clock. Any process that publishes the same
/// service (a planner, a joystick bridge) can take its place.
/// Exit codes: 0 the world ended the run; 1 error; 2 bad arguments; 130 SIGINT/SIGTERM.
#[derive(Parser, Debug)]
#[command(name = "swarm-navigator", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
}

fn run(a: &Args) -> Result<i32> {
    let c = a.common.start(None)?;
    let sc = &c.scenario;
    let names = ServiceNames::new(&c.run_id);
    let sz = Sizing { agents: sc.n() };
    let node = transport::node::create_node(&c.run_id, "navigator")?;
    let t = c.start_timeout;
    let reference = services::retry("opening reference", t, || {
        services::reference(&node, &names, sz, Access::Open)
    })?;
    let clock = services::retry("opening clock", t, || {
        services::clock(&node, &names, sz, Access::Open)
    })?;
    let wake = services::retry("opening navigator wake", t, || {
        services::event(&node, &names.navigator_wake(), sz, false, Access::Open)
    })?;
    let world_wake = services::retry("opening world wake event", t, || {
        services::event(&node, &names.world_wake(), sz, true, Access::Open)
    })?;
    let publisher = reference
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("reference publisher: {e:?}"))?;
    let clock_sub = clock
        .subscriber_builder()
        .history_request(1)
        .create()
        .map_err(|e| anyhow!("clock subscriber: {e:?}"))?;
    let listener = wake
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("navigator wake listener: {e:?}"))?;
    let world_wake = world_wake
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("world wake notifier: {e:?}"))?;
    let waiter = Waiter::new(c.wait, listener);
    let notify = c.wait.needs_notify();
    tracing::info!(trajectory = ?sc.trajectory, "connected");
    let mut next: Option<u64> = None;
    loop {
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            let mut newest = None;
            while let Some(s) = clock_sub.receive().map_err(|e| anyhow!("clock: {e:?}"))? {
                newest = Some(*s.payload());
            }
            Ok(newest)
        })?;
        let clk = match got {
            Waited::Got(c) => c,
            Waited::Stopped => return Ok(130),
            Waited::Timeout => {
                if clock.dynamic_config().number_of_publishers() == 0 && next.is_some() {
                    anyhow::bail!("the world is gone (no clock publisher)");
                }
                continue;
            }
        };
        if clk.stop != 0 {
            break;
        }
        // Ticks the clock skipped (a late navigator in realtime) still get their reference:
        // an agent may hold a perception of one of them and waits for its reference.
        let from = next.unwrap_or(clk.tick);
        let to = (clk.tick + REFERENCE_LEAD).min(clk.last_tick);
        for k in from..=to {
            let r = sc.trajectory.eval(sc.time(k));
            publisher
                .send_copy(Reference {
                    tick: k,
                    x: r.x.into(),
                    v: r.v.into(),
                    f: r.f.into(),
                })
                .map_err(|e| anyhow!("sending reference: {e:?}"))?;
        }
        if notify && from <= to {
            // The world waits for a reference only when the navigator fell behind.
            let _ = world_wake.notify();
        }
        next = Some(to + 1);
    }
    tracing::info!("run over");
    Ok(0)
}

fn main() -> ExitCode {
    let a = Args::parse();
    match run(&a) {
        Ok(code) => ExitCode::from(code as u8),
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("swarm-navigator: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
