//! World → viewer: the state of the swarm at one tick (header + one [`AgentState`] per
//! agent), handed over for watching only. Nothing of the run depends on it: the service
//! drops samples for a slow or absent viewer instead of making the world wait.

use crate::wire::Reference;
use iceoryx2::prelude::ZeroCopySend;

/// Header of a state sample: the tick, its reference and the run's figures so far. The
/// payload is a slice of [`AgentState`], agent `i` at index `i`, `agents` long.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.WorldState.v1")]
pub struct WorldState {
    pub tick: u64,
    /// Last tick of the run (inclusive).
    pub last_tick: u64,
    /// Simulation time of `tick` (s).
    pub t: f64,
    /// Number of agents in the payload slice.
    pub agents: u32,
    /// 1 if the `metrics_*` fields hold a recorded tick's metrics (0 before the first).
    pub has_metrics: u32,
    /// The navigator's reference the world used for this tick.
    pub reference: Reference,
    /// Smallest pairwise distance of the run so far (m; infinite while unknown).
    pub min_distance_so_far: f64,
    /// Tick of that smallest distance.
    pub min_distance_tick: u64,
    /// Contacts (`d <= 2 r_in`) so far, each entry into contact counted once.
    pub contacts: u64,
    /// Deadline misses so far, all agents together.
    pub deadline_misses: u64,
    /// Commands rejected so far.
    pub rejected_commands: u64,
    /// The last recorded tick's metrics (the row of `metrics.csv` for `metrics_tick`).
    pub metrics_tick: u64,
    pub metrics_min_distance: f64,
    pub metrics_laplacian_rank: u64,
    pub metrics_lambda2: f64,
    pub metrics_max_velocity_error: f64,
    pub metrics_max_formation_error: f64,
    pub metrics_energy: f64,
    /// Monotonic ns when the world published this sample.
    pub published_ns: u64,
}

/// One agent at the header's tick: position, velocity and the command integrated over
/// the tick (the columns of `trajectory.csv`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.AgentState.v1")]
pub struct AgentState {
    pub x: [f64; 3],
    pub v: [f64; 3],
    pub u: [f64; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_is_plain_and_fixed() {
        // Plain 8-byte fields only, so another language reads the same bytes.
        assert_eq!(std::mem::size_of::<AgentState>(), 72);
        assert_eq!(std::mem::align_of::<AgentState>(), 8);
        let reference = std::mem::size_of::<Reference>();
        assert_eq!(reference, 80);
        assert_eq!(
            std::mem::size_of::<WorldState>(),
            24 + 8 + reference + 13 * 8
        );
        assert_eq!(std::mem::offset_of!(WorldState, reference), 32);
        assert_eq!(
            std::mem::offset_of!(WorldState, published_ns),
            32 + 80 + 12 * 8
        );
    }
}
