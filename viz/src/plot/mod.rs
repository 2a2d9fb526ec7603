//! PNG figures of a run (the paper's Figs. 6-12) and of a seed sweep.
//!
//! Owns [`plot_run`] and the drawing conventions every figure shares: the
//! embedded font, the palette, canvas size, rendering into an RGB buffer and
//! encoding it with the `png` crate (no system libraries, no `image` crate).
//! Each figure lives in its own submodule; all of them draw decimated series
//! (min-max decimation, see the `decimate` module).

pub mod bench;
mod distances;
mod safety;
mod series;
mod sweep;
mod trajectories;

use std::fs::File;
use std::io::BufWriter;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, Context};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::run::{read_run, RunData};

pub use sweep::{plot_sweep, plot_sweep_arms, SweepArm};

/// Width and height (px) of every figure.
pub const FIGURE_SIZE: (u32, u32) = (1600, 1200);

/// File names [`plot_run`] writes, in order (`connectivity.png` and
/// `energy.png` only when the run has metrics).
pub const FIGURE_FILES: [&str; 6] = [
    "trajectories.png",
    "distances.png",
    "velocities.png",
    "controls.png",
    "connectivity.png",
    "energy.png",
];

/// The figure of the safety filter, drawn when the run folder has `safety.csv`.
pub const SAFETY_FIGURE: &str = "safety.png";

/// Reads the run folder `dir` and writes its figures into it.
///
/// Returns the paths written. A figure whose data file is missing
/// (`metrics.csv` for connectivity and energy) is skipped; the navigator is
/// left out of figures when `reference.csv` is missing.
pub fn plot_run(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let run = read_run(dir)?;
    plot_run_data(&run, dir)
}

/// Writes the figures of an already parsed run into `out_dir`.
pub fn plot_run_data(run: &RunData, out_dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    run.check()?;
    type Figure = fn(&RunData, &Path) -> anyhow::Result<()>;
    let mut jobs: Vec<(&str, Figure)> = vec![
        (FIGURE_FILES[0], trajectories::trajectories),
        (FIGURE_FILES[1], distances::distances),
        (FIGURE_FILES[2], series::velocities),
        (FIGURE_FILES[3], series::controls),
    ];
    if !run.metrics.ticks.is_empty() {
        jobs.push((FIGURE_FILES[4], series::connectivity));
        jobs.push((FIGURE_FILES[5], series::energy));
    }
    if run.safety.as_ref().is_some_and(|s| !s.ticks.is_empty()) {
        jobs.push((SAFETY_FIGURE, safety::safety));
    }
    // The figures are independent: draw them on all cores.
    let results: Vec<anyhow::Result<PathBuf>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .map(|&(name, figure)| {
                scope.spawn(move || {
                    let path = out_dir.join(name);
                    figure(run, &path).with_context(|| format!("drawing {}", path.display()))?;
                    Ok(path)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow!("a figure thread panicked")))
            })
            .collect()
    });
    results.into_iter().collect()
}

// ------------------------------------------------------------------ style

pub(crate) type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;
pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Font family name the embedded font is registered under.
pub(crate) const FONT: &str = "sans-serif";
pub(crate) const TITLE_SIZE: f64 = 38.0;
pub(crate) const PANEL_TITLE_SIZE: f64 = 28.0;
pub(crate) const AXIS_DESC_SIZE: f64 = 26.0;
pub(crate) const TICK_SIZE: f64 = 21.0;
pub(crate) const LEGEND_SIZE: f64 = 21.0;

static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans once per process.
fn register_font() -> anyhow::Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| anyhow!("the embedded font assets/DejaVuSans.ttf does not parse"))
}

/// Colours of agents 0..: the tab10 palette without its red (kept for
/// contacts) and grey (kept for links), then generated hues.
pub(crate) fn agent_color(i: usize) -> RGBColor {
    const BASE: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    if i < BASE.len() {
        return BASE[i];
    }
    // Golden-angle hues for the rest.
    let h = (i as f64 * 137.508).rem_euclid(360.0) / 360.0;
    let (r, g, b) = hsl_to_rgb(h, 0.65, 0.45);
    RGBColor(r, g, b)
}

