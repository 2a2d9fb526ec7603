//! The IPC floor of the latency benchmark: a raw iceoryx2 publish-subscribe ping-pong
//! between two processes, waiting with the same [`Wait`] strategies as the swarm.
//! `ping` creates the services and times each round trip; `pong` (another process)
//! echoes every sample. What is left of a swarm tick above n times this is the swarm's.

use crate::port;
use crate::services::{self, Access, Create, EventLimits, EventService, Open, PubSubLimits};
use crate::time::mono_ns;
use crate::wait::{Wait, Waited, Waiter};
use crate::Ipc;
use anyhow::{bail, Context, Result};
use contract::names::ServiceNames;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;
use std::time::{Duration, Instant};

/// The value `ping` sends to tell `pong` to end.
const STOP: u64 = u64::MAX;

type Leg = publish_subscribe::PortFactory<Ipc, u64, ()>;

/// One direction of the ping-pong: a publisher and a subscriber of `u64`s.
const LEG: PubSubLimits = PubSubLimits {
    publishers: 2,
    subscribers: 2,
    nodes: 4,
    buffer: 2,
    history: 0,
};

/// "A sample of one leg arrived".
const WAKE: EventLimits = EventLimits {
    notifiers: 2,
    listeners: 2,
    nodes: 4,
};

fn leg<A: Access>(node: &Node<Ipc>, name: &str, access: A) -> Result<Leg, A::Error> {
    services::pubsub::<u64, A>(node, name, &LEG, access)
}

fn wake<A: Access>(node: &Node<Ipc>, name: &str, access: A) -> Result<EventService, A::Error> {
    services::event_named(node, name, &WAKE, access)
}

/// Time `iterations` round trips (after `warmup` untimed ones) against a `pong` process
/// of the same run id, started by the caller. Returns the round-trip times in ns.
pub fn ping(
    run_id: &str,
    wait: Wait,
    warmup: u64,
    iterations: u64,
    timeout: Duration,
) -> Result<Vec<u64>> {
    let names = ServiceNames::new(run_id);
    let node = crate::node::create_node(run_id, "floor-ping")?;
    let out = leg(&node, &names.floor("ping"), Create)?;
    let back = leg(&node, &names.floor("pong"), Create)?;
    let out_wake = wake(&node, &names.floor_wake("ping"), Create)?;
    let back_wake = wake(&node, &names.floor_wake("pong"), Create)?;
    let publisher = port::publisher(&out)?;
    let subscriber = port::subscriber(&back)?;
    let notifier = port::notifier(&out_wake)?;
    let listener = port::listener(&back_wake)?;
    let waiter = Waiter::new(wait, listener);
    // The peer is ready once it subscribes to ping and publishes pong.
    let start = Instant::now();
    while out.dynamic_config().number_of_subscribers() == 0
        || back.dynamic_config().number_of_publishers() == 0
        || out_wake.dynamic_config().number_of_listeners() == 0
    {
        if start.elapsed() > timeout {
            bail!(
                "IPC floor: the pong process did not connect within {:.0} s",
                timeout.as_secs_f64()
            );
        }
        if crate::signals::stop_requested() {
            bail!("IPC floor: stopped by a signal");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let notify = wait.needs_notify();
    let mut rtt = Vec::with_capacity(iterations as usize);
    for k in 0..warmup + iterations {
        let t0 = mono_ns();
        publisher.send_copy(k)?;
        if notify {
            notifier.notify()?;
        }
        let got = waiter.wait(Some(t0 + timeout.as_nanos() as u64), || {
            while let Some(s) = subscriber.receive()? {
                if *s.payload() == k {
                    return Ok(Some(mono_ns()));
                }
            }
            Ok(None)
        })?;
        match got {
            Waited::Got(t1) => {
                if k >= warmup {
                    rtt.push(t1 - t0);
                }
            }
            Waited::Timeout => bail!("IPC floor: no pong for round trip {k}"),
            Waited::Stopped => bail!("IPC floor: stopped by a signal"),
        }
    }
    let _ = publisher.send_copy(STOP);
    let _ = notifier.notify();
    Ok(rtt)
}

/// Echo every ping of run `run_id` until `ping` says stop or disappears.
pub fn pong(run_id: &str, wait: Wait, timeout: Duration) -> Result<()> {
    let names = ServiceNames::new(run_id);
    let node = crate::node::create_node(run_id, "floor-pong")?;
    let t = timeout;
    let opening = "IPC floor: opening the ping process's services";
    let inp = services::retry(t, || leg(&node, &names.floor("ping"), Open)).context(opening)?;
    let back = services::retry(t, || leg(&node, &names.floor("pong"), Open)).context(opening)?;
    let in_wake =
        services::retry(t, || wake(&node, &names.floor_wake("ping"), Open)).context(opening)?;
    let back_wake =
        services::retry(t, || wake(&node, &names.floor_wake("pong"), Open)).context(opening)?;
    let listener = port::listener(&in_wake)?;
    let subscriber = port::subscriber(&inp)?;
    let notifier = port::notifier(&back_wake)?;
    let publisher = port::publisher(&back)?;
    let waiter = Waiter::new(wait, listener);
    let notify = wait.needs_notify();
    loop {
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            Ok(subscriber.receive()?.map(|s| *s.payload()))
        })?;
        match got {
            Waited::Got(STOP) => return Ok(()),
            Waited::Got(k) => {
                publisher.send_copy(k)?;
                if notify {
                    notifier.notify()?;
                }
            }
            Waited::Timeout => {
                if inp.dynamic_config().number_of_publishers() == 0 {
                    bail!("IPC floor: the ping process is gone");
                }
            }
            Waited::Stopped => return Ok(()),
        }
    }
}
