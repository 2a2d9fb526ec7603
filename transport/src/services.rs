//! The services of one run, sized from the swarm's n: created by the world (the
//! owner), opened by everyone else with a retry until the world has made them.

use crate::Ipc;
use anyhow::{anyhow, Result};
use contract::names::ServiceNames;
use contract::wire::{Clock, Command, NeighbourSample, PerceptionHeader, Reference};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::time::{Duration, Instant};

pub type PerceptionService =
    publish_subscribe::PortFactory<Ipc, [NeighbourSample], PerceptionHeader>;
pub type CommandService = publish_subscribe::PortFactory<Ipc, Command, ()>;
pub type ReferenceService = publish_subscribe::PortFactory<Ipc, Reference, ()>;
pub type ClockService = publish_subscribe::PortFactory<Ipc, Clock, ()>;
pub type EventService = event::PortFactory<Ipc>;

/// How many ticks ahead of the world's clock the navigator publishes.
pub const REFERENCE_LEAD: u64 = 2;

/// Service limits derived from n (with room for restarted processes and observers).
#[derive(Debug, Clone, Copy)]
pub struct Sizing {
    pub agents: usize,
}

impl Sizing {
    /// Ports on the many-to-one services: every agent, a restarted one for each, spares.
    fn many(&self) -> usize {
        2 * self.agents + 8
    }
    /// Longest neighbour slice a perception can need: everyone else.
    pub fn max_neighbours(&self) -> usize {
        self.agents.saturating_sub(1).max(1)
    }
}

fn service_name(s: &str) -> Result<ServiceName> {
    ServiceName::new(s).map_err(|e| anyhow!("service name {s}: {e:?}"))
}

/// Create (world) or open (everyone else) a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    Create,
    Open,
}

pub fn perception(
    node: &Node<Ipc>,
    names: &ServiceNames,
    id: u32,
    access: Access,
) -> Result<PerceptionService> {
    let name = names.perception(id);
    let b = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<[NeighbourSample]>()
        .user_header::<PerceptionHeader>();
    match access {
        Access::Create => b
            .max_publishers(2)
            .max_subscribers(4)
            .max_nodes(8)
            .subscriber_max_buffer_size(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}")),
        Access::Open => b.open().map_err(|e| anyhow!("opening {name}: {e:?}")),
    }
}

pub fn commands(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    access: Access,
) -> Result<CommandService> {
    let name = names.commands();
    let b = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<Command>();
    match access {
        Access::Create => b
            .max_publishers(sz.many())
            .max_subscribers(4)
            .max_nodes(sz.many() + 4)
            .subscriber_max_buffer_size(8)
            .history_size(0)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}")),
        Access::Open => b.open().map_err(|e| anyhow!("opening {name}: {e:?}")),
    }
}

pub fn reference(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    access: Access,
) -> Result<ReferenceService> {
    let name = names.reference();
    let b = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<Reference>();
    match access {
        Access::Create => b
            .max_publishers(4)
            .max_subscribers(sz.many())
            .max_nodes(sz.many() + 4)
            .subscriber_max_buffer_size(REFERENCE_LEAD as usize + 8)
            .history_size(REFERENCE_LEAD as usize + 4)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}")),
        Access::Open => b.open().map_err(|e| anyhow!("opening {name}: {e:?}")),
    }
}

pub fn clock(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    access: Access,
) -> Result<ClockService> {
    let name = names.clock();
    let b = node
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<Clock>();
    match access {
        Access::Create => b
            .max_publishers(2)
            .max_subscribers(sz.many())
            .max_nodes(sz.many() + 4)
            .subscriber_max_buffer_size(4)
            .history_size(1)
            .enable_safe_overflow(true)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}")),
        Access::Open => b.open().map_err(|e| anyhow!("opening {name}: {e:?}")),
    }
}

/// An event service; `many` sizes it for every agent as notifier (world wake-up).
pub fn event(
    node: &Node<Ipc>,
    name: &str,
    sz: Sizing,
    many: bool,
    access: Access,
) -> Result<EventService> {
    let b = node.service_builder(&service_name(name)?).event();
    let ports = if many { sz.many() } else { 4 };
    match access {
        Access::Create => b
            .max_notifiers(ports)
            .max_listeners(4)
            .max_nodes(ports + 4)
            .create()
            .map_err(|e| anyhow!("creating {name}: {e:?}")),
        Access::Open => b.open().map_err(|e| anyhow!("opening {name}: {e:?}")),
    }
}

/// Retry `f` until it succeeds, the timeout passes or a stop is requested.
pub fn retry<T>(what: &str, timeout: Duration, mut f: impl FnMut() -> Result<T>) -> Result<T> {
    let start = Instant::now();
    // Back off: hundreds of processes retrying every few ms would starve the world
    // that is creating the services.
    let mut pause = Duration::from_millis(2);
    loop {
        match f() {
            Ok(t) => return Ok(t),
            Err(e) => {
                if start.elapsed() > timeout {
                    return Err(e.context(format!("{what}: gave up after {:.1} s (is the world running with the same --run-id?)", timeout.as_secs_f64())));
                }
                if crate::signals::stop_requested() {
                    return Err(e.context(format!("{what}: stopped by a signal")));
                }
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(100));
            }
        }
    }
}
