//! The figure of a sweep over random seeds: the contact rate with its 95 %
//! Wilson interval, and the distribution of each run's `d_min` against the
//! contact distance `2 r_in`: how much the paper's collision-free claim depends on the draw
//! (docs/model.md, Contacts); with several arms (the safety filter on and off, same
//! seeds) side by side.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    builder, chart, dash, line, render, side_legend, split_legend, titled, Entry, CONTACT_RED,
};

/// One arm of a sweep: the same seeds run one way (e.g. with or without the safety
/// filter).
#[derive(Debug, Clone, Copy)]
pub struct SweepArm<'a> {
    /// Shown in the legend and under the bar; empty for a sweep of one arm.
    pub label: &'a str,
    /// `d_min[s]`: run `s`'s smallest pairwise distance (finite).
    pub d_min: &'a [f64],
    /// `contacts[s]`: run `s` had a contact.
    pub contacts: &'a [bool],
}

/// Writes the sweep figure to `out` (a PNG path) and returns it.
///
/// `d_min[s]` is run `s`'s smallest pairwise distance and `contacts[s]`
/// whether that run had a contact; both slices must have the same non-zero
/// length and `d_min` must be finite.
pub fn plot_sweep(
    out: &Path,
    d_min: &[f64],
    contacts: &[bool],
    contact_distance: f64,
) -> anyhow::Result<PathBuf> {
    let arm = SweepArm {
        label: "",
        d_min,
        contacts,
    };
    plot_sweep_arms(out, &[arm], contact_distance)
}

/// The arms' colours for runs without a contact, in order.
const ARM_COLOURS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
];

/// Writes the figure of a sweep of one to three arms over the same seeds, side by side:
/// (a) each arm's contact rate with its 95 % Wilson interval, (b) each arm's `d_min`
/// distribution against the contact distance, in shared bins.
pub fn plot_sweep_arms(
    out: &Path,
    arms: &[SweepArm<'_>],
    contact_distance: f64,
) -> anyhow::Result<PathBuf> {
    if arms.is_empty() || arms.len() > ARM_COLOURS.len() {
        bail!(
            "plot_sweep: {} arms (1 to {} can be drawn)",
            arms.len(),
            ARM_COLOURS.len()
        );
    }
    for a in arms {
        if a.d_min.len() != a.contacts.len() {
            bail!(
                "plot_sweep: {} d_min values but {} contact flags (one of each per seed)",
                a.d_min.len(),
                a.contacts.len()
            );
        }
        if a.d_min.is_empty() {
            bail!("plot_sweep: no runs to plot");
        }
        if let Some((s, d)) = a.d_min.iter().enumerate().find(|(_, d)| !d.is_finite()) {
            bail!("plot_sweep: d_min[{s}] = {d} is not a finite distance");
        }
    }
    if !(contact_distance.is_finite() && contact_distance > 0.0) {
        bail!("plot_sweep: contact distance {contact_distance} is not a positive number");
    }
    struct Stats {
        runs: usize,
        hits: usize,
        rate: f64,
        ci: (f64, f64),
        with: Vec<usize>,
        without: Vec<usize>,
    }
    let all: Vec<f64> = arms.iter().flat_map(|a| a.d_min.iter().copied()).collect();
    let bins = Bins::new(&all, contact_distance);
    let stats: Vec<Stats> = arms
        .iter()
        .map(|a| {
            let runs = a.d_min.len();
            let hits = a.contacts.iter().filter(|&&c| c).count();
            let pick = |contact: bool| -> Vec<f64> {
                a.d_min
                    .iter()
                    .zip(a.contacts)
                    .filter(|(_, &c)| c == contact)
                    .map(|(&d, _)| d)
                    .collect()
            };
            Stats {
                runs,
                hits,
                rate: hits as f64 / runs as f64,
                ci: wilson(hits, runs),
                with: bins.counts(&pick(true)),
                without: bins.counts(&pick(false)),
            }
        })
        .collect();
    let max_count = stats
        .iter()
        .flat_map(|s| s.with.iter().zip(&s.without).map(|(a, b)| a + b))
        .max()
        .unwrap_or(1)
        .max(1);
    let describe = |a: &SweepArm<'_>, s: &Stats| {
        let name = if a.label.is_empty() {
            String::new()
        } else {
            format!("{}: ", a.label)
        };
        format!(
            "{name}contact in {} ({:.1} %, 95 % CI {:.1}–{:.1} %)",
            s.hits,
            100.0 * s.rate,
            100.0 * s.ci.0,
            100.0 * s.ci.1
        )
    };
    let parts: Vec<String> = arms
        .iter()
        .zip(&stats)
        .map(|(a, s)| describe(a, s))
        .collect();
    let title = format!("Seed sweep — {} runs, {}", stats[0].runs, parts.join("; "));
    let k = arms.len() as f64;
    render(out, |root| {
        let body = titled(root, &title)?;
        let (main, strip) = split_legend(&body);
        let (w, _) = main.dim_in_pixel();
        let (left, right) = main.split_horizontally(w * 3 / 10);

        let ci_top = stats.iter().map(|s| s.ci.1).fold(0.0, f64::max);
        let y_top = (100.0 * ci_top * 1.3).clamp(10.0, 100.0);
        let mut c = builder(&left, "(a) contact rate").build_cartesian_2d(0.0..k, 0.0..y_top)?;
        c.configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("runs with a contact (%)")
            .label_style((super::FONT, super::TICK_SIZE))
            .axis_desc_style((super::FONT, super::AXIS_DESC_SIZE))
            .light_line_style(RGBColor(232, 232, 232))
            .max_light_lines(4)
            .y_label_formatter(&super::tick_label)
            .draw()?;
        let text = TextStyle::from((super::FONT, super::LEGEND_SIZE).into_font())
            .pos(Pos::new(HPos::Center, VPos::Bottom));
        for (i, (a, s)) in arms.iter().zip(&stats).enumerate() {
            let x0 = i as f64;
            c.draw_series(std::iter::once(Rectangle::new(
                [(x0 + 0.3, 0.0), (x0 + 0.7, 100.0 * s.rate)],
                CONTACT_RED.mix(0.75).filled(),
            )))?;
            c.draw_series(std::iter::once(ErrorBar::new_vertical(
                x0 + 0.5,
                100.0 * s.ci.0,
                100.0 * s.rate,
                100.0 * s.ci.1,
                BLACK.stroke_width(3),
                24,
            )))?;
            let label = if a.label.is_empty() {
                format!("{} / {}", s.hits, s.runs)
            } else {
                format!("{}: {} / {}", a.label, s.hits, s.runs)
            };
            c.draw_series(std::iter::once(Text::new(
                label,
                (x0 + 0.5, 100.0 * s.ci.1 + 0.03 * y_top),
                text.clone(),
            )))?;
        }

        let x = bins.start..bins.end();
        let mut h = chart(
            &right,
            "(b) distribution of d_min over seeds",
            x.clone(),
            0.0..max_count as f64 * 1.1,
            "d_min of a run (m)",
            "runs",
        )?;
        let share = bins.width / k;
        for b in 0..bins.count {
            for (i, s) in stats.iter().enumerate() {
                let lo = bins.edge(b) + i as f64 * share;
                let hi = lo + share;
                let (red, total) = (s.with[b] as f64, (s.with[b] + s.without[b]) as f64);
                for (y0, y1, color) in [(0.0, red, CONTACT_RED), (red, total, ARM_COLOURS[i])] {
                    if y1 > y0 {
                        h.draw_series([
                            Rectangle::new([(lo, y0), (hi, y1)], color.mix(0.7).filled()),
                            Rectangle::new([(lo, y0), (hi, y1)], WHITE.stroke_width(1)),
                        ])?;
                    }
                }
            }
        }
        let top = max_count as f64 * 1.1;
        line(
            &mut h,
            vec![(contact_distance, 0.0), (contact_distance, top)],
            dash(CONTACT_RED),
            3,
            None,
        )?;
        let mut legend = vec![Entry::block("runs with a contact", CONTACT_RED)];
        for (i, a) in arms.iter().enumerate() {
            let name = if a.label.is_empty() {
                "runs without".to_string()
            } else {
                format!("{}: runs without", a.label)
            };
            legend.push(Entry::block(name, ARM_COLOURS[i]));
        }
        legend.push(Entry::dashed(
            format!("2 r_in = {contact_distance} m"),
            CONTACT_RED,
        ));
        side_legend(&strip, &legend)
    })
    .with_context(|| format!("drawing {}", out.display()))?;
    Ok(out.to_path_buf())
}

