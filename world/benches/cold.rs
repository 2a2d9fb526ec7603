//! Experiment: the in-process world tick's CPU time back to back (how `swarm bench` times
//! its compute floor) and after a sleep before each tick (how a realtime world meets its
//! ticks), tick by tick in turn, so that what sleeping between ticks costs the same work
//! is measured apart from what the processes and their IPC cost.
//! Run: `cargo bench -p world --bench cold -- [N] [SLEEP_US] [ROUNDS]` (default 384
//! agents, 10000 us, 3 rounds of 800 ticks of each kind).

use shared::scenario::grow;
use std::time::Duration;
use transport::time::thread_cpu_ns;
use world::monitor::Monitor;
use world::record::NullSink;
use world::sim::Sim;

/// Ticks per round.
const TICKS: u64 = 800;

fn main() {
    // `cargo bench` passes `--bench`; only numbers are ours.
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let arg = |k: usize, default: u64| args.get(k).copied().unwrap_or(default);
    let (n, sleep_us, rounds) = (arg(0, 384) as usize, arg(1, 10_000), arg(2, 3));
    let s = grow::lattice(n, 1e6);
    let mut sim = Sim::new(&s, None);
    // The monitor's metrics every 101st tick: about as often as `swarm bench` records
    // (every 100th), but odd, so that both kinds of tick get them in turn.
    sim.core.monitor = Monitor::new(s.params, s.offsets.clone(), 101, u64::MAX);
    // Past the first ticks (their buffers grow) before anything is timed.
    for _ in 0..200 {
        sim.tick(&mut NullSink);
    }
    // Ticks alternate, one straight after the last, one after a sleep, so that both
    // kinds see the same swarm as it moves on.
    println!("n = {n}: CPU per agent-tick (us), {TICKS} ticks of each kind a round");
    for r in 1..=rounds {
        let (mut hot_ns, mut slept_ns) = (0, 0);
        for _ in 0..TICKS {
            let t0 = thread_cpu_ns();
            sim.tick(&mut NullSink);
            hot_ns += thread_cpu_ns() - t0;
            std::thread::sleep(Duration::from_micros(sleep_us));
            let t0 = thread_cpu_ns();
            sim.tick(&mut NullSink);
            slept_ns += thread_cpu_ns() - t0;
        }
        let per = |ns: u64| ns as f64 / 1e3 / (TICKS as f64 * n as f64);
        let (hot, slept) = (per(hot_ns), per(slept_ns));
        println!(
            "round {r}: straight after a tick {hot:.3}, after {sleep_us} us asleep {slept:.3}: {:.2} x",
            slept / hot
        );
    }
}
