//! Host 0's link: in the world's iceoryx2 domain it stands in for the far agents. Once a
//! far host says its agents are ready, the link subscribes to their perceptions and the
//! clock (and has one command publisher for every far agent), so the world's start
//! condition (every agent's ports) holds exactly when theirs do. Down: woken once a tick
//! on the far agents' group wake, it sends each host its clock samples and perceptions in
//! one message. Up: every command that arrives is published by that one publisher (the
//! world, which takes the far agents as one process, binds each far agent to it) and
//! wakes the world.

use crate::frame::{self, Item};
use crate::keys;
use crate::session::{self, Endpoints};
use anyhow::{bail, Context, Result};
use contract::names::ServiceNames;
use contract::wire::{Clock, Command, NeighbourSample, PerceptionHeader};
use iceoryx2::prelude::PortFactory;
use std::collections::BTreeMap;
use std::ops::RangeInclusive;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Duration;
use transport::port::{self, Publisher, Subscriber};
use transport::services::{self, Open, Sizing};
use transport::time::mono_ns;
use transport::wait::{Wait, Waited, Waiter};

/// What host 0's link is started with.
pub struct HomeSettings {
    pub run_id: String,
    pub n: usize,
    pub wait: Wait,
    pub start_timeout: Duration,
    /// The agents of host `h + 1` at index `h`.
    pub remote: Vec<RangeInclusive<u32>>,
    pub listen: String,
    /// Where to write the latencies at the end (`link-latency.json`), if anywhere.
    pub latency_out: Option<std::path::PathBuf>,
}

/// A far host whose agents are ready: the up side made their command publishers.
struct Joined {
    host: u32,
}

/// Run host 0's link until the world's stop has gone to every far host (Ok(0)), a
/// signal (Ok(130)) or an error.
pub fn run(s: &HomeSettings) -> Result<i32> {
    anyhow::ensure!(!s.remote.is_empty(), "--remote: no far host's agents given");
    let far_first = *s.remote[0].start();
    let session = Arc::new(session::open(Endpoints::Listen(&s.listen))?);
    tracing::info!(listen = %s.listen, hosts = s.remote.len(), "zenoh session open");
    let done = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel::<Joined>();
    let up = std::thread::Builder::new().name("up".into()).spawn({
        let (session, done) = (session.clone(), done.clone());
        let (run_id, n, wait, remote) = (s.run_id.clone(), s.n, s.wait, s.remote.clone());
        let (timeout, latency_out) = (s.start_timeout, s.latency_out.clone());
        move || {
            let r = up_loop(&session, &run_id, n, wait, timeout, &remote, &done, &tx)
                .and_then(|latency| write_latency(&latency, latency_out.as_deref()));
            done.store(true, Ordering::Relaxed);
            r
        }
    })?;
    let down = down_loop(s, far_first, &session, &done, &rx);
    done.store(true, Ordering::Relaxed);
    let up = up
        .join()
        .map_err(|_| anyhow::anyhow!("the up thread panicked"))?;
    let code = down?;
    up?;
    if let Ok(session) = Arc::try_unwrap(session) {
        let _ = zenoh::Wait::wait(session.close());
    }
    Ok(code)
}

/// A joined host's ports on the down side: a perception subscriber per agent and one
/// clock subscriber, whose samples are forwarded (the world counts a clock subscriber
/// per agent process; it takes the far agents as one).
type StandIn = (
    Vec<Subscriber<[NeighbourSample], PerceptionHeader>>,
    Subscriber<Clock>,
);

/// The far hosts' state on the down side.
struct FarHost {
    agents: RangeInclusive<u32>,
    publisher: zenoh::pubsub::Publisher<'static>,
    ports: Option<StandIn>,
    stopped: bool,
}

fn down_loop(
    s: &HomeSettings,
    far_first: u32,
    session: &zenoh::Session,
    done: &AtomicBool,
    joined: &mpsc::Receiver<Joined>,
) -> Result<i32> {
    let names = ServiceNames::new(&s.run_id);
    let sz = Sizing::new(s.n);
    let node = transport::node::create_node_in(&s.run_id, "link-0-down", 0)
        .context("link 0: starting iceoryx2")?;
    let t = s.start_timeout;
    let opening = |what: String| format!("link 0: opening the {what} service");
    let clock = services::retry(t, || services::clock(&node, &names, sz, Open))
        .with_context(|| opening("clock".into()))?;
    let mut perception = BTreeMap::new();
    for r in &s.remote {
        for i in r.clone() {
            let svc = services::retry(t, || services::perception(&node, &names, i, Open))
                .with_context(|| opening(names.perception(i)))?;
            perception.insert(i, svc);
        }
    }
    let wake = services::retry(t, || {
        services::event(&node, &names.agent_wake(far_first), sz, false, Open)
    })
    .with_context(|| opening(names.agent_wake(far_first)))?;
    let waiter = Waiter::new(s.wait, port::listener(&wake)?);
    let mut hosts: Vec<FarHost> = Vec::new();
    for (h, r) in s.remote.iter().enumerate() {
        hosts.push(FarHost {
            agents: r.clone(),
            publisher: session::publisher(session, keys::down(&s.run_id, h as u32 + 1))?,
            ports: None,
            stopped: false,
        });
    }
    tracing::info!("services open; waiting for the far hosts' agents");
    let mut buf = Vec::new();
    let mut world_seen = false;
    loop {
        if transport::signals::stop_requested() {
            return Ok(130);
        }
        if done.load(Ordering::Relaxed) {
            bail!("the up side ended first (see above)");
        }
        while let Ok(j) = joined.try_recv() {
            let host = &mut hosts[j.host as usize - 1];
            if host.ports.is_none() {
                let mut subs = Vec::new();
                for i in host.agents.clone() {
                    subs.push(port::subscriber(&perception[&i])?);
                }
                host.ports = Some((subs, port::subscriber(&clock)?));
                tracing::info!(host = j.host, agents = ?host.agents, "far host joined");
            }
            // Again for a repeated Ready: the first welcome may have been lost.
            buf.clear();
            frame::encode(&Item::Welcome { host: j.host }, &mut buf);
            session::put(&host.publisher, std::mem::take(&mut buf))?;
        }
        let got = waiter.wait(Some(mono_ns() + 20_000_000), || {
            let mut any = false;
            for host in hosts.iter_mut() {
                any |= forward(host, &mut buf)?;
            }
            Ok(any.then_some(()))
        })?;
        match got {
            Waited::Stopped => return Ok(130),
            Waited::Got(()) => {
                if hosts.iter().all(|h| h.stopped) {
                    tracing::info!("the world's stop went to every far host");
                    return Ok(0);
                }
            }
            Waited::Timeout => {
                let publishers = clock.dynamic_config().number_of_publishers();
                world_seen |= publishers > 0;
                if world_seen && publishers == 0 {
                    bail!("the world is gone (no clock publisher)");
                }
            }
        }
    }
}

