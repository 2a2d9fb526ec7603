//! Reading each file of a run folder into its table, checking columns, tick order and
//! consistency; a torn last line (a run killed mid-write) is dropped with a warning.

use super::*;
use crate::csv::{read_bytes, split_lines, Fields, Table};
use crate::error::ReadError;
use std::path::Path;

pub(super) fn read_scenario(path: &Path) -> Result<Scenario, ReadError> {
    let bytes = read_bytes(path)?;
    let text = String::from_utf8(bytes).map_err(|_| ReadError::Toml {
        path: path.to_path_buf(),
        message: "not valid UTF-8".into(),
    })?;
    let root: toml::Value = toml::from_str(&text).map_err(|e| ReadError::Toml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let key_error = |key: &str, message: String| ReadError::Key {
        path: path.to_path_buf(),
        key: key.into(),
        message,
    };

    let body_radius =
        positive(path, &root, &["agent.body_radius", "body_radius"])?.ok_or_else(|| {
            key_error(
                "agent.body_radius",
                "missing (expected a positive number, r_in in m)".into(),
            )
        })?;
    let sensing_radius = positive(path, &root, &["agent.sensing_radius", "sensing_radius"])?
        .ok_or_else(|| {
            key_error(
                "agent.sensing_radius",
                "missing (expected a positive number, R in m)".into(),
            )
        })?;
    let avoidance_radius = positive(path, &root, &["agent.avoidance_radius", "avoidance_radius"])?;
    let dt = positive(path, &root, &["run.dt", "dt"])?;

    let offsets = match lookup(&root, "formation.offsets") {
        None => Vec::new(),
        Some(value) => parse_offsets(value).map_err(|m| key_error("formation.offsets", m))?,
    };
    let dimensions = match lookup(&root, "dimensions").or_else(|| lookup(&root, "run.dimensions")) {
        Some(toml::Value::Integer(d @ (2 | 3))) => *d as usize,
        Some(other) => {
            return Err(key_error(
                "dimensions",
                format!("`{other}` is not valid (expected 2 or 3)"),
            ))
        }
        // Loose fallback: the offsets say it.
        None => match offsets.iter().any(|o| o[2] != 0.0) {
            true => 3,
            false => 2,
        },
    };
    Ok(Scenario {
        dimensions,
        body_radius,
        avoidance_radius,
        sensing_radius,
        offsets,
        dt,
        text,
    })
}

pub(super) fn lookup<'v>(root: &'v toml::Value, dotted: &str) -> Option<&'v toml::Value> {
    dotted.split('.').try_fold(root, |v, part| v.get(part))
}

/// The first of `keys` present, as a positive finite number.
pub(super) fn positive(
    path: &Path,
    root: &toml::Value,
    keys: &[&str],
) -> Result<Option<f64>, ReadError> {
    for key in keys {
        let Some(value) = lookup(root, key) else {
            continue;
        };
        let number = match value {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            _ => f64::NAN,
        };
        if !(number.is_finite() && number > 0.0) {
            return Err(ReadError::Key {
                path: path.to_path_buf(),
                key: (*key).into(),
                message: format!("`{value}` is not valid (expected a positive number)"),
            });
        }
        return Ok(Some(number));
    }
    Ok(None)
}

pub(super) fn parse_offsets(value: &toml::Value) -> Result<Vec<[f64; 3]>, String> {
    let rows = value
        .as_array()
        .ok_or("expected an array of [x, y] or [x, y, z] arrays")?;
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let bad = || format!("entry {i} `{row}` is not [x, y] or [x, y, z] of numbers");
            let items = row.as_array().ok_or_else(bad)?;
            if !(2..=3).contains(&items.len()) {
                return Err(bad());
            }
            let mut out = [0.0; 3];
            for (slot, item) in out.iter_mut().zip(items) {
                *slot = match item {
                    toml::Value::Float(f) if f.is_finite() => *f,
                    toml::Value::Integer(n) => *n as f64,
                    _ => return Err(bad()),
                };
            }
            Ok(out)
        })
        .collect()
}

// -------------------------------------------------------------- trajectory

