//! The time-series figures of a run (`distances.png`, Figs. 7/12, is in
//! [`super::distances`]): `velocities.png` (Fig. 8), `controls.png` (Fig. 9), `connectivity.png`
//! (Fig. 10) and `energy.png` (eq. 19).
//!
//! Every line is min-max decimated to at most [`MAX_POINTS`] points, so a
//! momentary near-contact or spike stays visible however long the run.

use std::path::Path;

use plotters::prelude::*;

use super::{
    agent_color, agent_entries, chart, dash, extent, line, mesh, padded, render, side_legend,
    split_legend, time_range, titled, Entry, AXES, LINK_GREY, NAVIGATOR,
};
use crate::decimate::{minmax_indices, series, MAX_POINTS};
use crate::run::RunData;

pub(super) const TIME: &str = "time t (s)";
/// Above this many agents the distance figure shows a band, not every pair.
pub(super) const MAX_PAIR_AGENTS: usize = 12;
/// Pair distances the band of a large swarm may evaluate (ticks are sampled beyond).
pub(super) const MAX_PAIR_EVALUATIONS: f64 = 1e8;
/// Upper bound on vertical event markers per kind.
pub(super) const MAX_EVENT_MARKERS: usize = 60;

/// The times of the first [`MAX_EVENT_MARKERS`] events of `kind` (for marker lines).
pub(super) fn event_times(run: &RunData, kind: &str) -> Vec<f64> {
    run.events
        .iter()
        .filter(|e| e.kind == kind)
        .take(MAX_EVENT_MARKERS)
        .map(|e| e.t)
        .collect()
}

/// tab20, for pair distances.
pub(super) const PAIR_COLORS: [RGBColor; 20] = [
    RGBColor(31, 119, 180),
    RGBColor(174, 199, 232),
    RGBColor(255, 127, 14),
    RGBColor(255, 187, 120),
    RGBColor(44, 160, 44),
    RGBColor(152, 223, 138),
    RGBColor(148, 103, 189),
    RGBColor(197, 176, 213),
    RGBColor(140, 86, 75),
    RGBColor(196, 156, 148),
    RGBColor(227, 119, 194),
    RGBColor(247, 182, 210),
    RGBColor(127, 127, 127),
    RGBColor(199, 199, 199),
    RGBColor(188, 189, 34),
    RGBColor(219, 219, 141),
    RGBColor(23, 190, 207),
    RGBColor(158, 218, 229),
    RGBColor(57, 59, 121),
    RGBColor(99, 121, 57),
];

pub(super) fn norm(p: [f64; 3]) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

pub(super) fn sub(p: [f64; 3], q: [f64; 3]) -> [f64; 3] {
    [p[0] - q[0], p[1] - q[1], p[2] - q[2]]
}

/// For each recorded trajectory tick, the index of the reference row of the
/// same tick, if there is one.
pub(super) fn reference_rows(run: &RunData) -> Vec<Option<usize>> {
    let refs = &run.reference.ticks;
    let mut j = 0;
    run.trajectory
        .ticks
        .iter()
        .map(|&tick| {
            while j < refs.len() && refs[j] < tick {
                j += 1;
            }
            (j < refs.len() && refs[j] == tick).then_some(j)
        })
        .collect()
}

/// A horizontal line across `t`.
pub(super) fn hline(t: &std::ops::Range<f64>, y: f64) -> Vec<(f64, f64)> {
    vec![(t.start, y), (t.end, y)]
}

// ---------------------------------------------------------------- distances

