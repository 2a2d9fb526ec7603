//! A far host's link (host h > 0): in domain h it stands in for the world. It creates the
//! run's services there with the world's own limits (`transport::services`: the same
//! buffers, history and port counts), tells host 0 once its agents have every port the
//! world waits for, then publishes the clock samples and perceptions that come down and
//! wakes the agents as the world would; the agents' commands go up as they are sent.

use crate::frame::{self, Item};
use crate::keys;
use crate::session::{self, Endpoints};
use anyhow::{Context, Result};
use contract::names::ServiceNames;
use contract::wire::{Clock, NeighbourSample, PerceptionHeader};
use iceoryx2::prelude::PortFactory;
use std::collections::BTreeMap;
use std::ops::RangeInclusive;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use transport::error::{CreateError, OpenError};
use transport::port::{self, Notifier, Publisher};
use transport::services::{self, Create, Open, PerceptionService, Sizing};
use transport::time::mono_ns;
use transport::wait::{Wait, Waited, Waiter};

/// What a far host's link is started with.
pub struct FarSettings {
    pub run_id: String,
    pub host: u32,
    pub n: usize,
    pub wait: Wait,
    pub start_timeout: Duration,
    /// The agents this host runs.
    pub agents: RangeInclusive<u32>,
    /// Agents woken together (their process's first agent's wake), as the world does.
    pub groups: Vec<RangeInclusive<u32>>,
    pub connect: String,
}

/// How long after the stop the link waits for its agents to leave.
const LINGER: Duration = Duration::from_secs(2);
/// How often a Ready is repeated until host 0 welcomes it.
const READY_EVERY: Duration = Duration::from_millis(100);
/// Nothing from host 0 for this long once welcomed: say Ready again (a restarted host 0
/// link knows nothing of this host until it does; a live one just welcomes it again).
const SILENCE: Duration = Duration::from_millis(300);

/// Run the link until the world's stop has reached the agents (Ok(0)), a signal
/// (Ok(130)) or an error.
pub fn run(s: &FarSettings) -> Result<i32> {
    let session = Arc::new(session::open(Endpoints::Connect(&s.connect))?);
    tracing::info!(connect = %s.connect, host = s.host, "zenoh session open");
    let up = Arc::new(session::publisher(&session, keys::up(&s.run_id, s.host))?);
    let down = Domain::create(s)?;
    let done = Arc::new(AtomicBool::new(false));
    let up_thread = std::thread::Builder::new().name("up".into()).spawn({
        let (up, done) = (up.clone(), done.clone());
        let (run_id, host, n, wait, timeout) =
            (s.run_id.clone(), s.host, s.n, s.wait, s.start_timeout);
        move || {
            let r = up_loop(&up, &run_id, host, n, wait, timeout, &done);
            done.store(true, Ordering::Relaxed);
            r
        }
    })?;
    let code = down_loop(s, &session, &up, &down, &done);
    done.store(true, Ordering::Relaxed);
    let upr = up_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the up thread panicked"))?;
    let code = code?;
    upr?;
    drop(up);
    if let Ok(session) = Arc::try_unwrap(session) {
        let _ = zenoh::Wait::wait(session.close());
    }
    Ok(code)
}

/// The services the link created in its domain and its ports on them.
struct Domain {
    perception: BTreeMap<
        u32,
        (
            PerceptionService,
            Publisher<[NeighbourSample], PerceptionHeader>,
        ),
    >,
    wakes: BTreeMap<u32, Notifier>,
    /// After agent i's perception: the wake to notify, if any (see [`wake_plan`]).
    plan: BTreeMap<u32, Option<u32>>,
    commands: services::CommandService,
    /// The command publishers (and clock subscribers) the host's agents have when ready:
    /// one per process.
    speakers: usize,
    clock_service: services::ClockService,
    clock: Publisher<Clock>,
    // Kept for the life of the link: the services of the domain stay while it lives.
    _world_wake: services::EventService,
    _wake_services: Vec<services::EventService>,
    _node: iceoryx2::prelude::Node<transport::Ipc>,
}

