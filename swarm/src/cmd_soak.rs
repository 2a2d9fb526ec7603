//! `swarm soak`: arguments -> checked settings -> the soak (`crate::soak`) -> its report
//! printed, and the exit code of its verdict.

use crate::cli::values::Seconds;
use crate::cli::SoakArgs;
use crate::cmd_bench::check_rate;
use crate::soak::plan::ChaosSpec;
use crate::soak::{self, report, Settings};
use crate::{exit, launching, load, CmdResult, Failure};
use anyhow::anyhow;
use launch::Mode;

fn settings(a: &SoakArgs) -> Result<Settings, Failure> {
    let Seconds(duration) = a.duration;
    let spec = ChaosSpec::parse(&a.chaos, a.hosts.hosts as usize).map_err(Failure::bad_input)?;
    let mut sets = a.set.clone();
    sets.push(format!("run.duration={duration:?}"));
    if let Some(r) = a.rate {
        sets.push(format!("run.dt={:?}", 1.0 / check_rate(r, 10_000.0)?));
    }
    if let Some(k) = a.record_every {
        sets.push(format!("run.record_every={k}"));
    }
    let s = load::parse(&a.scenario, &sets)?;
    if a.common.failsafe.watchdog <= 0.0 {
        return Err(Failure::bad_input(anyhow!(
            "--watchdog must be > 0 for a soak (a stalled agent must be braked)"
        )));
    }
    let out = a
        .common
        .output
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("soak", &s.name));
    let launch = launching::launch_config(
        &a.common,
        Mode::Realtime,
        &s,
        launch::PerProcess::Fixed(1),
        &out,
        (&a.hosts, false),
    )?;
    launching::announce_viewer(&launch);
    Ok(Settings {
        scenario: s,
        chaos: a.chaos.clone(),
        spec,
        seed: a.seed,
        duration,
        stall_for: a.stall_for,
        slow_for: a.slow_for,
        link_down_for: a.link_down_for,
        launch,
        show_progress: !a.common.output.json,
    })
}

pub fn soak(a: &SoakArgs) -> CmdResult {
    let st = settings(a)?;
    let out = st.launch.out.clone();
    let (report, code) = soak::run(st)?;
    if a.common.output.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!("{}", report::human(&report));
    }
    let code = if code == exit::INTERRUPTED {
        eprintln!("swarm: soak interrupted; the report covers the run up to the signal");
        exit::INTERRUPTED
    } else if report.ok {
        exit::OK
    } else {
        exit::FAILED
    };
    Ok(crate::cmd_plot::after_run(
        &out,
        a.common.figures,
        code,
        a.common.output.json,
    ))
}
