//! One agent inside an agent process: its perception (its own subscriber, or its part
//! of the process's group perception, [`Group`], read in place), the newest perception it
//! holds, and the step that turns a perception into a command.

use anyhow::{Context, Result};
use contract::names::ServiceNames;
use contract::wire::{
    group_parts, Command, GroupPerceptionHeader, NeighbourSample, PerceptionHeader,
    PerceptionRecord,
};
use iceoryx2::prelude::PortFactory;
use shared::control::{control_terms, Neighbour, RefState};
use shared::safety::safe_control;
use shared::scenario::Scenario;
use shared::Vec3;
use std::ops::RangeInclusive;
use std::time::Duration;
use transport::port::{Publisher, Subscriber};
use transport::services::{self, ClockService, Open, Sizing};
use transport::time::mono_ns;

/// One agent's ports and state between ticks.
pub struct Agent {
    pub id: u32,
    /// Its own perception subscriber; `None` when its process reads a [`Group`].
    perception: Option<Subscriber<[NeighbourSample], PerceptionHeader>>,
    held: Held,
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
    commands: Commands,
    clock: ClockService,
    clock_sub: Subscriber<contract::wire::Clock>,
    timeout: Duration,
}

/// Where a process's commands go: a sample per command on `commands` (an agent alone,
/// or a far host's process, whose link forwards each), or one sample a tick for all of
/// a group's on `group/commands`.
enum Commands {
    Each {
        _service: services::CommandService,
        publisher: Publisher<Command>,
    },
    Group {
        _service: services::GroupCommandService,
        publisher: Publisher<[Command]>,
    },
}

impl Shared {
    /// The node `name` of run `run_id` and the run's commands and clock services;
    /// `group`: the number of agents whose commands go out in one sample a tick (a
    /// [`Group`]'s), else one sample per command.
    pub fn open(
        run_id: &str,
        name: &str,
        n: usize,
        timeout: Duration,
        group: Option<usize>,
    ) -> Result<Self> {
        let names = ServiceNames::new(run_id);
        let sz = Sizing::new(n);
        let node = transport::node::create_node(run_id, name)
            .with_context(|| format!("{name}: starting iceoryx2"))?;
        let opening = |what: &str| format!("{name}: opening the {what} service");
        let port_on = |what: &str| format!("{name}: a port on the {what} service");
        let commands = match group {
            None => {
                let service =
                    services::retry(timeout, || services::commands(&node, &names, sz, 1, Open))
                        .with_context(|| opening("commands"))?;
                let publisher =
                    transport::port::publisher(&service).with_context(|| port_on("commands"))?;
                Commands::Each {
                    _service: service,
                    publisher,
                }
            }
            Some(k) => {
                let service = services::retry(timeout, || {
                    services::group_commands(&node, &names, sz, Open)
                })
                .with_context(|| opening("group commands"))?;
                let publisher = transport::port::slice_publisher(&service, k.max(1))
                    .with_context(|| port_on("group commands"))?;
                Commands::Group {
                    _service: service,
                    publisher,
                }
            }
        };
        let clock = services::retry(timeout, || services::clock(&node, &names, sz, Open))
            .with_context(|| opening("clock"))?;
        let clock_sub = transport::port::subscriber(&clock).with_context(|| port_on("clock"))?;
        Ok(Self {
            node,
            names,
            commands,
            clock,
            clock_sub,
            timeout,
        })
    }

