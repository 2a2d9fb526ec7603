//! What the machine probe's wake-ups say about a realtime run: the lateness of those
//! due within the run's recorded ticks, the stalls among them (a wake-up a whole period
//! or more late: the machine did not run that probe thread for so long), and which
//! deadline misses no stall explains. Pure: samples and times in, figures out.

use hdrhistogram::Histogram;
use std::collections::BTreeSet;

/// One probe thread's wake-ups: wake-up `k` was due at `first_due_ns + k period_ns`
/// (CLOCK_MONOTONIC) and came `late_ns[k]` late.
#[derive(Debug, Clone, Copy)]
pub struct Wakes<'a> {
    pub first_due_ns: u64,
    pub period_ns: u64,
    pub late_ns: &'a [u32],
}

impl Wakes<'_> {
    /// `(due_ns, late_ns)` of the wake-ups due in `[from_ns, to_ns)`.
    pub fn within(&self, from_ns: u64, to_ns: u64) -> impl Iterator<Item = (u64, u64)> + '_ {
        let p = self.period_ns.max(1);
        let index = |t: u64| t.saturating_sub(self.first_due_ns).div_ceil(p) as usize;
        let n = self.late_ns.len();
        let (a, b) = (index(from_ns).min(n), index(to_ns).min(n));
        let first = self.first_due_ns;
        self.late_ns[a..b.max(a)]
            .iter()
            .enumerate()
            .map(move |(i, &l)| (first + (a + i) as u64 * p, u64::from(l)))
    }
}

/// The latest (ns) of one thread's wake-ups due in `[from_ns, to_ns)`; 0 if none was due.
pub fn worst_within(w: &Wakes<'_>, from_ns: u64, to_ns: u64) -> u64 {
    w.within(from_ns, to_ns).map(|(_, l)| l).max().unwrap_or(0)
}

/// A stretch during which the machine did not run a probe thread: from a wake-up's due
/// time to the moment it ran.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    pub from_ns: u64,
    pub to_ns: u64,
}