pub(super) fn velocities(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let traj = &run.trajectory;
    let (n, len, dims) = (traj.agents, traj.len(), run.scenario.dimensions);
    let t = &traj.t;
    let tr = time_range(t);
    let rows = reference_rows(run);
    let reference = &run.reference;

    render(path, |root| {
        let body = titled(
            root,
            "Velocities of the agents and the navigator, and velocity errors",
        )?;
        let (main, strip) = split_legend(&body);
        let panels = main.split_evenly((dims + 1, 1));
        for axis in 0..dims {
            let values: Vec<Vec<f64>> = (0..n)
                .map(|i| (0..len).map(|k| traj.vel(k, i)[axis]).collect())
                .collect();
            let ext = extent(
                values
                    .iter()
                    .flatten()
                    .copied()
                    .chain(reference.v.iter().map(|v| v[axis])),
            );
            let name = AXES[axis];
            let mut chart = chart(
                &panels[axis],
                &format!("({}) velocity v_{name}", (b'a' + axis as u8) as char),
                tr.clone(),
                padded(ext, 0.05),
                "",
                &format!("v_{name} (m/s)"),
            )?;
            for (i, v) in values.iter().enumerate() {
                line(&mut chart, series(t, v), agent_color(i), 2, None)?;
            }
            if !reference.ticks.is_empty() {
                let vr: Vec<f64> = reference.v.iter().map(|v| v[axis]).collect();
                line(
                    &mut chart,
                    series(&reference.t, &vr),
                    dash(NAVIGATOR),
                    3,
                    None,
                )?;
            }
        }
        // |v_i - v_r| where the reference of the same tick is known.
        let errors: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..len)
                    .map(|k| match rows[k] {
                        Some(r) => norm(sub(traj.vel(k, i), reference.v[r])),
                        None => f64::NAN,
                    })
                    .collect()
            })
            .collect();
        let ext = extent(errors.iter().flatten().copied()).map(|(_, hi)| (0.0, hi));
        let mut chart = chart(
            &panels[dims],
            &format!(
                "({}) velocity error |v_i − v_r|",
                (b'a' + dims as u8) as char
            ),
            tr.clone(),
            padded(ext, 0.05),
            TIME,
            "|v_i − v_r| (m/s)",
        )?;
        for (i, e) in errors.iter().enumerate() {
            line(&mut chart, series(t, e), agent_color(i), 2, None)?;
        }
        let mut entries = agent_entries(n);
        if !reference.ticks.is_empty() {
            entries.push(Entry::dashed("navigator v_r", NAVIGATOR));
        }
        side_legend(&strip, &entries)
    })
}

// ----------------------------------------------------------------- controls

pub(super) fn controls(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let traj = &run.trajectory;
    let (n, len, dims) = (traj.agents, traj.len(), run.scenario.dimensions);
    let t = &traj.t;
    let tr = time_range(t);
    render(path, |root| {
        let body = titled(root, "Control inputs u_i per axis")?;
        let (main, strip) = split_legend(&body);
        let panels = main.split_evenly((dims, 1));
        for axis in 0..dims {
            let values: Vec<Vec<f64>> = (0..n)
                .map(|i| (0..len).map(|k| traj.control(k, i)[axis]).collect())
                .collect();
            let name = AXES[axis];
            let ext = extent(values.iter().flatten().copied());
            let mut chart = chart(
                &panels[axis],
                &format!("({}) u_{name}", (b'a' + axis as u8) as char),
                tr.clone(),
                padded(ext, 0.05),
                if axis + 1 == dims { TIME } else { "" },
                &format!("u_{name} (m/s²)"),
            )?;
            for (i, v) in values.iter().enumerate() {
                line(&mut chart, series(t, v), agent_color(i), 2, None)?;
            }
        }
        side_legend(&strip, &agent_entries(n))
    })
}

// ------------------------------------------------------------- connectivity

/// A step line through `(t_k, y_k)`: the value holds until the next sample.
pub(super) fn steps(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (k, (&tk, &yk)) in t.iter().zip(y).enumerate() {
        if k == 0 {
            out.push((tk, yk));
        } else if y[k - 1] != yk {
            out.push((tk, y[k - 1]));
            out.push((tk, yk));
        } else if k + 1 == t.len() {
            out.push((tk, yk));
        }
    }
    if out.len() > 2 * MAX_POINTS {
        // A chattering rank: fall back to min-max decimation of the samples.
        let idx = minmax_indices(y, MAX_POINTS);
        return idx.into_iter().map(|k| (t[k], y[k])).collect();
    }
    out
}

