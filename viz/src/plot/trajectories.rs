//! `trajectories.png`: the paths of the agents and the navigator with the
//! formation drawn at five instants (the paper's Figs. 6 and 11).
//!
//! Agents are drawn as discs of radius `r_in` in data units on equal-aspect
//! axes, links join agents closer than the sensing radius `R`. A 3-D run gets
//! two panels on one scale, the x-y and the x-z projection (a sphere projects
//! to a disc of the same radius), stacked or side by side, whichever draws
//! the swarm larger.

use std::f64::consts::TAU;
use std::ops::Range;
use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    agent_color, builder, dash, extent, legend, line, mesh, padded, render, titled, Area, AXES,
    CONTACT_RED, FONT, LINK_GREY, NAVIGATOR, PANEL_TITLE_SIZE, TICK_SIZE,
};
use crate::decimate::{stride_indices, MAX_POINTS};
use crate::run::RunData;

/// A panel's caption strip and its chart area.
type Panel<'b> = (Area<'b>, Area<'b>);

/// Height (px) of a 3-D panel's caption.
const CAPTION_STRIP: u32 = 44;

/// How many formation snapshots to draw.
const SNAPSHOTS: usize = 5;

pub(super) fn trajectories(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let sc = &run.scenario;
    let projections: &[(usize, usize)] = if sc.dimensions == 3 {
        &[(0, 1), (0, 2)]
    } else {
        &[(0, 1)]
    };
    let captions: &[&str] = if sc.dimensions == 3 {
        &[
            "(a) x-y projection (top view)",
            "(b) x-z projection (side view)",
        ]
    } else {
        &[""]
    };
    let title = format!(
        "Trajectories and formation snapshots — {} agents, r_in = {} m, R = {} m",
        run.agents(),
        sc.body_radius,
        sc.sensing_radius
    );
    render(path, |root| {
        let body = titled(root, &title)?;
        let ranges: Vec<_> = projections
            .iter()
            .map(|&(a, b)| (data_range(run, a), data_range(run, b)))
            .collect();
        // Two projections go one above the other or side by side, whichever
        // draws the swarm larger; all panels share one scale (m per pixel).
        let layouts: &[(usize, usize)] = if projections.len() == 2 {
            &[(2, 1), (1, 2)]
        } else {
            &[(1, 1)]
        };
        let mut best: Option<(f64, (f64, f64), Vec<Panel<'_>>)> = None;
        for &layout in layouts {
            // Each panel: a caption strip (drawn later) and the chart below it.
            let panels: Vec<Panel<'_>> = body
                .split_evenly(layout)
                .into_iter()
                .map(|p| match captions[0].is_empty() {
                    true => p.split_vertically(0),
                    false => p.split_vertically(CAPTION_STRIP),
                })
                .collect();
            // Building draws nothing without a caption: this only measures.
            let pixels = builder(&panels[0].1, "")
                .build_cartesian_2d(0.0..1.0, 0.0..1.0)?
                .plotting_area()
                .dim_in_pixel();
            let (pw, ph) = (f64::from(pixels.0.max(1)), f64::from(pixels.1.max(1)));
            let per_pixel = ranges
                .iter()
                .map(|(x, y)| ((x.end - x.start) / pw).max((y.end - y.start) / ph))
                .fold(0.0, f64::max);
            if best.as_ref().is_none_or(|b| per_pixel < b.0) {
                best = Some((per_pixel, (pw, ph), panels));
            }
        }
        let Some((per_pixel, (pw, ph), panels)) = best else {
            return Ok(());
        };
        let caption_style = TextStyle::from((FONT, PANEL_TITLE_SIZE).into_font())
            .pos(Pos::new(HPos::Center, VPos::Center));
        for (index, ((strip, panel), &axes)) in panels.iter().zip(projections).enumerate() {
            if !captions[index].is_empty() {
                let (w, h) = strip.dim_in_pixel();
                strip.draw(&Text::new(
                    captions[index],
                    (w as i32 / 2, h as i32 / 2),
                    caption_style.clone(),
                ))?;
            }
            let (x, y) = &ranges[index];
            let with_legend = index == 0;
            // The legend's panel keeps the swarm at the bottom and the spare
            // height on top, where the legend goes.
            let y = match with_legend {
                true => bottom_aligned(y, per_pixel * ph),
                false => scaled(y, per_pixel * ph),
            };
            let x = scaled(x, per_pixel * pw);
            projection(run, panel, axes, (x, y), with_legend)?;
        }
        Ok(())
    })
}

/// The extent of agents and navigator along `axis`, with room for the bodies
/// and the snapshot labels.
fn data_range(run: &RunData, axis: usize) -> Range<f64> {
    let r_in = run.scenario.body_radius;
    let e = extent(
        run.trajectory
            .x
            .iter()
            .map(|p| p[axis])
            .chain(run.reference.x.iter().map(|p| p[axis])),
    );
    padded(e.map(|(lo, hi)| (lo - 1.5 * r_in, hi + 2.5 * r_in)), 0.03)
}

/// `range` re-centred with the given span.
fn scaled(range: &Range<f64>, span: f64) -> Range<f64> {
    let c = (range.start + range.end) / 2.0;
    (c - span / 2.0)..(c + span / 2.0)
}

/// `range` with the given span, starting where it starts.
fn bottom_aligned(range: &Range<f64>, span: f64) -> Range<f64> {
    range.start..range.start + span.max(range.end - range.start)
}

/// Recorded tick indices of the snapshots: evenly spaced, first and last included.
fn snapshot_indices(len: usize) -> Vec<usize> {
    if len == 0 {
        return Vec::new();
    }
    let mut out: Vec<usize> = (0..SNAPSHOTS)
        .map(|s| ((s as f64 / (SNAPSHOTS - 1) as f64) * (len - 1) as f64).round() as usize)
        .collect();
    out.dedup();
    out
}

fn projection(
    run: &RunData,
    area: &Area<'_>,
    (a, b): (usize, usize),
    (xr, yr): (Range<f64>, Range<f64>),
    with_legend: bool,
) -> anyhow::Result<()> {
    let traj = &run.trajectory;
    let sc = &run.scenario;
    let (n, len) = (traj.agents, traj.len());
    let r_in = sc.body_radius;
    let reference = &run.reference;

    let mut chart = builder(area, "").build_cartesian_2d(xr, yr)?;
    mesh(
        &mut chart,
        &format!("{} (m)", AXES[a]),
        &format!("{} (m)", AXES[b]),
    )?;

    let path_idx = stride_indices(len, MAX_POINTS);
    let snapshots = distinct_snapshots(run, &snapshot_indices(len), (a, b));

    // Links of each snapshot under everything else.
    let mut any_link = false;
    for &k in &snapshots {
        for i in 0..n {
            for j in (i + 1)..n {
                let (p, q) = (traj.pos(k, i), traj.pos(k, j));
                if distance(p, q) < sc.sensing_radius {
                    any_link = true;
                    line(
                        &mut chart,
                        vec![(p[a], p[b]), (q[a], q[b])],
                        LINK_GREY,
                        2,
                        None,
                    )?;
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
    if with_legend && n > 12 {
        let label = format!("agents 0..{} (one colour each)", n - 1);
        line(&mut chart, Vec::new(), agent_color(0), 2, Some(&label))?;
    }
    if !reference.ticks.is_empty() {
        let points = stride_indices(reference.ticks.len(), MAX_POINTS)
            .into_iter()
            .map(|k| (reference.x[k][a], reference.x[k][b]))
            .collect();
        line(
            &mut chart,
            points,
            dash(NAVIGATOR),
            2,
            with_legend.then_some("navigator x_r"),
        )?;
    }
    if with_legend && any_link {
        // An empty series only for the legend, after the paths in its order.
        line(&mut chart, Vec::new(), LINK_GREY, 2, Some("link d < R"))?;
    }

    // Bodies at the snapshots, with ids and the time above each formation.
    let label_style = TextStyle::from((FONT, TICK_SIZE * 0.8).into_font())
        .pos(Pos::new(HPos::Center, VPos::Center));
    let time_style =
        TextStyle::from((FONT, TICK_SIZE).into_font()).pos(Pos::new(HPos::Center, VPos::Bottom));
    // Instants whose formations sit at one place (a periodic navigator) share one label.
    let mut time_labels: Vec<((f64, f64), Vec<f64>)> = Vec::new();
    for &k in &snapshots {
        for i in 0..n {
            let p = traj.pos(k, i);
            let color = agent_color(i);
            let disc = circle((p[a], p[b]), r_in);
            chart.draw_series(std::iter::once(Polygon::new(
                disc.clone(),
                color.mix(0.35).filled(),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(
                disc,
                color.stroke_width(2),
            )))?;
            if n <= 30 {
                chart.draw_series(std::iter::once(Text::new(
                    i.to_string(),
                    (p[a], p[b]),
                    label_style.clone(),
                )))?;
            }
        }
        if let Some(at) = reference_at(run, traj.ticks[k]) {
            let r = reference.x[at];
            chart.draw_series(std::iter::once(TriangleMarker::new(
                (r[a], r[b]),
                9,
                NAVIGATOR.filled(),
            )))?;
        }
        if !with_legend {
            // The second projection repeats the instants; its labels would only collide.
            continue;
        }
        let top = (0..n).map(|i| traj.pos(k, i)[b]).fold(f64::MIN, f64::max) + 1.3 * r_in;
        let mid = (0..n).map(|i| traj.pos(k, i)[a]).sum::<f64>() / n as f64;
        let near =
            |q: &(f64, f64)| (q.0 - mid).abs() < 4.0 * r_in && (q.1 - top).abs() < 2.0 * r_in;
        match time_labels.iter_mut().find(|(q, _)| near(q)) {
            Some((_, times)) => times.push(traj.t[k]),
            None => time_labels.push(((mid, top), vec![traj.t[k]])),
        }
    }
    for (at, times) in time_labels {
        let times: Vec<String> = times.iter().map(|t| format!("{t:.1}")).collect();
        chart.draw_series(std::iter::once(Text::new(
            format!("t = {} s", times.join(", ")),
            at,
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
        let anno = chart.draw_series(std::iter::once(Cross::new(
            mid,
            10,
            CONTACT_RED.stroke_width(4),
        )))?;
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

/// The snapshots worth drawing in projection `(a, b)`: the first and the last,
/// and those in between whose formation does not sit on top of one already
/// drawn (a slow navigator would stack them into a blur). "On top" means
/// centroids closer than half the swarm's spread (RMS distance from the
/// centroid), at least `2 r_in`.
fn distinct_snapshots(run: &RunData, snapshots: &[usize], (a, b): (usize, usize)) -> Vec<usize> {
    let traj = &run.trajectory;
    let n = traj.agents as f64;
    let centre = |k: usize| {
        let (sa, sb) = (0..traj.agents)
            .map(|i| traj.pos(k, i))
            .fold((0.0, 0.0), |(sa, sb), p| (sa + p[a], sb + p[b]));
        (sa / n, sb / n)
    };
    let spread = |k: usize| {
        let c = centre(k);
        let ss: f64 = (0..traj.agents)
            .map(|i| {
                let p = traj.pos(k, i);
                (p[a] - c.0).powi(2) + (p[b] - c.1).powi(2)
            })
            .sum();
        (ss / n).sqrt()
    };
    let (Some(&first), Some(&last)) = (snapshots.first(), snapshots.last()) else {
        return Vec::new();
    };
    let mut kept = vec![first, last];
    for &k in &snapshots[1..snapshots.len().saturating_sub(1)] {
        let c = centre(k);
        let far = kept.iter().all(|&q| {
            let d = centre(q);
            let room = (spread(k).max(spread(q)) / 2.0).max(2.0 * run.scenario.body_radius);
            ((c.0 - d.0).powi(2) + (c.1 - d.1).powi(2)).sqrt() >= room
        });
        if far {
            kept.push(k);
        }
    }
    kept.sort_unstable();
    kept.dedup();
    kept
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
    fn scaled_keeps_the_centre() {
        assert_eq!(scaled(&(0.0..10.0), 20.0), -5.0..15.0);
    }

    #[test]
    fn snapshots_cover_start_and_end() {
        assert_eq!(snapshot_indices(101), vec![0, 25, 50, 75, 100]);
        assert_eq!(snapshot_indices(1), vec![0]);
    }
}
