//! The services of one run, sized from the swarm's n: created by the world (the
//! owner), opened by everyone else with a retry until the world has made them.

use crate::error::{CreateError, OpenError, Transient};
use crate::Ipc;
use contract::names::ServiceNames;
use contract::wire::{
    AgentState, Clock, Command, GroupPerceptionHeader, NeighbourSample, PerceptionHeader,
    PerceptionRecord, Reference, WorldState,
};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::{event as event_builder, publish_subscribe as pubsub_builder};
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::fmt::Debug;
use std::time::{Duration, Instant};

pub type PerceptionService =
    publish_subscribe::PortFactory<Ipc, [NeighbourSample], PerceptionHeader>;
pub type GroupPerceptionService =
    publish_subscribe::PortFactory<Ipc, [PerceptionRecord], GroupPerceptionHeader>;
pub type CommandService = publish_subscribe::PortFactory<Ipc, Command, ()>;
pub type GroupCommandService = publish_subscribe::PortFactory<Ipc, [Command], ()>;
pub type ReferenceService = publish_subscribe::PortFactory<Ipc, Reference, ()>;
pub type ClockService = publish_subscribe::PortFactory<Ipc, Clock, ()>;
pub type EventService = event::PortFactory<Ipc>;
pub type StateService = publish_subscribe::PortFactory<Ipc, [AgentState], WorldState>;

/// How many ticks ahead of the world's clock the navigator keeps the reference: the world
/// wakes the navigator when fewer ticks than this lie ahead of its clock.
pub const REFERENCE_LEAD: u64 = 2;

/// How many ticks beyond [`REFERENCE_LEAD`] the navigator publishes each time it is woken,
/// so that it wakes once in about this many ticks, not every tick (a wake-up of an idle
/// process costs tens of microseconds of CPU here).
pub const REFERENCE_BATCH: u64 = 8;

/// The furthest tick the navigator publishes when woken at `tick`.
pub fn reference_horizon(tick: u64, last_tick: u64) -> u64 {
    (tick + REFERENCE_LEAD + REFERENCE_BATCH).min(last_tick)
}

/// Service limits derived from n and the processes that speak for the agents (with room
/// for restarted processes and observers). Only the creator's limits count: opening a
/// service takes it as it is.
#[derive(Debug, Clone, Copy)]
pub struct Sizing {
    pub agents: usize,
    /// The processes (and links) that publish the agents' commands: every agent alone, or
    /// fewer when processes host several. A publisher walks every subscriber slot of its
    /// service on each send, and a subscriber every publisher slot on each receive, so the
    /// many-to-one services get slots for these, not for every agent.
    pub speakers: usize,
}

impl Sizing {
    /// `agents` agents, each its own process (the most ports a run can have).
    pub const fn new(agents: usize) -> Self {
        Self {
            agents,
            speakers: agents,
        }
    }

    /// `agents` agents whose commands `speakers` processes publish.
    pub fn spoken_by(self, speakers: usize) -> Self {
        Self {
            speakers: speakers.clamp(1, self.agents.max(1)),
            ..self
        }
    }

    /// Ports on the many-to-one services: every speaker, a restarted one for each, spares
    /// (the navigator, links, viewers).
    fn many(&self) -> usize {
        2 * self.speakers + 8
    }
    /// Longest neighbour slice a perception can need: everyone else.
    pub fn max_neighbours(&self) -> usize {
        self.agents.saturating_sub(1).max(1)
    }
    /// Longest record slice the group perception of `group` agents can need: each
    /// agent's own record and everyone else as its neighbour.
    pub fn max_group_records(&self, group: usize) -> usize {
        group.max(1) * (1 + self.max_neighbours())
    }
}

/// The limits the owner creates a publish-subscribe service with (always with safe
/// overflow: a slow subscriber loses its oldest sample, it never blocks the publisher).
#[derive(Debug, Clone, Copy)]
pub struct PubSubLimits {
    pub publishers: usize,
    pub subscribers: usize,
    pub nodes: usize,
    pub buffer: usize,
    pub history: usize,
}

impl PubSubLimits {
    fn apply<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend>(
        &self,
        b: pubsub_builder::Builder<P, H, Ipc>,
    ) -> pubsub_builder::Builder<P, H, Ipc> {
        b.max_publishers(self.publishers)
            .max_subscribers(self.subscribers)
            .max_nodes(self.nodes)
            .subscriber_max_buffer_size(self.buffer)
            .history_size(self.history)
            .enable_safe_overflow(true)
    }
}

