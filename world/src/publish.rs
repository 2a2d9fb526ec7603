//! The tick's perceptions: what the world publishes to whom ([`publish_plan`]), written
//! into loaned shared memory as soon as the tick's state is known ([`Prepared::write`],
//! right after the previous tick's integration), and sent with their headers when the
//! tick starts ([`Prepared::send`]), so that the agents wait for no filtering then.

use crate::core::TickCore;
use crate::ports::WorldPorts;
use anyhow::{bail, Result};
use contract::wire::{
    GroupPerceptionHeader, NeighbourSample, PerceptionHeader, PerceptionRecord, Reference,
};
use iceoryx2::sample_mut::SampleMut;
use transport::time::mono_ns;
use transport::Ipc;

/// What the world publishes each tick, in id order: an agent alone (its perception, then
/// its wake event), or the agents of one process (`WorldSettings::hosts`): their group
/// perception (`batch`: the index of its ports, for groups of two or more) when their
/// process reads it, else each agent's own; then the wake event of the first agent, once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Unit {
    Alone(usize),
    Group {
        agents: std::ops::RangeInclusive<usize>,
        batch: Option<usize>,
    },
}

/// The [`Unit`]s of `n` agents when `hosts` (ascending, disjoint, below `n`) share a
/// process each.
pub fn publish_plan(n: usize, hosts: &[std::ops::RangeInclusive<u32>]) -> Vec<Unit> {
    let mut plan = Vec::new();
    let mut next = 0;
    let mut batches = 0;
    for h in hosts {
        let (first, last) = (*h.start() as usize, *h.end() as usize);
        plan.extend((next..first).map(Unit::Alone));
        let batch = (last > first).then(|| {
            batches += 1;
            batches - 1
        });
        plan.push(Unit::Group {
            agents: first..=last,
            batch,
        });
        next = last + 1;
    }
    plan.extend((next..n).map(Unit::Alone));
    plan
}

/// An agent's own perception, written, its header still without the tick's reference and
/// times.
type OwnSample = SampleMut<Ipc, [NeighbourSample], PerceptionHeader>;
/// A group perception, written, its header likewise.
type GroupSample = SampleMut<Ipc, [PerceptionRecord], GroupPerceptionHeader>;

/// One sample written ahead of its tick.
enum Written {
    /// Agent `agent`'s own perception.
    Own { agent: usize, sample: OwnSample },
    /// The group perception of the group with ports `batch`.
    Group { batch: usize, sample: GroupSample },
}

/// A tick's perceptions written into loaned shared memory, each with the agent whose wake
/// event follows its unit; sent by [`Prepared::send`], or released by [`Prepared::release`]
/// (a tick skipped) or when dropped (a run stopped). One buffer for the whole run: no
/// allocation a tick.
#[derive(Default)]
pub struct Prepared {
    /// The tick the samples are for (none once sent or released).
    tick: Option<u64>,
    /// The samples in the order of the plan; after the last of a unit, `Some(agent)`:
    /// the wake event to notify.
    samples: Vec<(Written, Option<usize>)>,
}

impl Prepared {
    /// Write every perception of the tick `core` has perceived
    /// ([`TickCore::perceive_pairs`]) from its state, in place of any still held: a
    /// group's sample where its process reads it, else each agent's own.
    pub fn write(&mut self, ports: &WorldPorts, core: &mut TickCore, plan: &[Unit]) -> Result<()> {
        self.release();
        for unit in plan {
            match unit {
                Unit::Alone(i) => self.samples.push((write_own(ports, core, *i)?, Some(*i))),
                Unit::Group { agents, batch } => {
                    match batch.filter(|&b| ports.groups[b].subscribed()) {
                        Some(b) => self.samples.push((write_group(ports, core, b)?, None)),
                        None => {
                            for i in agents.clone() {
                                self.samples.push((write_own(ports, core, i)?, None));
                            }
                        }
                    }
                    if let Some(last) = self.samples.last_mut() {
                        last.1 = Some(*agents.start());
                    }
                }
            }
        }
        self.tick = Some(core.tick());
        Ok(())
    }

    /// The tick the perceptions held are for, if any are.
    pub fn tick(&self) -> Option<u64> {
        self.tick
    }

    /// Give back every loaned sample unsent.
    pub fn release(&mut self) {
        self.tick = None;
        self.samples.clear();
    }

    /// Send every perception with `reference` and the tick's (scheduled) start, each
    /// unit's process woken once its perceptions are out (`notify`; else peers spin).
    /// Returns when the last one went out.
    pub fn send(
        &mut self,
        ports: &WorldPorts,
        reference: &Reference,
        tick_start: u64,
        notify: bool,
    ) -> Result<u64> {
        self.tick = None;
        let mut published_ns = 0;
        for (written, wake) in self.samples.drain(..) {
            published_ns = mono_ns();
            let stamp = (reference, published_ns, tick_start);
            match written {
                Written::Own { agent, mut sample } => {
                    sample.user_header_mut().stamp(stamp);
                    ports.agents[agent].publisher.send(sample)?;
                }
                Written::Group { batch, mut sample } => {
                    sample.user_header_mut().stamp(stamp);
                    ports.groups[batch].publisher.send(sample)?;
                }
            }
            if let (true, Some(agent)) = (notify, wake) {
                let _ = ports.agents[agent].wake.notify();
            }
        }
        Ok(published_ns)
    }
}

