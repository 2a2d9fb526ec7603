//! Micro-benchmarks (divan) of one in-process simulator tick at n = 1000, the case of
//! `swarm sim lattice-50 --set initial.count=1000 --set initial.box_size=400`: the whole
//! tick with metrics on every tick, every 10th tick and never, and each of its sections
//! on the state of tick 100 (the middle of a two-second run, hundreds of small groups),
//! the monitor of a swarm with no pair within R, and the tick of the formed lattice
//! (tick 1500, one component).
//! Formatting the run folder's rows is timed, writing them to files is not.
//! Run: `cargo bench -p world --bench sections`.

use contract::run_folder::{self as record, TickRecord};
use divan::{black_box, Bencher};
use shared::control::{control, step, RefState};
use shared::metrics::{self, TickMetrics};
use shared::neighbours::Perception;
use shared::scenario::{builtin, Scenario};
use shared::Vec3;
use world::monitor::Monitor;

fn main() {
    divan::main();
}

const N: usize = 1000;

fn scenario() -> Scenario {
    let sets = [
        format!("initial.count={N}"),
        "initial.box_size=400".to_string(),
        "run.duration=2".to_string(),
    ];
    Scenario::parse(builtin("lattice-50").expect("built-in"), &sets).expect("valid scenario")
}

/// The simulator's state: what `shared::sim::simulate` keeps between ticks.
struct World {
    s: Scenario,
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    u: Vec<Vec3>,
    perception: Perception,
    monitor: Monitor,
    tick: u64,
    buf: String,
}

impl World {
    fn new(record_every: u64) -> Self {
        let s = scenario();
        Self {
            x: s.positions.clone(),
            v: s.velocities.clone(),
            u: vec![Vec3::zeros(); N],
            perception: Perception::default(),
            monitor: Monitor::new(s.params, s.offsets.clone(), record_every, u64::MAX),
            tick: 0,
            buf: String::with_capacity(1 << 20),
            s,
        }
    }

    /// One tick as the simulator runs it, the records formatted (not written).
    fn tick(&mut self) {
        let s = &self.s;
        let t = s.time(self.tick);
        let r = s.trajectory.eval(t);
        self.perception.update(&self.x, &self.v, s.params.r_sense);
        for i in 0..N {
            self.u[i] = control(
                i,
                self.x[i],
                self.v[i],
                &self.perception.lists[i],
                &s.offsets,
                &r,
                &s.params,
            );
        }
        let m = self
            .monitor
            .observe(self.tick, t, &self.x, &self.v, &r, &self.perception);
        if let Some(m) = m {
            let rec = record_of(self.tick, t, (&self.x, &self.v, &self.u), &r, &m);
            self.buf.clear();
            record::trajectory_rows(&mut self.buf, &rec);
            record::reference_row(&mut self.buf, &rec);
            record::metrics_row(&mut self.buf, &rec);
        }
        for e in self.monitor.drain_events() {
            self.buf.push_str(&e.to_json());
        }
        for i in 0..N {
            step(&mut self.x[i], &mut self.v[i], self.u[i], s.dt);
        }
        self.tick += 1;
    }

    /// The state of tick 100, its perception filled in.
    fn at_tick_100(record_every: u64) -> Self {
        Self::at_tick(100, record_every)
    }

    /// The state of `tick` (run there without metrics), its perception filled in.
    fn at_tick(tick: u64, record_every: u64) -> Self {
        let mut w = Self::new(u64::MAX);
        while w.tick < tick {
            w.tick();
        }
        w.perception.update(&w.x, &w.v, w.s.params.r_sense);
        let s = &w.s;
        w.monitor = Monitor::new(s.params, s.offsets.clone(), record_every, u64::MAX);
        w
    }

    fn pairs(&self) -> Vec<(usize, usize, f64)> {
        let mut pairs = Vec::new();
        for (i, list) in self.perception.lists.iter().enumerate() {
            for nb in list.iter().filter(|nb| nb.id as usize > i) {
                pairs.push((i, nb.id as usize, nb.rel_x.norm()));
            }
        }
        pairs
    }
}

type State<'a> = (&'a [Vec3], &'a [Vec3], &'a [Vec3]);

fn record_of<'a>(
    tick: u64,
    t: f64,
    (x, v, u): State<'a>,
    reference: &'a RefState,
    metrics: &'a TickMetrics,
) -> TickRecord<'a> {
    TickRecord {
        tick,
        t,
        x,
        v,
        u,
        reference,
        metrics,
        safety: None,
    }
}

