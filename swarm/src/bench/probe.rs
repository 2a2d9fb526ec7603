//! The machine probe `swarm bench` runs beside every realtime configuration, in the way
//! of `cyclictest`: threads pinned to each CPU, sleeping to absolute deadlines at
//! the tick period or 1 ms, whichever is shorter (`clock_nanosleep(TIMER_ABSTIME)` on CLOCK_MONOTONIC, 1 ns timer
//! slack, SCHED_FIFO above every role under `--rt`), recording how late each wake-up
//! came, and its own CPU time (what a timer wake-up of an idle thread costs here). Its
//! deadlines fall where the swarm's wake-ups do: the world starts its ticks on multiples
//! of the period and wakes its spin-start lead ahead of them, and the probe
//! [`AHEAD_OF_THE_WORLD`] before that (a stall that delays the world's wake-up, or a paced
//! agent's just after it, delays the probe's by as much, instead of by whatever part of it
//! followed the probe's own phase), and, where the probe's period is the tick's, a second
//! thread per CPU [`AFTER_THE_TICK`] after the multiples (a stall that begins after the
//! first thread's wake-up, while the swarm answers, shows nearly whole there instead of
//! only from the next period on). The grids meet at every tick when the tick is
//! [`MAX_PERIOD`] or shorter, or a whole number of periods. What the samples say is
//! [`super::stalls`]'s.

use super::stalls::Wakes;
use anyhow::{anyhow, Context, Result};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use transport::time::{mono_ns, sleep_until_ns};

/// The probe's longest period: slower ticks are probed at 1 kHz (as `cyclictest -i 1000`),
/// so that a stall shows nearly whole whenever it comes (a probe at a 10 ms period sees a
/// 12 ms stall as anything from 2 to 12 ms late, by where its wake-up fell).
pub const MAX_PERIOD: Duration = Duration::from_millis(1);

/// The probe's period for ticks of `dt`.
pub fn period_for(dt: Duration) -> Duration {
    dt.min(MAX_PERIOD)
}

/// How much earlier than the world's wake-up the probe's deadlines lie: enough for a
/// probe thread to have run and slept again when the world's timer fires on the same CPU
/// (they would otherwise wake on one interrupt, the probe first, and delay the world),
/// little against the stalls it is there to see (a millisecond and more).
const AHEAD_OF_THE_WORLD: Duration = Duration::from_micros(20);

/// Where the second phase's deadlines lie after a multiple of the period: past the work
/// of an ordinary tick (1 kHz, 6 agents: tick p99 81-124 us on this VM), so that its
/// wake-ups seldom preempt the swarm, and soon enough to see a stall that began during
/// that work nearly whole.
pub const AFTER_THE_TICK: Duration = Duration::from_micros(150);

/// The phases a probe runs beside ticks of `dt` whose world wakes `world_lead` before
/// each multiple of the probe's period ([`period_for`]; the lead is
/// `world::runtime::spin_start_for`), each as how long before a multiple its deadlines
/// lie: [`AHEAD_OF_THE_WORLD`] before the world's wake-up and, where the probe's period is
/// the tick's and leaves room for both with their margins, [`AFTER_THE_TICK`] after the
/// multiples. Slower ticks get no second phase: the probe wakes several times a tick, so
/// a stall long enough to cost a deadline shows whole at a later wake-up of the same tick,
/// and a wake-up after the tick's start would land in the work of a large swarm (384
/// agents at 100 Hz work 400-600 us a tick here) and preempt it, one more run of the world
/// and of the agents a tick, in the CPU the bench measures.
pub fn phases(dt: Duration, world_lead: Duration) -> Vec<Duration> {
    let period = period_for(dt);
    let wake_before = world_lead + AHEAD_OF_THE_WORLD;
    let mut p = vec![wake_before];
    if period == dt && period >= 2 * (wake_before + AFTER_THE_TICK) {
        p.push(period - AFTER_THE_TICK);
    }
    p
}

/// Wake-ups one thread keeps (4 bytes each: 128 MiB, 9 hours at 1 kHz); later ones are
/// counted as dropped.
const MAX_WAKES: usize = 1 << 25;