    /// Send the commands of one pass over the process's agents (nothing if none), each
    /// with `sent_ns` = when it goes out.
    pub fn send(&self, commands: &[Command]) -> Result<()> {
        match &self.commands {
            Commands::Each { publisher, .. } => {
                for c in commands {
                    let c = Command {
                        sent_ns: mono_ns(),
                        ..*c
                    };
                    publisher
                        .send_copy(c)
                        .with_context(|| format!("agent {}: sending its command", c.agent))?;
                }
            }
            Commands::Group { publisher, .. } if !commands.is_empty() => {
                let sample = publisher
                    .loan_slice_uninit(commands.len())
                    .context("loaning the group's commands")?;
                // One sample: every command in it is sent now.
                let sent_ns = mono_ns();
                let sample = sample.write_from_fn(|k| Command {
                    sent_ns,
                    ..commands[k]
                });
                publisher
                    .send(sample)
                    .context("sending the group's commands")?;
            }
            Commands::Group { .. } => {}
        }
        Ok(())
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

/// The group perception of the agents of one process (`--ids A-B` on the world's host):
/// one subscriber and one sample a tick for all of them, each agent reading its own part
/// in place.
pub struct Group {
    agents: RangeInclusive<u32>,
    subscriber: Subscriber<[PerceptionRecord], GroupPerceptionHeader>,
    /// The newest group perception not yet answered, and when it arrived: the agents read
    /// their parts of it in place, in shared memory, when they answer.
    newest: Option<(GroupSample, u64)>,
}

/// A group perception sample as received.
type GroupSample =
    iceoryx2::sample::Sample<transport::Ipc, [PerceptionRecord], GroupPerceptionHeader>;

impl Group {
    /// A subscriber on the group perception of `agents` (the world has created it when
    /// its `--groups` lists `agents`).
    pub fn open(shared: &Shared, agents: RangeInclusive<u32>) -> Result<Self> {
        let first = *agents.start();
        let who = format!("agents {first}-{}", agents.end());
        let service = services::retry(shared.timeout, || {
            services::group_perception(&shared.node, &shared.names, first, Open)
        })
        .with_context(|| {
            format!(
                "{who}: opening the group perception service {} (the world's --groups must list {first}-{})",
                shared.names.group_perception(first),
                agents.end()
            )
        })?;
        let subscriber = transport::port::subscriber(&service)
            .with_context(|| format!("{who}: a port on the group perception service"))?;
        Ok(Self {
            agents,
            subscriber,
            newest: None,
        })
    }

    /// Take what arrived, keeping the newest sample (an older one not yet answered is
    /// dropped, as an agent alone keeps only its newest perception). A sample for another
    /// group is an error (the world's groups are not the processes'). True: a sample is
    /// waiting for its answers.
    pub fn receive(&mut self) -> Result<bool> {
        let (first, last) = (*self.agents.start(), *self.agents.end());
        let count = last - first + 1;
        while let Some(s) = self.subscriber.receive()? {
            // Every agent of the group holds its perception from now: one clock read.
            let received_ns = mono_ns();
            let h = s.user_header();
            anyhow::ensure!(
                h.first == first && h.agents == count,
                "agents {first}-{last}: the world's group perception holds agents {}-{} (its --groups must list each process's --ids)",
                h.first,
                (h.first + h.agents).saturating_sub(1)
            );
            self.newest = Some((s, received_ns));
        }
        Ok(self.newest.is_some())
    }

    /// Answer the newest sample: each of `agents` (this group's, in id order) computes its
    /// command from its part, read in place, and pushes it to `out`; `faults` is asked once
    /// for each agent that answers. A part that is malformed is rejected from the first
    /// agent it does not fit; a stale one (a tick the agent answered) is rejected.
    pub fn answer(
        &mut self,
        agents: &mut [Agent],
        s: &Scenario,
        mut faults: impl FnMut() -> Faults,
        out: &mut Vec<Command>,
    ) {
        let Some((sample, received_ns)) = self.newest.take() else {
            return;
        };
        let h = *sample.user_header();
        let parts = group_parts(sample.payload(), h.first, h.agents);
        for (ag, part) in agents.iter_mut().zip(parts) {
            match part {
                Ok(p) => {
                    let mine = h.agent_header(p.own);
                    if ag.held.accepts(ag.id, &mine) {
                        let neighbours = neighbours_in_place(p.neighbours);
                        out.push(ag.command(mine, received_ns, neighbours, s, faults()));
                    } else {
                        ag.rejected += 1;
                    }
                }
                Err(e) => {
                    ag.rejected += 1;
                    tracing::warn!(
                        agent = ag.id,
                        tick = h.tick,
                        "group perception rejected: {e}"
                    );
                }
            }
        }
    }
}

/// A group perception's neighbour records as the control law's neighbours, in place: a
/// record is `id`, a `u32` the neighbour does not use, `x_j - x_i`, `v_j - v_i`, and
/// [`Neighbour`] is laid out the same (`repr(C)`, checked below), so the agents read the
/// world's sample without copying it.
fn neighbours_in_place(records: &[PerceptionRecord]) -> &[Neighbour] {
    use std::mem::{align_of, offset_of, size_of};
    const _: () = {
        assert!(size_of::<Neighbour>() == size_of::<PerceptionRecord>());
        assert!(align_of::<Neighbour>() == align_of::<PerceptionRecord>());
        assert!(offset_of!(Neighbour, id) == offset_of!(PerceptionRecord, id));
        assert!(offset_of!(Neighbour, rel_x) == offset_of!(PerceptionRecord, x));
        assert!(offset_of!(Neighbour, rel_v) == offset_of!(PerceptionRecord, v));
        assert!(size_of::<Vec3>() == size_of::<[f64; 3]>());
    };
    // SAFETY: the two types have the same size, alignment and field offsets (asserted
    // above); `Neighbour`'s fields are a `u32` and six `f64`s, valid for any bits, and
    // its padding lies over the record's initialised `neighbours` field. The slice keeps
    // the records' length and lifetime.
    unsafe { std::slice::from_raw_parts(records.as_ptr().cast::<Neighbour>(), records.len()) }
}

/// What an agent holds between ticks: the newest perception it has not answered.
struct Held {
    neighbours: Vec<Neighbour>,
    /// The newest perception not yet answered, and when it arrived.
    pending: Option<(PerceptionHeader, u64)>,
    last_tick: Option<u64>,
}

impl Held {
    /// Keep perception `h` (with its `neighbours`, held since `received_ns`) if it is for
    /// agent `id` and for a tick not answered yet (it replaces an older one not yet
    /// answered); false: rejected.
    fn take(
        &mut self,
        id: u32,
        h: PerceptionHeader,
        neighbours: impl Iterator<Item = Neighbour>,
        received_ns: u64,
    ) -> bool {
        if !self.accepts(id, &h) {
            return false;
        }
        self.neighbours.clear();
        self.neighbours.extend(neighbours);
        self.pending = Some((h, received_ns));
        true
    }

    /// Is perception `h` for agent `id` and for a tick it has not answered yet?
    fn accepts(&self, id: u32, h: &PerceptionHeader) -> bool {
        if h.agent != id {
            tracing::warn!(
                agent = id,
                got = h.agent,
                tick = h.tick,
                "perception for another agent rejected"
            );
            return false;
        }
        if self.last_tick.is_some_and(|l| h.tick <= l) {
            tracing::warn!(agent = id, tick = h.tick, last = ?self.last_tick, "stale perception rejected");
            return false;
        }
        true
    }
}

impl Agent {
    /// Agent `id` with its own port: a subscriber on its perception service (the world
    /// has created it).
    pub fn open(shared: &Shared, id: u32) -> Result<Self> {
        let node = &shared.node;
        let perception = services::retry(shared.timeout, || {
            services::perception(node, &shared.names, id, Open)
        })
        .with_context(|| format!("agent {id}: opening the perception service"))?;
        let port_on = |what: &str| format!("agent {id}: a port on the {what} service");
        let sub =
            transport::port::subscriber(&perception).with_context(|| port_on("perception"))?;
        Ok(Self::new(id, Some(sub)))
    }

    /// Agent `id` of a [`Group`], which hands it its perceptions.
    pub fn in_group(id: u32) -> Self {
        Self::new(id, None)
    }

    fn new(id: u32, perception: Option<Subscriber<[NeighbourSample], PerceptionHeader>>) -> Self {
        Self {
            id,
            perception,
            held: Held {
                // Grown as needed: the agents' lists then lie close together in memory
                // (n entries each, reserved up front, put every list on its own pages).
                neighbours: Vec::new(),
                pending: None,
                last_tick: None,
            },
            commands: 0,
            rejected: 0,
        }
    }

    /// Take what arrived on the agent's own subscriber (none in a [`Group`]).
    pub fn receive(&mut self) -> Result<()> {
        let Some(sub) = &self.perception else {
            return Ok(());
        };
        while let Some(s) = sub.receive()? {
            let nbs = s.payload().iter().map(|p| Neighbour {
                id: p.id,
                rel_x: Vec3::from(p.rel_x),
                rel_v: Vec3::from(p.rel_v),
            });
            if !self.held.take(self.id, *s.user_header(), nbs, mono_ns()) {
                self.rejected += 1;
            }
        }
        Ok(())
    }

    /// Is a perception waiting for its answer?
    pub fn has_pending(&self) -> bool {
        self.held.pending.is_some()
    }

    /// Answer the pending perception, if any: the control law, then the command, for the
    /// process to send with its other agents' ([`Shared::send`], which stamps `sent_ns`).
    pub fn answer(&mut self, s: &Scenario, faults: Faults) -> Option<Command> {
        let (h, received) = self.held.pending.take()?;
        let neighbours = std::mem::take(&mut self.held.neighbours);
        let command = self.command(h, received, &neighbours, s, faults);
        self.held.neighbours = neighbours;
        Some(command)
    }

    /// The command for perception `h` (held since `received`) with its `neighbours`: the
    /// control law, the safety filter, the faults; the tick counts as answered.
    fn command(
        &mut self,
        h: PerceptionHeader,
        received: u64,
        neighbours: &[Neighbour],
        s: &Scenario,
        faults: Faults,
    ) -> Command {
        let r = h.reference;
        let reference = RefState {
            x: Vec3::from(r.x),
            v: Vec3::from(r.v),
            f: Vec3::from(r.f),
        };
        let (i, x, v) = (self.id as usize, Vec3::from(h.x), Vec3::from(h.v));
        let u_nom = control_terms(i, x, v, neighbours, &s.offsets, &reference, &s.params);
        let filtered = safe_control(u_nom.total(), i, v, neighbours, s.safety.as_ref());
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
        let command = Command {
            tick: h.tick,
            agent: self.id,
            active: u16::try_from(filtered.active).unwrap_or(u16::MAX),
            infeasible: u16::from(filtered.infeasible),
            u: u.into(),
            correction: filtered.correction,
            perception_published_ns: h.published_ns,
            received_ns: received,
            // Stamped by `Shared::send`.
            sent_ns: 0,
        };
        self.commands += 1;
        self.held.last_tick = Some(h.tick);
        command
    }
}
