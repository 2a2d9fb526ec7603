//! What /proc says about a process: whether it still exists (the transport's test),
//! its resident memory and proportional set size, and whether it has a handler for a
//! signal.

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

/// CPU time process `pid` has used so far, in seconds: the time on a CPU of each of its
/// threads (the first field of /proc/PID/task/TID/schedstat, in ns), added up. The
/// clock-tick figures of /proc/PID/stat move in steps of 10 ms, more than a few agents
/// spend in a second; this one is exact, but counts only the threads still there (the
/// processes of a run keep theirs).
pub fn cpu_seconds(pid: u32) -> Option<f64> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let mut ns = 0u64;
    let mut any = false;
    for t in tasks.flatten() {
        // A thread that ended between the listing and the read counts as nothing.
        let Ok(s) = std::fs::read_to_string(t.path().join("schedstat")) else {
            continue;
        };
        ns += s.split_whitespace().next()?.parse::<u64>().ok()?;
        any = true;
    }
    any.then_some(ns as f64 * 1e-9)
}

/// Proportional set size of process `pid` (kB): its private pages plus its share of
/// each shared one (`Pss:` of /proc/PID/smaps_rollup), so that the PSS of the processes
/// of a run adds up to the memory they use together.
pub fn pss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("Pss:"))?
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
    fn cpu_time_grows_by_what_a_busy_thread_spends() {
        let me = std::process::id();
        let before = cpu_seconds(me).unwrap();
        let t0 = std::time::Instant::now();
        let mut x = 0u64;
        while t0.elapsed() < std::time::Duration::from_millis(300) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let spent = cpu_seconds(me).unwrap() - before;
        // 0.3 s of wall time busy on one thread (less if the host took the CPU away;
        // other tests' threads may add some).
        assert!((0.1..5.0).contains(&spent), "{spent} s");
    }

    #[test]
    fn this_process_is_alive_with_memory_and_a_dead_one_is_not() {
        let me = std::process::id();
        assert!(alive(me));
        assert!(rss_kb(me).is_some_and(|kb| kb > 0));
        let pss = pss_kb(me).unwrap();
        assert!(pss > 0 && pss <= rss_kb(me).unwrap() + 1024, "{pss}");
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        assert!(!alive(pid));
        assert_eq!(rss_kb(pid), None);
        assert_eq!(pss_kb(pid), None);
        assert_eq!(cpu_seconds(pid), None);
        assert!(!catches(pid, Signal::SIGUSR1));
    }
}