pub(super) fn connectivity(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let m = &run.metrics;
    let n = run.agents();
    let tr = time_range(&m.t);
    let rank: Vec<f64> = m.laplacian_rank.iter().map(|&r| f64::from(r)).collect();
    let (lost, regained) = (
        event_times(run, "connectivity_lost"),
        event_times(run, "connectivity_regained"),
    );
    let green = RGBColor(44, 160, 44);

    render(path, |root| {
        let body = titled(
            root,
            "Connectivity — rank of the Laplacian and λ₂ (connected iff rank = n − 1)",
        )?;
        let (main, strip) = split_legend(&body);
        let panels = main.split_evenly((2, 1));
        let top = rank.iter().copied().fold(n as f64, f64::max) + 0.6;
        let mut c = chart(
            &panels[0],
            "(a) Laplacian rank",
            tr.clone(),
            -0.3..top,
            TIME,
            "rank L",
        )?;
        for (times, color) in [
            (&lost, RGBColor(235, 150, 150)),
            (&regained, RGBColor(150, 210, 150)),
        ] {
            for &te in times.iter() {
                line(&mut c, vec![(te, -0.3), (te, top)], color, 2, None)?;
            }
        }
        line(&mut c, steps(&m.t, &rank), RGBColor(31, 119, 180), 3, None)?;
        line(
            &mut c,
            hline(&tr, n.saturating_sub(1) as f64),
            dash(green),
            2,
            None,
        )?;

        let ext = extent(m.lambda2.iter().copied().chain([0.0]));
        let mut c = chart(
            &panels[1],
            "(b) algebraic connectivity λ₂",
            tr.clone(),
            padded(ext, 0.06),
            TIME,
            "λ₂",
        )?;
        line(&mut c, hline(&tr, 0.0), dash(LINK_GREY), 2, None)?;
        line(
            &mut c,
            series(&m.t, &m.lambda2),
            RGBColor(148, 103, 189),
            3,
            None,
        )?;

        let mut entries = vec![
            Entry::solid("rank L", RGBColor(31, 119, 180)),
            Entry::dashed(format!("n − 1 = {}", n.saturating_sub(1)), green),
            Entry::solid("λ₂", RGBColor(148, 103, 189)),
        ];
        if !lost.is_empty() {
            entries.push(Entry::solid("connectivity lost", RGBColor(235, 150, 150)));
        }
        if !regained.is_empty() {
            entries.push(Entry::solid(
                "connectivity regained",
                RGBColor(150, 210, 150),
            ));
        }
        side_legend(&strip, &entries)
    })
}

// ------------------------------------------------------------------- energy

pub(super) fn energy(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let m = &run.metrics;
    let tr = time_range(&m.t);
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    let ext = extent(m.energy.iter().copied());
    let positive = extent(m.energy.iter().copied().filter(|&e| e > 0.0));
    // Log scale when E spans decades and never reaches zero or below.
    let log = match (ext, positive) {
        (Some((lo, hi)), Some(_)) => lo > 0.0 && hi / lo > 100.0,
        _ => false,
    };
    render(path, |root| {
        let body = titled(root, "Energy E(t) of eq. (19) and formation error")?;
        let (main, strip) = split_legend(&body);
        let panels = main.split_evenly((2, 1));
        if let (true, Some((lo, hi))) = (log, ext) {
            let mut c = super::builder(&panels[0], "(a) energy E (log scale)")
                .build_cartesian_2d(tr.clone(), (lo / 1.5..hi * 1.5).log_scale())?;
            mesh(&mut c, TIME, "E")?;
            line(&mut c, series(&m.t, &m.energy), blue, 3, None)?;
        } else {
            let mut c = chart(
                &panels[0],
                "(a) energy E",
                tr.clone(),
                padded(ext, 0.05),
                TIME,
                "E",
            )?;
            line(&mut c, series(&m.t, &m.energy), blue, 3, None)?;
        }
        let ext = extent(m.max_formation_error.iter().copied().chain([0.0]));
        let mut c = chart(
            &panels[1],
            "(b) formation error max_i |x_i − p_i* − x_r|",
            tr.clone(),
            padded(ext, 0.05),
            TIME,
            "error (m)",
        )?;
        line(
            &mut c,
            series(&m.t, &m.max_formation_error),
            orange,
            3,
            None,
        )?;
        side_legend(
            &strip,
            &[
                Entry::solid("energy E", blue),
                Entry::solid("max formation error", orange),
            ],
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plot::distances::transient;

    #[test]
    fn close_up_covers_twice_the_settling_time() {
        let t: Vec<f64> = (0..=100).map(f64::from).collect();
        // Settles at t = 10 (within 2 % of 8 from then on).
        let d: Vec<f64> = t
            .iter()
            .map(|&x| if x < 10.0 { 5.0 } else { 8.0 })
            .collect();
        assert_eq!(transient(&t, &d), Some(18));
        // Never settles before the end: the whole run.
        let d: Vec<f64> = t
            .iter()
            .map(|&x| if x < 90.0 { 5.0 } else { 8.0 })
            .collect();
        assert_eq!(transient(&t, &d), None);
        // Constant: nothing to zoom onto.
        assert_eq!(transient(&t, &[8.0; 101]), None);
    }

    #[test]
    fn steps_hold_the_value_until_it_changes() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, 1.0, 2.0, 2.0];
        assert_eq!(
            steps(&t, &y),
            vec![(0.0, 1.0), (2.0, 1.0), (2.0, 2.0), (3.0, 2.0)]
        );
    }
}
