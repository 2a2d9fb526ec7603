//! Micro-benchmark (divan): one in-process world tick (`world::sim::Sim::tick`: the
//! sensing filter, every control, the monitor and the integration) for n from 6 to 384.
//! Run: `cargo bench -p world --bench tick`.

use divan::Bencher;
use shared::scenario::grow;
use world::monitor::Monitor;
use world::record::NullSink;
use world::sim::Sim;

fn main() {
    divan::main();
}

#[divan::bench(args = [6, 24, 96, 384])]
fn world_tick_in_process(bencher: Bencher, n: usize) {
    let s = grow::lattice(n, 1000.0);
    let mut sim = Sim::new(&s, None);
    // The monitor's cheap path on every tick: no metrics, nothing recorded.
    sim.core.monitor = Monitor::new(s.params, s.offsets.clone(), u64::MAX, u64::MAX);
    bencher.bench_local(|| sim.tick(&mut NullSink));
}
