//! After a supervised run (`swarm run`, `swarm soak`): the world's summary completed
//! with what only the launcher knows (the processes, why the run stopped), written back
//! to the run folder, and the exit code the run ends with.

use crate::exit;
use anyhow::Result;
use contract::summary::Summary;
use launch::{read_summary, Ending, Mode, Outcome};
use shared::scenario::Scenario;
use std::path::Path;

/// The run's summary as written to `out/summary.json`, and its exit code; the run's
/// agent processes hosted up to `per_process` agents each.
pub fn finish(
    o: &Outcome,
    out: &Path,
    s: &Scenario,
    mode: Mode,
    per_process: usize,
) -> Result<(Summary, u8)> {
    let mut summary = read_summary(out, s, mode.name());
    summary.processes = Some(o.processes.clone());
    summary.agents_per_process = Some(per_process);
    summary.placement = Some(o.placement.clone());
    summary.kernel_threads_moved = o.kernel_threads_moved.clone();
    if summary.wall_seconds == 0.0 {
        summary.wall_seconds = o.all_stopped.duration_since(o.started).as_secs_f64();
    }
    let code = match &o.ending {
        Ending::Complete => exit::OK,
        Ending::Signalled(sig) => {
            summary.interrupted = Some(true);
            summary.interrupt_reason.get_or_insert(format!(
                "launcher received {}",
                transport::signals::name(*sig)
            ));
            exit::INTERRUPTED
        }
        Ending::Failed(f) => {
            summary.interrupted = Some(true);
            summary.interrupt_reason = Some(f.clone());
            exit::FAILED
        }
    };
    world::record::write_summary(out, &summary)?;
    Ok((summary, code))
}