/// 95 % Wilson score interval of `hits` successes in `n` trials.
fn wilson(hits: usize, n: usize) -> (f64, f64) {
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (hits as f64, n as f64);
    let p = k / n;
    let denom = 1.0 + z * z / n;
    let center = (p + z * z / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / denom;
    ((center - half).max(0.0), (center + half).min(1.0))
}

/// Equal-width histogram bins with an edge exactly at the contact distance.
struct Bins {
    start: f64,
    width: f64,
    count: usize,
}

impl Bins {
    fn new(values: &[f64], contact: f64) -> Self {
        let lo = values.iter().copied().fold(contact, f64::min);
        let hi = values.iter().copied().fold(contact, f64::max);
        let target = ((values.len() as f64).sqrt().round() as usize).clamp(6, 40);
        let mut width = (hi - lo) / target as f64;
        if width <= 0.0 {
            width = (contact * 0.05).max(0.1);
        }
        let below = ((contact - lo) / width).ceil().max(1.0);
        let start = contact - below * width;
        let count = (((hi - start) / width).floor() as usize + 1).max(below as usize + 1);
        Self {
            start,
            width,
            count,
        }
    }

    fn edge(&self, b: usize) -> f64 {
        self.start + b as f64 * self.width
    }

    fn end(&self) -> f64 {
        self.edge(self.count)
    }

    /// Runs per bin.
    fn counts(&self, values: &[f64]) -> Vec<usize> {
        let mut counts = vec![0; self.count];
        for &v in values {
            let b = ((v - self.start) / self.width).floor().max(0.0) as usize;
            counts[b.min(self.count - 1)] += 1;
        }
        counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_interval_contains_the_rate() {
        let (lo, hi) = wilson(7, 50);
        assert!(lo < 0.14 && 0.14 < hi);
        assert_eq!(wilson(0, 10).0, 0.0);
    }

    #[test]
    fn bins_have_an_edge_at_the_contact_distance() {
        let values = [5.1, 6.5, 7.2, 7.9, 6.01];
        let bins = Bins::new(&values, 6.0);
        assert!((0..=bins.count).any(|b| (bins.edge(b) - 6.0).abs() < 1e-9));
        assert_eq!(bins.counts(&values).iter().sum::<usize>(), values.len());
        assert!(bins.end() >= 7.9);
    }
}