fn hsl_to_rgb(h: f64, s: f64, l: f64) -> (u8, u8, u8) {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h * 6.0;
    let x = c * (1.0 - (hp.rem_euclid(2.0) - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let to = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    (to(r), to(g), to(b))
}

pub(crate) const CONTACT_RED: RGBColor = RGBColor(214, 39, 40);
pub(crate) const LINK_GREY: RGBColor = RGBColor(150, 150, 150);
pub(crate) const NAVIGATOR: RGBColor = RGBColor(0, 0, 0);
const GRID: RGBColor = RGBColor(232, 232, 232);
const GRID_BOLD: RGBColor = RGBColor(205, 205, 205);

/// Axis names used in labels.
pub(crate) const AXES: [&str; 3] = ["x", "y", "z"];

// --------------------------------------------------------------- drawing

/// Draws into a white RGB canvas of [`FIGURE_SIZE`] and writes it as PNG.
pub(crate) fn render(
    path: &Path,
    draw: impl FnOnce(&Area<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    register_font()?;
    let (w, h) = FIGURE_SIZE;
    let mut buf = vec![255u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
    }
    write_png(path, w, h, &buf)
}

fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8]) -> anyhow::Result<()> {
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Balanced);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .write_image_data(rgb)
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .finish()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// Splits off a figure title and returns the area below it.
pub(crate) fn titled<'b>(root: &Area<'b>, title: &str) -> anyhow::Result<Area<'b>> {
    Ok(root.margin(14, 0, 0, 0).titled(title, (FONT, TITLE_SIZE))?)
}

/// Tick labels without float noise: `40` not `40.0`, `0.35`, `1e-4`.
pub(crate) fn tick_label(v: &f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.1e}").replace(".0e", "e");
    }
    let text = format!("{v:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    if text == "-0" {
        "0".into()
    } else {
        text.into()
    }
}

