//! Experiment: the in-process world tick's CPU time through seconds of ticking back to
//! back after a rest, 100 ticks at a time, to see how the host's speed moves with how long
//! the CPU has been busy (on the 2-vCPU VMs this project is measured on, a vCPU busy for
//! about half a second to two seconds runs the same ticks about 1.4 times faster, and is
//! slow again after a rest of 100 ms). `swarm bench`'s compute floor is a pass of this
//! kind, back to back; the swarm's processes at 100 Hz are never busy that long.
//! Run: `cargo bench -p world --bench sustained -- [N] [SECONDS] [REST_MS] [ROUNDS]`
//! (default 384 agents, 3 s, 1000 ms, 3 rounds).

mod common;

use std::time::{Duration, Instant};
use transport::time::thread_cpu_ns;
use world::record::NullSink;

/// Ticks per chunk.
const CHUNK: u64 = 100;

fn main() {
    let arg = common::numbers();
    let (n, seconds, rest_ms, rounds) = (arg(0, 384) as usize, arg(1, 3), arg(2, 1000), arg(3, 3));
    // The monitor's metrics every 100th tick, as `swarm bench` records.
    let s = common::lattice(n);
    let mut sim = common::ticking(&s, 100);
    println!(
        "n = {n}: CPU per tick (us), {CHUNK} ticks a chunk, {seconds} s back to back after {rest_ms} ms asleep"
    );
    for r in 1..=rounds {
        std::thread::sleep(Duration::from_millis(rest_ms));
        let (t0, mut chunks) = (Instant::now(), Vec::new());
        while t0.elapsed() < Duration::from_secs(seconds) {
            let c0 = thread_cpu_ns();
            for _ in 0..CHUNK {
                sim.tick(&mut NullSink);
            }
            chunks.push((thread_cpu_ns() - c0) as f64 / 1e3 / CHUNK as f64);
        }
        let fastest = chunks.iter().copied().fold(f64::INFINITY, f64::min);
        let slowest = chunks.iter().copied().fold(0.0, f64::max);
        // The first chunk within 10 % of the fastest, and the CPU time spent before it.
        let fast_from = chunks.iter().position(|&c| c < fastest * 1.1).unwrap_or(0);
        // (`+ 0.0`: the sum of no chunk is -0.0.)
        let busy_s = chunks[..fast_from].iter().sum::<f64>() * CHUNK as f64 / 1e6 + 0.0;
        let list: Vec<String> = chunks.iter().map(|c| format!("{c:.0}")).collect();
        println!(
            "round {r}: first chunk {:.1}, fastest {fastest:.1}, slowest {slowest:.1} ({:.2} x); \
             within 10 % of the fastest from chunk {fast_from} of {}, after {busy_s:.2} s busy",
            chunks[0],
            slowest / fastest,
            chunks.len()
        );
        println!("  chunks: {}", list.join(" "));
    }
}
