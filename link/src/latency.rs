//! What the links add, measured in the run from the timestamps every sample carries
//! (docs/wire.md): for each command host 0's link sees, how long the world's perception
//! took to reach the agent (`received_ns - perception_published_ns`), split by whether
//! the agent runs on host 0 (iceoryx2 only) or on a far host (iceoryx2, the two links and
//! Zenoh), and for the far agents how long their command took from the agent to the
//! world's domain. Meaningful on one machine, where every process reads the same
//! CLOCK_MONOTONIC; across machines the clocks differ and only the first is exact.

use contract::bench::{HistogramStats, Hop};
use hdrhistogram::Histogram;

/// Nanoseconds, 1 ns to one minute, 3 significant digits.
fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

/// The three latencies of a run.
pub struct Latency {
    /// World -> agent on host 0.
    pub local_deliver: Histogram<u64>,
    /// World -> agent on a far host.
    pub far_deliver: Histogram<u64>,
    /// Far agent -> its command published in the world's domain.
    pub far_return: Histogram<u64>,
}

impl Default for Latency {
    fn default() -> Self {
        Self {
            local_deliver: histogram(),
            far_deliver: histogram(),
            far_return: histogram(),
        }
    }
}

/// `later - earlier` if both are set and in order (0 means "not measured" on the wire).
fn span(earlier: u64, later: u64) -> Option<u64> {
    (earlier != 0 && later >= earlier).then(|| (later - earlier).max(1))
}

impl Latency {
    /// A command of an agent on host 0, as the world's domain carried it.
    pub fn local(&mut self, c: &contract::wire::Command) {
        if let Some(ns) = span(c.perception_published_ns, c.received_ns) {
            let _ = self.local_deliver.record(ns);
        }
    }

    /// A far agent's command, published in the world's domain at `now_ns`.
    pub fn far(&mut self, c: &contract::wire::Command, now_ns: u64) {
        if let Some(ns) = span(c.perception_published_ns, c.received_ns) {
            let _ = self.far_deliver.record(ns);
        }
        if let Some(ns) = span(c.sent_ns, now_ns) {
            let _ = self.far_return.record(ns);
        }
    }

    /// The three as `link-latency.json` holds them.
    pub fn summary(&self) -> contract::bench::LinkLatency {
        contract::bench::LinkLatency {
            local_deliver: Hop::from(&HistogramStats::of(&self.local_deliver)),
            far_deliver: Hop::from(&HistogramStats::of(&self.far_deliver)),
            far_return: Hop::from(&HistogramStats::of(&self.far_return)),
        }
    }

    /// One line per latency: `name: n samples, p50 .. us, p99 .. us, max .. us`.
    pub fn report(&self) -> Vec<String> {
        let line = |name: &str, h: &Histogram<u64>| {
            let s = HistogramStats::of(h);
            format!(
                "{name}: {} samples, p50 {:.1} us, p99 {:.1} us, max {:.1} us",
                s.count, s.p50_us, s.p99_us, s.max_us
            )
        };
        vec![
            line("world -> agent on host 0", &self.local_deliver),
            line("world -> agent on a far host", &self.far_deliver),
            line("far agent -> world's domain", &self.far_return),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::wire::Command;

    fn command(published: u64, received: u64, sent: u64) -> Command {
        Command {
            perception_published_ns: published,
            received_ns: received,
            sent_ns: sent,
            ..Command::default()
        }
    }

    #[test]
    fn latencies_come_from_the_commands_timestamps_and_unset_ones_are_skipped() {
        let mut l = Latency::default();
        l.local(&command(1_000, 21_000, 25_000));
        l.local(&command(0, 21_000, 25_000)); // not measured by its sender
        l.far(&command(1_000, 301_000, 305_000), 905_000);
        l.far(&command(1_000, 500, 0), 905_000); // out of order, no send time
        assert_eq!(l.local_deliver.len(), 1);
        assert_eq!(l.far_deliver.len(), 1);
        assert_eq!(l.far_return.len(), 1);
        // HdrHistogram keeps 3 significant digits: 600 us reads back as 600.1.
        let r = l.report();
        assert_eq!(
            r[0],
            "world -> agent on host 0: 1 samples, p50 20.0 us, p99 20.0 us, max 20.0 us"
        );
        assert_eq!(
            r[1],
            "world -> agent on a far host: 1 samples, p50 300.0 us, p99 300.0 us, max 300.0 us"
        );
        assert_eq!(
            r[2],
            "far agent -> world's domain: 1 samples, p50 600.1 us, p99 600.1 us, max 600.1 us"
        );
        let s = l.summary();
        assert_eq!((s.far_deliver.count, s.far_deliver.p50_us), (1, 300.031));
        assert_eq!(
            (s.local_deliver.p99_us, s.far_return.max_us),
            (20.015, 600.063)
        );
    }
}