/// Splits a polyline into the pieces inside `lo <= y <= hi`, cutting each
/// crossing segment where it meets the bound (plotters does not clip).
pub(crate) fn clip_y(points: &[(f64, f64)], lo: f64, hi: f64) -> Vec<Vec<(f64, f64)>> {
    let inside = |y: f64| (lo..=hi).contains(&y);
    let cut = |a: (f64, f64), b: (f64, f64), y: f64| {
        let s = (y - a.1) / (b.1 - a.1);
        (a.0 + s * (b.0 - a.0), y)
    };
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for (k, &p) in points.iter().enumerate() {
        if k > 0 {
            let q = points[k - 1];
            // Where the segment q -> p enters and leaves the band.
            let mut crossings: Vec<(f64, f64)> = [lo, hi]
                .into_iter()
                .filter(|&y| (q.1 - y) * (p.1 - y) < 0.0)
                .map(|y| cut(q, p, y))
                .collect();
            crossings.sort_by(|a, b| a.0.total_cmp(&b.0));
            for c in crossings {
                if current.is_empty() {
                    current.push(c);
                } else {
                    current.push(c);
                    out.push(std::mem::take(&mut current));
                }
            }
        }
        if inside(p.1) {
            current.push(p);
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The smallest and largest finite values, if any.
pub(crate) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `lo..hi` widened by `frac` of its span on each side; a degenerate or
/// missing extent becomes a unit-wide range.
pub(crate) fn padded(extent: Option<(f64, f64)>, frac: f64) -> Range<f64> {
    let (lo, hi) = extent.unwrap_or((0.0, 1.0));
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        let half = (lo.abs() * 0.1).max(0.5);
        return (lo - half)..(hi + half);
    }
    (lo - frac * span)..(hi + frac * span)
}

/// Time axis of a run: from the first to the last recorded time.
pub(crate) fn time_range(t: &[f64]) -> Range<f64> {
    match (t.first(), t.last()) {
        (Some(&a), Some(&b)) if b > a => a..b,
        (Some(&a), _) => a..a + 1.0,
        _ => 0.0..1.0,
    }
}

/// A chart in `area` with a panel title, axis descriptions and a light grid.
pub(crate) fn chart<'a, 'b>(
    area: &'a Area<'b>,
    caption: &str,
    x: Range<f64>,
    y: Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> anyhow::Result<Chart<'a, 'b>> {
    let mut b = builder(area, caption);
    if x_desc.is_empty() {
        // Tick labels only: a stacked panel whose time axis the bottom panel names.
        b.x_label_area_size(38);
    }
    let mut chart = b.build_cartesian_2d(x, y)?;
    mesh(&mut chart, x_desc, y_desc)?;
    Ok(chart)
}

/// The chart builder every panel uses (same margins everywhere).
pub(crate) fn builder<'a, 'b>(
    area: &'a Area<'b>,
    caption: &str,
) -> ChartBuilder<'a, 'b, BitMapBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.margin(14)
        .margin_right(30)
        .x_label_area_size(62)
        .y_label_area_size(104);
    if !caption.is_empty() {
        b.caption(caption, (FONT, PANEL_TITLE_SIZE));
    }
    b
}

/// Grid, tick labels and axis descriptions.
pub(crate) fn mesh<'b, X, Y>(
    chart: &mut ChartContext<'_, BitMapBackend<'b>, Cartesian2d<X, Y>>,
    x_desc: &str,
    y_desc: &str,
) -> anyhow::Result<()>
where
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    // About one label per 45 px of height, so short stacked panels stay legible.
    let y_labels = (chart.plotting_area().dim_in_pixel().1 / 45).clamp(5, 10) as usize;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, TICK_SIZE))
        .axis_desc_style((FONT, AXIS_DESC_SIZE))
        .light_line_style(GRID)
        .bold_line_style(GRID_BOLD)
        .max_light_lines(4)
        .x_labels(10)
        .y_labels(y_labels)
        .x_label_formatter(&tick_label)
        .y_label_formatter(&tick_label)
        .draw()?;
    Ok(())
}

/// How a line is drawn: its colour, solid or dashed (a bare colour is solid).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pen {
    color: RGBColor,
    dashed: bool,
}

impl From<RGBColor> for Pen {
    fn from(color: RGBColor) -> Pen {
        Pen {
            color,
            dashed: false,
        }
    }
}

/// A dashed pen of `color`.
pub(crate) fn dash(color: RGBColor) -> Pen {
    Pen {
        color,
        dashed: true,
    }
}

/// A line drawn with `pen` (a colour, or [`dash`] of one), with a legend entry when
/// `label` is given.
pub(crate) fn line<'b, X, Y>(
    chart: &mut ChartContext<'_, BitMapBackend<'b>, Cartesian2d<X, Y>>,
    points: Vec<(f64, f64)>,
    pen: impl Into<Pen>,
    width: u32,
    label: Option<&str>,
) -> anyhow::Result<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let Pen { color, dashed } = pen.into();
    let style = color.stroke_width(width);
    let anno = match dashed {
        false => chart.draw_series(LineSeries::new(points, style))?,
        true => chart.draw_series(DashedLineSeries::new(points, 14, 8, style))?,
    };
    let Some(label) = label else {
        return Ok(());
    };
    let anno = anno.label(label);
    let sample = move |(x, y): (i32, i32)| vec![(x, y), (x + 28, y)];
    match dashed {
        false => {
            anno.legend(move |p| PathElement::new(sample(p), color.stroke_width(width.max(3))))
        }
        true => anno.legend(move |p| {
            DashedPathElement::new(sample(p), 8, 4, color.stroke_width(width.max(2)))
        }),
    };
    Ok(())
}

/// Draws the legend box in a corner of the plotting area.
pub(crate) fn legend<'b, CT: CoordTranslate>(
    chart: &mut ChartContext<'b, BitMapBackend<'b>, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.88))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, LEGEND_SIZE))
        .margin(12)
        .draw()?;
    Ok(())
}

