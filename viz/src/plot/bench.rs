//! The figures of `swarm bench`: tick-latency percentiles against the number of
//! agents (with the compute floor and the floor bound), and the latency distribution
//! of every configuration (percentile spectrum, HdrHistogram style). Both axes of
//! latency are logarithmic: the spread between p50 and the maximum is decades wide.

use std::path::{Path, PathBuf};

use anyhow::bail;
use plotters::prelude::*;

use super::{agent_color, builder, dash, line, render, side_legend, split_legend, titled, Entry};

/// One configuration's percentiles at each agent count.
pub struct PercentileSeries {
    pub label: String,
    /// `(n, p50_us, p99_us, p999_us)`, ascending n.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// One configuration's latency distribution.
pub struct Distribution {
    pub label: String,
    /// `(quantile in [0, 1], latency_us)`, ascending quantile.
    pub curve: Vec<(f64, f64)>,
}

fn log10_label(v: &f64) -> String {
    let x = 10f64.powf(*v);
    if x >= 1.0 {
        format!("{x:.0}")
    } else {
        format!("{x:.2}")
    }
}

fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let (lo, hi) = (lo.log10().floor(), hi.log10().ceil());
    if hi > lo {
        lo..hi
    } else {
        lo..lo + 1.0
    }
}

fn lg(v: f64) -> f64 {
    v.max(1e-3).log10()
}

/// Tick latency p50 (solid) and p99 (dashed) against n, with the compute floor
/// and the floor bound `compute + 1.5 n one-way IPC`. Writes `out` and returns it.
pub fn plot_percentiles(
    out: &Path,
    series: &[PercentileSeries],
    compute_floor: &[(f64, f64)],
    floor_bound: &[(f64, f64)],
) -> anyhow::Result<PathBuf> {
    if series.iter().all(|s| s.points.is_empty()) {
        bail!("plot_percentiles: no configuration has a measured point");
    }
    let ns = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .chain(compute_floor.iter().map(|p| p.0));
    let (nlo, nhi) = ns.fold((f64::INFINITY, 0f64), |(a, b), v| (a.min(v), b.max(v)));
    let x = if nhi > nlo {
        lg(nlo) - 0.05..lg(nhi) + 0.05
    } else {
        lg(nlo) - 0.5..lg(nlo) + 0.5
    };
    let y = log_range(
        series
            .iter()
            .flat_map(|s| s.points.iter().flat_map(|p| [p.1, p.2, p.3]))
            .chain(compute_floor.iter().map(|p| p.1))
            .chain(floor_bound.iter().map(|p| p.1)),
    );
    render(out, |root| {
        let body = titled(
            root,
            "swarm bench — tick latency against the number of agents",
        )?;
        let (main, strip) = split_legend(&body);
        let mut c = builder(&main, "p50 solid, p99 dashed, p99.9 dotted (log-log)")
            .build_cartesian_2d(x.clone(), y.clone())?;
        c.configure_mesh()
            .x_desc("agents n")
            .y_desc("tick latency (us)")
            .label_style((super::FONT, super::TICK_SIZE))
            .axis_desc_style((super::FONT, super::AXIS_DESC_SIZE))
            .light_line_style(RGBColor(232, 232, 232))
            .x_label_formatter(&log10_label)
            .y_label_formatter(&log10_label)
            .draw()?;
        let mut entries = Vec::new();
        for (k, s) in series.iter().enumerate() {
            let color = agent_color(k);
            let pick = |f: fn(&(f64, f64, f64, f64)) -> f64| -> Vec<(f64, f64)> {
                s.points.iter().map(|p| (lg(p.0), lg(f(p)))).collect()
            };
            line(&mut c, pick(|p| p.1), color, 3, None)?;
            line(&mut c, pick(|p| p.2), dash(color), 2, None)?;
            c.draw_series(
                pick(|p| p.3)
                    .into_iter()
                    .map(|q| Circle::new(q, 4, color.filled())),
            )?;
            c.draw_series(
                pick(|p| p.1)
                    .into_iter()
                    .map(|q| Circle::new(q, 6, color.filled())),
            )?;
            entries.push(Entry::solid(s.label.clone(), color));
        }
        let floor: Vec<(f64, f64)> = compute_floor.iter().map(|p| (lg(p.0), lg(p.1))).collect();
        line(&mut c, floor, BLACK, 2, None)?;
        entries.push(Entry::solid("compute floor (sim)", BLACK));
        let bound: Vec<(f64, f64)> = floor_bound.iter().map(|p| (lg(p.0), lg(p.1))).collect();
        let grey = RGBColor(120, 120, 120);
        line(&mut c, bound, dash(grey), 2, None)?;
        entries.push(Entry::dashed("target: compute + 1.5 n IPC", grey));
        side_legend(&strip, &entries)?;
        Ok(())
    })?;
    Ok(out.to_path_buf())
}

