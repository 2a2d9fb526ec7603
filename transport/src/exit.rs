//! How a process of a run ends: its exit code, and a failure logged and printed once,
//! named after the process (`swarm-agent 3: error: ...`).

use std::process::ExitCode;

/// The exit code of `result`: its code when it ran to the end, else 1 with the error in the
/// log and on stderr as `<who>: error: <cause chain>`.
pub fn exit_code(who: &str, result: anyhow::Result<u8>) -> ExitCode {
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("{who}: error: {e:#}");
            ExitCode::from(1)
        }
    }
}
