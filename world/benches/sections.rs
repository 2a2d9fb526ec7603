//! Micro-benchmarks (divan) of one in-process simulator tick at n = 1000, the case of
//! `swarm sim lattice-50 --set initial.count=1000 --set initial.box_size=400`: the whole
//! tick (`world::sim::Sim::tick`) with metrics on every tick, every 10th tick and never,
//! and each of its sections on the state of tick 100 (hundreds of small groups), the
//! sensing filter also called once after each 9 ms asleep (as the world calls it at
//! 100 Hz), the monitor of a swarm with no pair within R, and the tick of the formed
//! lattice (tick 1500, one component).
//! Formatting the run folder's rows is timed, writing them to files is not.
//! Run: `cargo bench -p world --bench sections`.

use contract::events::Event;
use contract::run_folder::{self as record, TickRecord};
use divan::{black_box, Bencher};
use shared::control::control_terms;
use shared::metrics::{self, TickMetrics};
use shared::neighbours::Perception;
use shared::scenario::{grow, Scenario};
use shared::Vec3;
use std::sync::OnceLock;
use world::monitor::Monitor;
use world::record::{NullSink, RunSink};
use world::sim::Sim;

fn main() {
    divan::main();
}

const N: usize = 1000;

/// `lattice-50` with N agents, long enough for every tick a bench reaches.
fn scenario() -> &'static Scenario {
    static S: OnceLock<Scenario> = OnceLock::new();
    S.get_or_init(|| grow::lattice(N, 1000.0))
}

/// A sink that formats the rows the run writer would write, and keeps nothing.
#[derive(Default)]
struct Formatting {
    buf: String,
}

impl RunSink for Formatting {
    fn record(&mut self, rec: &TickRecord<'_>) {
        self.buf.clear();
        record::trajectory_rows(&mut self.buf, rec);
        record::reference_row(&mut self.buf, rec);
        record::metrics_row(&mut self.buf, rec);
    }
    fn event(&mut self, e: &Event) {
        self.buf.push_str(&e.to_json());
    }
}

/// The simulator at a tick, its perception filled in for that tick's state.
struct World {
    sim: Sim<'static>,
    s: &'static Scenario,
    tick: u64,
}

impl World {
    /// The state of tick 100 with metrics every `record_every`-th tick from there.
    fn at_tick_100(record_every: u64) -> Self {
        Self::at_tick(100, record_every)
    }

    /// The state of `tick` (run there without metrics), with metrics every
    /// `record_every`-th tick from there.
    fn at_tick(tick: u64, record_every: u64) -> Self {
        let s = scenario();
        let mut sim = Sim::new(s, None);
        sim.core.monitor = monitor(u64::MAX);
        while sim.next_tick() < tick {
            sim.tick(&mut NullSink);
        }
        sim.core.perceive(tick, s.time(tick));
        sim.core.monitor = monitor(record_every);
        World { sim, s, tick }
    }

    fn perception(&self) -> &Perception {
        self.sim.core.perception()
    }

    fn reference(&self) -> shared::control::RefState {
        self.s.trajectory.eval(self.s.time(self.tick))
    }
}

fn monitor(record_every: u64) -> Monitor {
    let s = scenario();
    Monitor::new(s.params, s.offsets.clone(), record_every, u64::MAX)
}

/// The whole tick: metrics (and records) every `k`-th tick, 0 = never.
#[divan::bench(args = [1, 10, 0])]
fn sim_tick(bencher: Bencher, k: u64) {
    let mut w = World::at_tick_100(if k == 0 { u64::MAX } else { k });
    let mut sink = Formatting::default();
    bencher.bench_local(|| w.sim.tick(&mut sink));
}

/// The whole tick, metrics every 10th tick, once the swarm is one connected lattice
/// (tick 1500, t = 15 s): `lambda2` by Lanczos on every recorded tick.
#[divan::bench(sample_count = 300)]
fn sim_tick_formed(bencher: Bencher) {
    let mut w = World::at_tick(1500, 10);
    let mut sink = Formatting::default();
    bencher.bench_local(|| w.sim.tick(&mut sink));
}

#[divan::bench]
fn section_laplacian_spectrum_formed(bencher: Bencher) {
    let w = World::at_tick(1500, 10);
    let pairs = w.perception().pairs();
    let (rank, lambda2) = metrics::laplacian_spectrum(pairs, N, &w.s.params);
    assert!(rank == N - 1 && lambda2 > 0.0, "{rank} {lambda2}");
    bencher.bench_local(|| metrics::laplacian_spectrum(black_box(pairs), N, &w.s.params));
}

#[divan::bench]
fn section_sensing_filter(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let (x, v) = (&w.sim.core.x, &w.sim.core.v);
    let mut p = Perception::default();
    bencher.bench_local(|| p.update(black_box(x), black_box(v), w.s.params.r_sense));
}

