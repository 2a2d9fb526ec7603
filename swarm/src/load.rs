//! Turning a SCENARIO argument (built-in name or file path) into a validated `Scenario`.

use crate::cli::ScenarioArgs;
use crate::Failure;
use anyhow::anyhow;
use shared::scenario::{builtin, Scenario, BUILTINS};
use std::path::{Path, PathBuf};

/// The scenario text and a label for messages.
pub fn scenario_text(arg: &str) -> Result<(String, String), Failure> {
    if let Some(t) = builtin(arg) {
        return Ok((t.to_string(), format!("built-in scenario `{arg}`")));
    }
    let p = Path::new(arg);
    if p.exists() {
        let text = launch::scenario_file::read(p).map_err(|e| Failure::bad_input(anyhow!(e)))?;
        return Ok((text, format!("scenario {}", p.display())));
    }
    let names: Vec<&str> = BUILTINS.iter().map(|b| b.0).collect();
    Err(Failure::bad_input(anyhow!(
        "no built-in scenario or file named `{arg}` (built-ins: {})",
        names.join(", ")
    )))
}

/// Parse with overrides; errors name the file, line and key.
pub fn parse(arg: &str, sets: &[String]) -> Result<Scenario, Failure> {
    let (text, label) = scenario_text(arg)?;
    Scenario::parse(&text, sets).map_err(|e| Failure::bad_input(anyhow!("{label}: {e}")))
}

/// Load from the common scenario arguments.
pub fn load(a: &ScenarioArgs) -> Result<Scenario, Failure> {
    parse(&a.scenario, &a.sets())
}

/// `runs/<name>-<utc time>[-k]`, a folder that does not exist yet.
pub fn default_out(kind: &str, name: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let base = format!("runs/{kind}-{name}-{}", utc_stamp(secs));
    let mut p = PathBuf::from(&base);
    let mut k = 1;
    while p.exists() {
        k += 1;
        p = PathBuf::from(format!("{base}-{k}"));
    }
    p
}

/// `YYYYMMDD-HHMMSS` in UTC from Unix seconds (civil-from-days).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_stamp_matches_known_dates() {
        assert_eq!(super::utc_stamp(0), "19700101-000000");
        assert_eq!(super::utc_stamp(1_797_051_600), "20261212-050000");
    }
}
