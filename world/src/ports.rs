//! The world's iceoryx2 ports: it creates every service of the run (it owns them)
//! and waits until every peer has connected before tick 0; [`StatePort`] hands the
//! state to viewers (only when one was asked for) without ever waiting for them.
//! Every agent has its perception service; every group of agents that share a process
//! (`--groups`) also has a group perception service, which the swarm's own agent
//! processes on this host read instead (one sample a tick for all their agents).

use crate::core::TickCore;
use crate::relay::Relay;
use anyhow::{bail, Context, Result};
use contract::names::ServiceNames;
use contract::wire::{
    AgentState, Clock, Command, GroupPerceptionHeader, NeighbourSample, PerceptionHeader,
    PerceptionRecord, Reference, WorldState,
};
use iceoryx2::prelude::{Node, PortFactory};
use iceoryx2::service::port_factory::event;
use std::time::{Duration, Instant};
use transport::port::{self, Listener, Notifier, Publisher, Subscriber};
use transport::services::{
    self, ClockService, CommandService, Create, EventService, GroupCommandService,
    GroupPerceptionService, PerceptionService, ReferenceService, Sizing, StateService,
};
use transport::time::mono_ns;
use transport::{Ipc, Standard};

pub struct AgentPorts {
    pub service: PerceptionService,
    pub publisher: Publisher<[NeighbourSample], PerceptionHeader>,
    pub wake: AgentWake,
}

/// An agent's wake-up: the runtime's own event for the swarm's agent processes, the
/// standard `ipc` one for an external agent (`--external`; see [`crate::relay`]).
pub enum AgentWake {
    Own(EventService, Notifier),
    External(event::PortFactory<Standard>, Notifier<Standard>),
}

impl AgentWake {
    /// Wake the agent's listeners; returns how many were notified.
    pub fn notify(&self) -> Result<usize, transport::SendError> {
        match self {
            AgentWake::Own(_, n) => n.notify(),
            AgentWake::External(_, n) => n.notify(),
        }
    }
}

/// The group perception of agents that share a process.
pub struct GroupPorts {
    pub agents: std::ops::RangeInclusive<u32>,
    pub service: GroupPerceptionService,
    pub publisher: Publisher<[PerceptionRecord], GroupPerceptionHeader>,
}

impl GroupPorts {
    /// Does a process read this group's sample (else its agents' own services are used:
    /// host 0's link for far agents)?
    pub fn subscribed(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() > 0
    }
}

pub struct WorldPorts {
    /// External agents' wake-ups passed on to `wake` (only with external agents).
    pub relay: Option<Relay>,
    pub agents: Vec<AgentPorts>,
    /// One per group of two agents or more, in the order of the groups.
    pub groups: Vec<GroupPorts>,
    pub commands_service: CommandService,
    pub commands: Subscriber<Command>,
    /// The swarm's own agent processes' commands, a process's tick in one sample.
    pub group_commands_service: GroupCommandService,
    pub group_commands: Subscriber<[Command]>,
    pub wake_service: EventService,
    pub wake: Option<Listener>,
    pub reference_service: ReferenceService,
    pub reference: Subscriber<Reference>,
    pub clock_service: ClockService,
    pub clock: Publisher<Clock>,
    pub navigator_wake_service: EventService,
    pub navigator_wake: Notifier,
    /// The command publishers (and clock subscribers, the navigator's aside) tick 0 waits
    /// for: one per agent process (its agents share them; host 0's link speaks for every
    /// far agent), one per agent alone.
    pub speakers: usize,
    // Dropped last: the ports above hold the nodes' resources.
    pub node: Node<Ipc>,
    /// The external agents' wake-ups (only with external agents).
    pub outside_node: Option<Node<Standard>>,
}

