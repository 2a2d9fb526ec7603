//! Durations as a user writes them: `2h`, `30m`, `90s`, `1h30m`, `1.5h`, `250ms` or
//! plain seconds (`--duration`, `--stall-for`, the soak's `KIND=EVERY` and `KIND@TIME`).

use anyhow::{anyhow, bail, Result};

/// `2h`, `30m`, `90s`, `1h30m`, `1.5h`, `250ms` or plain seconds.
pub fn parse_duration(s: &str) -> Result<f64> {
    let t = s.trim();
    if t.is_empty() {
        bail!("empty duration");
    }
    if let Ok(v) = t.parse::<f64>() {
        return check_secs(s, v);
    }
    let mut total = 0.0;
    let mut rest = t;
    while !rest.is_empty() {
        let num_len = rest
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .ok_or_else(|| anyhow!("duration `{s}`: `{rest}` has no unit (h, m, s or ms)"))?;
        if num_len == 0 {
            bail!("duration `{s}`: expected a number before `{rest}`");
        }
        let v: f64 = rest[..num_len]
            .parse()
            .map_err(|_| anyhow!("duration `{s}`: bad number `{}`", &rest[..num_len]))?;
        rest = &rest[num_len..];
        let unit_len = rest
            .find(|c: char| c.is_ascii_digit() || c == '.')
            .unwrap_or(rest.len());
        let scale = match &rest[..unit_len] {
            "h" => 3600.0,
            "m" | "min" => 60.0,
            "s" => 1.0,
            "ms" => 1e-3,
            u => bail!("duration `{s}`: unknown unit `{u}` (h, m, s or ms)"),
        };
        total += v * scale;
        rest = &rest[unit_len..];
    }
    check_secs(s, total)
}

fn check_secs(s: &str, v: f64) -> Result<f64> {
    if !v.is_finite() || v < 0.0 {
        bail!("duration `{s}` must be a finite number of seconds >= 0");
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_parse_with_units() {
        assert_eq!(parse_duration("2h").unwrap(), 7200.0);
        assert_eq!(parse_duration("30m").unwrap(), 1800.0);
        assert_eq!(parse_duration("90s").unwrap(), 90.0);
        assert_eq!(parse_duration("1h30m").unwrap(), 5400.0);
        assert_eq!(parse_duration("1.5h").unwrap(), 5400.0);
        assert_eq!(parse_duration("250ms").unwrap(), 0.25);
        assert_eq!(parse_duration("42").unwrap(), 42.0);
        for bad in ["", "h", "2x", "-3", "1h-2m", "inf", "3 s"] {
            assert!(parse_duration(bad).is_err(), "{bad} should be rejected");
        }
    }
}