/// Send `host` what arrived for it (its clock samples first, then its perceptions);
/// whether anything went.
fn forward(host: &mut FarHost, buf: &mut Vec<u8>) -> Result<bool> {
    let Some((subs, clock)) = &host.ports else {
        return Ok(false);
    };
    buf.clear();
    while let Some(c) = clock.receive()? {
        let c = *c.payload();
        host.stopped |= c.stop != 0;
        frame::encode(&Item::Clock(c), buf);
    }
    for sub in subs {
        while let Some(p) = sub.receive()? {
            frame::encode_perception(p.user_header(), p.payload(), buf);
        }
    }
    if buf.is_empty() {
        return Ok(false);
    }
    session::put(&host.publisher, std::mem::take(buf))?;
    Ok(true)
}

#[allow(clippy::too_many_arguments)]
fn up_loop(
    session: &zenoh::Session,
    run_id: &str,
    n: usize,
    wait: Wait,
    timeout: Duration,
    remote: &[RangeInclusive<u32>],
    done: &AtomicBool,
    joined: &mpsc::Sender<Joined>,
) -> Result<crate::latency::Latency> {
    let names = ServiceNames::new(run_id);
    let sz = Sizing::new(n);
    let node = transport::node::create_node_in(run_id, "link-0-up", 0)
        .context("link 0: starting iceoryx2")?;
    let commands = services::retry(timeout, || services::commands(&node, &names, sz, 1, Open))
        .context("link 0: opening the commands service")?;
    let world_wake = services::retry(timeout, || {
        services::event(&node, &names.world_wake(), sz, true, Open)
    })
    .context("link 0: opening the world's wake-up service")?;
    let world_wake = port::notifier(&world_wake)?;
    // Watches the commands of host 0's agents too: their latency is the floor the far
    // agents' is measured against (docs/hosts.md).
    let observer = port::subscriber(&commands)?;
    let far = |i: u32| remote.iter().any(|r| r.contains(&i));
    let mut latency = crate::latency::Latency::default();
    let inbox = session::subscriber(session, keys::every_up(run_id))?;
    // One publisher speaks for every far agent (the world takes the far agents as one
    // process), made when the first far host is ready; `joined`: the agents it speaks for.
    let mut stand_in: Option<Publisher<Command>> = None;
    let mut speaks_for: std::collections::BTreeSet<u32> = std::collections::BTreeSet::new();
    let mut unknown = 0u64;
    while !done.load(Ordering::Relaxed) && !transport::signals::stop_requested() {
        while let Some(c) = observer.receive()? {
            if !far(c.agent) {
                latency.local(c.payload());
            }
        }
        let Some(items) = session::receive(&inbox, Duration::from_millis(5))? else {
            continue;
        };
        let mut sent = false;
        for item in items {
            match item {
                Item::Ready { host, agents } => {
                    let expected: Vec<u32> = host
                        .checked_sub(1)
                        .and_then(|h| remote.get(h as usize))
                        .map(|r| r.clone().collect())
                        .unwrap_or_default();
                    if expected.is_empty() || agents != expected {
                        bail!(
                            "host {host} says it runs agents {agents:?}; this run gives it {expected:?}"
                        );
                    }
                    if stand_in.is_none() {
                        stand_in = Some(port::publisher(&commands)?);
                    }
                    speaks_for.extend(agents);
                    let _ = joined.send(Joined { host });
                }
                Item::Command(c) => {
                    match stand_in.as_ref().filter(|_| speaks_for.contains(&c.agent)) {
                        Some(p) => {
                            p.send_copy(c)?;
                            latency.far(&c, mono_ns());
                            sent = true;
                        }
                        None => {
                            unknown += 1;
                            if unknown == 1 {
                                tracing::warn!(
                                    agent = c.agent,
                                    "command for an agent no far host runs; dropped"
                                );
                            }
                        }
                    }
                }
                other => tracing::warn!(?other, "unexpected item from a far host; ignored"),
            }
        }
        if sent && wait.needs_notify() {
            let _ = world_wake.notify();
        }
    }
    Ok(latency)
}

/// Log the latencies, and write them to `out` if given.
fn write_latency(latency: &crate::latency::Latency, out: Option<&std::path::Path>) -> Result<()> {
    for line in latency.report() {
        tracing::info!("latency {line}");
    }
    if let Some(p) = out {
        let text = serde_json::to_string_pretty(&latency.summary())?;
        std::fs::write(p, text + "\n").with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
