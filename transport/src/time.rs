//! Clocks, absolute sleeps and CPU placement.

use anyhow::{Context, Result};
use nix::sys::time::TimeSpec;
use nix::time::{clock_gettime, clock_nanosleep, ClockId, ClockNanosleepFlags};

/// CLOCK_MONOTONIC in nanoseconds: comparable across the processes of a machine.
pub fn mono_ns() -> u64 {
    let t = clock_gettime(ClockId::CLOCK_MONOTONIC).unwrap_or(TimeSpec::new(0, 0));
    t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64
}

/// The CPU time the calling thread has used so far (ns): `CLOCK_THREAD_CPUTIME_ID`.
pub fn thread_cpu_ns() -> u64 {
    let t = clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).unwrap_or(TimeSpec::new(0, 0));
    t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64
}

/// Sleep until the monotonic time `ns` (absolute: no drift).
///
/// The first call sets the calling thread's timer slack to 1 ns: Linux's default of
/// 50 us would otherwise be added to every realtime tick start (measured by `swarm bench`).
pub fn sleep_until_ns(ns: u64) {
    thread_local!(static SLACK_SET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });
    SLACK_SET.with(|s| {
        if !s.replace(true) {
            let _ = nix::sys::prctl::set_timerslack(1);
        }
    });
    let ts = TimeSpec::new((ns / 1_000_000_000) as i64, (ns % 1_000_000_000) as i64);
    while let Err(nix::errno::Errno::EINTR) = clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &ts,
    ) {
        if crate::signals::stop_requested() {
            return;
        }
    }
}

/// Sleep until `spin` before the monotonic time `ns`, then spin to it: the timer
/// wake-up's own latency (tens of microseconds here, more under load) lands inside the
/// spin instead of on the tick start. `spin` zero: [`sleep_until_ns`].
pub fn sleep_until_ns_then_spin(ns: u64, spin: std::time::Duration) {
    let spin = spin.as_nanos() as u64;
    if spin > 0 && ns > spin {
        sleep_until_ns(ns - spin);
        while mono_ns() < ns {
            if crate::signals::stop_requested() {
                return;
            }
            std::hint::spin_loop();
        }
    } else {
        sleep_until_ns(ns);
    }
}

/// Parse a CPU list such as `0`, `1`, `0,1` or `0-1`.
pub fn parse_cpus(s: &str) -> Result<Vec<usize>> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if let Some((a, b)) = part.split_once('-') {
            let (a, b): (usize, usize) = (
                a.parse().context("cpu list")?,
                b.parse().context("cpu list")?,
            );
            out.extend(a..=b);
        } else {
            out.push(part.parse().with_context(|| format!("cpu list `{s}`"))?);
        }
    }
    anyhow::ensure!(!out.is_empty(), "empty cpu list `{s}`");
    Ok(out)
}

/// The CPUs of an affinity mask, ascending.
pub fn cpus_in(set: &nix::sched::CpuSet) -> Vec<usize> {
    (0..nix::sched::CpuSet::count())
        .filter(|&c| set.is_set(c).unwrap_or(false))
        .collect()
}

/// The affinity mask of `cpus`.
pub fn cpu_set(cpus: &[usize]) -> Result<nix::sched::CpuSet> {
    let mut set = nix::sched::CpuSet::new();
    for &c in cpus {
        set.set(c).with_context(|| format!("cpu {c}"))?;
    }
    Ok(set)
}

/// The CPUs the calling thread may run on (its `sched_getaffinity` mask).
pub fn allowed_cpus() -> Result<Vec<usize>> {
    let set = nix::sched::sched_getaffinity(nix::unistd::Pid::from_raw(0))
        .context("reading this thread's CPU affinity")?;
    Ok(cpus_in(&set))
}

/// Pin the calling thread to `cpus` (`sched_setaffinity(0)` sets the mask of the caller
/// only). Threads it starts afterwards inherit the mask, so called at start-up, before
/// any other thread exists, it places the whole process.
pub fn pin(cpus: &[usize]) -> Result<()> {
    nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &cpu_set(cpus)?)
        .with_context(|| format!("pinning to cpus {cpus:?}"))
}