/// One probe thread's record.
#[derive(Debug, Clone)]
pub struct ThreadWakes {
    pub first_due_ns: u64,
    pub period_ns: u64,
    /// Wake-up `k` was due at `first_due_ns + k period_ns` and came this late (ns,
    /// saturated at 4.29 s).
    pub late_ns: Vec<u32>,
    /// Wake-ups past [`MAX_WAKES`], not kept.
    pub dropped: u64,
    /// The thread's CPU time over its wake-ups (ns).
    pub cpu_ns: u64,
}

impl ThreadWakes {
    pub fn wakes(&self) -> Wakes<'_> {
        Wakes {
            first_due_ns: self.first_due_ns,
            period_ns: self.period_ns,
            late_ns: &self.late_ns,
        }
    }
}

/// The running probe.
pub struct Probe {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<Result<ThreadWakes>>>,
    /// Its SCHED_FIFO priority, if it has one.
    pub fifo_priority: Option<u8>,
}

/// The first deadline after `now_ns + period_ns` that lies `before_ns` before a
/// multiple of the period.
fn first_due(now_ns: u64, period_ns: u64, before_ns: u64) -> u64 {
    let before_ns = before_ns % period_ns;
    (now_ns + period_ns + before_ns).next_multiple_of(period_ns) - before_ns
}

fn run_thread(
    cpu: usize,
    period_ns: u64,
    before_ns: u64,
    fifo: Option<u8>,
    expected: usize,
    stop: &AtomicBool,
) -> Result<ThreadWakes> {
    transport::time::pin(&[cpu])?;
    if let Some(p) = fifo {
        transport::rt::set_fifo(p).context("the machine probe")?;
    }
    let mut late_ns = Vec::with_capacity(expected.min(MAX_WAKES));
    let mut dropped = 0;
    let first_due_ns = first_due(mono_ns(), period_ns, before_ns);
    let mut due = first_due_ns;
    let cpu0 = transport::time::thread_cpu_ns();
    // At least one wake-up, then until told to stop.
    loop {
        sleep_until_ns(due);
        let late = mono_ns().saturating_sub(due);
        if late_ns.len() < MAX_WAKES {
            late_ns.push(u32::try_from(late).unwrap_or(u32::MAX));
        } else {
            dropped += 1;
        }
        // The next deadline is the next period, however late this one came (so a stall
        // shows as the wake-ups it made late, as cyclictest counts them).
        due += period_ns;
        if stop.load(Ordering::Relaxed) {
            break;
        }
    }
    Ok(ThreadWakes {
        first_due_ns,
        period_ns,
        late_ns,
        dropped,
        cpu_ns: transport::time::thread_cpu_ns().saturating_sub(cpu0),
    })
}

