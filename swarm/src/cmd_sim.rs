//! `swarm scenarios`, `swarm check` and `swarm sim`: the in-process reference simulator.

use crate::cli::{CheckArgs, SimArgs};
use crate::progress::Progress;
use crate::{exit, load, CmdResult, Failure};
use anyhow::anyhow;
use contract::events::Event;
use contract::run_folder::TickRecord;
use shared::scenario::{Scenario, BUILTINS};
use std::time::Instant;
use transport::signals;
use world::record::RunSink;
use world::record::RunWriter;

pub fn scenarios() -> CmdResult {
    for (name, text) in BUILTINS {
        let s = Scenario::parse(text, &[]).map_err(|e| anyhow!("built-in {name}: {e}"))?;
        println!(
            "{name:28} {}-D {:4} agents  {:6} s  {}",
            s.dimensions,
            s.n(),
            s.duration,
            s.description.as_deref().unwrap_or("")
        );
    }
    Ok(exit::OK)
}

pub fn check(a: &CheckArgs) -> CmdResult {
    let s = load::parse(&a.scenario, &a.set)?;
    if a.resolved {
        print!("{}", s.resolved_toml());
    } else {
        println!(
            "{}: ok ({} agents, {}-D, {} ticks of dt = {} s, a = {}, c = {})",
            a.scenario,
            s.n(),
            s.dimensions,
            s.ticks,
            s.dt,
            s.params.a(),
            s.params.c()
        );
    }
    Ok(exit::OK)
}

/// Writes files, shows progress and stops on a signal.
struct SimSink {
    writer: RunWriter,
    progress: Progress,
    total: u64,
    stopped_at: Option<u64>,
}

impl RunSink for SimSink {
    fn record(&mut self, rec: &TickRecord<'_>) {
        self.writer.record(rec);
    }
    fn event(&mut self, e: &Event) {
        self.writer.event(e);
    }
    fn tick_done(&mut self, tick: u64) -> bool {
        self.writer.tick_done(tick);
        self.progress.update(tick, self.total, "");
        if signals::received().is_some() {
            self.stopped_at = Some(tick);
            return false;
        }
        true
    }
}

pub fn sim(a: &SimArgs) -> CmdResult {
    // Through the scenario, so the run folder's scenario.toml repeats the run exactly.
    let mut args = a.scenario.clone();
    if let Some(k) = a.record_every {
        if k == 0 {
            return Err(Failure::bad_input(anyhow!("--record-every must be >= 1")));
        }
        args.set.push(format!("run.record_every={k}"));
    }
    let s = load::load(&args)?;
    let out = a
        .output
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("sim", &s.name));
    signals::install();
    let writer = RunWriter::create(&out, &s)?;
    let start = Instant::now();
    let mut sink = SimSink {
        writer,
        progress: Progress::new("sim"),
        total: s.ticks,
        stopped_at: None,
    };
    let monitor = world::sim::simulate(&s, &mut sink);
    sink.progress.finish();
    let mut summary = monitor.summary(&s, "sim");
    summary.wall_seconds = start.elapsed().as_secs_f64();
    if let Some(tick) = sink.stopped_at {
        summary.interrupted = Some(true);
        let sig = signals::name(signals::received().unwrap_or(2));
        summary.interrupt_reason = Some(format!("{sig} at tick {tick}"));
        sink.writer.event(&Event::Interrupted {
            tick,
            t: s.time(tick),
            reason: sig,
        });
    }
    sink.writer.finish(&summary)?;
    if a.output.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!("{}", summary.human());
        println!("  run folder     {}", out.display());
    }
    let code = if sink.stopped_at.is_some() {
        exit::INTERRUPTED
    } else {
        exit::OK
    };
    Ok(crate::cmd_plot::after_run(
        &out,
        a.figures,
        code,
        a.output.json,
    ))
}