/// The limits the owner creates an event service with.
#[derive(Debug, Clone, Copy)]
pub struct EventLimits {
    pub notifiers: usize,
    pub listeners: usize,
    pub nodes: usize,
}

/// Why iceoryx2 refused a service name.
pub type NameError = iceoryx2::service::service_name::ServiceNameError;

/// One publish-subscribe service to create or open: its builder, the limits the owner
/// gives it, and the builder's own `create` / `open` (which differ between sized and
/// slice payloads, so the caller names them: `|b| b.create()`, `|b| b.open()`).
pub struct PubSubCall<'a, P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend, F> {
    pub node: &'a Node<Ipc>,
    pub service: &'a str,
    pub builder: pubsub_builder::Builder<P, H, Ipc>,
    pub limits: &'a PubSubLimits,
    pub create: CreateFn<P, H, F>,
    pub open: OpenFn<P, H, F>,
}

/// One event service to create or open: its builder and the limits the owner gives it.
pub struct EventCall<'a, S: iceoryx2::service::Service = Ipc> {
    pub node: &'a Node<S>,
    pub service: &'a str,
    pub builder: event_builder::Builder<S>,
    pub limits: &'a EventLimits,
}

/// A publish-subscribe builder's `create`.
pub type CreateFn<P, H, F> = fn(
    pubsub_builder::Builder<P, H, Ipc>,
) -> Result<F, pubsub_builder::PublishSubscribeCreateError>;
/// A publish-subscribe builder's `open`.
pub type OpenFn<P, H, F> =
    fn(pubsub_builder::Builder<P, H, Ipc>) -> Result<F, pubsub_builder::PublishSubscribeOpenError>;

/// Whether a call creates a service (the world, its owner) or opens one (everyone
/// else): [`Create`] fails with a [`CreateError`], [`Open`] with an [`OpenError`].
pub trait Access: Copy {
    type Error: std::error::Error + Transient + Send + Sync + 'static;

    /// The error for a service name iceoryx2 does not accept.
    fn invalid_name(service: &str, cause: NameError) -> Self::Error;

    /// Create the publish-subscribe service `call.builder` with `call.limits`, or open it.
    fn pubsub<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend, F>(
        self,
        call: PubSubCall<'_, P, H, F>,
    ) -> Result<F, Self::Error>;

    /// Create the event service `call.builder` with `call.limits`, or open it.
    fn event<S: iceoryx2::service::Service>(
        self,
        call: EventCall<'_, S>,
    ) -> Result<event::PortFactory<S>, Self::Error>;
}

/// Create the service (the owner).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Create;

/// Open a service that the owner has created.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Open;

/// The other live nodes of `node`'s run; 0 if they cannot be listed (the error then
/// points at `swarm clean`, which lists them itself and leaves a live run alone).
fn others<S: iceoryx2::service::Service>(node: &Node<S>) -> usize {
    crate::node::other_live_nodes(node).unwrap_or(0)
}

impl Access for Create {
    type Error = CreateError;

    fn invalid_name(service: &str, cause: NameError) -> CreateError {
        CreateError::InvalidName {
            service: service.to_string(),
            cause,
        }
    }

    fn pubsub<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend, F>(
        self,
        c: PubSubCall<'_, P, H, F>,
    ) -> Result<F, CreateError> {
        (c.create)(c.limits.apply(c.builder))
            .map_err(|e| CreateError::new(c.service, e, || others(c.node)))
    }

    fn event<S: iceoryx2::service::Service>(
        self,
        c: EventCall<'_, S>,
    ) -> Result<event::PortFactory<S>, CreateError> {
        c.builder
            .max_notifiers(c.limits.notifiers)
            .max_listeners(c.limits.listeners)
            .max_nodes(c.limits.nodes)
            .create()
            .map_err(|e| CreateError::new(c.service, e, || others(c.node)))
    }
}

impl Access for Open {
    type Error = OpenError;

    fn invalid_name(service: &str, cause: NameError) -> OpenError {
        OpenError::InvalidName {
            service: service.to_string(),
            cause,
        }
    }

