//! World → agent: one perception sample per agent per tick (header + neighbour slice),
//! or, for the agents of one of the swarm's own agent processes, one group sample a tick
//! holding all of their perceptions ([`GroupPerceptionHeader`], [`group_parts`]). It
//! holds everything an agent needs for the tick, so an agent waits on one thing.

use crate::wire::Reference;
use iceoryx2::prelude::ZeroCopySend;

/// Header of a perception sample: the agent's own absolute state at `tick` and the
/// navigator's reference for it. The payload is a slice of [`NeighbourSample`],
/// `neighbours` long.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.PerceptionHeader.v2")]
pub struct PerceptionHeader {
    pub tick: u64,
    pub agent: u32,
    /// Number of neighbours in the payload slice (all agents with `d < R`).
    pub neighbours: u32,
    pub x: [f64; 3],
    pub v: [f64; 3],
    /// The navigator's reference the world uses for this tick (and records):
    /// `reference.tick == tick`, or an earlier tick's while the navigator is late.
    pub reference: Reference,
    /// Monotonic ns when the world published this sample.
    pub published_ns: u64,
    /// Monotonic ns of the tick's scheduled start (realtime) or its start (lockstep).
    pub tick_start_ns: u64,
}

/// One neighbour inside the sensing radius, relative to the receiving agent.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.NeighbourSample.v1")]
pub struct NeighbourSample {
    pub id: u32,
    pub _reserved: u32,
    /// `x_j - x_i`
    pub rel_x: [f64; 3],
    /// `v_j - v_i`
    pub rel_v: [f64; 3],
}

/// Header of a group perception sample: one sample a tick for the agents `first..first +
/// agents` that share one of the swarm's own agent processes (`swarm-world --groups`).
/// The payload is a slice of [`PerceptionRecord`]: for each agent in id order, its own
/// record followed by its `neighbours` neighbour records (see [`group_parts`]).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.GroupPerceptionHeader.v1")]
pub struct GroupPerceptionHeader {
    pub tick: u64,
    /// The group's first agent id.
    pub first: u32,
    /// How many agents the sample holds (ids `first..first + agents`).
    pub agents: u32,
    /// As in [`PerceptionHeader`]: the reference the world uses for this tick.
    pub reference: Reference,
    /// Monotonic ns when the world published this sample.
    pub published_ns: u64,
    /// Monotonic ns of the tick's scheduled start (realtime) or its start (lockstep).
    pub tick_start_ns: u64,
}

/// One record of a group perception's payload, the size of a [`NeighbourSample`]. An
/// agent's own record has `id` = the agent, `neighbours` = the number of neighbour
/// records that follow it, `x` / `v` = its absolute state; a neighbour record has `id` =
/// the neighbour `j`, `neighbours` = 0, `x` = `x_j - x_i`, `v` = `v_j - v_i`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.PerceptionRecord.v1")]
pub struct PerceptionRecord {
    pub id: u32,
    pub neighbours: u32,
    pub x: [f64; 3],
    pub v: [f64; 3],
}

impl PerceptionRecord {
    /// Agent `id`'s own record: its state and how many neighbour records follow.
    pub fn own(id: u32, neighbours: u32, x: [f64; 3], v: [f64; 3]) -> Self {
        Self {
            id,
            neighbours,
            x,
            v,
        }
    }

    /// The record of neighbour `id` at `rel_x = x_j - x_i`, `rel_v = v_j - v_i`.
    pub fn neighbour(id: u32, rel_x: [f64; 3], rel_v: [f64; 3]) -> Self {
        Self {
            id,
            neighbours: 0,
            x: rel_x,
            v: rel_v,
        }
    }
}

impl GroupPerceptionHeader {
    /// The per-agent header an agent of the group would have had on its own service,
    /// from the group's header and the agent's `own` record.
    pub fn agent_header(&self, own: &PerceptionRecord) -> PerceptionHeader {
        PerceptionHeader {
            tick: self.tick,
            agent: own.id,
            neighbours: own.neighbours,
            x: own.x,
            v: own.v,
            reference: self.reference,
            published_ns: self.published_ns,
            tick_start_ns: self.tick_start_ns,
        }
    }
}

/// One agent's part of a group perception: its own record and its neighbour records.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentPart<'a> {
    pub own: &'a PerceptionRecord,
    pub neighbours: &'a [PerceptionRecord],
}

