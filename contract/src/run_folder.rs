//! The run folder's files: their names, the CSV columns, and the formatting of rows
//! (no file access here: the world's writer writes the text; viz and the soak check
//! read it back by these names). Floats use Rust's shortest round-trip form, so they
//! parse back to the same f64.

use shared::control::RefState;
use shared::metrics::TickMetrics;
use shared::Vec3;
use std::fmt::Write;

use std::path::{Path, PathBuf};

/// The resolved scenario: `swarm sim DIR/scenario.toml` repeats the run exactly.
pub const SCENARIO_FILE: &str = "scenario.toml";
/// One JSON object a line: [`crate::events::Event`].
pub const EVENTS_FILE: &str = "events.jsonl";
/// [`crate::summary::Summary`], written atomically at the end.
pub const SUMMARY_FILE: &str = "summary.json";
/// Multi-process runs: every process that took part ([`crate::summary::ProcessInfo`]).
pub const PROCESSES_FILE: &str = "processes.json";
/// Multi-process runs: one log per process (`world.log`, `navigator.log`, `agent-<i>.log`).
pub const LOGS_DIR: &str = "logs";
/// Multi-process runs: the run's iceoryx2 config (prefix and root path) as TOML. Under
/// `config/` because iceoryx2 0.10 reads `config/iceoryx2.toml` of the working directory
/// first: `cd RUN_DIR && iox2 service list` lists the run's services.
pub const IOX2_CONFIG_FILE: &str = "config/iceoryx2.toml";
/// A run over hosts: what the links added, measured by host 0's link
/// ([`crate::bench::LinkLatency`]), written when it ends.
pub const LINK_LATENCY_FILE: &str = "link-latency.json";

/// A CSV file of the run folder: its name and its header line, the column names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Csv {
    pub name: &'static str,
    pub header: &'static str,
}

impl Csv {
    /// The column names, in order.
    pub fn columns(&self) -> impl Iterator<Item = &'static str> {
        self.header.split(',')
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns().position(|c| c == name)
    }

    /// The number of columns.
    pub fn width(&self) -> usize {
        self.columns().count()
    }

    /// The file in run folder `dir`.
    pub fn path(&self, dir: &Path) -> PathBuf {
        dir.join(self.name)
    }
}

/// The state at each recorded tick and the command computed from it, one row per agent.
pub const TRAJECTORY: Csv = Csv {
    name: "trajectory.csv",
    header: "tick,t,agent,x,y,z,vx,vy,vz,ux,uy,uz",
};
/// The navigator's `x_r, v_r, f_r` at each recorded tick.
pub const REFERENCE: Csv = Csv {
    name: "reference.csv",
    header: "tick,t,x,y,z,vx,vy,vz,fx,fy,fz",
};
/// The figures of each recorded tick ([`TickMetrics`]).
pub const METRICS: Csv = Csv {
    name: "metrics.csv",
    header:
        "tick,t,min_distance,laplacian_rank,lambda2,max_velocity_error,max_formation_error,energy",
};
/// With `control.safety = "cbf"` only: the filter's figures at each recorded tick
/// ([`SafetyTick`]).
pub const SAFETY: Csv = Csv {
    name: "safety.csv",
    header: "tick,t,max_correction,mean_correction,active_constraints,infeasible_agents",
};
pub const TRAJECTORY_HEADER: &str = TRAJECTORY.header;
pub const REFERENCE_HEADER: &str = REFERENCE.header;
pub const METRICS_HEADER: &str = METRICS.header;

/// One recorded tick: the state at the tick and the commands computed from it.
#[derive(Debug, Clone, Copy)]
pub struct TickRecord<'a> {
    pub tick: u64,
    pub t: f64,
    pub x: &'a [Vec3],
    pub v: &'a [Vec3],
    pub u: &'a [Vec3],
    pub reference: &'a RefState,
    pub metrics: &'a TickMetrics,
    /// The safety filter's figures, with `control.safety = "cbf"` only.
    pub safety: Option<&'a SafetyTick>,
}

/// The safety filter's figures of one tick, over the agents' reports.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyTick {
    pub tick: u64,
    pub t: f64,
    /// Largest and mean `|u - u_nominal|` over the agents, m/s^2.
    pub max_correction: f64,
    pub mean_correction: f64,
    /// Constraints binding at the agents' commands, summed over the agents.
    pub active_constraints: u64,
    /// Agents whose solve was infeasible.
    pub infeasible_agents: u64,
}

