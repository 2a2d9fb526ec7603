//! One agent inside an agent process: its own ports (on the process's node), the newest
//! perception it holds, and the step that turns a perception into a command.

use anyhow::{Context, Result};
use contract::names::ServiceNames;
use contract::wire::{Command, PerceptionHeader};
use iceoryx2::prelude::PortFactory;
use shared::control::{control_terms, Neighbour, RefState};
use shared::safety::safe_control;
use shared::scenario::Scenario;
use shared::Vec3;
use std::time::Duration;
use transport::port::{Publisher, Subscriber};
use transport::services::{self, ClockService, Open, Sizing};
use transport::time::mono_ns;

/// One agent's ports and state between ticks.
pub struct Agent {
    pub id: u32,
    perception: Subscriber<[contract::wire::NeighbourSample], PerceptionHeader>,
    neighbours: Vec<Neighbour>,
    /// The newest perception not yet answered, and when it arrived.
    pending: Option<(PerceptionHeader, u64)>,
    last_tick: Option<u64>,
    pub commands: u64,
    pub rejected: u64,
}

/// What the process's faults do to the next command (soak tests).
#[derive(Debug, Clone, Copy, Default)]
pub struct Faults {
    /// Sleep before sending (a slow agent).
    pub delay: Duration,
    /// Send this value in every component instead of the command (a corrupt command).
    pub corrupt: Option<f64>,
}

/// What the agents of one process share: one iceoryx2 node, the run-wide services
/// opened once, one publisher for all their commands (the world binds each agent to it)
/// and one clock subscriber. With a node per agent, every new node made iceoryx2 read the
/// details of every node already on the shared services: quadratic in the agents at
/// start. With a command publisher per agent, the world's one subscriber had n
/// connections to look through for every command it took: quadratic in the agents every
/// tick; with a clock subscriber per agent, every clock sample went out n times.
pub struct Shared {
    node: iceoryx2::prelude::Node<transport::Ipc>,
    names: ServiceNames,
    _commands: services::CommandService,
    publisher: Publisher<Command>,
    clock: ClockService,
    clock_sub: Subscriber<contract::wire::Clock>,
    n: usize,
    timeout: Duration,
}

impl Shared {
    /// The node `name` of run `run_id` and the run's commands and clock services.
    pub fn open(run_id: &str, name: &str, n: usize, timeout: Duration) -> Result<Self> {
        let names = ServiceNames::new(run_id);
        let sz = Sizing { agents: n };
        let node = transport::node::create_node(run_id, name)
            .with_context(|| format!("{name}: starting iceoryx2"))?;
        let opening = |what: &str| format!("{name}: opening the {what} service");
        let commands = services::retry(timeout, || services::commands(&node, &names, sz, 1, Open))
            .with_context(|| opening("commands"))?;
        let publisher = transport::port::publisher(&commands)
            .with_context(|| format!("{name}: a port on the commands service"))?;
        let clock = services::retry(timeout, || services::clock(&node, &names, sz, Open))
            .with_context(|| opening("clock"))?;
        let clock_sub = transport::port::subscriber(&clock)
            .with_context(|| format!("{name}: a port on the clock service"))?;
        Ok(Self {
            node,
            names,
            _commands: commands,
            publisher,
            clock,
            clock_sub,
            n,
            timeout,
        })
    }

    /// The process's iceoryx2 node.
    pub fn node(&self) -> &iceoryx2::prelude::Node<transport::Ipc> {
        &self.node
    }

    /// The run's service names.
    pub fn names(&self) -> &ServiceNames {
        &self.names
    }

    /// Is the world still there (it publishes the clock)?
    pub fn world_alive(&self) -> bool {
        self.clock.dynamic_config().number_of_publishers() > 0
    }

    /// Take the clock samples that arrived: whether the world asked to stop.
    pub fn stop_requested(&self) -> Result<bool> {
        let mut stop = false;
        while let Some(c) = self.clock_sub.receive()? {
            stop |= c.payload().stop != 0;
        }
        Ok(stop)
    }
}

impl Agent {
    /// Agent `id`'s port: a subscriber on its perception service (the world has created it).
    pub fn open(shared: &Shared, id: u32) -> Result<Self> {
        let node = &shared.node;
        let perception = services::retry(shared.timeout, || {
            services::perception(node, &shared.names, id, Open)
        })
        .with_context(|| format!("agent {id}: opening the perception service"))?;
        let port_on = |what: &str| format!("agent {id}: a port on the {what} service");
        Ok(Self {
            id,
            perception: transport::port::subscriber(&perception)
                .with_context(|| port_on("perception"))?,
            neighbours: Vec::with_capacity(shared.n),
            pending: None,
            last_tick: None,
            commands: 0,
            rejected: 0,
        })
    }

    /// Take what arrived: keeps the newest perception of a tick this agent has not
    /// answered yet.
    pub fn receive(&mut self) -> Result<()> {
        let id = self.id;
        while let Some(s) = self.perception.receive()? {
            let h = *s.user_header();
            if h.agent != id {
                self.rejected += 1;
                tracing::warn!(
                    agent = id,
                    got = h.agent,
                    tick = h.tick,
                    "perception for another agent rejected"
                );
                continue;
            }
            if self.last_tick.is_some_and(|l| h.tick <= l) {
                self.rejected += 1;
                tracing::warn!(agent = id, tick = h.tick, last = ?self.last_tick, "stale perception rejected");
                continue;
            }
            self.neighbours.clear();
            self.neighbours
                .extend(s.payload().iter().map(|p| Neighbour {
                    id: p.id,
                    rel_x: Vec3::from(p.rel_x),
                    rel_v: Vec3::from(p.rel_v),
                }));
            self.pending = Some((h, mono_ns()));
        }
        Ok(())
    }

    /// Is a perception waiting for its answer?
    pub fn has_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// Answer the pending perception, if any: the control law, then the command, sent
    /// through the process's publisher (`shared`).
    pub fn answer(&mut self, shared: &Shared, s: &Scenario, faults: Faults) -> Result<bool> {
        let Some((h, received)) = self.pending.take() else {
            return Ok(false);
        };
        let r = h.reference;
        let reference = RefState {
            x: Vec3::from(r.x),
            v: Vec3::from(r.v),
            f: Vec3::from(r.f),
        };
        let (i, x, v) = (self.id as usize, Vec3::from(h.x), Vec3::from(h.v));
        let u_nom = control_terms(i, x, v, &self.neighbours, &s.offsets, &reference, &s.params);
        let filtered = safe_control(u_nom.total(), i, v, &self.neighbours, s.safety.as_ref());
        let mut u = filtered.u;
        if !faults.delay.is_zero() {
            std::thread::sleep(faults.delay);
        }
        if let Some(bad) = faults.corrupt {
            tracing::warn!(
                agent = self.id,
                tick = h.tick,
                value = bad,
                "fault injection: corrupting this command"
            );
            u = Vec3::new(bad, bad, bad);
        }
        let sent_ns = mono_ns();
        shared
            .publisher
            .send_copy(Command {
                tick: h.tick,
                agent: self.id,
                active: u16::try_from(filtered.active).unwrap_or(u16::MAX),
                infeasible: u16::from(filtered.infeasible),
                u: u.into(),
                correction: filtered.correction,
                perception_published_ns: h.published_ns,
                received_ns: received,
                sent_ns,
            })
            .with_context(|| format!("agent {}: sending its command", self.id))?;
        self.commands += 1;
        self.last_tick = Some(h.tick);
        Ok(true)
    }
}