    fn pubsub<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend, F>(
        self,
        c: PubSubCall<'_, P, H, F>,
    ) -> Result<F, OpenError> {
        (c.open)(c.builder).map_err(|e| OpenError::new(c.service, e))
    }

    fn event<S: iceoryx2::service::Service>(
        self,
        c: EventCall<'_, S>,
    ) -> Result<event::PortFactory<S>, OpenError> {
        c.builder.open().map_err(|e| OpenError::new(c.service, e))
    }
}

fn service_name<A: Access>(s: &str) -> Result<ServiceName, A::Error> {
    ServiceName::new(s).map_err(|e| A::invalid_name(s, e))
}

/// A publish-subscribe service of fixed-size `P` samples named `name` (what the floor
/// benchmark and tests use; the run's services have their own functions below).
pub fn pubsub<P: Debug + IceoryxSend + ZeroCopySend, A: Access>(
    node: &Node<Ipc>,
    name: &str,
    limits: &PubSubLimits,
    access: A,
) -> Result<publish_subscribe::PortFactory<Ipc, P, ()>, A::Error> {
    let b = node
        .service_builder(&service_name::<A>(name)?)
        .publish_subscribe::<P>();
    access.pubsub(PubSubCall {
        node,
        service: name,
        builder: b,
        limits,
        create: |b| b.create(),
        open: |b| b.open(),
    })
}

/// An event service named `name`.
pub fn event_named<S: iceoryx2::service::Service, A: Access>(
    node: &Node<S>,
    name: &str,
    limits: &EventLimits,
    access: A,
) -> Result<event::PortFactory<S>, A::Error> {
    let b = node.service_builder(&service_name::<A>(name)?).event();
    access.event(EventCall {
        node,
        service: name,
        builder: b,
        limits,
    })
}

/// The limits of a world -> reader slice service (perception, state): the world (and a
/// restarted one) publishes, a few readers; a buffer of 2 and no history, so a reader that
/// is slow or late starts at the next sample and the world never waits for one.
const WORLD_SLICES: PubSubLimits = PubSubLimits {
    publishers: 2,
    subscribers: 4,
    nodes: 8,
    buffer: 2,
    history: 0,
};

/// A slice service of `T` with the user header `H`, named `name`, sized [`WORLD_SLICES`].
fn world_slices<T, H, A>(
    node: &Node<Ipc>,
    name: &str,
    access: A,
) -> Result<publish_subscribe::PortFactory<Ipc, [T], H>, A::Error>
where
    T: Debug + IceoryxSend + ZeroCopySend,
    H: Debug + ZeroCopySend,
    A: Access,
{
    let b = node
        .service_builder(&service_name::<A>(name)?)
        .publish_subscribe::<[T]>()
        .user_header::<H>();
    access.pubsub(PubSubCall {
        node,
        service: name,
        builder: b,
        limits: &WORLD_SLICES,
        create: |b| b.create(),
        open: |b| b.open(),
    })
}

/// World -> agent `id`: the agent's perception (its own state and its neighbours).
pub fn perception<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    id: u32,
    access: A,
) -> Result<PerceptionService, A::Error> {
    world_slices(node, &names.perception(id), access)
}

/// World -> the agent process hosting agents `first..`: their perceptions, one sample a
/// tick (the swarm's own processes; every agent keeps its [`perception`] service too).
pub fn group_perception<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    first: u32,
    access: A,
) -> Result<GroupPerceptionService, A::Error> {
    world_slices(node, &names.group_perception(first), access)
}

/// The limits of a service one side of which is every agent (and everyone else): its
/// nodes are its ports plus spares for observers.
fn fan(publishers: usize, subscribers: usize, buffer: usize, history: usize) -> PubSubLimits {
    PubSubLimits {
        publishers,
        subscribers,
        nodes: publishers.max(subscribers) + 4,
        buffer,
        history,
    }
}

/// Every agent -> world: the commands. `batch` (for the creator): the most commands one
/// publisher sends in a tick, the agents of the largest process (an agent process
/// publishes its agents' commands through one publisher, host 0's link those of every
/// far agent); each subscriber buffers twice that per publisher, so a tick's commands and
/// a late tick's fit without one being lost.
pub fn commands<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    batch: usize,
    access: A,
) -> Result<CommandService, A::Error> {
    let buffer = (2 * batch + 4).max(8);
    pubsub(
        node,
        &names.commands(),
        &fan(sz.many(), 4, buffer, 0),
        access,
    )
}