pub(super) fn read_trajectory(
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Trajectory, ReadError> {
    let bytes = read_bytes(path)?;
    let table = Table::parse(path, &bytes)?;
    note_torn(path, table.torn, warnings);
    let [c_tick, c_t, c_agent] = table.columns(["tick", "t", "agent"])?;
    let cx = table.columns(["x", "y", "z"])?;
    let cv = table.columns(["vx", "vy", "vz"])?;
    let cu = table.columns(["ux", "uy", "uz"])?;

    let inconsistent = |line: usize, message: String| ReadError::Inconsistent {
        path: path.to_path_buf(),
        line,
        message,
    };

    /// One parsed line of the tick being collected.
    struct Row {
        agent: usize,
        line: usize,
        t: f64,
        x: [f64; 3],
        v: [f64; 3],
        u: [f64; 3],
    }

    let mut out = Trajectory::default();
    let mut group: Vec<Row> = Vec::new();
    let mut group_tick: Option<(u64, usize)> = None;
    let mut agents: Option<usize> = None;

    // Moves a finished tick into `out`, checking it has every agent once.
    let flush = |group: &mut Vec<Row>,
                 tick: u64,
                 agents: &mut Option<usize>,
                 out: &mut Trajectory|
     -> Result<(), ReadError> {
        let n = *agents.get_or_insert(group.len());
        if group.len() != n {
            let line = group.last().map_or(0, |g| g.line);
            return Err(inconsistent(
                line,
                format!(
                    "tick {tick} has {} rows, expected one per agent ({n})",
                    group.len()
                ),
            ));
        }
        group.sort_by_key(|g| g.agent);
        for (expected, row) in group.iter().enumerate() {
            if row.agent != expected {
                return Err(inconsistent(
                    row.line,
                    format!(
                        "tick {tick}: agent ids must be 0..{} once each, found {} (duplicate or out of range)",
                        n - 1,
                        row.agent
                    ),
                ));
            }
        }
        out.ticks.push(tick);
        out.t.push(group[0].t);
        for row in group.drain(..) {
            out.x.push(row.x);
            out.v.push(row.v);
            out.u.push(row.u);
        }
        Ok(())
    };

    for line in &table.rows {
        let f = table.fields(line)?;
        let tick = f.u64(c_tick)?;
        let t = f.finite(c_t)?;
        let agent = f.u64(c_agent)? as usize;
        let row = Row {
            agent,
            line: line.number,
            t,
            x: f.vec3(cx)?,
            v: f.vec3(cv)?,
            u: f.vec3(cu)?,
        };
        match group_tick {
            Some((current, _)) if current == tick => {}
            Some((current, _)) if tick < current => {
                return Err(inconsistent(
                    line.number,
                    format!("tick {tick} after tick {current} (ticks must ascend)"),
                ))
            }
            Some((current, _)) => {
                flush(&mut group, current, &mut agents, &mut out)?;
                group_tick = Some((tick, line.number));
            }
            None => group_tick = Some((tick, line.number)),
        }
        if let Some(n) = agents {
            if agent >= n {
                return Err(inconsistent(
                    line.number,
                    format!(
                        "agent {agent} out of range (the first tick has agents 0..{})",
                        n - 1
                    ),
                ));
            }
        }
        group.push(row);
    }
    if let Some((tick, first_line)) = group_tick {
        // The final tick may be short if the writer was killed.
        let complete = agents.is_none_or(|n| group.len() == n);
        if complete {
            flush(&mut group, tick, &mut agents, &mut out)?;
        } else {
            warnings.push(format!(
                "{}:{first_line}: last tick {tick} is incomplete ({} of {} agents); dropped",
                path.display(),
                group.len(),
                agents.unwrap_or(0)
            ));
        }
    }
    out.agents = agents.unwrap_or(0);
    if out.is_empty() || out.agents == 0 {
        return Err(ReadError::NoData {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// Checks that `tick` follows `previous` strictly.
pub(super) fn ascending(
    path: &Path,
    line: usize,
    previous: Option<&u64>,
    tick: u64,
) -> Result<(), ReadError> {
    match previous {
        Some(&p) if tick <= p => Err(ReadError::Inconsistent {
            path: path.to_path_buf(),
            line,
            message: format!("tick {tick} after tick {p} (ticks must strictly ascend)"),
        }),
        _ => Ok(()),
    }
}

/// Reads a per-tick table (reference, metrics, safety): its torn last line noted, the
/// `tick` and `t` columns checked (ticks strictly ascending, t finite), and `row` given
/// each line's tick, t and fields with the indices of `columns`.
fn each_tick<const N: usize>(
    path: &Path,
    bytes: &[u8],
    warnings: &mut Vec<String>,
    columns: [&str; N],
    mut row: impl FnMut(u64, f64, &Fields, &[usize; N]) -> Result<(), ReadError>,
) -> Result<(), ReadError> {
    let table = Table::parse(path, bytes)?;
    note_torn(path, table.torn, warnings);
    let [c_tick, c_t] = table.columns(["tick", "t"])?;
    let c = table.columns(columns)?;
    let mut last = None;
    for line in &table.rows {
        let f = table.fields(line)?;
        let tick = f.u64(c_tick)?;
        ascending(path, line.number, last.as_ref(), tick)?;
        last = Some(tick);
        row(tick, f.finite(c_t)?, &f, &c)?;
    }
    Ok(())
}

pub(super) fn read_reference(
    path: &Path,
    bytes: &[u8],
    warnings: &mut Vec<String>,
) -> Result<Reference, ReadError> {
    let mut out = Reference::default();
    each_tick(
        path,
        bytes,
        warnings,
        ["x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz"],
        |tick, t, f, &[x, y, z, vx, vy, vz, fx, fy, fz]| {
            let (x, v, fr) = (
                f.vec3([x, y, z])?,
                f.vec3([vx, vy, vz])?,
                f.vec3([fx, fy, fz])?,
            );
            out.ticks.push(tick);
            out.t.push(t);
            out.x.push(x);
            out.v.push(v);
            out.f.push(fr);
            Ok(())
        },
    )?;
    Ok(out)
}

pub(super) fn read_metrics(
    path: &Path,
    bytes: &[u8],
    warnings: &mut Vec<String>,
) -> Result<Metrics, ReadError> {
    let mut out = Metrics::default();
    each_tick(
        path,
        bytes,
        warnings,
        [
            "min_distance",
            "laplacian_rank",
            "lambda2",
            "max_velocity_error",
            "max_formation_error",
            "energy",
        ],
        |tick, t, f, &[c_min, c_rank, c_l2, c_ve, c_fe, c_e]| {
            let row = (
                f.f64(c_min)?,
                f.count(c_rank)?,
                f.f64(c_l2)?,
                f.f64(c_ve)?,
                f.f64(c_fe)?,
                f.f64(c_e)?,
            );
            out.ticks.push(tick);
            out.t.push(t);
            out.min_distance.push(row.0);
            out.laplacian_rank.push(row.1);
            out.lambda2.push(row.2);
            out.max_velocity_error.push(row.3);
            out.max_formation_error.push(row.4);
            out.energy.push(row.5);
            Ok(())
        },
    )?;
    Ok(out)
}

pub(super) fn read_safety(
    path: &Path,
    bytes: &[u8],
    warnings: &mut Vec<String>,
) -> Result<Safety, ReadError> {
    let mut out = Safety::default();
    each_tick(
        path,
        bytes,
        warnings,
        [
            "max_correction",
            "mean_correction",
            "active_constraints",
            "infeasible_agents",
        ],
        |tick, t, f, &[c_max, c_mean, c_active, c_infeasible]| {
            let row = (
                f.finite(c_max)?,
                f.finite(c_mean)?,
                f.u64(c_active)?,
                f.u64(c_infeasible)?,
            );
            out.ticks.push(tick);
            out.t.push(t);
            out.max_correction.push(row.0);
            out.mean_correction.push(row.1);
            out.active_constraints.push(row.2);
            out.infeasible_agents.push(row.3);
            Ok(())
        },
    )?;
    Ok(out)
}

pub(super) fn read_events(
    path: &Path,
    bytes: &[u8],
    warnings: &mut Vec<String>,
) -> Result<Vec<Event>, ReadError> {
    let lines = split_lines(path, bytes)?;
    note_torn(path, lines.torn, warnings);
    let mut events = Vec::with_capacity(lines.lines.len());
    for line in &lines.lines {
        let bad = |message: String| ReadError::Json {
            path: path.to_path_buf(),
            line: line.number,
            message,
        };
        let value: serde_json::Value =
            serde_json::from_str(line.text).map_err(|e| bad(format!("not JSON: {e}")))?;
        let serde_json::Value::Object(json) = value else {
            return Err(bad("expected a JSON object".into()));
        };
        let kind = json
            .get("kind")
            .and_then(|k| k.as_str())
            .ok_or_else(|| bad("missing string key \"kind\"".into()))?
            .to_string();
        let tick = json
            .get("tick")
            .and_then(|k| k.as_u64())
            .ok_or_else(|| bad("missing unsigned integer key \"tick\"".into()))?;
        let t = json
            .get("t")
            .and_then(|k| k.as_f64())
            .filter(|t| t.is_finite())
            .ok_or_else(|| bad("missing number key \"t\"".into()))?;
        let index = |key: &str| json.get(key).and_then(|v| v.as_u64()).map(|v| v as usize);
        let pair = index("i").zip(index("j"));
        let distance = json.get("distance").and_then(|v| v.as_f64());
        events.push(Event {
            kind,
            tick,
            t,
            pair,
            distance,
            json,
        });
    }
    events.sort_by_key(|e| e.tick);
    Ok(events)
}
