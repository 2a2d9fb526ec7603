//! Scenario TOML text in and out: parsing with `--set` overrides, the key and line of
//! an error, and the resolved text written back.

use super::{Scenario, ScenarioError, ScenarioFile, R};

impl Scenario {
    /// Parse and validate TOML text, with `overrides` (`key=value`, TOML values,
    /// bare words taken as strings) applied first.
    pub fn parse(src: &str, overrides: &[String]) -> R<Scenario> {
        let mut table: toml::Table = toml::from_str(src).map_err(|e| toml_error(&e, src))?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        let text = if overrides.is_empty() {
            src.to_string()
        } else {
            table.to_string()
        };
        let file: ScenarioFile = toml::from_str(&text).map_err(|e| toml_error(&e, &text))?;
        Scenario::from_file(file).map_err(|mut e| {
            if let Some(k) = &e.key {
                e.line = locate(&text, k);
            }
            e
        })
    }

    /// The scenario as TOML with every drawn value written out: parsing it gives
    /// back this scenario exactly.
    pub fn resolved_toml(&self) -> String {
        toml::to_string(&self.file).expect("a ScenarioFile always serialises")
    }
}

fn toml_error(e: &toml::de::Error, src: &str) -> ScenarioError {
    let start = e.span().map(|s| s.start.min(src.len()));
    ScenarioError {
        key: start.and_then(|at| key_at(src, at)),
        line: start.map(|at| src[..at].matches('\n').count() + 1),
        message: e.message().trim().to_string(),
    }
}

/// The dotted key (`table.key`) of the `key = value` line holding byte `at`, if it is one.
fn key_at(src: &str, at: usize) -> Option<String> {
    let line_start = src[..at].rfind('\n').map_or(0, |i| i + 1);
    let line = src[line_start..].lines().next().unwrap_or("");
    let (key, _) = line.split_once('=')?;
    let key = key.trim().trim_matches('"');
    if key.is_empty() || key.starts_with('[') || key.starts_with('#') {
        return None;
    }
    let table = src[..line_start].lines().rev().find_map(|l| {
        let l = l.trim();
        (l.starts_with('[') && !l.starts_with("[["))
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    });
    Some(match table {
        Some(t) if !t.is_empty() => format!("{t}.{key}"),
        _ => key.to_string(),
    })
}

/// Apply `a.b=value` to the table; the value is TOML, or a bare string.
fn apply_override(table: &mut toml::Table, o: &str) -> R<()> {
    let (key, value) = o.split_once('=').ok_or_else(|| ScenarioError {
        key: None,
        line: None,
        message: format!("--set `{o}`: expected key=value"),
    })?;
    let (key, value) = (key.trim(), value.trim());
    let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(ScenarioError {
            key: None,
            line: None,
            message: format!("--set `{o}`: bad key `{key}`"),
        });
    }
    let mut t = table;
    for p in &parts[..parts.len() - 1] {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| ScenarioError::at(key, format!("--set: `{p}` is not a table")))?;
    }
    let last = parts[parts.len() - 1];
    // Setting one of two mutually exclusive keys replaces the other.
    for (a, b) in [
        ("positions", "count"),
        ("velocities", "velocity_box"),
        ("shape", "offsets"),
    ] {
        if last == a {
            t.remove(b);
        } else if last == b {
            t.remove(a);
        }
    }
    t.insert(last.to_string(), parsed);
    Ok(())
}

/// The 1-based line where `path` (`table.key` or `key`) is set in `src`, if found.
fn locate(src: &str, path: &str) -> Option<usize> {
    let (table, key) = match path.rsplit_once('.') {
        Some((t, k)) => (t, k),
        None => ("", path),
    };
    let mut current = String::new();
    let mut table_line = None;
    for (i, line) in src.lines().enumerate() {
        let l = line.trim();
        if let Some(h) = l.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
            current = h.trim().to_string();
            if current == path {
                table_line = Some(i + 1);
            }
            continue;
        }
        if current == table {
            if let Some(rest) = l.strip_prefix(key) {
                if rest.trim_start().starts_with('=') {
                    return Some(i + 1);
                }
            }
        }
    }
    table_line
}