impl Probe {
    /// Start, on every allowed CPU, one thread per phase with this period, its deadlines
    /// that phase's time before the multiples of the period (CPU by CPU, the phases in
    /// order); `expected`: about how many wake-ups each will make (their buffers are
    /// reserved up front). `fifo`: run them under SCHED_FIFO at that priority.
    pub fn start(
        period: Duration,
        phases: &[Duration],
        fifo: Option<u8>,
        expected: usize,
    ) -> Result<Probe> {
        let period_ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX).max(1);
        let stop = Arc::new(AtomicBool::new(false));
        let mut threads = Vec::new();
        for cpu in transport::time::allowed_cpus()? {
            for (i, before) in phases.iter().enumerate() {
                let before_ns = u64::try_from(before.as_nanos()).unwrap_or(0);
                let stop = stop.clone();
                let h = std::thread::Builder::new()
                    .name(format!("probe-cpu{cpu}-{i}"))
                    .spawn(move || run_thread(cpu, period_ns, before_ns, fifo, expected, &stop))
                    .context("starting a machine probe thread")?;
                threads.push(h);
            }
        }
        Ok(Probe {
            stop,
            threads,
            fifo_priority: fifo,
        })
    }

    /// Stop every thread (within one period) and take their records.
    pub fn stop(self) -> Result<Vec<ThreadWakes>> {
        self.stop.store(true, Ordering::Relaxed);
        self.threads
            .into_iter()
            .map(|h| {
                h.join()
                    .map_err(|_| anyhow!("a machine probe thread panicked"))?
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slow_ticks_are_probed_every_millisecond_and_fast_ones_at_their_period() {
        assert_eq!(period_for(Duration::from_millis(10)), MAX_PERIOD);
        assert_eq!(period_for(Duration::from_millis(1)), MAX_PERIOD);
        assert_eq!(
            period_for(Duration::from_micros(500)),
            Duration::from_micros(500)
        );
    }

    #[test]
    fn the_first_deadline_lies_the_lead_before_a_multiple_of_the_period_and_a_period_ahead() {
        // Period 1 ms, now 10.3 ms: the first multiple after 11.3 ms (+ the lead) is 12 ms.
        assert_eq!(first_due(10_300_000, 1_000_000, 200_000), 11_800_000);
        assert_eq!(first_due(10_300_000, 1_000_000, 0), 12_000_000);
        // A lead of a period or more wraps.
        assert_eq!(first_due(10_300_000, 1_000_000, 1_200_000), 11_800_000);
        // At least a period ahead.
        assert_eq!(first_due(10_900_000, 1_000_000, 200_000), 12_800_000);
        assert_eq!(first_due(10_700_000, 1_000_000, 200_000), 11_800_000);
    }

    #[test]
    fn a_second_phase_lies_after_the_tick_where_the_probe_runs_at_the_tick_and_has_room() {
        let us = Duration::from_micros;
        // 1 kHz, paced (200 us spin-start lead): 20 us before the world, and 150 us after.
        assert_eq!(phases(us(1000), us(200)), [us(220), us(850)]);
        // 1 kHz, block (no lead): 20 us before, 150 us after.
        assert_eq!(phases(us(1000), us(0)), [us(20), us(850)]);
        // 100 Hz, probed every 1 ms: only ahead of the world's wake-ups.
        assert_eq!(phases(us(10_000), us(0)), [us(20)]);
        assert_eq!(phases(us(1001), us(200)), [us(220)]);
        // 2 kHz: no room for both with their margins.
        assert_eq!(phases(us(500), us(200)), [us(220)]);
        assert_eq!(phases(us(740), us(200)), [us(220), us(590)]);
        assert_eq!(phases(us(739), us(200)), [us(220)]);
    }

    #[test]
    fn every_cpu_gets_a_thread_per_phase_whose_wakes_follow_the_period() {
        let t0 = mono_ns();
        let (before, after) = (Duration::from_micros(200), Duration::from_micros(1850));
        let p = Probe::start(Duration::from_millis(2), &[before, after], None, 100).unwrap();
        std::thread::sleep(Duration::from_millis(20));
        let t = p.stop().unwrap();
        let t1 = mono_ns();
        assert_eq!(t.len(), 2 * transport::time::allowed_cpus().unwrap().len());
        for (i, w) in t.iter().enumerate() {
            let cpu = i / 2;
            assert_eq!(w.period_ns, 2_000_000);
            assert_eq!(w.dropped, 0);
            // Some CPU, and less than the wall time it ran.
            assert!(
                w.cpu_ns > 0 && w.cpu_ns < t1 - t0,
                "cpu {cpu}: {} ns",
                w.cpu_ns
            );
            assert!(w.first_due_ns > t0 && w.first_due_ns <= t1 + w.period_ns);
            // The first thread of a CPU 200 us before a multiple of the period, as the
            // world's paced wake-ups; the second 150 us after one.
            let phase = if i % 2 == 0 { 200_000 } else { 1_850_000 };
            assert_eq!((w.first_due_ns + phase) % w.period_ns, 0, "thread {i}");
            // Every wake-up kept happened (due and late) before the stop was over.
            let n = w.late_ns.len() as u64;
            assert!(n >= 1, "cpu {cpu}");
            let last_due = w.first_due_ns + (n - 1) * w.period_ns;
            assert!(
                last_due + u64::from(w.late_ns[n as usize - 1]) <= t1,
                "cpu {cpu}"
            );
        }
    }
}