impl WorldPorts {
    /// Create every service of the run and the world's ports on them; `groups`: the
    /// agents that share a process (and one publisher of commands); `external`: the
    /// agents of processes outside the runtime, woken by standard `ipc` events. Fails at
    /// once if the run's services exist already (the run id is in use).
    pub fn create(
        run_id: &str,
        names: &ServiceNames,
        n: usize,
        groups: &[std::ops::RangeInclusive<u32>],
        external: &[u32],
    ) -> Result<Self> {
        let node =
            transport::node::create_node(run_id, "world").context("world: starting iceoryx2")?;
        let outside_node = if external.is_empty() {
            None
        } else {
            Some(
                transport::node::create_node_of::<Standard>(
                    run_id,
                    "world",
                    transport::node::domain(),
                )
                .context("world: starting iceoryx2")?,
            )
        };
        let (speakers, batch) = services::command_speakers(n, groups);
        let sz = Sizing::new(n).spoken_by(speakers);
        // Every error names its service; a run id in use fails at the first one.
        let creating = "world: creating the run's services";
        let mut agents = Vec::with_capacity(n);
        for id in 0..n as u32 {
            let service = services::perception(&node, names, id, Create).context(creating)?;
            let publisher = port::slice_publisher(&service, sz.max_neighbours())?;
            let wake_name = names.agent_wake(id);
            let wake = match outside_node.as_ref().filter(|_| external.contains(&id)) {
                Some(outside) => {
                    let s = services::event(outside, &wake_name, sz, false, Create)
                        .context(creating)?;
                    let n = port::notifier(&s)?;
                    AgentWake::External(s, n)
                }
                None => {
                    let s =
                        services::event(&node, &wake_name, sz, false, Create).context(creating)?;
                    let n = port::notifier(&s)?;
                    AgentWake::Own(s, n)
                }
            };
            agents.push(AgentPorts {
                service,
                publisher,
                wake,
            });
        }
        let mut group_ports = Vec::new();
        for g in groups.iter().filter(|g| g.end() > g.start()) {
            let service =
                services::group_perception(&node, names, *g.start(), Create).context(creating)?;
            let k = g.clone().count();
            let publisher = port::slice_publisher(&service, sz.max_group_records(k))?;
            group_ports.push(GroupPorts {
                agents: g.clone(),
                service,
                publisher,
            });
        }
        let commands_service =
            services::commands(&node, names, sz, batch, Create).context(creating)?;
        let commands = port::subscriber(&commands_service)?;
        let group_commands_service =
            services::group_commands(&node, names, sz, Create).context(creating)?;
        let group_commands = port::subscriber(&group_commands_service)?;
        let wake_service =
            services::event(&node, &names.world_wake(), sz, true, Create).context(creating)?;
        let wake = Some(port::listener(&wake_service)?);
        let reference_service = services::reference(&node, names, sz, Create).context(creating)?;
        let reference = port::subscriber(&reference_service)?;
        let clock_service = services::clock(&node, names, sz, Create).context(creating)?;
        let clock = port::publisher(&clock_service)?;
        let navigator_wake_service =
            services::event(&node, &names.navigator_wake(), sz, false, Create).context(creating)?;
        let navigator_wake = port::notifier(&navigator_wake_service)?;
        let relay = match external.is_empty() {
            true => None,
            false => Some(Relay::start(run_id, sz)?),
        };
        Ok(Self {
            relay,
            agents,
            groups: group_ports,
            commands_service,
            commands,
            group_commands_service,
            group_commands,
            wake_service,
            wake,
            reference_service,
            reference,
            clock_service,
            clock,
            navigator_wake_service,
            navigator_wake,
            speakers,
            node,
            outside_node,
        })
    }

    /// How many services the world created: a perception and a wake-up per agent, a
    /// perception per group, the commands and the group commands, the world's wake-up
    /// (and the external agents' one), the reference, the clock, the navigator's wake-up.
    pub fn services(&self) -> usize {
        2 * self.agents.len() + self.groups.len() + 6 + usize::from(self.relay.is_some())
    }

    /// What is still missing before tick 0 can go out.
    pub fn missing_peers(&self) -> Vec<String> {
        let mut missing = Vec::new();
        // An agent reads its perception on its own service or its group's.
        let mut read = vec![false; self.agents.len()];
        for g in self.groups.iter().filter(|g| g.subscribed()) {
            for i in g.agents.clone() {
                read[i as usize] = true;
            }
        }
        let waiting: Vec<String> = self
            .agents
            .iter()
            .enumerate()
            .filter(|(i, a)| !read[*i] && a.service.dynamic_config().number_of_subscribers() < 1)
            .map(|(i, _)| i.to_string())
            .collect();
        if !waiting.is_empty() {
            let shown: Vec<String> = waiting.iter().take(10).cloned().collect();
            missing.push(format!(
                "{} agent(s) not subscribed to their perception ({}{})",
                waiting.len(),
                shown.join(", "),
                if waiting.len() > 10 { ", ..." } else { "" }
            ));
        }
        // A process of several agents on this host publishes on the group commands.
        let pubs = self
            .commands_service
            .dynamic_config()
            .number_of_publishers()
            + self
                .group_commands_service
                .dynamic_config()
                .number_of_publishers();
        if pubs < self.speakers {
            missing.push(format!(
                "{pubs} of {} command publishers (one per agent process)",
                self.speakers
            ));
        }
        if self
            .reference_service
            .dynamic_config()
            .number_of_publishers()
            < 1
        {
            missing.push("the navigator's reference publisher".into());
        }
        let subs = self.clock_service.dynamic_config().number_of_subscribers();
        if subs < self.speakers + 1 {
            missing.push(format!(
                "{subs} of {} clock subscribers (one per agent process + navigator)",
                self.speakers + 1
            ));
        }
        missing
    }

