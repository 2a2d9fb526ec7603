//! Writes a paper-like run folder (Section 4.1: six agents, triangle, 100 s at
//! dt = 0.01) with a small stand-in simulator, then times `plot_run` and
//! `write_mcap` on it.
//!
//! The stand-in exists only so the figures can be looked at before the
//! project's simulator writes run folders; it follows SPEC section 1 (clamp
//! barrier, zero-order-hold integrator) but is not the reference
//! implementation and is not tested against it.
//!
//! `cargo run --release --example paper_run -- OUT_DIR [SECONDS] [hexagon]`

// Index loops mirror the paper's sums over i and j.
#![allow(clippy::needless_range_loop)]

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

const R_IN: f64 = 3.0;
const R_OUT: f64 = 5.0;
const R: f64 = 10.0;
const K: f64 = 0.02;
const H: f64 = 0.9;
const A: f64 = R_IN + R_OUT;
const C: f64 = 2.0 * R_IN;
const MARGIN: f64 = 0.05;

fn zeta(z: f64) -> f64 {
    if z < H {
        1.0
    } else if z <= 1.0 {
        (1.0 + (std::f64::consts::PI * (z - H) / (1.0 - H)).cos()) / 2.0
    } else {
        0.0
    }
}

fn phi(s: f64) -> f64 {
    let s = s.max(C + MARGIN);
    if s > R {
        0.0
    } else {
        -K * (s - A) * (s - R) / (s - C)
    }
}

fn psi(s: f64) -> f64 {
    let s = s.clamp(C + MARGIN, R);
    -K * ((s * s - A * A) / 2.0
        + (C - A - R) * (s - A)
        + (C - A) * (C - R) * ((s - C) / (A - C)).ln())
}

type V = [f64; 3];
fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn norm(a: V) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn reference(t: f64) -> (V, V, V) {
    (
        [t, -64.0 * (t / 8.0).sin() / 3.0, 0.0],
        [1.0, -(8.0 / 3.0) * (t / 8.0).cos(), 0.0],
        [0.0, (t / 8.0).sin() / 3.0, 0.0],
    )
}

