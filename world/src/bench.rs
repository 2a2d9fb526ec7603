//! The latency benchmark's observer inside the world: HdrHistograms of the tick latency,
//! the three hops of a command and (realtime) the tick-start jitter, written at the end
//! as `<file>.json` (percentiles) and `<file>.hlog` (HdrHistogram interval log).
//!
//! Tick latency is measured from the first perception the world published for tick k
//! (lockstep) or from tick k's scheduled start (realtime: a late tick start counts
//! against the latency, so coordinated omission is not hidden) to the arrival of the
//! last of the n commands of tick k. A realtime tick whose commands did not all arrive
//! by the deadline is a deadline miss and is recorded as one full period (a lower bound);
//! each command that still came, later, is kept with its time stamps (`late_commands`).

use crate::runtime::{Mode, TickObserver};
use anyhow::{anyhow, Context, Result};
use contract::bench::{
    to_sorted_json, HistogramStats, LateCommand, MissedTick, WorldBench, WorldHistograms,
    MAX_TICK_RECORDS,
};
use contract::wire::Command;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::V2Serializer;
use hdrhistogram::Histogram;
use std::path::Path;
use std::time::Duration;

/// Highest value a histogram holds (ns): one minute.
const HIGHEST_NS: u64 = 60_000_000_000;

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HIGHEST_NS, 3).expect("valid histogram bounds")
}

/// The named histograms, in the order they are written.
pub const METRICS: [&str; 5] = ["tick", "deliver", "compute", "return", "jitter"];

/// Fills the histograms from the world loop's hooks.
pub struct BenchObserver {
    mode: Mode,
    dt_ns: u64,
    /// Ticks below this are warm-up and not recorded.
    warmup: u64,
    tick: Histogram<u64>,
    deliver: Histogram<u64>,
    compute: Histogram<u64>,
    ret: Histogram<u64>,
    jitter: Histogram<u64>,
    first_pub: u64,
    ticks: u64,
    missed_ticks: u64,
    /// The first recorded tick and its start: realtime tick `k` starts `(k - first) dt`
    /// after it, as the world schedules them.
    first_start: Option<u64>,
    first_tick: u64,
    last_end: u64,
    late: Vec<LateCommand>,
    /// The current tick's start as the world saw it: its previous tick's end, its wake-up.
    began: (Option<u64>, u64),
    missed: Vec<MissedTick>,
    /// Hops (deliver, compute, return, ns) not yet in their histograms, and how many
    /// commands in a row had them: the commands of one group sample share their time
    /// stamps, so a run is recorded once ([`BenchObserver::settle`]).
    hops: Option<([u64; 3], u64)>,
}

impl BenchObserver {
    /// `ticks` is the run's last tick; the first 5 % (at most 200) are warm-up.
    pub fn new(mode: Mode, dt: f64, ticks: u64) -> Self {
        Self {
            mode,
            dt_ns: (dt * 1e9).round() as u64,
            warmup: (ticks / 20).clamp(1, 200),
            tick: histogram(),
            deliver: histogram(),
            compute: histogram(),
            ret: histogram(),
            jitter: histogram(),
            first_pub: u64::MAX,
            ticks: 0,
            missed_ticks: 0,
            first_start: None,
            first_tick: 0,
            last_end: 0,
            late: Vec::new(),
            began: (None, 0),
            missed: Vec::new(),
            hops: None,
        }
    }

    /// Record the pending run of equal hops.
    fn settle(&mut self) {
        if let Some(([deliver, compute, ret], count)) = self.hops.take() {
            self.deliver.saturating_record_n(deliver, count);
            self.compute.saturating_record_n(compute, count);
            self.ret.saturating_record_n(ret, count);
        }
    }

    fn hists(&self) -> [&Histogram<u64>; 5] {
        [
            &self.tick,
            &self.deliver,
            &self.compute,
            &self.ret,
            &self.jitter,
        ]
    }

    /// Ticks recorded (after warm-up).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The summary: microseconds, percentiles of every histogram.
    pub fn summary(&mut self) -> WorldBench {
        self.settle();
        let span_ns = self
            .first_start
            .map_or(0, |s| self.last_end.saturating_sub(s));
        let ticks_per_s = if span_ns > 0 {
            self.ticks as f64 / (span_ns as f64 * 1e-9)
        } else {
            0.0
        };
        WorldBench {
            mode: self.mode.name().into(),
            warmup_ticks: self.warmup,
            ticks: self.ticks,
            ticks_per_s,
            deadline_misses: self.missed_ticks,
            period_us: self.dt_ns as f64 / 1e3,
            histograms: WorldHistograms {
                tick: HistogramStats::of(&self.tick),
                deliver: HistogramStats::of(&self.deliver),
                compute: HistogramStats::of(&self.compute),
                ret: HistogramStats::of(&self.ret),
                jitter: HistogramStats::of(&self.jitter),
            },
            late_commands: self.late.clone(),
            missed_ticks: self.missed.clone(),
        }
    }

