//! Thinning long series before they are drawn.
//!
//! Owns the two reductions the figures use: min-max decimation for time series
//! (keeps every peak and dip, so a brief near-contact in a distance plot is not
//! lost) and a plain stride for spatial paths, which are smooth.

/// Upper bound on the points of one drawn line.
pub(crate) const MAX_POINTS: usize = 4000;

/// Indices into `y` to draw: all of them if there are at most `max_points`,
/// else the first, the last, and the minimum and maximum of each of
/// `max_points / 2` equal buckets, in ascending order. Non-finite values are
/// never chosen as extremes but are not dropped from a short series.
pub(crate) fn minmax_indices(y: &[f64], max_points: usize) -> Vec<usize> {
    let n = y.len();
    if n <= max_points.max(4) {
        return (0..n).collect();
    }
    let buckets = (max_points / 2).max(1);
    let mut out = Vec::with_capacity(2 * buckets + 2);
    out.push(0);
    for b in 0..buckets {
        let lo = b * n / buckets;
        let hi = ((b + 1) * n / buckets).max(lo + 1);
        let mut min: Option<usize> = None;
        let mut max: Option<usize> = None;
        for (i, v) in y.iter().enumerate().take(hi).skip(lo) {
            if !v.is_finite() {
                continue;
            }
            if min.is_none_or(|m| *v < y[m]) {
                min = Some(i);
            }
            if max.is_none_or(|m| *v > y[m]) {
                max = Some(i);
            }
        }
        if let (Some(a), Some(b)) = (min, max) {
            let (first, second) = if a <= b { (a, b) } else { (b, a) };
            out.push(first);
            if second != first {
                out.push(second);
            }
        }
    }
    out.push(n - 1);
    out.dedup();
    out
}

/// Every `stride`-th index of `0..n` so that at most about `max_points`
/// remain, always ending with `n - 1`.
pub(crate) fn stride_indices(n: usize, max_points: usize) -> Vec<usize> {
    if n == 0 {
        return Vec::new();
    }
    let stride = n.div_ceil(max_points.max(2) - 1).max(1);
    let mut out: Vec<usize> = (0..n).step_by(stride).collect();
    if out.last() != Some(&(n - 1)) {
        out.push(n - 1);
    }
    out
}

/// `(t, y)` points of a series after min-max decimation, finite values only.
pub(crate) fn series(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    minmax_indices(y, MAX_POINTS)
        .into_iter()
        .filter(|&i| y[i].is_finite() && t[i].is_finite())
        .map(|i| (t[i], y[i]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_series_is_untouched() {
        assert_eq!(minmax_indices(&[1.0, 2.0, 3.0], 10), vec![0, 1, 2]);
    }

    #[test]
    fn long_series_keeps_extremes_and_is_bounded() {
        let mut y: Vec<f64> = (0..100_000).map(|i| (i as f64 * 0.001).sin()).collect();
        y[54_321] = -10.0;
        y[77_777] = 10.0;
        let idx = minmax_indices(&y, 1000);
        assert!(idx.len() <= 1002, "{}", idx.len());
        assert!(idx.contains(&54_321) && idx.contains(&77_777));
        assert!(idx.windows(2).all(|w| w[0] < w[1]));
        assert_eq!((idx[0], *idx.last().unwrap()), (0, 99_999));
    }

    #[test]
    fn stride_ends_at_last_and_is_bounded() {
        let idx = stride_indices(10_001, 4000);
        assert!(idx.len() <= 4001);
        assert_eq!(*idx.last().unwrap(), 10_000);
        assert_eq!(stride_indices(3, 4000), vec![0, 1, 2]);
    }
}
