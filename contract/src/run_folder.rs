//! Formatting of the run folder's rows (no file access: callers write the text).
//! Floats use Rust's shortest round-trip form, so they parse back to the same f64.

use shared::control::RefState;
use shared::metrics::TickMetrics;
use shared::Vec3;
use std::fmt::Write;

pub const TRAJECTORY_HEADER: &str = "tick,t,agent,x,y,z,vx,vy,vz,ux,uy,uz";
pub const REFERENCE_HEADER: &str = "tick,t,x,y,z,vx,vy,vz,fx,fy,fz";
pub const METRICS_HEADER: &str =
    "tick,t,min_distance,laplacian_rank,lambda2,max_velocity_error,max_formation_error,energy";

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

