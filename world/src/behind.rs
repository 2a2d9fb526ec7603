//! When a realtime world that keeps falling behind stops the run: a tick begun more than a
//! period late is skipped (its exchange, not its integration), and skipped ticks are cheap,
//! so after a stall of the machine the world catches up within milliseconds. A world still
//! skipping after [`BEHIND_LIMIT`] of wall-clock time never will: the machine cannot hold
//! the rate, and every tick from then on would be a miss the run goes on recording.

use std::time::Duration;

/// How long the world may stay more than a tick behind, skipping tick after tick, before
/// it stops the run. A stall of the machine of any length is followed by a catch-up of a
/// few milliseconds (a skipped tick costs microseconds), far below this.
pub const BEHIND_LIMIT: Duration = Duration::from_secs(1);

/// The current run of skipped ticks.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Behind {
    /// When the first tick of the run was skipped (monotonic ns), and how many since.
    since: Option<(u64, u64)>,
}

impl Behind {
    /// A tick was skipped at `now_ns`: `Some((how long the world has been skipping, ticks
    /// skipped in a row))` once that is [`BEHIND_LIMIT`] or longer.
    pub fn skipped(&mut self, now_ns: u64) -> Option<(Duration, u64)> {
        let (first, count) = self.since.get_or_insert((now_ns, 0));
        *count += 1;
        let skipping = Duration::from_nanos(now_ns.saturating_sub(*first));
        (skipping >= BEHIND_LIMIT).then_some((skipping, *count))
    }

    /// A tick began in time: the run of skipped ticks, if any, is over.
    pub fn caught_up(&mut self) {
        self.since = None;
    }

    /// Ticks skipped in a row so far.
    pub fn in_a_row(&self) -> u64 {
        self.since.map_or(0, |(_, count)| count)
    }
}

/// What the world says when it stops a run it cannot hold: the rate, the agents, how long
/// it has been behind.
pub fn cannot_hold(dt_s: f64, agents: usize, skipping: Duration, in_a_row: u64) -> String {
    format!(
        "this machine cannot hold {:.0} Hz with {agents} agents: the world has been more than \
         a tick behind for {:.1} s, {in_a_row} ticks skipped in a row, without catching up \
         (a tick's work takes longer than its period of {:.0} us); lower the rate (run.dt) or \
         the number of agents",
        1.0 / dt_s,
        skipping.as_secs_f64(),
        dt_s * 1e6
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn a_world_that_catches_up_goes_on_and_one_that_never_does_stops_after_the_limit() {
        let mut b = Behind::default();
        // A stall of the machine: 57 ticks skipped within 2 ms of wall-clock time, then a
        // tick in time.
        for k in 0..57 {
            assert_eq!(b.skipped(10 * MS + k * 35_000), None);
        }
        assert_eq!(b.in_a_row(), 57);
        b.caught_up();
        assert_eq!(b.in_a_row(), 0);
        // Behind for good: a skipped tick every 10 us; the limit counts from the first.
        let start = 20 * MS;
        let mut stopped = None;
        for k in 0.. {
            let now = start + k * 10_000;
            if let Some(s) = b.skipped(now) {
                stopped = Some((now, s));
                break;
            }
        }
        let (now, (skipping, in_a_row)) = stopped.unwrap();
        assert_eq!(skipping, BEHIND_LIMIT);
        assert_eq!(now - start, 1_000 * MS);
        assert_eq!(in_a_row, 100_001);
    }

    #[test]
    fn the_message_names_the_rate_the_agents_and_what_to_change() {
        let m = cannot_hold(1e-5, 6, Duration::from_millis(1_004), 83_334);
        assert!(
            m.starts_with("this machine cannot hold 100000 Hz with 6 agents"),
            "{m}"
        );
        assert!(
            m.contains("behind for 1.0 s, 83334 ticks skipped in a row"),
            "{m}"
        );
        assert!(m.contains("its period of 10 us"), "{m}");
        assert!(
            m.ends_with("lower the rate (run.dt) or the number of agents"),
            "{m}"
        );
    }
}
