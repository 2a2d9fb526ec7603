//! What /proc says about a process: whether it still exists (the transport's test),
//! its resident memory, and whether it has a handler for a signal.

use nix::sys::signal::Signal;

/// One line's value of /proc/PID/status (`VmRSS:`, `SigCgt:`, ...).
fn status_field(pid: u32, key: &str) -> Option<String> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix(key))
        .map(|v| v.trim().to_string())
}

/// Whether process `pid` exists (a zombie counts as gone): the transport's one test.
pub use transport::process::alive;

/// Resident memory of process `pid` (kB).
pub fn rss_kb(pid: u32) -> Option<u64> {
    status_field(pid, "VmRSS:")?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Whether process `pid` has a handler installed for signal `sig` (`SigCgt`). A freshly
/// started process has none for a moment: SIGUSR1/2 would then kill it.
pub fn catches(pid: u32, sig: Signal) -> bool {
    status_field(pid, "SigCgt:")
        .and_then(|m| u64::from_str_radix(&m, 16).ok())
        .is_some_and(|mask| mask & (1u64 << (sig as i32 - 1)) != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_is_alive_with_memory_and_a_dead_one_is_not() {
        let me = std::process::id();
        assert!(alive(me));
        assert!(rss_kb(me).is_some_and(|kb| kb > 0));
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        assert!(!alive(pid));
        assert_eq!(rss_kb(pid), None);
        assert!(!catches(pid, Signal::SIGUSR1));
    }
}