/// The swarm's own agent processes on the world's host -> world: each process's commands
/// of a tick in one sample (a slice as long as the process has agents; each publisher
/// sizes its own). Each subscriber buffers 4 samples per publisher: a tick's, a late
/// tick's, and spares.
pub fn group_commands<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    access: A,
) -> Result<GroupCommandService, A::Error> {
    let name = names.group_commands();
    let b = node
        .service_builder(&service_name::<A>(&name)?)
        .publish_subscribe::<[Command]>();
    access.pubsub(PubSubCall {
        node,
        service: &name,
        builder: b,
        limits: &fan(sz.many(), 4, 4, 0),
        create: |b| b.create(),
        open: |b| b.open(),
    })
}

/// The publishers of commands of agents `0..n` when `groups` share a process each (one
/// publisher per process; every other agent its own), and the largest group's size.
pub fn command_speakers(n: usize, groups: &[std::ops::RangeInclusive<u32>]) -> (usize, usize) {
    let shared: usize = groups
        .iter()
        .map(|g| g.clone().count().saturating_sub(1))
        .sum();
    let batch = groups.iter().map(|g| g.clone().count()).max().unwrap_or(1);
    (n.saturating_sub(shared), batch.max(1))
}

/// Navigator -> world and agents: the reference, a few ticks ahead.
pub fn reference<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    access: A,
) -> Result<ReferenceService, A::Error> {
    let lead = (REFERENCE_LEAD + REFERENCE_BATCH) as usize;
    pubsub(
        node,
        &names.reference(),
        &fan(4, sz.many(), lead + 8, lead + 4),
        access,
    )
}

/// World -> everyone: the clock (tick, last tick, stop).
pub fn clock<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    sz: Sizing,
    access: A,
) -> Result<ClockService, A::Error> {
    pubsub(node, &names.clock(), &fan(2, sz.many(), 4, 1), access)
}

/// World -> viewers: the swarm's state, for watching only (a viewer that is slow or gone
/// loses samples; see [`WORLD_SLICES`]).
pub fn state<A: Access>(
    node: &Node<Ipc>,
    names: &ServiceNames,
    access: A,
) -> Result<StateService, A::Error> {
    world_slices(node, &names.state(), access)
}

/// An event service of the run; `many` sizes it for every agent as notifier (world wake-up).
pub fn event<S: iceoryx2::service::Service, A: Access>(
    node: &Node<S>,
    name: &str,
    sz: Sizing,
    many: bool,
    access: A,
) -> Result<event::PortFactory<S>, A::Error> {
    let ports = if many { sz.many() } else { 4 };
    let limits = EventLimits {
        notifiers: ports,
        listeners: 4,
        nodes: ports + 4,
    };
    event_named(node, name, &limits, access)
}

/// Why [`retry`] gave up.
#[derive(Debug, thiserror::Error)]
pub enum RetryError<E: std::error::Error + 'static> {
    /// A failure that waiting cannot fix, returned at the first attempt.
    #[error(transparent)]
    Failed(E),
    /// Still failing (with a failure that could pass) when the timeout ran out.
    #[error("gave up after {:.1} s", .waited.as_secs_f64())]
    TimedOut {
        waited: Duration,
        #[source]
        last: E,
    },
    /// SIGINT/SIGTERM arrived while waiting.
    #[error("stopped by a signal while waiting")]
    Stopped {
        #[source]
        last: E,
    },
}

impl<E: std::error::Error + 'static> RetryError<E> {
    /// The last failure.
    pub fn last(&self) -> &E {
        match self {
            Self::Failed(e) | Self::TimedOut { last: e, .. } | Self::Stopped { last: e } => e,
        }
    }
}

