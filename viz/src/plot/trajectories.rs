//! `trajectories.png`: the paths of the agents and the navigator with the
//! formation drawn at five instants (the paper's Figs. 6 and 11).
//!
//! Agents are drawn as discs of radius `r_in` in data units on equal-aspect
//! axes, links join agents closer than the sensing radius `R`. A 3-D run gets
//! two panels, the x-y and the x-z projection (a sphere projects to a disc of
//! the same radius).

use std::f64::consts::TAU;
use std::ops::Range;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    agent_color, builder, dashed, extent, legend, line, mesh, padded, render, titled, Area, AXES,
    CONTACT_RED, FONT, LINK_GREY, NAVIGATOR, TICK_SIZE,
};
use crate::decimate::{stride_indices, MAX_POINTS};
use crate::run::RunData;

/// How many formation snapshots to draw.
const SNAPSHOTS: usize = 5;

pub(super) fn trajectories(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let sc = &run.scenario;
    let projections: &[(usize, usize)] = if sc.dimensions == 3 {
        &[(0, 1), (0, 2)]
    } else {
        &[(0, 1)]
    };
    let title = format!(
        "Trajectories and formation snapshots — {} agents, r_in = {} m, R = {} m",
        run.agents(),
        sc.body_radius,
        sc.sensing_radius
    );
    render(path, |root| {
        let body = titled(root, &title)?;
        let panels = body.split_evenly((projections.len(), 1));
        for (index, (panel, &axes)) in panels.iter().zip(projections).enumerate() {
            projection(run, panel, axes, index == 0)?;
        }
        Ok(())
    })
}

/// Recorded tick indices of the snapshots: evenly spaced, first and last included.
fn snapshot_indices(len: usize) -> Vec<usize> {
    let mut out: Vec<usize> = (0..SNAPSHOTS)
        .map(|s| ((s as f64 / (SNAPSHOTS - 1) as f64) * (len - 1) as f64).round() as usize)
        .collect();
    out.dedup();
    out
}

/// Widens `x` or `y` so one data unit spans the same pixels on both axes.
fn equal_aspect(x: Range<f64>, y: Range<f64>, pixels: (u32, u32)) -> (Range<f64>, Range<f64>) {
    let (pw, ph) = (f64::from(pixels.0.max(1)), f64::from(pixels.1.max(1)));
    let per_pixel = ((x.end - x.start) / pw).max((y.end - y.start) / ph);
    let (cx, cy) = ((x.start + x.end) / 2.0, (y.start + y.end) / 2.0);
    let (hw, hh) = (per_pixel * pw / 2.0, per_pixel * ph / 2.0);
    ((cx - hw)..(cx + hw), (cy - hh)..(cy + hh))
}