/// The sensing filter as the world runs it at 100 Hz: after sleeping 9 ms, on caches the
/// rest of the machine has used meanwhile (an iteration a sample, each after the sleep).
#[divan::bench(sample_count = 200, sample_size = 1)]
fn section_sensing_filter_after_9ms_asleep(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let (x, v) = (&w.sim.core.x, &w.sim.core.v);
    let mut p = Perception::default();
    p.update(x, v, w.s.params.r_sense);
    bencher
        .with_inputs(|| std::thread::sleep(std::time::Duration::from_millis(9)))
        .bench_local_values(|()| p.update(black_box(x), black_box(v), w.s.params.r_sense));
}

#[divan::bench]
fn section_control_all(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let (r, c, p) = (w.reference(), &w.sim.core, w.perception());
    let mut u = vec![Vec3::zeros(); N];
    bencher.bench_local(|| {
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = control_terms(
                i,
                c.x[i],
                c.v[i],
                p.neighbours(i),
                &w.s.offsets,
                &r,
                &w.s.params,
            )
            .total();
        }
    });
}

/// The monitor on ticks after tick 100, with metrics every `record_every`-th tick.
fn bench_monitor(bencher: Bencher, mut w: World, record_every: u64) {
    let mut m = monitor(record_every);
    let (r, c) = (w.reference(), &w.sim.core);
    if record_every == 1 {
        // The first recorded tick also stores every pairwise distance; keep that out.
        m.observe(w.tick, 1.0, &c.x, &c.v, &r, c.perception());
    }
    bencher.bench_local(|| {
        w.tick += 1;
        black_box(m.observe(w.tick, 1.0, &c.x, &c.v, &r, c.perception()));
        m.drain_events().for_each(drop);
    });
}

/// The monitor on a tick that is not recorded: contacts, connectivity, minimum distance.
#[divan::bench]
fn section_monitor_unrecorded(bencher: Bencher) {
    bench_monitor(bencher, World::at_tick_100(u64::MAX), u64::MAX);
}

/// The monitor on a recorded tick: the above plus rank, lambda2, errors and energy.
#[divan::bench]
fn section_monitor_recorded(bencher: Bencher) {
    bench_monitor(bencher, World::at_tick_100(1), 1);
}

#[divan::bench]
fn section_laplacian_spectrum(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let pairs = w.perception().pairs();
    bencher.bench_local(|| metrics::laplacian_spectrum(black_box(pairs), N, &w.s.params));
}

#[divan::bench]
fn section_energy(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let (pairs, r, c) = (w.perception().pairs(), w.reference(), &w.sim.core);
    bencher.bench_local(|| {
        metrics::energy(&c.x, &c.v, &w.s.offsets, &r, black_box(pairs), &w.s.params)
    });
}

#[divan::bench]
fn section_connectivity(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let pairs = w.perception().pairs();
    bencher.bench_local(|| metrics::is_connected(black_box(pairs), N));
}

/// The monitor when no pair is within R (1000 agents 12 m apart): its smallest distance
/// then comes from a scan of all n (n - 1) / 2 pairs.
#[divan::bench]
fn section_monitor_no_pairs(bencher: Bencher) {
    let s = scenario();
    let x: Vec<Vec3> = (0..N)
        .map(|k| Vec3::new(12.0 * (k % 32) as f64, 12.0 * (k / 32) as f64, 0.0))
        .collect();
    let v = vec![Vec3::zeros(); N];
    let mut p = Perception::default();
    p.update(&x, &v, s.params.r_sense);
    assert!(p.pairs().is_empty());
    let mut m = monitor(u64::MAX);
    let r = s.trajectory.eval(0.0);
    let mut tick = 0;
    bencher.bench_local(|| {
        tick += 1;
        black_box(m.observe(tick, 1.0, &x, &v, &r, &p));
        m.drain_events().for_each(drop);
    });
}

/// The 1000 `trajectory.csv` rows of one recorded tick (formatting only).
#[divan::bench]
fn section_trajectory_rows(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let (r, c) = (w.reference(), &w.sim.core);
    let m = TickMetrics {
        min_distance: 1.0,
        laplacian_rank: 1,
        lambda2: 0.0,
        max_velocity_error: 0.0,
        max_formation_error: 0.0,
        energy: 0.0,
    };
    let rec = TickRecord {
        tick: w.tick,
        t: 1.0,
        x: &c.x,
        v: &c.v,
        u: &c.u,
        reference: &r,
        metrics: &m,
        safety: None,
    };
    let mut buf = String::with_capacity(1 << 20);
    bencher.bench_local(|| {
        buf.clear();
        record::trajectory_rows(&mut buf, &rec);
        buf.len()
    });
}