/// A perception header's fields known only when it is sent: the tick's reference, when it
/// went out, the tick's (scheduled) start.
trait Stamp {
    fn stamp(&mut self, at: (&Reference, u64, u64));
}

impl Stamp for PerceptionHeader {
    fn stamp(&mut self, (reference, published_ns, tick_start_ns): (&Reference, u64, u64)) {
        self.reference = *reference;
        self.published_ns = published_ns;
        self.tick_start_ns = tick_start_ns;
    }
}

impl Stamp for GroupPerceptionHeader {
    fn stamp(&mut self, (reference, published_ns, tick_start_ns): (&Reference, u64, u64)) {
        self.reference = *reference;
        self.published_ns = published_ns;
        self.tick_start_ns = tick_start_ns;
    }
}

/// Agent `i`'s perception for its own service: its state and its neighbours.
fn write_own(ports: &WorldPorts, core: &mut TickCore, i: usize) -> Result<Written> {
    core.fill_lists();
    let list = core.perception().neighbours(i);
    let mut sample = ports.agents[i].publisher.loan_slice_uninit(list.len())?;
    *sample.user_header_mut() = PerceptionHeader {
        tick: core.tick(),
        agent: i as u32,
        neighbours: list.len() as u32,
        x: core.x[i].into(),
        v: core.v[i].into(),
        // Set when sent.
        reference: Reference::default(),
        published_ns: 0,
        tick_start_ns: 0,
    };
    let sample = sample.write_from_fn(|k| {
        let nb = &list[k];
        NeighbourSample {
            id: nb.id,
            _reserved: 0,
            rel_x: nb.rel_x.into(),
            rel_v: nb.rel_v.into(),
        }
    });
    Ok(Written::Own { agent: i, sample })
}

/// The group perception of the agents of `ports.groups[batch]` in one sample (layout:
/// `contract::wire::group_parts`), each record written once, straight into the loaned
/// shared memory: agent `i`'s own record, then its neighbours, `i` ascending.
fn write_group(ports: &WorldPorts, core: &mut TickCore, batch: usize) -> Result<Written> {
    let g = &ports.groups[batch];
    let agents = *g.agents.start() as usize..*g.agents.end() as usize + 1;
    let (first, base) = (agents.start, core.perception().start(agents.start));
    let len = agents.len() + core.perception().records_of(agents.clone());
    let mut sample = g.publisher.loan_slice_uninit(len)?;
    *sample.user_header_mut() = GroupPerceptionHeader {
        tick: core.tick(),
        first: first as u32,
        agents: agents.len() as u32,
        // Set when sent.
        reference: Reference::default(),
        published_ns: 0,
        tick_start_ns: 0,
    };
    // Record `at` of the flat lists (agent `i`'s) lies after one own record for each
    // agent up to `i`: agent `i`'s own record at `slot(start(i), i)`, its list after it.
    let slot = |at: usize, i: usize| at - base + (i - first);
    let slots = sample.payload_mut();
    let p = core.perception();
    for i in agents.clone() {
        let (start, end) = (p.start(i), p.start(i + 1));
        let own = PerceptionRecord::own(
            i as u32,
            (end - start) as u32,
            core.x[i].into(),
            core.v[i].into(),
        );
        slots[slot(start, i)].write(own);
    }
    let mut written = agents.len();
    core.place(agents.clone(), |at, i, nb| {
        let record = PerceptionRecord::neighbour(nb.id, nb.rel_x.into(), nb.rel_v.into());
        slots[slot(at, i) + 1].write(record);
        written += 1;
    });
    if written != len {
        bail!("group perception of agents {agents:?}: {written} records written of {len}");
    }
    // SAFETY: every slot is written: the own records at each agent's place, and `place`
    // hands each agent's `start(i + 1) - start(i)` records at `start(i)..start(i + 1)`,
    // the slots after its own; `len` writes in all (checked above), none out of bounds
    // (slice indexing).
    let sample = unsafe { sample.assume_init() };
    Ok(Written::Group { batch, sample })
}

#[cfg(test)]
mod tests {
    use super::{publish_plan, Unit};

    #[test]
    fn a_host_process_is_one_unit_woken_on_its_first_agent() {
        let plan = publish_plan(7, &[1..=3, 5..=5]);
        assert_eq!(
            plan,
            [
                Unit::Alone(0),
                Unit::Group {
                    agents: 1..=3,
                    batch: Some(0)
                },
                Unit::Alone(4),
                Unit::Group {
                    agents: 5..=5,
                    batch: None
                },
                Unit::Alone(6),
            ]
        );
        assert_eq!(publish_plan(2, &[]), [Unit::Alone(0), Unit::Alone(1)]);
    }
}
