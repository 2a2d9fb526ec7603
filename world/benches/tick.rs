//! Micro-benchmark (divan): one in-process world tick (the sensing filter, every
//! control, the monitor and the integration) for n from 6 to 384.
//! Run: `cargo bench -p world --bench tick`.

use divan::{black_box, Bencher};
use shared::control::{control, step};
use shared::neighbours::Perception;
use shared::scenario::{builtin, Scenario};
use shared::Vec3;
use world::monitor::Monitor;

fn main() {
    divan::main();
}

fn scenario(n: usize) -> Scenario {
    let box_size = (13.0 * (n as f64).sqrt()).max(30.0);
    let sets = vec![
        format!("initial.count={n}"),
        format!("initial.box_size={box_size:?}"),
        "run.duration=1.0".to_string(),
    ];
    Scenario::parse(builtin("lattice-50").expect("built-in"), &sets).expect("valid scenario")
}

#[divan::bench(args = [6, 24, 96, 384])]
fn world_tick_in_process(bencher: Bencher, n: usize) {
    let s = scenario(n);
    let mut x = s.positions.clone();
    let mut v = s.velocities.clone();
    let mut u = vec![Vec3::zeros(); n];
    let mut p = Perception::default();
    let mut m = Monitor::new(s.params, s.offsets.clone(), u64::MAX, 1_000_000);
    let mut tick = 0u64;
    bencher.bench_local(|| {
        let t = s.time(tick);
        let r = s.trajectory.eval(t);
        p.update(&x, &v, s.params.r_sense);
        for i in 0..n {
            u[i] = control(i, x[i], v[i], &p.lists[i], &s.offsets, &r, &s.params);
        }
        black_box(m.observe(tick, t, &x, &v, &r, &p));
        m.drain_events().for_each(drop);
        for i in 0..n {
            step(&mut x[i], &mut v[i], u[i], s.dt);
        }
        tick += 1;
    });
}