/// Appends the `safety.csv` line.
pub fn safety_row(buf: &mut String, s: &SafetyTick) {
    let _ = writeln!(
        buf,
        "{},{},{},{},{},{}",
        s.tick, s.t, s.max_correction, s.mean_correction, s.active_constraints, s.infeasible_agents
    );
}

fn v3(buf: &mut String, v: &Vec3) {
    let _ = write!(buf, ",{},{},{}", v.x, v.y, v.z);
}

/// Appends one `trajectory.csv` line per agent.
pub fn trajectory_rows(buf: &mut String, r: &TickRecord<'_>) {
    for i in 0..r.x.len() {
        let _ = write!(buf, "{},{},{}", r.tick, r.t, i);
        v3(buf, &r.x[i]);
        v3(buf, &r.v[i]);
        v3(buf, &r.u[i]);
        buf.push('\n');
    }
}

/// Appends the `reference.csv` line.
pub fn reference_row(buf: &mut String, r: &TickRecord<'_>) {
    let _ = write!(buf, "{},{}", r.tick, r.t);
    v3(buf, &r.reference.x);
    v3(buf, &r.reference.v);
    v3(buf, &r.reference.f);
    buf.push('\n');
}

/// Appends the `metrics.csv` line.
pub fn metrics_row(buf: &mut String, r: &TickRecord<'_>) {
    let m = r.metrics;
    let _ = writeln!(
        buf,
        "{},{},{},{},{},{},{},{}",
        r.tick,
        r.t,
        m.min_distance,
        m.laplacian_rank,
        m.lambda2,
        m.max_velocity_error,
        m.max_formation_error,
        m.energy
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_has_as_many_fields_as_its_header() {
        let x = [Vec3::new(1.0, 2.0, 0.0), Vec3::new(0.5, -1.0, 0.0)];
        let v = [Vec3::new(0.1, 0.2, 0.0), Vec3::zeros()];
        let u = [Vec3::zeros(), Vec3::new(1e-300, f64::MAX, 0.0)];
        let reference = RefState {
            x: Vec3::zeros(),
            v: Vec3::new(1.0, 0.0, 0.0),
            f: Vec3::zeros(),
        };
        let metrics = TickMetrics {
            min_distance: 1.25,
            laplacian_rank: 1,
            lambda2: 0.5,
            max_velocity_error: 0.0,
            max_formation_error: 2.0,
            energy: 3.0,
        };
        let r = TickRecord {
            tick: 3,
            t: 0.03,
            x: &x,
            v: &v,
            u: &u,
            reference: &reference,
            metrics: &metrics,
            safety: None,
        };
        let mut buf = String::new();
        for (csv, rows, write) in [
            (
                TRAJECTORY,
                2,
                trajectory_rows as fn(&mut String, &TickRecord<'_>),
            ),
            (REFERENCE, 1, reference_row),
            (METRICS, 1, metrics_row),
        ] {
            buf.clear();
            write(&mut buf, &r);
            assert_eq!(buf.lines().count(), rows, "{}", csv.name);
            for line in buf.lines() {
                assert_eq!(line.split(',').count(), csv.width(), "{}: {line}", csv.name);
            }
        }
        buf.clear();
        let st = SafetyTick {
            tick: 3,
            t: 0.03,
            max_correction: 2.5,
            mean_correction: 0.25,
            active_constraints: 4,
            infeasible_agents: 1,
        };
        safety_row(&mut buf, &st);
        assert_eq!(buf, "3,0.03,2.5,0.25,4,1\n");
        assert_eq!(buf.trim_end().split(',').count(), SAFETY.width());
        assert_eq!(TRAJECTORY.column("ux"), Some(9));
        assert_eq!(METRICS.column("energy"), Some(7));
        // Shortest round-trip form: the numbers parse back to the same f64.
        buf.clear();
        trajectory_rows(&mut buf, &r);
        let last: Vec<f64> = buf
            .lines()
            .nth(1)
            .unwrap()
            .split(',')
            .map(|f| f.parse().unwrap())
            .collect();
        assert_eq!(last[10], f64::MAX);
        assert_eq!(last[9], 1e-300);
    }
}