    /// Write `<base>.json` and `<base>.hlog`.
    pub fn write(&mut self, base: &Path) -> Result<()> {
        let json_path = base.with_extension("json");
        let text = to_sorted_json(&self.summary())?;
        std::fs::write(&json_path, text)
            .with_context(|| format!("writing {}", json_path.display()))?;
        let hlog_path = base.with_extension("hlog");
        let mut buf = Vec::new();
        let mut ser = V2Serializer::new();
        {
            let mut w = IntervalLogWriterBuilder::new()
                .add_comment("swarm bench: world-side latency histograms, values in ns")
                .with_max_value_divisor(1000.0)
                .begin_log_with(&mut buf, &mut ser)
                .map_err(|e| anyhow!("hlog header: {e}"))?;
            let span = Duration::from_nanos(
                self.first_start
                    .map_or(0, |s| self.last_end.saturating_sub(s)),
            );
            for (name, h) in METRICS.iter().zip(self.hists()) {
                let tag = Tag::new(name).ok_or_else(|| anyhow!("bad tag {name}"))?;
                w.write_histogram(h, Duration::ZERO, span, Some(tag))
                    .map_err(|e| anyhow!("hlog {name}: {e:?}"))?;
            }
        }
        std::fs::write(&hlog_path, buf)
            .with_context(|| format!("writing {}", hlog_path.display()))?;
        Ok(())
    }
}

/// `ns` (CLOCK_MONOTONIC) in us after `start_ns`; negative before it.
fn us_after(start_ns: u64, ns: u64) -> f64 {
    (ns as f64 - start_ns as f64) / 1e3
}

impl TickObserver for BenchObserver {
    fn on_command(&mut self, c: &Command, recv_ns: u64) {
        if c.tick < self.warmup {
            return;
        }
        self.first_pub = self.first_pub.min(c.perception_published_ns);
        let hops = [
            c.received_ns.saturating_sub(c.perception_published_ns),
            c.sent_ns.saturating_sub(c.received_ns),
            recv_ns.saturating_sub(c.sent_ns),
        ];
        match &mut self.hops {
            Some((same, count)) if *same == hops => *count += 1,
            _ => {
                self.settle();
                self.hops = Some((hops, 1));
            }
        }
    }

    fn on_tick_start(&mut self, _tick: u64, previous_end_ns: Option<u64>, woke_ns: u64) {
        self.began = (previous_end_ns, woke_ns);
    }

    fn on_late_command(&mut self, c: &Command, recv_ns: u64) {
        let Some(first) = self.first_start else {
            return;
        };
        if self.mode != Mode::Realtime || c.tick < self.first_tick {
            return;
        }
        if self.late.len() >= MAX_TICK_RECORDS {
            return;
        }
        let start = first + (c.tick - self.first_tick) * self.dt_ns;
        let us = |ns| us_after(start, ns);
        self.late.push(LateCommand {
            tick: c.tick,
            agent: c.agent,
            published_us: us(c.perception_published_ns),
            received_us: us(c.received_ns),
            sent_us: us(c.sent_ns),
            arrived_us: us(recv_ns),
        });
    }