/// Call `f` until it succeeds, fails with what cannot pass by waiting ([`Transient`]
/// says which), the timeout runs out or a stop is requested.
pub fn retry<T, E: std::error::Error + Transient + 'static>(
    timeout: Duration,
    mut f: impl FnMut() -> Result<T, E>,
) -> Result<T, RetryError<E>> {
    let start = Instant::now();
    // Back off: hundreds of processes retrying every few ms would starve the world
    // that is creating the services.
    let mut pause = Duration::from_millis(2);
    loop {
        match f() {
            Ok(t) => return Ok(t),
            Err(e) if !e.is_transient() => return Err(RetryError::Failed(e)),
            Err(e) => {
                let waited = start.elapsed();
                if waited > timeout {
                    return Err(RetryError::TimedOut { waited, last: e });
                }
                if crate::signals::stop_requested() {
                    return Err(RetryError::Stopped { last: e });
                }
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(100));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::create_node;
    use std::sync::mpsc::channel;

    /// Removes the run's files when the test ends (after its nodes are dropped).
    struct Cleanup(String);

    impl Drop for Cleanup {
        fn drop(&mut self) {
            let _ = crate::clean::clean_run(&self.0);
        }
    }

    fn run(tag: &str) -> (Cleanup, String, ServiceNames) {
        let id = format!("u-{tag}-{}", std::process::id());
        (Cleanup(id.clone()), id.clone(), ServiceNames::new(&id))
    }

    const SZ: Sizing = Sizing::new(2);

    #[test]
    fn a_process_of_k_agents_is_one_speaker_with_a_batch_of_k() {
        assert_eq!(command_speakers(6, &[]), (6, 1));
        assert_eq!(command_speakers(6, &[0..=1, 3..=5]), (3, 3));
        assert_eq!(command_speakers(1000, &[0..=124, 125..=249]), (752, 125));
    }

    #[test]
    fn the_many_to_one_services_have_slots_for_the_speakers_not_every_agent() {
        let (_clean, id, names) = run("speakers");
        let node = create_node(&id, "world").unwrap();
        // 1000 agents in 8 processes: 2 x 8 + 8 slots; alone, 2 x 1000 + 8.
        let sz = Sizing::new(1000).spoken_by(8);
        let clk = clock(&node, &names, sz, Create).unwrap();
        assert_eq!(clk.static_config().max_subscribers(), 24);
        let cmds = group_commands(&node, &names, sz, Create).unwrap();
        assert_eq!(cmds.static_config().max_publishers(), 24);
        let wake = event(&node, &names.world_wake(), sz, true, Create).unwrap();
        assert_eq!(wake.static_config().max_notifiers(), 24);
        let alone = commands(&node, &names, Sizing::new(1000), 1, Create).unwrap();
        assert_eq!(alone.static_config().max_publishers(), 2008);
        // Never fewer slots than one speaker, never more than every agent.
        assert_eq!(Sizing::new(5).spoken_by(0).speakers, 1);
        assert_eq!(Sizing::new(5).spoken_by(9).speakers, 5);
        // An opener takes the service as it was made, whatever its own sizing.
        let agents = create_node(&id, "agents").unwrap();
        let opened = clock(&agents, &names, Sizing::new(1000), Open).unwrap();
        assert_eq!(opened.static_config().max_subscribers(), 24);
    }

    #[test]
    fn one_publisher_s_batch_of_commands_reaches_the_world_whole() {
        let (_clean, id, names) = run("batch");
        let node = create_node(&id, "world").unwrap();
        let sz = Sizing::new(300);
        let svc = commands(&node, &names, sz, 125, Create).unwrap();
        let world = crate::port::subscriber(&svc).unwrap();
        let agents = create_node(&id, "agents").unwrap();
        let theirs = commands(&agents, &names, sz, 1, Open).unwrap();
        let publisher = crate::port::publisher(&theirs).unwrap();
        // Two ticks of 125 agents before the world looks: none may be overwritten.
        for k in 0..250u32 {
            let c = Command {
                agent: k % 125,
                tick: u64::from(k / 125),
                ..Command::default()
            };
            publisher.send_copy(c).unwrap();
        }
        let mut got = Vec::new();
        while let Some(s) = world.receive().unwrap() {
            got.push((s.payload().tick, s.payload().agent));
        }
        let want: Vec<(u64, u32)> = (0..250u32).map(|k| (u64::from(k / 125), k % 125)).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn a_group_perception_as_long_as_it_can_get_and_a_group_s_commands_arrive_whole() {
        use contract::wire::{group_parts, GroupPerceptionHeader, PerceptionRecord};
        let (_clean, id, names) = run("group");
        let sz = Sizing::new(5);
        let world = create_node(&id, "world").unwrap();
        let svc = group_perception(&world, &names, 2, Create).unwrap();
        let publisher = crate::port::slice_publisher(&svc, sz.max_group_records(3)).unwrap();
        let cmds = group_commands(&world, &names, sz, Create).unwrap();
        let world_sub = crate::port::subscriber(&cmds).unwrap();
        let agents = create_node(&id, "agents").unwrap();
        let opened = group_perception(&agents, &names, 2, Open).unwrap();
        assert_eq!(
            opened.name().as_str(),
            "swarm/".to_string() + &id + "/group/2/perception"
        );
        let sub = crate::port::subscriber(&opened).unwrap();
        // Agents 2, 3, 4, each with every other agent as a neighbour: the longest slice.
        let mut records = Vec::new();
        for i in 2..5u32 {
            records.push(PerceptionRecord::own(i, 4, [f64::from(i); 3], [0.0; 3]));
            for j in (0..5u32).filter(|&j| j != i) {
                records.push(PerceptionRecord::neighbour(j, [f64::from(j); 3], [0.0; 3]));
            }
        }
        assert_eq!(records.len(), sz.max_group_records(3));
        let mut sample = publisher.loan_slice_uninit(records.len()).unwrap();
        *sample.user_header_mut() = GroupPerceptionHeader {
            tick: 9,
            first: 2,
            agents: 3,
            ..GroupPerceptionHeader::default()
        };
        let sample = sample.write_from_fn(|k| records[k]);
        assert_eq!(publisher.send(sample).unwrap(), 1);
        let got = sub.receive().unwrap().expect("the group's sample");
        let h = *got.user_header();
        let parts: Vec<_> = group_parts(got.payload(), h.first, h.agents)
            .map(Result::unwrap)
            .collect();
        assert_eq!(parts.len(), 3);
        assert_eq!(parts[1].own.id, 3);
        assert_eq!(
            parts[1].neighbours.iter().map(|r| r.id).collect::<Vec<_>>(),
            [0, 1, 2, 4]
        );
        // The process's commands of the tick in one sample.
        let theirs = group_commands(&agents, &names, sz, Open).unwrap();
        let out = crate::port::slice_publisher(&theirs, 3).unwrap();
        let sample = out.loan_slice_uninit(3).unwrap();
        let sample = sample.write_from_fn(|k| Command {
            tick: 9,
            agent: 2 + k as u32,
            ..Command::default()
        });
        out.send(sample).unwrap();
        let got = world_sub.receive().unwrap().expect("the commands");
        let agents_got: Vec<(u64, u32)> = got.payload().iter().map(|c| (c.tick, c.agent)).collect();
        assert_eq!(agents_got, [(9, 2), (9, 3), (9, 4)]);
    }

    #[test]
    fn opening_a_service_not_yet_created_retries_until_another_thread_creates_it() {
        let (_clean, id, names) = run("open-later");
        let (done_tx, done_rx) = channel::<()>();
        let creator = std::thread::spawn({
            let id = id.clone();
            move || {
                std::thread::sleep(Duration::from_millis(300));
                let node = create_node(&id, "creator").unwrap();
                let svc = clock(&node, &ServiceNames::new(&id), SZ, Create).unwrap();
                // Hold the service until the opener has it.
                let _ = done_rx.recv_timeout(Duration::from_secs(30));
                drop(svc);
            }
        });
        let node = create_node(&id, "opener").unwrap();
        let start = Instant::now();
        let mut attempts = 0;
        let opened = retry(Duration::from_secs(20), || {
            attempts += 1;
            clock(&node, &names, SZ, Open)
        });
        let took = start.elapsed();
        done_tx.send(()).unwrap();
        creator.join().unwrap();
        let svc = opened.expect("the service is opened once it exists");
        assert_eq!(svc.name().as_str(), names.clock());
        assert!(
            attempts >= 2,
            "opened at attempt {attempts}, before it was created"
        );
        assert!(took >= Duration::from_millis(300), "opened after {took:?}");
        assert!(took < Duration::from_secs(10), "opened only after {took:?}");
    }

    #[test]
    fn a_service_that_never_appears_times_out_with_the_last_failure() {
        let (_clean, id, names) = run("never");
        let node = create_node(&id, "opener").unwrap();
        let start = Instant::now();
        let r = retry(Duration::from_millis(200), || {
            reference(&node, &names, SZ, Open)
        });
        let took = start.elapsed();
        match r {
            Err(RetryError::TimedOut {
                last: OpenError::NotYetCreated { service, .. },
                ..
            }) => assert_eq!(service, names.reference()),
            other => panic!("expected a time-out on a missing service, got {other:?}"),
        }
        assert!(took >= Duration::from_millis(200), "gave up after {took:?}");
    }

    #[test]
    fn a_state_viewer_that_does_not_read_only_loses_samples() {
        let (_clean, id, names) = run("state");
        let world = create_node(&id, "world").unwrap();
        let svc = state(&world, &names, Create).unwrap();
        let publisher = crate::port::slice_publisher(&svc, 3).unwrap();
        let viewer = create_node(&id, "viewer").unwrap();
        let opened = state(&viewer, &names, Open).unwrap();
        let sub = crate::port::subscriber(&opened).unwrap();
        // Far more samples than the buffer holds, nobody reading: every send returns.
        let start = Instant::now();
        for tick in 0..100u64 {
            let mut sample = publisher.loan_slice_uninit(3).unwrap();
            *sample.user_header_mut() = WorldState {
                tick,
                agents: 3,
                ..WorldState::default()
            };
            let sample = sample.write_from_fn(|i| AgentState {
                x: [tick as f64, i as f64, 0.0],
                ..AgentState::default()
            });
            assert_eq!(publisher.send(sample).unwrap(), 1);
        }
        assert!(
            start.elapsed() < Duration::from_secs(2),
            "{:?}",
            start.elapsed()
        );
        // The newest two are kept.
        let mut got = Vec::new();
        while let Some(s) = sub.receive().unwrap() {
            assert_eq!(s.payload().len(), 3);
            assert_eq!(s.payload()[2].x, [s.user_header().tick as f64, 2.0, 0.0]);
            got.push(s.user_header().tick);
        }
        assert_eq!(got, [98, 99]);
        assert_eq!(opened.name().as_str(), names.state());
    }

    #[test]
    fn opening_with_another_payload_type_fails_at_once_naming_the_service() {
        let (_clean, id, names) = run("types");
        let owner = create_node(&id, "owner").unwrap();
        let _svc = clock(&owner, &names, SZ, Create).unwrap();
        let other = create_node(&id, "other-build").unwrap();
        let limits = PubSubLimits {
            publishers: 1,
            subscribers: 1,
            nodes: 1,
            buffer: 1,
            history: 0,
        };
        let start = Instant::now();
        let r = retry(Duration::from_secs(20), || {
            pubsub::<u64, _>(&other, &names.clock(), &limits, Open)
        });
        let took = start.elapsed();
        let e = match r {
            Err(RetryError::Failed(e @ OpenError::IncompatibleTypes { .. })) => e,
            other => panic!("expected IncompatibleTypes at once, got {other:?}"),
        };
        assert!(took < Duration::from_secs(2), "failed only after {took:?}");
        assert_eq!(e.service(), names.clock());
        let text = format!("{:#}", anyhow::Error::from(e));
        assert!(text.contains(&names.clock()), "{text}");
        assert!(text.contains("another payload type"), "{text}");
        assert!(
            text.contains("IncompatibleTypes"),
            "iceoryx2's cause is kept: {text}"
        );
    }

    #[test]
    fn creating_a_service_twice_fails_with_the_run_id_in_use() {
        let (_clean, id, names) = run("twice");
        let first = create_node(&id, "world").unwrap();
        let _svc = clock(&first, &names, SZ, Create).unwrap();
        let _wake = event(&first, &names.world_wake(), SZ, true, Create).unwrap();
        let second = create_node(&id, "second-world").unwrap();
        match clock(&second, &names, SZ, Create) {
            Err(CreateError::RunIdInUse {
                service,
                live_nodes,
                ..
            }) => {
                assert_eq!(service, names.clock());
                assert_eq!(
                    live_nodes, 1,
                    "the first world's node is the other live one"
                );
            }
            other => panic!("expected RunIdInUse, got {other:?}"),
        }
        match event(&second, &names.world_wake(), SZ, true, Create) {
            Err(e @ CreateError::RunIdInUse { .. }) => {
                assert_eq!(e.service(), names.world_wake());
                assert!(e.to_string().contains("run id is in use"), "{e}");
            }
            other => panic!("expected RunIdInUse for the event, got {other:?}"),
        }
    }
}