/// Eigenvalues of a symmetric matrix (cyclic Jacobi).
fn eigenvalues(mut m: Vec<Vec<f64>>) -> Vec<f64> {
    let n = m.len();
    for _ in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i][j] * m[i][j])
            .sum();
        if off < 1e-22 {
            break;
        }
        for p in 0..n {
            for q in (p + 1)..n {
                if m[p][q].abs() < 1e-300 {
                    continue;
                }
                let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[k][p], m[k][q]);
                    m[k][p] = c * mkp - s * mkq;
                    m[k][q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p][k], m[q][k]);
                    m[p][k] = c * mpk - s * mqk;
                    m[q][k] = s * mpk + c * mqk;
                }
            }
        }
    }
    let mut ev: Vec<f64> = (0..n).map(|i| m[i][i]).collect();
    ev.sort_by(f64::total_cmp);
    ev
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "/tmp/paper_run".into()));
    let seconds: f64 = args.next().map_or(Ok(100.0), |s| s.parse())?;
    let hexagon = args.next().is_some_and(|s| s == "hexagon");
    let dt = 0.01;
    let ticks = (seconds / dt).round() as usize;
    std::fs::create_dir_all(&dir)?;

    let s3 = 3f64.sqrt();
    let offsets: Vec<V> = if hexagon {
        (0..6)
            .map(|i| {
                let a = std::f64::consts::PI * i as f64 / 3.0;
                [A * a.cos(), A * a.sin(), 0.0]
            })
            .collect()
    } else {
        vec![
            [0.0, 0.0, 0.0],
            [A, 0.0, 0.0],
            [2.0 * A, 0.0, 0.0],
            [A / 2.0, A * s3 / 2.0, 0.0],
            [1.5 * A, A * s3 / 2.0, 0.0],
            [A, A * s3, 0.0],
        ]
    };
    let mut x: Vec<V> = vec![
        [5.0, -15.0, 0.0],
        [8.0, -8.0, 0.0],
        [13.0, 10.0, 0.0],
        [3.0, 8.0, 0.0],
        [10.0, 20.0, 0.0],
        [7.0, 26.0, 0.0],
    ];
    let mut seed: u64 = 0x5eed;
    let mut rand = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    };
    let mut v: Vec<V> = (0..6).map(|_| [rand(), rand(), 0.0]).collect();
    let n = x.len();

    let offsets_toml: Vec<String> = offsets
        .iter()
        .map(|o| format!("[{:?}, {:?}]", o[0], o[1]))
        .collect();
    std::fs::write(
        dir.join("scenario.toml"),
        format!(
            "dimensions = 2\n\n[agent]\nbody_radius = {R_IN:?}\navoidance_radius = {R_OUT:?}\nsensing_radius = {R:?}\n\n[formation]\noffsets = [{}]\n\n[run]\ndt = {dt:?}\n",
            offsets_toml.join(", ")
        ),
    )?;
    let (mut traj, mut refs, mut mets, mut events) = (
        String::from("tick,t,agent,x,y,z,vx,vy,vz,ux,uy,uz\n"),
        String::from("tick,t,x,y,z,vx,vy,vz,fx,fy,fz\n"),
        String::from("tick,t,min_distance,laplacian_rank,lambda2,max_velocity_error,max_formation_error,energy\n"),
        String::new(),
    );
    let mut contact = vec![vec![false; n]; n];
    let mut connected = true;
    for k in 0..=ticks {
        let t = k as f64 * dt;
        let (xr, vr, fr) = reference(t);
        let e: Vec<V> = (0..n).map(|i| sub(x[i], offsets[i])).collect();
        let mut adj = vec![vec![0.0; n]; n];
        let mut d_min = f64::INFINITY;
        for i in 0..n {
            for j in 0..n {
                if i != j {
                    let d = norm(sub(x[i], x[j]));
                    adj[i][j] = zeta(d / R);
                    d_min = d_min.min(d);
                    if i < j {
                        let now = d <= C;
                        if now && !contact[i][j] {
                            writeln!(events, "{{\"kind\":\"contact\",\"tick\":{k},\"t\":{t},\"i\":{i},\"j\":{j},\"distance\":{d}}}")?;
                        }
                        contact[i][j] = now;
                    }
                }
            }
        }
        let mut u = vec![[0.0; 3]; n];
        let mut energy = 0.0;
        for i in 0..n {
            for j in 0..n {
                if i == j || adj[i][j] == 0.0 {
                    continue;
                }
                let rel = sub(x[i], x[j]);
                let d = norm(rel);
                for a in 0..3 {
                    u[i][a] += -adj[i][j] * phi(d) * rel[a] / d; // eq. (14)
                    u[i][a] += -adj[i][j] * (e[i][a] - e[j][a]) - adj[i][j] * (v[i][a] - v[j][a]);
                    // eq. (17)
                }
                energy += 0.5
                    * (adj[i][j] * psi(norm(rel))
                        + 0.5 * adj[i][j] * norm(sub(e[i], e[j])).powi(2));
            }
            for a in 0..3 {
                u[i][a] += -(e[i][a] - xr[a]) - (v[i][a] - vr[a]) + fr[a]; // eq. (18)
            }
            energy += 0.5 * (norm(sub(v[i], vr)).powi(2) + norm(sub(e[i], xr)).powi(2));
        }
        let lap: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            adj[i].iter().sum()
                        } else {
                            -adj[i][j]
                        }
                    })
                    .collect()
            })
            .collect();
        let ev = eigenvalues(lap);
        let rank = ev.iter().filter(|&&l| l > 1e-9).count();
        if (rank == n - 1) != connected {
            connected = rank == n - 1;
            let kind = if connected {
                "connectivity_regained"
            } else {
                "connectivity_lost"
            };
            writeln!(events, "{{\"kind\":\"{kind}\",\"tick\":{k},\"t\":{t}}}")?;
        }
        let ve = (0..n).map(|i| norm(sub(v[i], vr))).fold(0.0, f64::max);
        let fe = (0..n).map(|i| norm(sub(e[i], xr))).fold(0.0, f64::max);
        for i in 0..n {
            writeln!(
                traj,
                "{k},{t},{i},{},{},{},{},{},{},{},{},{}",
                x[i][0], x[i][1], x[i][2], v[i][0], v[i][1], v[i][2], u[i][0], u[i][1], u[i][2]
            )?;
        }
        writeln!(
            refs,
            "{k},{t},{},{},{},{},{},{},{},{},{}",
            xr[0], xr[1], xr[2], vr[0], vr[1], vr[2], fr[0], fr[1], fr[2]
        )?;
        writeln!(mets, "{k},{t},{d_min},{rank},{},{ve},{fe},{energy}", ev[1])?;
        for i in 0..n {
            for a in 0..3 {
                x[i][a] += v[i][a] * dt + u[i][a] * dt * dt / 2.0;
                v[i][a] += u[i][a] * dt;
            }
        }
    }
    std::fs::write(dir.join("trajectory.csv"), traj)?;
    std::fs::write(dir.join("reference.csv"), refs)?;
    std::fs::write(dir.join("metrics.csv"), mets)?;
    std::fs::write(dir.join("events.jsonl"), events)?;

    let start = Instant::now();
    let run = viz::read_run(&dir)?;
    let read = start.elapsed();
    let start = Instant::now();
    let figures = viz::plot_run(&dir)?;
    let plot = start.elapsed();
    let start = Instant::now();
    let mcap = viz::write_mcap(&dir)?;
    let log = start.elapsed();
    println!(
        "{} agents x {} ticks: read_run {:.3} s, plot_run {:.3} s (incl. reading), write_mcap {:.3} s ({} kB), contacts {}",
        run.agents(),
        run.trajectory.len(),
        read.as_secs_f64(),
        plot.as_secs_f64(),
        log.as_secs_f64(),
        std::fs::metadata(&mcap)?.len() / 1024,
        run.contacts()
    );
    for f in figures {
        println!("{}", f.display());
    }
    Ok(())
}