/// The latency distribution of every configuration: latency against the percentile,
/// on an axis of `log10(1 / (1 - q))` (0 = p0, 1 = p90, 2 = p99, 3 = p99.9, ...).
pub fn plot_distribution(out: &Path, dists: &[Distribution]) -> anyhow::Result<PathBuf> {
    if dists.iter().all(|d| d.curve.is_empty()) {
        bail!("plot_distribution: no configuration has a measured distribution");
    }
    let xq = |q: f64| (1.0 / (1.0 - q.min(0.999_999))).log10();
    let xmax = dists
        .iter()
        .flat_map(|d| d.curve.iter().map(|p| xq(p.0)))
        .fold(1.0f64, f64::max)
        .ceil();
    let y = log_range(dists.iter().flat_map(|d| d.curve.iter().map(|p| p.1)));
    let pct = |v: &f64| {
        let q = 1.0 - 10f64.powf(-*v);
        format!("{}%", super::tick_label(&(100.0 * q)))
    };
    render(out, |root| {
        let body = titled(root, "swarm bench — tick latency distribution")?;
        let (main, strip) = split_legend(&body);
        let mut c = builder(&main, "percentile spectrum (log latency)")
            .build_cartesian_2d(0.0..xmax, y.clone())?;
        c.configure_mesh()
            .x_desc("percentile")
            .y_desc("tick latency (us)")
            .label_style((super::FONT, super::TICK_SIZE))
            .axis_desc_style((super::FONT, super::AXIS_DESC_SIZE))
            .light_line_style(RGBColor(232, 232, 232))
            .x_labels(xmax as usize + 1)
            .x_label_formatter(&pct)
            .y_label_formatter(&log10_label)
            .draw()?;
        let mut entries = Vec::new();
        for (k, d) in dists.iter().enumerate() {
            let color = agent_color(k);
            let pts: Vec<(f64, f64)> = d.curve.iter().map(|p| (xq(p.0), lg(p.1))).collect();
            line(&mut c, pts, color, 3, None)?;
            entries.push(Entry::solid(d.label.clone(), color));
        }
        side_legend(&strip, &entries)?;
        Ok(())
    })?;
    Ok(out.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_figures_are_written_as_png() {
        let dir = tempfile::tempdir().unwrap();
        let s = vec![PercentileSeries {
            label: "lockstep block".into(),
            points: vec![(6.0, 40.0, 80.0, 120.0), (24.0, 150.0, 300.0, 500.0)],
        }];
        let p = plot_percentiles(
            &dir.path().join("a.png"),
            &s,
            &[(6.0, 3.0), (24.0, 12.0)],
            &[(6.0, 30.0), (24.0, 100.0)],
        )
        .unwrap();
        let d = vec![Distribution {
            label: "x".into(),
            curve: vec![(0.0, 10.0), (0.5, 20.0), (0.99, 50.0), (0.9999, 90.0)],
        }];
        let q = plot_distribution(&dir.path().join("b.png"), &d).unwrap();
        for f in [p, q] {
            let bytes = std::fs::read(&f).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{}", f.display());
            assert!(bytes.len() > 10_000);
        }
    }

    #[test]
    fn empty_input_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let e = plot_distribution(&dir.path().join("b.png"), &[]).unwrap_err();
        assert!(e.to_string().contains("no configuration"), "{e}");
    }
}