/// The lateness (ns) of every wake-up of `threads` due in `[from_ns, to_ns)`.
pub fn lateness(threads: &[Wakes<'_>], from_ns: u64, to_ns: u64) -> Histogram<u64> {
    let mut h =
        Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds");
    for w in threads {
        for (_, late) in w.within(from_ns, to_ns) {
            h.saturating_record(late.max(1));
        }
    }
    h
}

/// The stalls of `threads` within `[from_ns, to_ns)`: wake-ups at least `min_late_ns`
/// late, in order of their start, overlapping ones merged (a thread that wakes 20 periods
/// late then catches up with wake-ups 19, 18, ... periods late: one stall; two CPUs
/// stalled at once: one stall).
pub fn stalls(threads: &[Wakes<'_>], from_ns: u64, to_ns: u64, min_late_ns: u64) -> Vec<Stall> {
    let mut s: Vec<Stall> = threads
        .iter()
        .flat_map(|w| w.within(from_ns, to_ns))
        .filter(|&(_, late)| late >= min_late_ns)
        .map(|(due, late)| Stall {
            from_ns: due,
            to_ns: due + late,
        })
        .collect();
    s.sort_by_key(|s| (s.from_ns, s.to_ns));
    let mut merged: Vec<Stall> = Vec::with_capacity(s.len());
    for x in s {
        match merged.last_mut() {
            Some(last) if x.from_ns <= last.to_ns => last.to_ns = last.to_ns.max(x.to_ns),
            _ => merged.push(x),
        }
    }
    merged
}

/// The missed ticks (tick `k` runs from `start_ns + k dt_ns` to its deadline
/// `start_ns + (k + 1) dt_ns`) that overlap no stall: the misses the machine does not
/// explain. A tick missed by several agents is there once.
pub fn unexplained_ticks(
    missed_ticks: impl IntoIterator<Item = u64>,
    start_ns: u64,
    dt_ns: u64,
    stalls: &[Stall],
) -> BTreeSet<u64> {
    let ticks: BTreeSet<u64> = missed_ticks.into_iter().collect();
    ticks
        .into_iter()
        .filter(|&k| {
            let begin = start_ns + k * dt_ns;
            let end = begin + dt_ns;
            // Only stalls that begin by the deadline can overlap the tick.
            let upto = stalls.partition_point(|s| s.from_ns <= end);
            !stalls[..upto].iter().any(|s| s.to_ns >= begin)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unexplained(
        missed: impl IntoIterator<Item = u64>,
        start: u64,
        dt: u64,
        stalls: &[Stall],
    ) -> u64 {
        unexplained_ticks(missed, start, dt, stalls).len() as u64
    }

    const MS: u64 = 1_000_000;

    #[test]
    fn wakes_within_a_window_are_those_due_in_it() {
        let late = [10, 20, 30, 40, 50];
        let w = Wakes {
            first_due_ns: 100,
            period_ns: 10,
            late_ns: &late,
        };
        // Due at 100, 110, 120, 130, 140.
        let got: Vec<_> = w.within(110, 130).collect();
        assert_eq!(got, [(110, 20), (120, 30)]);
        assert_eq!(w.within(0, 105).collect::<Vec<_>>(), [(100, 10)]);
        assert_eq!(w.within(111, 1000).count(), 3);
        assert_eq!(w.within(200, 300).count(), 0);
        assert_eq!(w.within(130, 120).count(), 0);
    }

    #[test]
    fn a_stall_is_a_wake_up_at_least_a_period_late_on_any_thread() {
        let a = [5, 1200, 200, 7];
        let b = [3, 4, 1000, 6];
        let threads = [
            Wakes {
                first_due_ns: 0,
                period_ns: 1000,
                late_ns: &a,
            },
            Wakes {
                first_due_ns: 500,
                period_ns: 1000,
                late_ns: &b,
            },
        ];
        let s = stalls(&threads, 0, 10_000, 1000);
        assert_eq!(
            s,
            [
                Stall {
                    from_ns: 1000,
                    to_ns: 2200
                },
                Stall {
                    from_ns: 2500,
                    to_ns: 3500
                }
            ]
        );
        // Half a period (500 ns) is not reached by the 200 ns wake-up due at 2000; a 200 ns
        // threshold takes it in, inside the first stall: merged into it.
        assert_eq!(stalls(&threads, 0, 10_000, 500), s);
        assert_eq!(stalls(&threads, 0, 10_000, 200), s);
        assert_eq!(stalls(&threads, 0, 10_000, 5).len(), 3);
        // A catch-up after a long stall, and a second CPU stalled meanwhile: one stall.
        let c = [10, 3000, 1999, 998, 5];
        let d = [2, 1500, 3];
        let caught = [
            Wakes {
                first_due_ns: 0,
                period_ns: 1000,
                late_ns: &c,
            },
            Wakes {
                first_due_ns: 1200,
                period_ns: 1000,
                late_ns: &d,
            },
        ];
        assert_eq!(
            stalls(&caught, 0, 10_000, 1000),
            [Stall {
                from_ns: 1000,
                to_ns: 4000
            }]
        );
        // The window cuts the second thread's stall off.
        assert_eq!(stalls(&threads, 0, 2500, 1000).len(), 1);
        let h = lateness(&threads, 0, 10_000);
        assert_eq!(h.len(), 8);
        assert_eq!(h.max(), h.highest_equivalent(1200));
    }

    #[test]
    fn the_worst_wake_up_of_a_window_is_its_latest() {
        let late = [10, 70, 30, 40, 50];
        let w = Wakes {
            first_due_ns: 100,
            period_ns: 10,
            late_ns: &late,
        };
        assert_eq!(worst_within(&w, 100, 130), 70);
        assert_eq!(worst_within(&w, 120, 150), 50);
        assert_eq!(worst_within(&w, 200, 300), 0);
    }

    #[test]
    fn a_miss_is_explained_by_a_stall_overlapping_its_tick() {
        // Ticks of 1 ms from t = 10 ms: tick k runs [10 + k, 11 + k] ms.
        let start = 10 * MS;
        let stalls = [
            // Inside tick 2.
            Stall {
                from_ns: 12 * MS + 100,
                to_ns: 13 * MS - 100,
            },
            // From tick 5 into tick 7 (its start at 17 ms).
            Stall {
                from_ns: 15 * MS + 500_000,
                to_ns: 17 * MS,
            },
        ];
        // Tick 2: inside; 5, 6, 7: covered; 3: none (the first stall ended before it);
        // 9: none. Tick 2 twice (two agents) counts once.
        let got = unexplained([2, 2, 3, 5, 6, 7, 9], start, MS, &stalls);
        assert_eq!(got, 2);
        assert_eq!(
            unexplained_ticks([2, 2, 3, 5, 6, 7, 9], start, MS, &stalls),
            BTreeSet::from([3, 9])
        );
        assert_eq!(unexplained([3, 9], start, MS, &stalls), 2);
        assert_eq!(unexplained([], start, MS, &stalls), 0);
        assert_eq!(unexplained([4], start, MS, &[]), 1);
        // A stall that ends exactly at tick 8's start still touches it.
        assert_eq!(
            unexplained(
                [8],
                start,
                MS,
                &[Stall {
                    from_ns: 17 * MS,
                    to_ns: 18 * MS
                }]
            ),
            0
        );
    }
}
