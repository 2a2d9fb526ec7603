//! Synthetic run folders for the tests and the `synthetic_run` example.
//!
//! Writes the run folder format by hand (not through any simulator): agents
//! converge exponentially onto `x_r + p_i*` along the paper's sinusoid, so
//! positions, velocities and controls are exact derivatives of each other.
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::Path;

/// What to generate.
pub struct Synth {
    pub agents: usize,
    pub ticks: usize,
    pub dt: f64,
    pub dimensions: usize,
}

fn reference(t: f64, dims: usize) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let z = if dims == 3 { 4.0 } else { 0.0 };
    (
        [t, -64.0 * (t / 8.0).sin() / 3.0, z * (t / 10.0).sin()],
        [
            1.0,
            -(8.0 / 3.0) * (t / 8.0).cos(),
            z * (t / 10.0).cos() / 10.0,
        ],
        [0.0, (t / 8.0).sin() / 3.0, -z * (t / 10.0).sin() / 100.0],
    )
}

pub fn offsets(n: usize, dims: usize) -> Vec<[f64; 3]> {
    let a = 8.0;
    (0..n)
        .map(|i| {
            let phi = std::f64::consts::TAU * i as f64 / n as f64;
            let z = if dims == 3 {
                a * 0.5 * ((i % 2) as f64 - 0.5)
            } else {
                0.0
            };
            [a * phi.cos(), a * phi.sin(), z]
        })
        .collect()
}

/// Writes `scenario.toml`, `trajectory.csv`, `reference.csv`, `metrics.csv`,
/// `events.jsonl` and `summary.json` into `dir`.
pub fn write_run(dir: &Path, s: &Synth) {
    std::fs::create_dir_all(dir).unwrap();
    let p = offsets(s.agents, s.dimensions);
    let offsets_toml: Vec<String> = p
        .iter()
        .map(|o| match s.dimensions {
            3 => format!("[{:?}, {:?}, {:?}]", o[0], o[1], o[2]),
            _ => format!("[{:?}, {:?}]", o[0], o[1]),
        })
        .collect();
    let scenario = format!(
        "dimensions = {dims}\nseed = 7\n\n[agent]\nbody_radius = 3.0\navoidance_radius = 5.0\nsensing_radius = 10.0\nk = 0.02\n\n\
         [formation]\nshape = \"ring\"\noffsets = [{}]\n\n[run]\ndt = {dt:?}\nduration = {dur:?}\n",
        offsets_toml.join(", "),
        dims = s.dimensions,
        dt = s.dt,
        dur = s.dt * (s.ticks - 1) as f64,
    );
    std::fs::write(dir.join("scenario.toml"), scenario).unwrap();

    let lambda = 0.15;
    // Initial errors: spread out, two agents start close together.
    let e0: Vec<[f64; 3]> = (0..s.agents)
        .map(|i| {
            let f = i as f64;
            let z = if s.dimensions == 3 {
                3.0 * (f * 0.7).cos()
            } else {
                0.0
            };
            [6.0 * (f * 1.3).sin(), 14.0 * (f * 0.9).cos() - 4.0, z]
        })
        .collect();

    let mut traj = String::from("tick,t,agent,x,y,z,vx,vy,vz,ux,uy,uz\n");
    let mut refs = String::from("tick,t,x,y,z,vx,vy,vz,fx,fy,fz\n");
    let mut metrics =
        String::from("tick,t,min_distance,laplacian_rank,lambda2,max_velocity_error,max_formation_error,energy\n");
    for k in 0..s.ticks {
        let t = k as f64 * s.dt;
        let (xr, vr, fr) = reference(t, s.dimensions);
        let decay = (-lambda * t).exp();
        let mut xs = Vec::with_capacity(s.agents);
        let (mut max_e, mut energy) = (0.0_f64, 0.0);
        for i in 0..s.agents {
            let e = [e0[i][0] * decay, e0[i][1] * decay, e0[i][2] * decay];
            let x: Vec<f64> = (0..3).map(|a| xr[a] + p[i][a] + e[a]).collect();
            let v: Vec<f64> = (0..3).map(|a| vr[a] - lambda * e[a]).collect();
            let u: Vec<f64> = (0..3).map(|a| fr[a] + lambda * lambda * e[a]).collect();
            writeln!(
                traj,
                "{k},{t},{i},{},{},{},{},{},{},{},{},{}",
                x[0], x[1], x[2], v[0], v[1], v[2], u[0], u[1], u[2]
            )
            .unwrap();
            let en = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
            max_e = max_e.max(en);
            energy += en * en * (1.0 + lambda * lambda);
            xs.push(x);
        }
        writeln!(
            refs,
            "{k},{t},{},{},{},{},{},{},{},{},{}",
            xr[0], xr[1], xr[2], vr[0], vr[1], vr[2], fr[0], fr[1], fr[2]
        )
        .unwrap();
        let mut d_min = f64::INFINITY;
        for i in 0..s.agents {
            for j in (i + 1)..s.agents {
                let d = ((xs[i][0] - xs[j][0]).powi(2)
                    + (xs[i][1] - xs[j][1]).powi(2)
                    + (xs[i][2] - xs[j][2]).powi(2))
                .sqrt();
                d_min = d_min.min(d);
            }
        }
        let rank = if (s.ticks / 5..s.ticks / 4).contains(&k) {
            s.agents - 2
        } else {
            s.agents - 1
        };
        let lambda2 = if rank == s.agents - 1 {
            0.5 + 0.3 * (t / 5.0).sin().abs()
        } else {
            0.0
        };
        writeln!(
            metrics,
            "{k},{t},{d_min},{rank},{lambda2},{},{max_e},{}",
            lambda * max_e,
            energy / 2.0 + 0.1
        )
        .unwrap();
    }
    std::fs::write(dir.join("trajectory.csv"), traj).unwrap();
    std::fs::write(dir.join("reference.csv"), refs).unwrap();
    std::fs::write(dir.join("metrics.csv"), metrics).unwrap();

    let tick = |k: usize| (k, k as f64 * s.dt);
    let (k1, t1) = tick(s.ticks / 10);
    let (k2, t2) = tick(s.ticks / 5);
    let (k3, t3) = tick(s.ticks / 4);
    let events = format!(
        "{{\"kind\":\"contact\",\"tick\":{k1},\"t\":{t1},\"i\":0,\"j\":1,\"distance\":5.9}}\n\
         {{\"kind\":\"connectivity_lost\",\"tick\":{k2},\"t\":{t2}}}\n\
         {{\"kind\":\"connectivity_regained\",\"tick\":{k3},\"t\":{t3}}}\n"
    );
    std::fs::write(dir.join("events.jsonl"), events).unwrap();
    std::fs::write(
        dir.join("summary.json"),
        format!(
            "{{\"agents\":{},\"dimensions\":{},\"dt\":{},\"ticks\":{}}}\n",
            s.agents, s.dimensions, s.dt, s.ticks
        ),
    )
    .unwrap();
}
