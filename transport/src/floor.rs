//! The IPC floor of the latency benchmark: a raw iceoryx2 publish-subscribe ping-pong
//! between two processes, waiting with the same [`Wait`] strategies as the swarm.
//! `ping` creates the services and times each round trip; `pong` (another process)
//! echoes every sample. What is left of a swarm tick above n times this is the swarm's.

use crate::time::mono_ns;
use crate::wait::{Wait, Waited, Waiter};
use crate::Ipc;
use anyhow::{anyhow, bail, Result};
use contract::names::ServiceNames;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::time::{Duration, Instant};

/// The value `ping` sends to tell `pong` to end.
const STOP: u64 = u64::MAX;

type Leg = publish_subscribe::PortFactory<Ipc, u64, ()>;

fn leg(node: &Node<Ipc>, name: &str, create: bool) -> Result<Leg> {
    let sn = ServiceName::new(name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
    let b = node.service_builder(&sn).publish_subscribe::<u64>();
    if create {
        b.max_publishers(2)
            .max_subscribers(2)
            .max_nodes(4)
            .subscriber_max_buffer_size(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}"))
    } else {
        b.open().map_err(|e| anyhow!("opening {name}: {e:?}"))
    }
}

fn wake(node: &Node<Ipc>, name: &str, create: bool) -> Result<event::PortFactory<Ipc>> {
    let sn = ServiceName::new(name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
    let b = node.service_builder(&sn).event();
    if create {
        b.max_notifiers(2)
            .max_listeners(2)
            .max_nodes(4)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}"))
    } else {
        b.open().map_err(|e| anyhow!("opening {name}: {e:?}"))
    }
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
    let out = leg(&node, &names.floor("ping"), true)?;
    let back = leg(&node, &names.floor("pong"), true)?;
    let out_wake = wake(&node, &names.floor_wake("ping"), true)?;
    let back_wake = wake(&node, &names.floor_wake("pong"), true)?;
    let publisher = out
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("ping publisher: {e:?}"))?;
    let subscriber = back
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow!("pong subscriber: {e:?}"))?;
    let notifier = out_wake
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("ping notifier: {e:?}"))?;
    let listener = back_wake
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("pong listener: {e:?}"))?;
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
        publisher
            .send_copy(k)
            .map_err(|e| anyhow!("sending ping: {e:?}"))?;
        if notify {
            notifier
                .notify()
                .map_err(|e| anyhow!("notifying pong: {e:?}"))?;
        }
        let got = waiter.wait(Some(t0 + timeout.as_nanos() as u64), || {
            while let Some(s) = subscriber
                .receive()
                .map_err(|e| anyhow!("receiving pong: {e:?}"))?
            {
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
    let inp = crate::services::retry("opening floor ping", t, || {
        leg(&node, &names.floor("ping"), false)
    })?;
    let back = crate::services::retry("opening floor pong", t, || {
        leg(&node, &names.floor("pong"), false)
    })?;
    let in_wake = crate::services::retry("opening floor ping wake", t, || {
        wake(&node, &names.floor_wake("ping"), false)
    })?;
    let back_wake = crate::services::retry("opening floor pong wake", t, || {
        wake(&node, &names.floor_wake("pong"), false)
    })?;
    let listener = in_wake
        .listener_builder()
        .create()
        .map_err(|e| anyhow!("ping listener: {e:?}"))?;
    let subscriber = inp
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow!("ping subscriber: {e:?}"))?;
    let notifier = back_wake
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("pong notifier: {e:?}"))?;
    let publisher = back
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("pong publisher: {e:?}"))?;
    let waiter = Waiter::new(wait, listener);
    let notify = wait.needs_notify();
    loop {
        let got = waiter.wait(Some(mono_ns() + 1_000_000_000), || {
            Ok(subscriber
                .receive()
                .map_err(|e| anyhow!("receiving ping: {e:?}"))?
                .map(|s| *s.payload()))
        })?;
        match got {
            Waited::Got(STOP) => return Ok(()),
            Waited::Got(k) => {
                publisher
                    .send_copy(k)
                    .map_err(|e| anyhow!("sending pong: {e:?}"))?;
                if notify {
                    notifier
                        .notify()
                        .map_err(|e| anyhow!("notifying ping: {e:?}"))?;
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