impl Domain {
    /// Create every service the host's agents open, as the world creates them; a
    /// restarted link (its predecessor was killed) opens them instead, since its agents
    /// still hold them.
    fn create(s: &FarSettings) -> Result<Self> {
        let names = ServiceNames::new(&s.run_id);
        // The host's agent processes: one command publisher each, with its agents' batch.
        let here: Vec<RangeInclusive<u32>> = s
            .groups
            .iter()
            .filter(|g| s.agents.contains(g.start()))
            .cloned()
            .collect();
        let (speakers, batch) = services::command_speakers(s.agents.clone().count(), &here);
        let sz = Sizing::new(s.n).spoken_by(speakers);
        let who = format!("link {}", s.host);
        let node =
            transport::node::create_node_in(&s.run_id, &format!("link-{}-down", s.host), s.host)
                .with_context(|| format!("{who}: starting iceoryx2"))?;
        let creating = format!("{who}: creating the run's services in domain {}", s.host);
        let mut reopened = 0;
        // The clock first: creating the node removed a killed predecessor's clock
        // publisher, and an agent that finds none for long takes the world for gone.
        let clock_service = own(
            &mut reopened,
            || services::clock(&node, &names, sz, Create),
            || services::clock(&node, &names, sz, Open),
        )
        .context(creating.clone())?;
        let clock = port::publisher(&clock_service)?;
        let mut perception = BTreeMap::new();
        let mut wakes = BTreeMap::new();
        let mut wake_services = Vec::new();
        for i in s.agents.clone() {
            let svc = own(
                &mut reopened,
                || services::perception(&node, &names, i, Create),
                || services::perception(&node, &names, i, Open),
            )
            .context(creating.clone())?;
            let publisher = port::slice_publisher(&svc, sz.max_neighbours())?;
            perception.insert(i, (svc, publisher));
            let wake = names.agent_wake(i);
            let w = own(
                &mut reopened,
                || services::event(&node, &wake, sz, false, Create),
                || services::event(&node, &wake, sz, false, Open),
            )
            .context(creating.clone())?;
            wakes.insert(i, port::notifier(&w)?);
            wake_services.push(w);
        }
        let commands = own(
            &mut reopened,
            || services::commands(&node, &names, sz, batch, Create),
            || services::commands(&node, &names, sz, 1, Open),
        )
        .context(creating.clone())?;
        let world_wake = own(
            &mut reopened,
            || services::event(&node, &names.world_wake(), sz, true, Create),
            || services::event(&node, &names.world_wake(), sz, true, Open),
        )
        .context(creating.clone())?;
        Ok(Self {
            perception,
            wakes,
            plan: wake_plan(&s.agents, &s.groups),
            commands,
            speakers,
            clock_service,
            clock,
            _world_wake: world_wake,
            _wake_services: wake_services,
            _node: node,
        })
    }

    /// Do the host's agents have every port the world waits for (a perception
    /// subscriber each, a command publisher and a clock subscriber per process)?
    fn ready(&self) -> bool {
        self.perception
            .values()
            .all(|(svc, _)| svc.dynamic_config().number_of_subscribers() >= 1)
            && self.commands.dynamic_config().number_of_publishers() >= self.speakers
            && self.clock_service.dynamic_config().number_of_subscribers() >= self.speakers
    }

    /// Has every agent left (no perception subscriber)?
    fn deserted(&self) -> bool {
        self.perception
            .values()
            .all(|(svc, _)| svc.dynamic_config().number_of_subscribers() == 0)
    }
}

/// `create`, or `open` where the service exists and live processes hold it: a restarted
/// link (its predecessor was killed) finds its agents still holding the domain's
/// services. Counts the reopened ones in `reopened`.
fn own<S>(
    reopened: &mut usize,
    create: impl FnOnce() -> Result<S, CreateError>,
    open: impl FnOnce() -> Result<S, OpenError>,
) -> Result<S> {
    match create() {
        Ok(s) => Ok(s),
        Err(CreateError::RunIdInUse { .. }) => {
            *reopened += 1;
            Ok(open()?)
        }
        Err(e) => Err(e.into()),
    }
}

/// For each agent of `agents`: the wake to notify after its perception. An agent alone
/// in its process is woken on its own; a group on its first agent's, after its last.
fn wake_plan(
    agents: &RangeInclusive<u32>,
    groups: &[RangeInclusive<u32>],
) -> BTreeMap<u32, Option<u32>> {
    let mut plan: BTreeMap<u32, Option<u32>> = agents.clone().map(|i| (i, Some(i))).collect();
    for g in groups {
        for i in g.clone() {
            plan.insert(i, None);
        }
        plan.insert(*g.end(), Some(*g.start()));
    }
    plan
}