fn projection(run: &RunData, area: &Area<'_>, (a, b): (usize, usize), with_legend: bool) -> anyhow::Result<()> {
    let traj = &run.trajectory;
    let sc = &run.scenario;
    let (n, len) = (traj.agents, traj.len());
    let r_in = sc.body_radius;
    let reference = &run.reference;

    let xs = extent(traj.x.iter().map(|p| p[a]).chain(reference.x.iter().map(|p| p[a])));
    let ys = extent(traj.x.iter().map(|p| p[b]).chain(reference.x.iter().map(|p| p[b])));
    let grow = |e: Option<(f64, f64)>| e.map(|(lo, hi)| (lo - 1.5 * r_in, hi + 2.5 * r_in));
    let (x0, y0) = (padded(grow(xs), 0.03), padded(grow(ys), 0.03));
    // Measure the plotting area first (building draws nothing without a caption).
    let pixels = builder(area, "")
        .build_cartesian_2d(x0.clone(), y0.clone())?
        .plotting_area()
        .dim_in_pixel();
    let (xr, yr) = equal_aspect(x0, y0, pixels);

    let mut chart = builder(area, "").build_cartesian_2d(xr, yr)?;
    mesh(
        &mut chart,
        &format!("{} (m)", AXES[a]),
        &format!("{} (m)", AXES[b]),
    )?;

    let path_idx = stride_indices(len, MAX_POINTS);
    let snapshots = snapshot_indices(len);

    // Links of each snapshot under everything else.
    let mut any_link = false;
    for &k in &snapshots {
        for i in 0..n {
            for j in (i + 1)..n {
                let (p, q) = (traj.pos(k, i), traj.pos(k, j));
                if distance(p, q) < sc.sensing_radius {
                    any_link = true;
                    line(&mut chart, vec![(p[a], p[b]), (q[a], q[b])], LINK_GREY, 2, None)?;
                }
            }
        }
    }

    // Paths.
    for i in 0..n {
        let points = path_idx.iter().map(|&k| {
            let p = traj.pos(k, i);
            (p[a], p[b])
        });
        let label = format!("agent {i}");
        let label = (with_legend && n <= 12).then_some(label.as_str());
        line(&mut chart, points.collect(), agent_color(i), 2, label)?;
    }
    if !reference.ticks.is_empty() {
        let points = stride_indices(reference.ticks.len(), MAX_POINTS)
            .into_iter()
            .map(|k| (reference.x[k][a], reference.x[k][b]))
            .collect();
        dashed(&mut chart, points, NAVIGATOR, 2, with_legend.then_some("navigator x_r"))?;
    }
    if with_legend && any_link {
        // An empty series only for the legend, after the paths in its order.
        line(&mut chart, Vec::new(), LINK_GREY, 2, Some("link d < R"))?;
    }

    // Bodies at the snapshots, with ids and the time above each formation.
    let label_style = TextStyle::from((FONT, TICK_SIZE * 0.8).into_font())
        .pos(Pos::new(HPos::Center, VPos::Center));
    let time_style = TextStyle::from((FONT, TICK_SIZE).into_font())
        .pos(Pos::new(HPos::Center, VPos::Bottom));
    for &k in &snapshots {
        for i in 0..n {
            let p = traj.pos(k, i);
            let color = agent_color(i);
            let disc = circle((p[a], p[b]), r_in);
            chart.draw_series(std::iter::once(Polygon::new(disc.clone(), color.mix(0.35).filled())))?;
            chart.draw_series(std::iter::once(PathElement::new(disc, color.stroke_width(2))))?;
            if n <= 30 {
                chart.draw_series(std::iter::once(Text::new(i.to_string(), (p[a], p[b]), label_style.clone())))?;
            }
        }
        if let Some(at) = reference_at(run, traj.ticks[k]) {
            let r = reference.x[at];
            chart.draw_series(std::iter::once(TriangleMarker::new((r[a], r[b]), 9, NAVIGATOR.filled())))?;
        }
        let top = (0..n).map(|i| traj.pos(k, i)[b]).fold(f64::MIN, f64::max) + 1.3 * r_in;
        let mid = (0..n).map(|i| traj.pos(k, i)[a]).sum::<f64>() / n as f64;
        chart.draw_series(std::iter::once(Text::new(
            format!("t = {:.1} s", traj.t[k]),
            (mid, top),
            time_style.clone(),
        )))?;
    }

    // Contacts where they happened.
    let mut first_contact = true;
    for event in run.events.iter().filter(|e| e.kind == "contact") {
        let (Some((i, j)), Ok(k)) = (event.pair, traj.ticks.binary_search(&event.tick)) else {
            continue;
        };
        if i >= n || j >= n {
            continue;
        }
        let (p, q) = (traj.pos(k, i), traj.pos(k, j));
        let mid = ((p[a] + q[a]) / 2.0, (p[b] + q[b]) / 2.0);
        let anno = chart.draw_series(std::iter::once(Cross::new(mid, 10, CONTACT_RED.stroke_width(4))))?;
        if with_legend && first_contact {
            anno.label("contact d ≤ 2 r_in")
                .legend(|(x, y)| Cross::new((x + 14, y), 8, CONTACT_RED.stroke_width(3)));
        }
        first_contact = false;
    }

    if with_legend {
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// A closed polygon approximating a circle in data units.
fn circle(c: (f64, f64), r: f64) -> Vec<(f64, f64)> {
    (0..=48)
        .map(|s| {
            let phi = TAU * s as f64 / 48.0;
            (c.0 + r * phi.cos(), c.1 + r * phi.sin())
        })
        .collect()
}

fn distance(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

/// Index of the reference row of `tick`, if recorded.
fn reference_at(run: &RunData, tick: u64) -> Option<usize> {
    run.reference.ticks.binary_search(&tick).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_gives_same_scale() {
        let (x, y) = equal_aspect(0.0..100.0, 0.0..10.0, (1000, 500));
        let sx = (x.end - x.start) / 1000.0;
        let sy = (y.end - y.start) / 500.0;
        assert!((sx - sy).abs() < 1e-12);
        assert!(x.start <= 0.0 && x.end >= 100.0 && y.start <= 0.0 && y.end >= 10.0);
    }

    #[test]
    fn snapshots_cover_start_and_end() {
        assert_eq!(snapshot_indices(101), vec![0, 25, 50, 75, 100]);
        assert_eq!(snapshot_indices(1), vec![0]);
    }
}
