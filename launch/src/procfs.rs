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

/// What a process has had of the CPUs so far, over all its threads.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CpuUse {
    /// Time on a CPU (s).
    pub seconds: f64,
    /// Times a thread was put on a CPU (each wake-up, and each return after being
    /// preempted).
    pub runs: u64,
}

/// CPU use of process `pid` so far: of each of its threads the first (time on a CPU, ns)
/// and third (times put on a CPU) field of /proc/PID/task/TID/schedstat, added up. The
/// clock-tick figures of /proc/PID/stat move in steps of 10 ms, more than a few agents
/// spend in a second; these are exact, but count only the threads still there (the
/// processes of a run keep theirs).
pub fn cpu_use(pid: u32) -> Option<CpuUse> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let (mut ns, mut runs) = (0u64, 0u64);
    let mut any = false;
    for t in tasks.flatten() {
        // A thread that ended between the listing and the read counts as nothing.
        let Some((n, r)) = schedstat(&t.path()) else {
            continue;
        };
        ns += n;
        runs += r;
        any = true;
    }
    any.then_some(CpuUse {
        seconds: ns as f64 * 1e-9,
        runs,
    })
}

/// Time on a CPU (ns) and times put on one, of the thread whose /proc folder is `task`.
fn schedstat(task: &std::path::Path) -> Option<(u64, u64)> {
    let s = std::fs::read_to_string(task.join("schedstat")).ok()?;
    let mut f = s.split_whitespace().map(str::parse::<u64>);
    let ns = f.next()?.ok()?;
    Some((ns, f.nth(1)?.ok()?))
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
        let before = cpu_use(me).unwrap();
        let t0 = std::time::Instant::now();
        let mut x = 0u64;
        while t0.elapsed() < std::time::Duration::from_millis(300) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let after = cpu_use(me).unwrap();
        let spent = after.seconds - before.seconds;
        // 0.3 s of wall time busy on one thread (less if the host took the CPU away;
        // other tests' threads may add some).
        assert!((0.1..5.0).contains(&spent), "{spent} s");
        assert!(after.runs >= before.runs);
    }

    #[test]
    fn every_wake_up_of_a_sleeping_thread_is_a_run() {
        let me = std::process::id();
        let h = std::thread::spawn(move || {
            let task = format!("/proc/{me}/task/{}", nix::unistd::gettid());
            let read = || schedstat(std::path::Path::new(&task)).unwrap().1;
            let before = read();
            for _ in 0..20 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            read() - before
        });
        // Each sleep ends in a wake-up: at least 20 runs (more if it was preempted).
        let runs = h.join().unwrap();
        assert!((20..200).contains(&runs), "{runs}");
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
        assert_eq!(cpu_use(pid), None);
        assert!(!catches(pid, Signal::SIGUSR1));
    }
}
