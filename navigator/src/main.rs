//! `swarm-navigator`: the virtual navigator (eq. 2). Follows the world's clock and
//! publishes the reference ticks ahead of it, a batch each time the world wakes it; the
//! world forwards each tick's reference to the agents in their perceptions.

use anyhow::{Context, Result};
use clap::Parser;
use contract::names::ServiceNames;
use contract::wire::Reference;
use iceoryx2::prelude::PortFactory;
use launch::child::CommonArgs;
use std::process::ExitCode;
use transport::port;
use transport::services::{self, reference_horizon, Open, Sizing};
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

fn run(a: &Args) -> Result<u8> {
    let c = a.common.start(None)?;
    let sc = &c.scenario;
    let names = ServiceNames::new(&c.run_id);
    let sz = Sizing::new(sc.n());
    let node = transport::node::create_node(&c.run_id, "navigator")
        .context("navigator: starting iceoryx2")?;
    let t = c.start_timeout;
    let opening = |what: &str| format!("navigator: opening the {what} service");
    let reference = services::retry(t, || services::reference(&node, &names, sz, Open))
        .with_context(|| opening("reference"))?;
    let clock = services::retry(t, || services::clock(&node, &names, sz, Open))
        .with_context(|| opening("clock"))?;
    let wake = services::retry(t, || {
        services::event(&node, &names.navigator_wake(), sz, false, Open)
    })
    .with_context(|| opening("navigator wake-up"))?;
    let world_wake = services::retry(t, || {
        services::event(&node, &names.world_wake(), sz, true, Open)
    })
    .with_context(|| opening("world wake-up"))?;
    let port_on = |what: &str| format!("navigator: a port on the {what} service");
    let publisher = port::publisher(&reference).with_context(|| port_on("reference"))?;
    let clock_sub = port::subscriber_with_history(&clock, 1).with_context(|| port_on("clock"))?;
    let listener = port::listener(&wake).with_context(|| port_on("navigator wake-up"))?;
    let world_wake = port::notifier(&world_wake).with_context(|| port_on("world wake-up"))?;
    // The navigator runs ticks ahead of the world: nothing waits on its wake-up.
    let wait = c.wait.off_tick_path();
    let waiter = Waiter::new(wait, listener);
    let notify = wait.needs_notify();
    tracing::info!(trajectory = ?sc.trajectory, "connected");
    let mut next: Option<u64> = None;
    loop {
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            let mut newest = None;
            while let Some(s) = clock_sub.receive()? {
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
        let to = reference_horizon(clk.tick, clk.last_tick);
        for k in from..=to {
            let r = sc.trajectory.eval(sc.time(k));
            publisher.send_copy(Reference {
                tick: k,
                x: r.x.into(),
                v: r.v.into(),
                f: r.f.into(),
            })?;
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
    transport::exit::exit_code("swarm-navigator", run(&a))
}