/// The whole tick: metrics (and records) every `k`-th tick, 0 = never.
#[divan::bench(args = [1, 10, 0])]
fn sim_tick(bencher: Bencher, k: u64) {
    let mut w = World::at_tick_100(if k == 0 { u64::MAX } else { k });
    bencher.bench_local(|| w.tick());
}

/// The whole tick, metrics every 10th tick, once the swarm is one connected lattice
/// (tick 1500, t = 15 s): `lambda2` by Lanczos on every recorded tick.
#[divan::bench(sample_count = 300)]
fn sim_tick_formed(bencher: Bencher) {
    let mut w = World::at_tick(1500, 10);
    bencher.bench_local(|| w.tick());
}

#[divan::bench]
fn section_laplacian_spectrum_formed(bencher: Bencher) {
    let w = World::at_tick(1500, 10);
    let pairs = w.pairs();
    let (rank, lambda2) = metrics::laplacian_spectrum(&pairs, N, &w.s.params);
    assert!(rank == N - 1 && lambda2 > 0.0, "{rank} {lambda2}");
    bencher.bench_local(|| metrics::laplacian_spectrum(black_box(&pairs), N, &w.s.params));
}

#[divan::bench]
fn section_sensing_filter(bencher: Bencher) {
    let mut w = World::at_tick_100(10);
    let r = w.s.params.r_sense;
    bencher.bench_local(|| w.perception.update(black_box(&w.x), black_box(&w.v), r));
}

#[divan::bench]
fn section_control_all(bencher: Bencher) {
    let mut w = World::at_tick_100(10);
    let r = w.s.trajectory.eval(w.s.time(w.tick));
    bencher.bench_local(|| {
        for i in 0..N {
            w.u[i] = control(
                i,
                w.x[i],
                w.v[i],
                &w.perception.lists[i],
                &w.s.offsets,
                &r,
                &w.s.params,
            );
        }
    });
}

/// The monitor on a tick that is not recorded: contacts, connectivity, minimum distance.
#[divan::bench]
fn section_monitor_unrecorded(bencher: Bencher) {
    let mut w = World::at_tick_100(u64::MAX);
    let r = w.s.trajectory.eval(w.s.time(w.tick));
    bencher.bench_local(|| {
        w.tick += 1;
        black_box(
            w.monitor
                .observe(w.tick, 1.0, &w.x, &w.v, &r, &w.perception),
        );
        w.monitor.drain_events().for_each(drop);
    });
}

/// The monitor on a recorded tick: the above plus rank, lambda2, errors and energy.
#[divan::bench]
fn section_monitor_recorded(bencher: Bencher) {
    let mut w = World::at_tick_100(1);
    let r = w.s.trajectory.eval(w.s.time(w.tick));
    // The first recorded tick also stores every pairwise distance; keep that out.
    w.monitor
        .observe(w.tick, 1.0, &w.x, &w.v, &r, &w.perception);
    bencher.bench_local(|| {
        w.tick += 1;
        black_box(
            w.monitor
                .observe(w.tick, 1.0, &w.x, &w.v, &r, &w.perception),
        );
        w.monitor.drain_events().for_each(drop);
    });
}

#[divan::bench]
fn section_laplacian_spectrum(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let pairs = w.pairs();
    bencher.bench_local(|| metrics::laplacian_spectrum(black_box(&pairs), N, &w.s.params));
}

#[divan::bench]
fn section_energy(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let (pairs, r) = (w.pairs(), w.s.trajectory.eval(w.s.time(w.tick)));
    bencher.bench_local(|| {
        metrics::energy(&w.x, &w.v, &w.s.offsets, &r, black_box(&pairs), &w.s.params)
    });
}

#[divan::bench]
fn section_connectivity(bencher: Bencher) {
    let w = World::at_tick_100(10);
    let pairs = w.pairs();
    bencher.bench_local(|| metrics::is_connected(black_box(&pairs), N));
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
    assert_eq!(p.max_degree(), 0);
    let mut m = Monitor::new(s.params, s.offsets.clone(), u64::MAX, u64::MAX);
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
    let mut w = World::at_tick_100(10);
    let r = w.s.trajectory.eval(w.s.time(w.tick));
    let m = TickMetrics {
        min_distance: 1.0,
        laplacian_rank: 1,
        lambda2: 0.0,
        max_velocity_error: 0.0,
        max_formation_error: 0.0,
        energy: 0.0,
    };
    let mut buf = std::mem::take(&mut w.buf);
    bencher.bench_local(|| {
        buf.clear();
        record::trajectory_rows(
            &mut buf,
            &record_of(w.tick, 1.0, (&w.x, &w.v, &w.u), &r, &m),
        );
        buf.len()
    });
}