/// How a side-legend entry is drawn.
#[derive(Clone, Copy)]
pub(crate) enum Stroke {
    Marker,
    Block,
    Solid,
    Dashed,
}

/// One entry of a [`side_legend`].
pub(crate) struct Entry {
    pub label: String,
    pub color: RGBColor,
    pub stroke: Stroke,
}

impl Entry {
    pub fn solid(label: impl Into<String>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            color,
            stroke: Stroke::Solid,
        }
    }

    pub fn marker(label: impl Into<String>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            color,
            stroke: Stroke::Marker,
        }
    }

    pub fn block(label: impl Into<String>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            color,
            stroke: Stroke::Block,
        }
    }

    pub fn dashed(label: impl Into<String>, color: RGBColor) -> Self {
        Self {
            label: label.into(),
            color,
            stroke: Stroke::Dashed,
        }
    }
}

/// Width (px) of the strip [`split_legend`] reserves on the right.
const LEGEND_STRIP: u32 = 330;

/// Splits `area` into the panels' part and a legend strip on the right.
pub(crate) fn split_legend<'b>(area: &Area<'b>) -> (Area<'b>, Area<'b>) {
    let (w, _) = area.dim_in_pixel();
    area.split_horizontally(w.saturating_sub(LEGEND_STRIP))
}

/// Entries for agents: one per agent up to 16, else a single summary entry.
pub(crate) fn agent_entries(n: usize) -> Vec<Entry> {
    if n <= 16 {
        (0..n)
            .map(|i| Entry::solid(format!("agent {i}"), agent_color(i)))
            .collect()
    } else {
        vec![Entry::solid(format!("agents 0..{}", n - 1), agent_color(0))]
    }
}

/// A legend drawn outside the panels, shared by all of them.
pub(crate) fn side_legend(area: &Area<'_>, entries: &[Entry]) -> anyhow::Result<()> {
    let text =
        TextStyle::from((FONT, LEGEND_SIZE).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let mut y = 60;
    for entry in entries {
        let segment = vec![(8, y), (52, y)];
        match entry.stroke {
            Stroke::Marker => area.draw(&Circle::new((30, y), 7, entry.color.filled()))?,
            Stroke::Block => area.draw(&Rectangle::new(
                [(14, y - 9), (46, y + 9)],
                entry.color.mix(0.7).filled(),
            ))?,
            Stroke::Solid => area.draw(&PathElement::new(segment, entry.color.stroke_width(3)))?,
            Stroke::Dashed => area.draw(&DashedPathElement::new(
                segment,
                9,
                5,
                entry.color.stroke_width(3),
            ))?,
        }
        area.draw(&Text::new(entry.label.clone(), (62, y), text.clone()))?;
        y += 32;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(&40.0), "40");
        assert_eq!(tick_label(&-20.000000001), "-20");
        assert_eq!(tick_label(&0.35), "0.35");
        assert_eq!(tick_label(&9.999999999e-5), "1e-4");
        assert_eq!(tick_label(&0.0), "0");
    }

    #[test]
    fn clipping_cuts_at_the_bounds() {
        let pts = [(0.0, 0.0), (1.0, 2.0), (2.0, 0.0), (3.0, -2.0), (4.0, 0.5)];
        let pieces = clip_y(&pts, -1.0, 1.0);
        assert_eq!(pieces.len(), 3);
        assert_eq!(pieces[0], vec![(0.0, 0.0), (0.5, 1.0)]);
        assert_eq!(pieces[1], vec![(1.5, 1.0), (2.0, 0.0), (2.5, -1.0)]);
        assert!((pieces[2][0].0 - 3.4).abs() < 1e-12 && pieces[2][0].1 == -1.0);
        assert!(clip_y(&[(0.0, 5.0), (1.0, 6.0)], 0.0, 1.0).is_empty());
    }
}
