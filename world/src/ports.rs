//! The world's iceoryx2 ports: it creates every service of the run (it owns them)
//! and waits until every peer has connected before tick 0.

use anyhow::{bail, Result};
use contract::names::ServiceNames;
use contract::wire::{Clock, Command, NeighbourSample, PerceptionHeader, Reference};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{Node, PortFactory};
use std::time::{Duration, Instant};
use transport::services::{
    self, Access, ClockService, CommandService, EventService, PerceptionService, ReferenceService,
    Sizing,
};
use transport::Ipc;

pub struct AgentPorts {
    pub service: PerceptionService,
    pub publisher: Publisher<Ipc, [NeighbourSample], PerceptionHeader>,
    pub wake_service: EventService,
    pub wake: Notifier<Ipc>,
}

pub struct WorldPorts {
    pub agents: Vec<AgentPorts>,
    pub commands_service: CommandService,
    pub commands: Subscriber<Ipc, Command, ()>,
    pub wake_service: EventService,
    pub wake: Option<Listener<Ipc>>,
    pub reference_service: ReferenceService,
    pub reference: Subscriber<Ipc, Reference, ()>,
    pub clock_service: ClockService,
    pub clock: Publisher<Ipc, Clock, ()>,
    pub navigator_wake_service: EventService,
    pub navigator_wake: Notifier<Ipc>,
    // Dropped last: the ports above hold the node's resources.
    pub node: Node<Ipc>,
}

impl WorldPorts {
    pub fn create(run_id: &str, names: &ServiceNames, n: usize) -> Result<Self> {
        let node = transport::node::create_node(run_id, "world")?;
        let sz = Sizing { agents: n };
        let e = |x: anyhow::Error| x;
        let mut agents = Vec::with_capacity(n);
        for id in 0..n as u32 {
            let service = services::perception(&node, names, id, Access::Create)?;
            let publisher = service
                .publisher_builder()
                .initial_max_slice_len(sz.max_neighbours())
                .create()
                .map_err(|x| anyhow::anyhow!("perception publisher of agent {id}: {x:?}"))?;
            let wake_service =
                services::event(&node, &names.agent_wake(id), sz, false, Access::Create)?;
            let wake = wake_service
                .notifier_builder()
                .create()
                .map_err(|x| anyhow::anyhow!("agent {id} wake notifier: {x:?}"))?;
            agents.push(AgentPorts {
                service,
                publisher,
                wake_service,
                wake,
            });
        }
        let commands_service = services::commands(&node, names, sz, Access::Create).map_err(e)?;
        let commands = commands_service
            .subscriber_builder()
            .create()
            .map_err(|x| anyhow::anyhow!("commands subscriber: {x:?}"))?;
        let wake_service = services::event(&node, &names.world_wake(), sz, true, Access::Create)?;
        let wake = Some(
            wake_service
                .listener_builder()
                .create()
                .map_err(|x| anyhow::anyhow!("world wake listener: {x:?}"))?,
        );
        let reference_service = services::reference(&node, names, sz, Access::Create)?;
        let reference = reference_service
            .subscriber_builder()
            .create()
            .map_err(|x| anyhow::anyhow!("reference subscriber: {x:?}"))?;
        let clock_service = services::clock(&node, names, sz, Access::Create)?;
        let clock = clock_service
            .publisher_builder()
            .create()
            .map_err(|x| anyhow::anyhow!("clock publisher: {x:?}"))?;
        let navigator_wake_service =
            services::event(&node, &names.navigator_wake(), sz, false, Access::Create)?;
        let navigator_wake = navigator_wake_service
            .notifier_builder()
            .create()
            .map_err(|x| anyhow::anyhow!("navigator wake notifier: {x:?}"))?;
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
