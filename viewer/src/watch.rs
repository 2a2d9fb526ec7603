//! The viewer's loop: every period, the newest state sample of the world becomes a
//! frame for the live server, and new lines of `events.jsonl` become events. Off the
//! tick path: the viewer only reads (the state service drops what it does not take in
//! time) and is counted nowhere the world waits on; it subscribes to the clock only
//! after the first state sample, so it is never mistaken for a peer before tick 0.

use crate::events::EventTail;
use crate::frame::frame;
use anyhow::{Context, Result};
use contract::names::ServiceNames;
use contract::wire::Clock;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use shared::scenario::Scenario;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use transport::port::{self, Subscriber};
use transport::services::{self, Open, RetryError, Sizing, StateService};
use transport::Ipc;
use viz::live::{Frame, LiveServer};

/// How to watch.
pub struct WatchSettings {
    pub run_id: String,
    pub scenario: Scenario,
    /// How long to wait for the world's state service.
    pub start_timeout: Duration,
    /// Time between two looks at the state (the live view's frame rate).
    pub period: Duration,
    /// The run folder, to follow its `events.jsonl`; `None`: no events.
    pub out: Option<PathBuf>,
}

/// Why the viewer ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The world sent the clock's stop.
    Stopped,
    /// The world's state publisher is gone (the world ended).
    PublisherGone,
    /// The world's node is dead (it was killed).
    WorldDead,
    /// SIGINT or SIGTERM.
    Signal,
}

/// What the viewer saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Watched {
    /// State samples taken (the newest of each period).
    pub samples: u64,
    /// Samples that were replaced by a newer one within the same period.
    pub skipped: u64,
    /// Events forwarded.
    pub events: u64,
    /// The last tick seen.
    pub last_tick: Option<u64>,
}

/// Is a node named `world` of this run alive (or not inspectable)?
fn world_alive(node: &Node<Ipc>) -> bool {
    let mut alive = false;
    let listed = Node::<Ipc>::list(node.config(), |state| {
        let named_world = |d: &Option<iceoryx2::node::NodeDetails>| {
            d.as_ref().is_some_and(|d| d.name().as_str() == "world")
        };
        match &state {
            NodeState::Alive(v) if named_world(v.details()) => alive = true,
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => alive = true,
            _ => {}
        }
        CallbackProgression::Continue
    });
    // Nodes that cannot be listed count as alive: the clock or the launcher ends us.
    listed.is_err() || alive
}

struct Source {
    state: Subscriber<[contract::wire::AgentState], contract::wire::WorldState>,
    service: StateService,
}

impl Source {
    /// The newest sample there is, as a frame, and how many older ones it replaced.
    fn newest(&self, sc: &Scenario) -> Result<(Option<Frame>, u64)> {
        let (mut newest, mut taken) = (None, 0u64);
        while let Some(sample) = self.state.receive()? {
            let h = *sample.user_header();
            let agents = sample.payload();
            let n = (h.agents as usize).min(agents.len());
            newest = Some(frame(sc, &h, &agents[..n]));
            taken += 1;
        }
        Ok((newest, taken.saturating_sub(1)))
    }

    fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }
}

/// Follow the run `s` and feed `server` until the world stops or a signal comes.
pub fn watch(s: &WatchSettings, server: &LiveServer) -> Result<(End, Watched)> {
    let sc = &s.scenario;
    let names = ServiceNames::new(&s.run_id);
    let node =
        transport::node::create_node(&s.run_id, "viewer").context("viewer: starting iceoryx2")?;
    let opened = services::retry(s.start_timeout, || services::state(&node, &names, Open));
    let service =
        match opened {
            Ok(service) => service,
            Err(RetryError::Stopped { .. }) => return Ok((End::Signal, Watched::default())),
            Err(e) => return Err(e).context(
                "viewer: opening the world's state service (is the world running with --state?)",
            ),
        };
    let state = port::subscriber(&service).context("viewer: a port on the state service")?;
    let source = Source { state, service };
    let sz = Sizing::new(sc.n());
    let clock_service =
        services::retry(s.start_timeout, || services::clock(&node, &names, sz, Open))
            .context("viewer: opening the clock service")?;
    let mut clock: Option<Subscriber<Clock>> = None;
    let mut events = s
        .out
        .as_ref()
        .map(|o| EventTail::new(o.join("events.jsonl")));
    let mut seen = Watched::default();
    let mut last_sample = Instant::now();
    let mut last_liveness = Instant::now();
    let mut had_publisher = false;
    let mut stop_seen: Option<Instant> = None;
    tracing::info!(service = %names.state(), "following the world's state");
    let end = loop {
        let round = Instant::now();
        if transport::signals::stop_requested() {
            break End::Signal;
        }
        // Before looking at the state: a stop seen here has its last sample queued.
        let stopped = match &clock {
            Some(c) => {
                let mut stop = false;
                while let Some(sample) = c.receive()? {
                    stop |= sample.payload().stop != 0;
                }
                stop
            }
            None => false,
        };
        let publishers = source.publishers();
        had_publisher |= publishers > 0;
        let gone = had_publisher && publishers == 0;
        let (newest, skipped) = source.newest(sc)?;
        if let Some(f) = newest {
            seen.samples += 1;
            seen.skipped += skipped;
            seen.last_tick = Some(f.tick);
            last_sample = round;
            server.offer(f);
            if clock.is_none() {
                clock = Some(
                    port::subscriber_with_history(&clock_service, 1)
                        .context("viewer: a port on the clock service")?,
                );
            }
        }
        if seen.samples > 0 {
            if let Some(tail) = events.as_mut() {
                match tail.poll() {
                    Ok(lines) => {
                        for e in lines {
                            server.log_event(e.t, e.json.as_bytes());
                            seen.events += 1;
                        }
                    }
                    Err(err) => {
                        tracing::warn!("events.jsonl no longer followed: {err}");
                        events = None;
                    }
                }
            }
        }
        // After its stop the world flushes events.jsonl, then drops its publisher:
        // follow the file until then (or 2 s).
        if stopped && stop_seen.is_none() {
            stop_seen = Some(round);
        }
        if gone {
            break match stop_seen {
                Some(_) => End::Stopped,
                None => End::PublisherGone,
            };
        }
        if stop_seen.is_some_and(|t| t.elapsed() > Duration::from_secs(2)) {
            break End::Stopped;
        }
        if last_sample.elapsed() > Duration::from_secs(2)
            && last_liveness.elapsed() > Duration::from_secs(1)
        {
            last_liveness = Instant::now();
            if !world_alive(&node) {
                break End::WorldDead;
            }
        }
        let next = round + s.period;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    };
    Ok((end, seen))
}
