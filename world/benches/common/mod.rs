//! What the experiment benches (`cold`, `sustained`) share: their arguments and the swarm
//! they tick.

use shared::scenario::{grow, Scenario};
use world::monitor::Monitor;
use world::record::NullSink;
use world::sim::Sim;

/// The numbers on the command line (`cargo bench` passes `--bench`; only numbers are
/// ours): `arg(k, default)` is the `k`-th, else `default`.
pub fn numbers() -> impl Fn(usize, u64) -> u64 {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    move |k, default| args.get(k).copied().unwrap_or(default)
}

/// A lattice of `n` agents.
pub fn lattice(n: usize) -> Scenario {
    grow::lattice(n, 1e6)
}

/// `s` in the simulator, the monitor's metrics every `record_every`-th tick, past its
/// first 200 ticks (their buffers grow) before anything is timed.
pub fn ticking(s: &Scenario, record_every: u64) -> Sim<'_> {
    let mut sim = Sim::new(s, None);
    sim.core.monitor = Monitor::new(s.params, s.offsets.clone(), record_every, u64::MAX);
    for _ in 0..200 {
        sim.tick(&mut NullSink);
    }
    sim
}