    /// Wait until every agent and the navigator is connected.
    pub fn wait_for_peers(&self, timeout: Duration) -> Result<()> {
        let start = Instant::now();
        loop {
            let missing = self.missing_peers();
            if missing.is_empty() {
                return Ok(());
            }
            if transport::signals::stop_requested() {
                bail!(
                    "stopped by a signal while waiting for peers: {}",
                    missing.join("; ")
                );
            }
            if start.elapsed() > timeout {
                bail!(
                    "peers did not connect within {:.0} s: missing {}",
                    timeout.as_secs_f64(),
                    missing.join("; ")
                );
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// State samples per second of wall time at most: twice what a viewer shows (30 Hz), so
/// the viewer's newest sample is never older than about 17 ms.
pub const STATE_HZ: u64 = 60;

/// The world's publisher of its state for viewers (`swarm-viewer`): at most
/// [`STATE_HZ`] samples a second of wall time, plus the last tick's. A send never waits
/// (safe overflow); a failed one is logged and the run goes on without it.
pub struct StatePort {
    pub publisher: Publisher<[AgentState], WorldState>,
    pub service: StateService,
    period_ns: u64,
    next_ns: u64,
    /// Samples sent, the time spent sending them (ns), the longest send (ns).
    pub sent: u64,
    pub busy_ns: u64,
    pub longest_ns: u64,
    pub failures: u64,
}

impl StatePort {
    /// Create the state service of the run on the world's `node` for `n` agents.
    pub fn create(node: &Node<Ipc>, names: &ServiceNames, n: usize) -> Result<Self> {
        let service = services::state(node, names, Create)
            .context("world: creating the state service for viewers")?;
        let publisher = port::slice_publisher(&service, n.max(1))?;
        Ok(Self {
            publisher,
            service,
            period_ns: 1_000_000_000 / STATE_HZ,
            next_ns: 0,
            sent: 0,
            busy_ns: 0,
            longest_ns: 0,
            failures: 0,
        })
    }

    /// After tick `tick` (of `0..=last`) closed, before the step: send its state if a
    /// sample is due. Costs one clock read when none is.
    pub fn offer(&mut self, core: &TickCore, tick: u64, t: f64, last: u64, reference: &Reference) {
        let now = mono_ns();
        if now < self.next_ns && tick != last {
            return;
        }
        self.next_ns = now + self.period_ns;
        match self.send(core, tick, t, last, reference) {
            Ok(()) => {
                let took = mono_ns().saturating_sub(now);
                self.sent += 1;
                self.busy_ns += took;
                self.longest_ns = self.longest_ns.max(took);
            }
            Err(e) => {
                if self.failures == 0 {
                    tracing::warn!("state for viewers not sent (the run goes on): {e:#}");
                }
                self.failures += 1;
            }
        }
    }

    fn send(
        &self,
        core: &TickCore,
        tick: u64,
        t: f64,
        last_tick: u64,
        reference: &Reference,
    ) -> Result<()> {
        let n = core.x.len();
        let mut sample = self.publisher.loan_slice_uninit(n)?;
        *sample.user_header_mut() = state_header(core, tick, t, last_tick, reference);
        let sample = sample.write_from_fn(|i| AgentState {
            x: core.x[i].into(),
            v: core.v[i].into(),
            u: core.u[i].into(),
        });
        self.publisher.send(sample)?;
        Ok(())
    }

    /// One line for the log: how much the samples cost the world.
    pub fn report(&self, ticks: u64) {
        let mean_us = |ns: u64, k: u64| {
            if k == 0 {
                0.0
            } else {
                ns as f64 / k as f64 / 1e3
            }
        };
        tracing::info!(
            samples = self.sent,
            failures = self.failures,
            mean_us = format!("{:.2}", mean_us(self.busy_ns, self.sent)),
            max_us = format!("{:.2}", self.longest_ns as f64 / 1e3),
            per_tick_us = format!("{:.3}", mean_us(self.busy_ns, ticks)),
            "state for viewers"
        );
    }
}

/// The header of tick `tick`'s state sample: the figures the monitor has so far.
fn state_header(
    core: &TickCore,
    tick: u64,
    t: f64,
    last_tick: u64,
    reference: &Reference,
) -> WorldState {
    let m = &core.monitor;
    let (min_distance_so_far, min_distance_tick) =
        m.min.map_or((f64::INFINITY, 0), |(d, k, ..)| (d, k));
    let mut h = WorldState {
        tick,
        last_tick,
        t,
        agents: core.x.len() as u32,
        reference: *reference,
        min_distance_so_far,
        min_distance_tick,
        contacts: m.collisions,
        deadline_misses: core.slots.iter().map(|s| s.misses).sum(),
        rejected_commands: core.rejected,
        published_ns: mono_ns(),
        ..WorldState::default()
    };
    if let Some((k, metrics)) = &m.last {
        h.has_metrics = 1;
        h.metrics_tick = *k;
        h.metrics_min_distance = metrics.min_distance;
        h.metrics_laplacian_rank = metrics.laplacian_rank as u64;
        h.metrics_lambda2 = metrics.lambda2;
        h.metrics_max_velocity_error = metrics.max_velocity_error;
        h.metrics_max_formation_error = metrics.max_formation_error;
        h.metrics_energy = metrics.energy;
    }
    h
}