    fn on_tick(&mut self, tick: u64, start_ns: u64, published_ns: u64, complete_ns: Option<u64>) {
        self.settle();
        let first_pub = std::mem::replace(&mut self.first_pub, u64::MAX);
        if tick < self.warmup {
            return;
        }
        let first_pub = if first_pub == u64::MAX {
            published_ns
        } else {
            first_pub
        };
        if self.first_start.is_none() {
            self.first_start = Some(start_ns);
            self.first_tick = tick;
        }
        self.ticks += 1;
        match (self.mode, complete_ns) {
            (Mode::Lockstep, Some(c)) => {
                self.tick.saturating_record(c.saturating_sub(first_pub));
                self.last_end = c;
            }
            (Mode::Realtime, Some(c)) => {
                self.tick.saturating_record(c.saturating_sub(start_ns));
                self.jitter
                    .saturating_record(first_pub.saturating_sub(start_ns));
                self.last_end = start_ns + self.dt_ns;
            }
            (_, None) => {
                self.missed_ticks += 1;
                if self.mode == Mode::Realtime && self.missed.len() < MAX_TICK_RECORDS {
                    let us = |ns| us_after(start_ns, ns);
                    let (previous_end, woke) = self.began;
                    self.missed.push(MissedTick {
                        tick,
                        previous_end_us: previous_end.map(us),
                        woke_us: us(woke),
                        published_us: us(published_ns),
                    });
                }
                self.tick.saturating_record(self.dt_ns);
                self.jitter
                    .saturating_record(first_pub.saturating_sub(start_ns));
                self.last_end = start_ns + self.dt_ns;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(tick: u64, published: u64, received: u64, sent: u64) -> Command {
        Command {
            tick,
            perception_published_ns: published,
            received_ns: received,
            sent_ns: sent,
            ..Command::default()
        }
    }

    #[test]
    fn commands_with_the_same_stamps_are_recorded_once_as_a_run_and_none_is_lost() {
        let mut o = BenchObserver::new(Mode::Lockstep, 0.01, 20);
        // Tick 5 (past the warm-up): a group sample of three commands, one of its own,
        // and another group of two; the last run still pending when the summary is made.
        for _ in 0..3 {
            o.on_command(&cmd(5, 1_000, 3_000, 7_000), 12_000);
        }
        o.on_command(&cmd(5, 1_000, 4_000, 9_000), 12_000);
        for _ in 0..2 {
            o.on_command(&cmd(5, 1_000, 3_000, 7_000), 13_000);
        }
        let h = o.summary().histograms;
        assert_eq!((h.deliver.count, h.compute.count, h.ret.count), (6, 6, 6));
        assert!((h.deliver.max_us - 3.0).abs() < 0.01, "{:?}", h.deliver);
        assert!((h.compute.max_us - 5.0).abs() < 0.01, "{:?}", h.compute);
        assert!((h.ret.max_us - 6.0).abs() < 0.01 && (h.ret.p50_us - 5.0).abs() < 0.01);
        // Settled once: a second summary counts the same.
        assert_eq!(o.summary().histograms.deliver.count, 6);
    }

    #[test]
    fn lockstep_latency_runs_from_the_first_perception_to_the_last_command() {
        let mut o = BenchObserver::new(Mode::Lockstep, 0.01, 20);
        // Tick 0 is warm-up; tick 1: perceptions at 1000 and 1500, commands back at 9000, 12000.
        o.on_command(&cmd(0, 0, 1, 2), 3);
        o.on_tick(0, 0, 0, Some(3));
        o.on_command(&cmd(1, 1000, 3000, 5000), 9000);
        o.on_command(&cmd(1, 1500, 3500, 6000), 12_000);
        o.on_tick(1, 500, 1500, Some(12_000));
        let s = o.summary();
        assert_eq!(s.ticks, 1);
        let h = &s.histograms;
        assert_eq!(h.tick.count, 1);
        assert!((h.tick.p50_us - 11.0).abs() < 0.02);
        assert_eq!(h.deliver.count, 2);
        assert!((h.deliver.max_us - 2.0).abs() < 0.01);
        assert!((h.ret.max_us - 6.0).abs() < 0.01);
        assert_eq!(s.deadline_misses, 0);
    }

    #[test]
    fn realtime_latency_counts_from_the_scheduled_start_and_misses_count_a_period() {
        let mut o = BenchObserver::new(Mode::Realtime, 0.001, 20);
        o.on_tick(0, 0, 0, Some(1));
        // Scheduled at 1_000_000, first perception 30 us late, complete 80 us after schedule.
        o.on_command(&cmd(1, 1_030_000, 1_040_000, 1_050_000), 1_080_000);
        o.on_tick(1, 1_000_000, 1_030_000, Some(1_080_000));
        o.on_tick(2, 2_000_000, 2_010_000, None);
        let s = o.summary();
        assert_eq!(s.deadline_misses, 1);
        let h = &s.histograms;
        assert!((h.tick.p50_us - 80.0).abs() < 0.1);
        assert!((h.tick.max_us - 1000.0).abs() < 1.0);
        assert!((h.jitter.max_us - 30.0).abs() < 0.05);
    }

    #[test]
    fn a_command_after_its_deadline_is_kept_with_its_times_from_its_tick_s_start() {
        let mut o = BenchObserver::new(Mode::Realtime, 0.001, 20);
        // Tick 0 is warm-up: its late command is not kept.
        o.on_tick(0, 0, 0, Some(1));
        o.on_late_command(&cmd(0, 10_000, 20_000, 30_000), 1_100_000);
        o.on_tick(1, 1_000_000, 1_010_000, Some(1_080_000));
        // Tick 2 missed: the world's tick 1 ended 620 us into it, it woke at +650.
        o.on_tick_start(2, Some(2_620_000), 2_650_000);
        o.on_tick(2, 2_000_000, 2_660_000, None);
        // Tick 2's command: perception out at +10 us, held at +1,200 us (after the
        // 1 ms deadline), sent at +1,210, in at tick 3 (+1,250).
        o.on_late_command(&cmd(2, 2_010_000, 3_200_000, 3_210_000), 3_250_000);
        let s = o.summary();
        assert_eq!(s.late_commands.len(), 1);
        let l = s.late_commands[0];
        assert_eq!((l.tick, l.agent), (2, 0));
        assert!((l.published_us - 10.0).abs() < 1e-9, "{l:?}");
        assert!((l.received_us - 1200.0).abs() < 1e-9, "{l:?}");
        assert!((l.sent_us - 1210.0).abs() < 1e-9, "{l:?}");
        assert!((l.arrived_us - 1250.0).abs() < 1e-9, "{l:?}");
        assert_eq!(l.passed_in(s.period_us), contract::bench::PassedIn::Deliver);
        assert_eq!(s.missed_ticks.len(), 1);
        let m = s.missed_ticks[0];
        assert_eq!(m.tick, 2);
        assert!((m.previous_end_us.unwrap() - 620.0).abs() < 1e-9, "{m:?}");
        assert!((m.woke_us - 650.0).abs() < 1e-9, "{m:?}");
        assert!((m.published_us - 660.0).abs() < 1e-9, "{m:?}");
        let start = m.world_start(s.period_us);
        assert_eq!(start, contract::bench::WorldStart::Overran);
    }
}
