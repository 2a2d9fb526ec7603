//! Experiment: the in-process world tick's CPU time after a sleep before it (how a
//! realtime world meets its ticks), after as long spent spinning (the CPU kept busy, by
//! this thread), and straight after a tick (how `swarm bench` times its compute floor),
//! tick by tick in turn, so that what a CPU left idle between ticks costs the same work
//! is measured apart from what the processes and their IPC cost. Run beside a busy loop
//! of the idle class on the same CPU (`taskset -c 0 chrt -i 0 sh -c 'while :; do :;
//! done'`), the CPU never idles: the three kinds then cost the same.
//! Run: `cargo bench -p world --bench cold -- [N] [SLEEP_US] [ROUNDS]` (default 384
//! agents, 10000 us, 3 rounds of 800 ticks of each kind).

mod common;

use std::time::Duration;
use transport::time::{mono_ns, sleep_until_ns_then_spin, thread_cpu_ns};
use world::record::NullSink;
use world::sim::Sim;

/// Ticks per round.
const TICKS: u64 = 800;

fn main() {
    let arg = common::numbers();
    let (n, sleep_us, rounds) = (arg(0, 384) as usize, arg(1, 10_000), arg(2, 3));
    // The monitor's metrics every 101st tick: about as often as `swarm bench` records
    // (every 100th), but odd, so that both kinds of tick get them in turn.
    let s = common::lattice(n);
    let mut sim = common::ticking(&s, 101);
    // The kinds of tick take turns, so that all of them see the same swarm as it moves on.
    println!("n = {n}: CPU per agent-tick (us), {TICKS} ticks of each kind a round");
    for r in 1..=rounds {
        let (mut slept_ns, mut spun_ns, mut hot_ns) = (0, 0, 0);
        for _ in 0..TICKS {
            std::thread::sleep(Duration::from_micros(sleep_us));
            slept_ns += timed_tick(&mut sim);
            // Spun, not slept: the sleep ends where it begins.
            let spin = Duration::from_micros(sleep_us);
            sleep_until_ns_then_spin(mono_ns() + spin.as_nanos() as u64, spin);
            spun_ns += timed_tick(&mut sim);
            hot_ns += timed_tick(&mut sim);
        }
        let per = |ns: u64| ns as f64 / 1e3 / (TICKS as f64 * n as f64);
        let (slept, spun, hot) = (per(slept_ns), per(spun_ns), per(hot_ns));
        println!(
            "round {r}: after {sleep_us} us asleep {slept:.3}, after as long spinning {spun:.3}, \
             straight after a tick {hot:.3}: asleep / spinning {:.2} x, asleep / straight {:.2} x",
            slept / spun,
            slept / hot
        );
    }
}

/// One tick's CPU time on this thread, ns.
fn timed_tick(sim: &mut Sim) -> u64 {
    let t0 = thread_cpu_ns();
    sim.tick(&mut NullSink);
    thread_cpu_ns() - t0
}
