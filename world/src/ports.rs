//! The world's iceoryx2 ports: it creates every service of the run (it owns them)
//! and waits until every peer has connected before tick 0.

use anyhow::{bail, Context, Result};
use contract::names::ServiceNames;
use contract::wire::{Clock, Command, NeighbourSample, PerceptionHeader, Reference};
use iceoryx2::prelude::{Node, PortFactory};
use std::time::{Duration, Instant};
use transport::port::{self, Listener, Notifier, Publisher, Subscriber};
use transport::services::{
    self, ClockService, CommandService, Create, EventService, PerceptionService, ReferenceService,
    Sizing,
};
use transport::Ipc;

pub struct AgentPorts {
    pub service: PerceptionService,
    pub publisher: Publisher<[NeighbourSample], PerceptionHeader>,
    pub wake_service: EventService,
    pub wake: Notifier,
}

pub struct WorldPorts {
    pub agents: Vec<AgentPorts>,
    pub commands_service: CommandService,
    pub commands: Subscriber<Command>,
    pub wake_service: EventService,
    pub wake: Option<Listener>,
    pub reference_service: ReferenceService,
    pub reference: Subscriber<Reference>,
    pub clock_service: ClockService,
    pub clock: Publisher<Clock>,
    pub navigator_wake_service: EventService,
    pub navigator_wake: Notifier,
    // Dropped last: the ports above hold the node's resources.
    pub node: Node<Ipc>,
}

impl WorldPorts {
    /// Create every service of the run and the world's ports on them. Fails at once if
    /// the run's services exist already (the run id is in use).
    pub fn create(run_id: &str, names: &ServiceNames, n: usize) -> Result<Self> {
        let node =
            transport::node::create_node(run_id, "world").context("world: starting iceoryx2")?;
        let sz = Sizing { agents: n };
        // Every error names its service; a run id in use fails at the first one.
        let creating = "world: creating the run's services";
        let mut agents = Vec::with_capacity(n);
        for id in 0..n as u32 {
            let service = services::perception(&node, names, id, Create).context(creating)?;
            let publisher = port::slice_publisher(&service, sz.max_neighbours())?;
            let wake_service = services::event(&node, &names.agent_wake(id), sz, false, Create)
                .context(creating)?;
            let wake = port::notifier(&wake_service)?;
            agents.push(AgentPorts {
                service,
                publisher,
                wake_service,
                wake,
            });
        }
        let commands_service = services::commands(&node, names, sz, Create).context(creating)?;
        let commands = port::subscriber(&commands_service)?;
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
        Ok(Self {
            agents,
            commands_service,
            commands,
            wake_service,
            wake,
            reference_service,
            reference,
            clock_service,
            clock,
            navigator_wake_service,
            navigator_wake,
            node,
        })
    }

    /// What is still missing before tick 0 can go out.
    pub fn missing_peers(&self) -> Vec<String> {
        let mut missing = Vec::new();
        let waiting: Vec<String> = self
            .agents
            .iter()
            .enumerate()
            .filter(|(_, a)| a.service.dynamic_config().number_of_subscribers() < 1)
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
        let pubs = self
            .commands_service
            .dynamic_config()
            .number_of_publishers();
        if pubs < self.agents.len() {
            missing.push(format!(
                "{pubs} of {} command publishers",
                self.agents.len()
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
        if subs < self.agents.len() + 1 {
            missing.push(format!(
                "{subs} of {} clock subscribers (agents + navigator)",
                self.agents.len() + 1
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
