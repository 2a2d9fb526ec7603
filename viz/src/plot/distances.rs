//! `distances.png` (Figs. 7/12): the pairwise distances of a run against the contact
//! and avoidance distances, with the closest approach and the contacts marked.

use std::path::Path;

use plotters::prelude::*;

use super::series::*;
use super::{
    chart, clip_y, dash, line, render, side_legend, split_legend, time_range, titled, Entry,
    CONTACT_RED, LINK_GREY,
};
use crate::decimate::series;
use crate::run::RunData;

pub(super) fn distances(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let traj = &run.trajectory;
    let sc = &run.scenario;
    let (n, len) = (traj.agents, traj.len());
    let contact = sc.contact_distance();
    let t = &traj.t;
    let tr = time_range(t);

    let pairs: Vec<(usize, usize)> = (0..n)
        .flat_map(|i| ((i + 1)..n).map(move |j| (i, j)))
        .collect();
    // Minimum over all ticks and pairs, at full resolution.
    let mut d_min: Option<(f64, usize, (usize, usize))> = None;
    let mut d_max = 0.0_f64;
    let per_pair: Vec<Vec<f64>> = if n <= MAX_PAIR_AGENTS {
        pairs
            .iter()
            .map(|&(i, j)| {
                (0..len)
                    .map(|k| norm(sub(traj.pos(k, i), traj.pos(k, j))))
                    .collect()
            })
            .collect()
    } else {
        Vec::new()
    };
    // Nearest-neighbour band for large swarms: min, median and max over agents
    // of each agent's nearest-neighbour distance.
    // Huge swarms are sampled every `stride` ticks to bound the work.
    let mut band: Vec<[f64; 3]> = Vec::new();
    let mut band_t: Vec<f64> = Vec::new();
    let stride = (pairs.len() as f64 * len as f64 / MAX_PAIR_EVALUATIONS)
        .ceil()
        .max(1.0) as usize;
    if n > MAX_PAIR_AGENTS {
        band.reserve(len / stride + 1);
        let mut nn = vec![f64::INFINITY; n];
        for k in (0..len).step_by(stride) {
            band_t.push(t[k]);
            nn.iter_mut().for_each(|d| *d = f64::INFINITY);
            for &(i, j) in &pairs {
                let d = norm(sub(traj.pos(k, i), traj.pos(k, j)));
                nn[i] = nn[i].min(d);
                nn[j] = nn[j].min(d);
                if d_min.is_none_or(|m| d < m.0) {
                    d_min = Some((d, k, (i, j)));
                }
            }
            let mut sorted = nn.clone();
            sorted.sort_by(f64::total_cmp);
            band.push([sorted[0], sorted[n / 2], sorted[n - 1]]);
            d_max = d_max.max(sorted[n - 1]);
        }
    }
    for (p, d) in per_pair.iter().enumerate() {
        for (k, &v) in d.iter().enumerate() {
            if d_min.is_none_or(|m| v < m.0) {
                d_min = Some((v, k, pairs[p]));
            }
            d_max = d_max.max(v);
        }
    }

    let title = match d_min {
        Some((d, k, (i, j))) => format!(
            "Pairwise distances — d_min = {d:.2} m at t = {:.1} s (agents {i}, {j}); contacts: {}",
            t[k],
            run.contacts()
        ),
        None => "Pairwise distances — fewer than two agents".to_string(),
    };
    let top = d_max.max(sc.sensing_radius).max(contact) * 1.06;

    // Per-tick minimum over pairs, for the close-up panel.
    let (nearest_t, nearest): (&[f64], Vec<f64>) = if n <= MAX_PAIR_AGENTS {
        let d = (0..len)
            .map(|k| per_pair.iter().map(|d| d[k]).fold(f64::INFINITY, f64::min))
            .collect();
        (t, d)
    } else {
        (&band_t, band.iter().map(|b| b[0]).collect())
    };
    let contact_times: Vec<(f64, f64)> = run
        .events
        .iter()
        .filter(|e| e.kind == "contact")
        .take(MAX_EVENT_MARKERS)
        .map(|e| (e.t, e.distance.unwrap_or(contact)))
        .collect();

    render(path, |root| {
        let body = titled(root, &title)?;
        let (main, strip) = split_legend(&body);
        let (_, h) = main.dim_in_pixel();
        let (upper, lower) = main.split_vertically(h * 63 / 100);
        let caption = if n <= MAX_PAIR_AGENTS {
            "(a) every pair"
        } else {
            "(a) nearest-neighbour distance of each agent: min, median, band to max"
        };
        let caption = if stride > 1 {
            format!("{caption} (every {stride}th tick)")
        } else {
            caption.to_string()
        };
        let mut chart = chart(
            &upper,
            &caption,
            tr.clone(),
            0.0..top,
            TIME,
            "distance d_ij (m)",
        )?;
        let mut entries = Vec::new();
        if n <= MAX_PAIR_AGENTS {
            for (p, d) in per_pair.iter().enumerate() {
                let color = PAIR_COLORS[p % PAIR_COLORS.len()];
                line(&mut chart, series(t, d), color, 2, None)?;
                if pairs.len() <= 21 {
                    entries.push(Entry::solid(
                        format!("d {}-{}", pairs[p].0, pairs[p].1),
                        color,
                    ));
                }
            }
            if pairs.len() > 21 {
                entries.push(Entry::solid(
                    format!("{} pairs", pairs.len()),
                    PAIR_COLORS[0],
                ));
            }
        } else {
            let lo: Vec<f64> = band.iter().map(|b| b[0]).collect();
            let mid: Vec<f64> = band.iter().map(|b| b[1]).collect();
            let hi: Vec<f64> = band.iter().map(|b| b[2]).collect();
            let blue = RGBColor(31, 119, 180);
            // Band polygon: upper edge forward, lower edge back.
            let mut polygon = series(&band_t, &hi);
            polygon.extend(series(&band_t, &lo).into_iter().rev());
            chart.draw_series(std::iter::once(Polygon::new(
                polygon,
                blue.mix(0.18).filled(),
            )))?;
            line(
                &mut chart,
                series(&band_t, &mid),
                RGBColor(90, 150, 200),
                2,
                None,
            )?;
            line(&mut chart, series(&band_t, &lo), blue, 3, None)?;
            entries.push(Entry::solid("min distance", blue));
            entries.push(Entry::solid("median NN distance", RGBColor(90, 150, 200)));
            entries.push(Entry::solid("NN band (min..max)", RGBColor(190, 210, 235)));
        }
        let dark = RGBColor(90, 90, 90);
        // Reference levels, each only where the panel's y range shows it.
        let references = |chart: &mut super::Chart<'_, '_>,
                          tr: &std::ops::Range<f64>,
                          y: std::ops::Range<f64>|
         -> anyhow::Result<()> {
            let levels = [
                (sc.spacing(), dark, 2),
                (Some(sc.sensing_radius), LINK_GREY, 2),
                (Some(contact), CONTACT_RED, 3),
            ];
            for (level, color, width) in levels {
                if let Some(level) = level.filter(|l| y.contains(l)) {
                    line(chart, hline(tr, level), dash(color), width, None)?;
                }
            }
            Ok(())
        };
        references(&mut chart, &tr, 0.0..top)?;

        // (b) the closest pair at each tick, zoomed onto the contact margin.
        let d_lo = d_min.map_or(contact, |m| m.0.min(contact));
        let ceiling = sc.spacing().unwrap_or(sc.sensing_radius).max(contact * 1.2);
        let (lo, hi) = (
            d_lo - 0.15 * (ceiling - d_lo),
            ceiling + 0.35 * (ceiling - d_lo),
        );
        // Its time axis covers the transient, where contacts happen.
        let shown = transient(nearest_t, &nearest);
        let window = match shown {
            Some(end) => tr.start..nearest_t[end],
            None => tr.clone(),
        };
        let caption = match shown {
            Some(_) => format!(
                "(b) closest pair min_ij d_ij near the contact line, first {} s",
                super::tick_label(&(window.end - window.start))
            ),
            None => "(b) closest pair min_ij d_ij, near the contact line".to_string(),
        };
        let mut close = chart_with(&lower, &caption, window.clone(), lo.max(0.0)..hi)?;
        references(&mut close, &window, lo.max(0.0)..hi)?;
        let upto = shown.map_or(nearest.len(), |end| end + 1);
        for piece in clip_y(
            &series(&nearest_t[..upto], &nearest[..upto]),
            lo.max(0.0),
            hi,
        ) {
            line(&mut close, piece, RGBColor(31, 119, 180), 3, None)?;
        }
        close.draw_series(
            contact_times
                .iter()
                .filter(|(te, d)| (lo..=hi).contains(d) && window.contains(te))
                .map(|&(te, d)| Circle::new((te, d), 7, CONTACT_RED.filled())),
        )?;

        entries.push(Entry::solid("closest pair (b)", RGBColor(31, 119, 180)));
        if let Some(a) = sc.spacing() {
            entries.push(Entry::dashed(format!("a = r_in + r_out = {a} m"), dark));
        }
        entries.push(Entry::dashed(
            format!("R = {} m", sc.sensing_radius),
            LINK_GREY,
        ));
        entries.push(Entry::dashed(
            format!("contact 2 r_in = {contact} m"),
            CONTACT_RED,
        ));
        if !contact_times.is_empty() {
            entries.push(Entry::marker("contact event", CONTACT_RED));
        }
        side_legend(&strip, &entries)
    })
}

/// Where a close-up of `d` over `t` should end: twice the time `d` takes to
/// settle (to within 2 % of its final value), at least a tenth of the run;
/// `None` when that is most of the run anyway.
pub(super) fn transient(t: &[f64], d: &[f64]) -> Option<usize> {
    let (&t0, &t1, &last) = (t.first()?, t.last()?, d.last()?);
    let tolerance = 0.02 * last.abs().max(1.0);
    // A non-finite value counts as not settled.
    let within = |v: f64| (v - last).abs() <= tolerance;
    let settled = d.iter().rposition(|&v| !within(v))?;
    let end = t0 + (2.0 * (t[settled] - t0)).max(0.1 * (t1 - t0));
    if end >= t0 + 0.7 * (t1 - t0) {
        return None;
    }
    Some(t.partition_point(|&x| x <= end).saturating_sub(1))
}

/// A time-series panel with the distance axis.
fn chart_with<'a, 'b>(
    area: &'a super::Area<'b>,
    caption: &str,
    t: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
) -> anyhow::Result<super::Chart<'a, 'b>> {
    chart(area, caption, t, y, TIME, "distance (m)")
}

// --------------------------------------------------------------- velocities
