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

/// The cause of the last failure [`exit_code`] printed into `log` (a process's stderr, as
/// its log file keeps it beside its timestamped log lines): what follows `<who>: error: `
/// on the last line that has it, `<who>` holding no `:`.
pub fn last_error(log: &str) -> Option<&str> {
    log.lines().rev().find_map(|line| {
        let (who, cause) = line.split_once(": error: ")?;
        (!who.is_empty() && !who.contains(':')).then_some(cause.trim())
    })
}

#[cfg(test)]
mod tests {
    use super::last_error;

    #[test]
    fn the_last_printed_failure_is_found_among_the_log_lines() {
        let log = "2026-12-24T00:40:54.638546Z  WARN the world is more than a tick behind: skipping\n\
                   2026-12-24T00:40:55.640000Z ERROR swarm_world: error: in a log line, not printed\n\
                   swarm-agent 3: error: an older one\n\
                   swarm-world: error: this machine cannot hold 100000 Hz\n\
                   2026-12-24T00:40:55.700000Z  INFO cleaned\n";
        assert_eq!(last_error(log), Some("this machine cannot hold 100000 Hz"));
        assert_eq!(
            last_error("swarm-agent 3: error: opening: no such service\n"),
            Some("opening: no such service")
        );
        assert_eq!(last_error("2026-12-24T00:40:55Z ERROR x: error: y\n"), None);
        assert_eq!(last_error(""), None);
    }
}