fn down_loop(
    s: &FarSettings,
    session: &zenoh::Session,
    up: &zenoh::pubsub::Publisher<'static>,
    d: &Domain,
    done: &AtomicBool,
) -> Result<i32> {
    let inbox = session::subscriber(session, keys::down(&s.run_id, s.host))?;
    let notify = s.wait.needs_notify();
    let mut welcomed = false;
    let mut last_ready: Option<Instant> = None;
    let mut last_heard = Instant::now();
    let mut stopped_at: Option<Instant> = None;
    let mut unknown = 0u64;
    loop {
        if transport::signals::stop_requested() {
            return Ok(130);
        }
        if done.load(Ordering::Relaxed) {
            anyhow::bail!("the up side ended first (see above)");
        }
        if let Some(at) = stopped_at {
            if d.deserted() || at.elapsed() > LINGER {
                tracing::info!(
                    deserted = d.deserted(),
                    "the world's stop reached the agents"
                );
                return Ok(0);
            }
        }
        if welcomed && stopped_at.is_none() && last_heard.elapsed() >= SILENCE {
            tracing::warn!(
                silent_ms = last_heard.elapsed().as_millis() as u64,
                "nothing from host 0; saying Ready again"
            );
            welcomed = false;
        }
        if !welcomed && last_ready.is_none_or(|t| t.elapsed() >= READY_EVERY) && d.ready() {
            let mut buf = Vec::new();
            frame::encode(
                &Item::Ready {
                    host: s.host,
                    agents: s.agents.clone().collect(),
                },
                &mut buf,
            );
            session::put(up, buf)?;
            if last_ready.is_none() {
                tracing::info!("the agents are ready; told host 0");
            }
            last_ready = Some(Instant::now());
        }
        let Some(items) = session::receive(&inbox, Duration::from_millis(10))? else {
            continue;
        };
        last_heard = Instant::now();
        let mut stop = false;
        for item in items {
            match item {
                Item::Welcome { .. } => {
                    if !welcomed {
                        tracing::info!("host 0 stands in for the agents");
                    }
                    welcomed = true;
                }
                Item::Clock(c) => {
                    stop |= c.stop != 0;
                    d.clock.send_copy(c)?;
                }
                Item::Perception { header, neighbours } => {
                    let Some((_, publisher)) = d.perception.get(&header.agent) else {
                        unknown += 1;
                        if unknown == 1 {
                            tracing::warn!(
                                agent = header.agent,
                                "perception for an agent of another host; dropped"
                            );
                        }
                        continue;
                    };
                    let sample = publisher.loan_slice_uninit(neighbours.len())?;
                    let mut sample = sample;
                    *sample.user_header_mut() = header;
                    let sample = sample.write_from_fn(|k| neighbours[k]);
                    publisher.send(sample)?;
                    if let (true, Some(Some(w))) = (notify, d.plan.get(&header.agent)) {
                        let _ = d.wakes[w].notify();
                    }
                }
                other => tracing::warn!(?other, "unexpected item from host 0; ignored"),
            }
        }
        if stop {
            for w in d.wakes.values() {
                let _ = w.notify();
            }
            stopped_at.get_or_insert_with(Instant::now);
        }
    }
}

fn up_loop(
    up: &zenoh::pubsub::Publisher<'static>,
    run_id: &str,
    host: u32,
    n: usize,
    wait: Wait,
    timeout: Duration,
    done: &AtomicBool,
) -> Result<()> {
    let names = ServiceNames::new(run_id);
    let sz = Sizing::new(n);
    let who = format!("link {host}");
    let node = transport::node::create_node_in(run_id, &format!("link-{host}-up"), host)
        .with_context(|| format!("{who}: starting iceoryx2"))?;
    let commands = services::retry(timeout, || services::commands(&node, &names, sz, 1, Open))
        .with_context(|| format!("{who}: opening the commands service"))?;
    let commands = port::subscriber(&commands)?;
    let wake = services::retry(timeout, || {
        services::event(&node, &names.world_wake(), sz, true, Open)
    })
    .with_context(|| format!("{who}: opening the world's wake-up service"))?;
    let waiter = Waiter::new(wait, port::listener(&wake)?);
    let mut buf = Vec::new();
    while !done.load(Ordering::Relaxed) {
        let got = waiter.wait(Some(mono_ns() + 50_000_000), || {
            buf.clear();
            while let Some(c) = commands.receive()? {
                frame::encode(&Item::Command(*c.payload()), &mut buf);
            }
            Ok((!buf.is_empty()).then_some(()))
        })?;
        match got {
            Waited::Got(()) => session::put(up, std::mem::take(&mut buf))?,
            Waited::Stopped => break,
            Waited::Timeout => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_group_is_woken_on_its_first_agent_after_its_last() {
        let plan = super::wake_plan(&(3..=7), &[4..=6]);
        let got: Vec<_> = plan.into_iter().collect();
        assert_eq!(
            got,
            [
                (3, Some(3)),
                (4, None),
                (5, None),
                (6, Some(4)),
                (7, Some(7))
            ]
        );
    }
}