/// The parts of a group perception's `records` for agents `first..first + agents`, in
/// order. An item is an error (and the last one) where the slice does not hold the next
/// agent's own record and its neighbours: a short slice, another agent's record, or
/// records left over after the last agent.
pub fn group_parts(
    records: &[PerceptionRecord],
    first: u32,
    agents: u32,
) -> impl Iterator<Item = Result<AgentPart<'_>, String>> {
    let mut at = 0usize;
    let mut k = 0u32;
    let mut failed = false;
    std::iter::from_fn(move || {
        if failed {
            return None;
        }
        if k == agents {
            if at == records.len() {
                return None;
            }
            failed = true;
            return Some(Err(format!(
                "{} records left over after the group's {agents} agents",
                records.len() - at
            )));
        }
        let want = first.saturating_add(k);
        let part = match records.get(at) {
            None => Err(format!(
                "the slice of {} records ends before agent {want}'s record",
                records.len()
            )),
            Some(own) if own.id != want => Err(format!(
                "record {at} is agent {}'s, not agent {want}'s",
                own.id
            )),
            Some(own) => {
                let end = at + 1 + own.neighbours as usize;
                match records.get(at + 1..end) {
                    Some(neighbours) => {
                        at = end;
                        Ok(AgentPart { own, neighbours })
                    }
                    None => Err(format!(
                        "agent {want}'s {} neighbours run past the slice of {} records",
                        own.neighbours,
                        records.len()
                    )),
                }
            }
        };
        failed = part.is_err();
        k += 1;
        Some(part)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Agents 4, 5, 6: with 2, 0 and 1 neighbours.
    fn group() -> Vec<PerceptionRecord> {
        vec![
            PerceptionRecord::own(4, 2, [4.0; 3], [0.4; 3]),
            PerceptionRecord::neighbour(5, [1.0; 3], [0.1; 3]),
            PerceptionRecord::neighbour(9, [5.0; 3], [0.5; 3]),
            PerceptionRecord::own(5, 0, [5.0; 3], [0.5; 3]),
            PerceptionRecord::own(6, 1, [6.0; 3], [0.6; 3]),
            PerceptionRecord::neighbour(2, [-4.0; 3], [-0.4; 3]),
        ]
    }

    #[test]
    fn each_agent_of_a_group_gets_its_own_record_and_only_its_neighbours() {
        let r = group();
        let parts: Vec<AgentPart> = group_parts(&r, 4, 3).map(Result::unwrap).collect();
        assert_eq!(parts.len(), 3);
        assert_eq!(parts[0].own.x, [4.0; 3]);
        assert_eq!(
            parts[0].neighbours.iter().map(|p| p.id).collect::<Vec<_>>(),
            [5, 9]
        );
        assert_eq!(parts[1].own.id, 5);
        assert!(parts[1].neighbours.is_empty());
        assert_eq!(parts[2].neighbours, &[r[5]]);
        let h = GroupPerceptionHeader {
            tick: 7,
            first: 4,
            agents: 3,
            published_ns: 11,
            tick_start_ns: 10,
            ..Default::default()
        };
        let a = h.agent_header(parts[2].own);
        assert_eq!((a.tick, a.agent, a.neighbours, a.x), (7, 6, 1, [6.0; 3]));
        assert_eq!((a.published_ns, a.tick_start_ns), (11, 10));
    }

    #[test]
    fn a_malformed_group_ends_with_an_error_naming_what_is_wrong() {
        let r = group();
        let last = |records: &[PerceptionRecord], first, agents| {
            group_parts(records, first, agents)
                .last()
                .unwrap()
                .map(|p| p.own.id)
        };
        assert_eq!(
            last(&r, 4, 2).unwrap_err(),
            "2 records left over after the group's 2 agents"
        );
        assert_eq!(
            last(&r, 4, 4).unwrap_err(),
            "the slice of 6 records ends before agent 7's record"
        );
        assert_eq!(
            last(&r, 3, 3).unwrap_err(),
            "record 0 is agent 4's, not agent 3's"
        );
        assert_eq!(
            last(&r[..5], 4, 3).unwrap_err(),
            "agent 6's 1 neighbours run past the slice of 5 records"
        );
        // Nothing after the first error.
        assert_eq!(group_parts(&r, 3, 3).count(), 1);
        assert_eq!(group_parts(&[], 0, 0).count(), 0);
    }
}
