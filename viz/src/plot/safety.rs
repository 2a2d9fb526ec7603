//! `safety.png`: what the safety filter did over a run, from `safety.csv`: (a) the
//! largest and mean correction `|u - u_nominal|` over the agents, (b) the constraints
//! that bind and the agents whose solve was infeasible, with the `safety_infeasible`
//! entries and the contacts marked.

use std::path::Path;

use anyhow::Context;
use plotters::prelude::*;

use super::series::{event_times, TIME};
use super::{
    chart, extent, line, padded, render, side_legend, split_legend, time_range, titled, Entry,
    CONTACT_RED,
};
use crate::decimate::series;
use crate::run::RunData;

const MAX_BLUE: RGBColor = RGBColor(31, 119, 180);
const MEAN_ORANGE: RGBColor = RGBColor(255, 127, 14);
const ACTIVE_GREEN: RGBColor = RGBColor(44, 160, 44);
const INFEASIBLE_PURPLE: RGBColor = RGBColor(148, 103, 189);
const ENTRY_PINK: RGBColor = RGBColor(240, 180, 220);

pub(super) fn safety(run: &RunData, path: &Path) -> anyhow::Result<()> {
    let s = run
        .safety
        .as_ref()
        .context("the run folder has no safety.csv")?;
    let tr = time_range(&s.t);
    let active: Vec<f64> = s.active_constraints.iter().map(|&k| k as f64).collect();
    let infeasible: Vec<f64> = s.infeasible_agents.iter().map(|&k| k as f64).collect();
    let (entries_t, contacts_t) = (
        event_times(run, "safety_infeasible"),
        event_times(run, "contact"),
    );
    let peak = s.max_correction.iter().copied().fold(0.0, f64::max);
    let worst = s.infeasible_agents.iter().copied().max().unwrap_or(0);
    let title = format!(
        "Safety filter — largest correction {} m/s², up to {worst} infeasible agents at once",
        super::tick_label(&peak)
    );
    render(path, |root| {
        let body = titled(root, &title)?;
        let (main, strip) = split_legend(&body);
        let panels = main.split_evenly((2, 1));

        let y = padded(extent(s.max_correction.iter().copied().chain([0.0])), 0.06);
        let mut c = chart(
            &panels[0],
            "(a) correction |u − u_nominal| over the agents",
            tr.clone(),
            y,
            TIME,
            "m/s²",
        )?;
        line(
            &mut c,
            series(&s.t, &s.mean_correction),
            MEAN_ORANGE,
            2,
            None,
        )?;
        line(&mut c, series(&s.t, &s.max_correction), MAX_BLUE, 3, None)?;

        let top = active
            .iter()
            .chain(&infeasible)
            .copied()
            .fold(1.0, f64::max)
            * 1.08;
        let mut c = chart(
            &panels[1],
            "(b) binding constraints and infeasible agents",
            tr.clone(),
            0.0..top,
            TIME,
            "count",
        )?;
        for (times, color) in [(&entries_t, ENTRY_PINK), (&contacts_t, CONTACT_RED)] {
            for &te in times.iter() {
                line(&mut c, vec![(te, 0.0), (te, top)], color, 2, None)?;
            }
        }
        line(&mut c, series(&s.t, &active), ACTIVE_GREEN, 2, None)?;
        line(
            &mut c,
            series(&s.t, &infeasible),
            INFEASIBLE_PURPLE,
            3,
            None,
        )?;

        let mut entries = vec![
            Entry::solid("largest correction (a)", MAX_BLUE),
            Entry::solid("mean correction (a)", MEAN_ORANGE),
            Entry::solid("binding constraints (b)", ACTIVE_GREEN),
            Entry::solid("infeasible agents (b)", INFEASIBLE_PURPLE),
        ];
        if !entries_t.is_empty() {
            entries.push(Entry::solid("an agent turns infeasible", ENTRY_PINK));
        }
        if !contacts_t.is_empty() {
            entries.push(Entry::solid("contact", CONTACT_RED));
        }
        side_legend(&strip, &entries)
    })
}
