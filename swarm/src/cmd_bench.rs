//! `swarm bench`: the latency benchmark. Runs the real multi-process swarm for every
//! configuration (agents x mode x wait x placement), reads the world's HdrHistograms,
//! measures the floors in the same run, prints a table with ratios and targets, writes
//! `bench.json`, the HdrHistogram logs and the plots, and compares with a baseline.

use crate::bench_floor::{compute_floor_us, ipc_floor, IpcFloor};
use crate::cli::BenchArgs;
use crate::cmd_run::prepare_out;
use crate::{exit, load, CmdResult, Failure};
use anyhow::{anyhow, bail, Context, Result};
use launch::{LaunchConfig, Placement, Role, Swarm};
use serde_json::{json, Value};
use shared::scenario::Scenario;
use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::time::{Duration, Instant};

/// Validated settings of one benchmark.
struct Settings {
    agents: Vec<usize>,
    modes: Vec<String>,
    waits: Vec<String>,
    placements: Vec<Placement>,
    rate_hz: f64,
    ticks: u64,
    quick: bool,
    out: PathBuf,
    run_id: String,
    baseline: Option<Value>,
    round_trips: u64,
}

fn list(name: &str, v: &str) -> Result<Vec<String>, Failure> {
    let items: Vec<String> = v
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    if items.is_empty() {
        return Err(Failure::bad_input(anyhow!("{name}: empty list")));
    }
    Ok(items)
}

fn settings(a: &BenchArgs) -> Result<Settings, Failure> {
    let bad = |m: String| Failure::bad_input(anyhow!(m));
    let q = a.quick;
    let agents_s = a
        .agents
        .clone()
        .unwrap_or(if q { "6,24" } else { "6,24,96" }.into());
    let mut agents = Vec::new();
    for s in list("--agents", &agents_s)? {
        let n: usize = s
            .parse()
            .map_err(|_| bad(format!("--agents: `{s}` is not a whole number")))?;
        if !(2..=2000).contains(&n) {
            return Err(bad(format!("--agents: {n} is outside 2..=2000")));
        }
        agents.push(n);
    }
    let modes = list("--modes", &a.modes)?;
    for m in &modes {
        if m != "lockstep" && m != "realtime" {
            return Err(bad(format!("--modes: `{m}` is not lockstep or realtime")));
        }
    }
    let waits_s = a
        .wait
        .clone()
        .unwrap_or(if q { "block,spin" } else { "block,spin,hybrid" }.into());
    let waits = list("--wait", &waits_s)?;
    for w in &waits {
        w.parse::<transport::wait::Wait>()
            .map_err(|e| bad(format!("--wait: {e}")))?;
    }
    let mut placements = Vec::new();
    for p in list("--placement", &a.placement)? {
        placements.push(Placement::parse(&p).map_err(|e| bad(format!("--placement: {e}")))?);
    }
    if !(a.rate.is_finite() && a.rate > 0.0 && a.rate <= 100_000.0) {
        return Err(bad(format!("--rate: {} is not in (0, 100000] Hz", a.rate)));
    }
    let ticks = match (a.ticks, a.duration) {
        (Some(t), _) => t,
        (None, Some(d)) => {
            if !(d.is_finite() && d > 0.0) {
                return Err(bad(format!(
                    "--duration: {d} is not a positive number of seconds"
                )));
            }
            (d * a.rate).round() as u64
        }
        (None, None) => {
            if q {
                1000
            } else {
                (3.0 * a.rate).round() as u64
            }
        }
    };
    if !(20..=100_000_000).contains(&ticks) {
        return Err(bad(format!(
            "--ticks: {ticks} ticks is outside 20..=100000000 (--duration x --rate)"
        )));
    }
    let run_id = match &a.run_id {
        Some(id) => {
            // Each configuration appends `-cNN`/`-fNN`.
            if id.len() > 34 {
                return Err(bad(format!(
                    "--run-id: `{id}` is longer than 34 characters"
                )));
            }
            transport::node::check_run_id(id).map_err(|e| bad(format!("--run-id: {e}")))?;
            id.clone()
        }
        None => transport::node::new_run_id(),
    };
    let baseline = match &a.baseline {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| bad(format!("--baseline {}: {e}", p.display())))?;
            let v: Value = serde_json::from_str(&text)
                .map_err(|e| bad(format!("--baseline {}: not JSON: {e}", p.display())))?;
            if !v["results"].is_array() {
                return Err(bad(format!(
                    "--baseline {}: no `results` array (not a bench.json)",
                    p.display()
                )));
            }
            Some(v)
        }
        None => None,
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| load::default_out("bench", "swarm"));
    Ok(Settings {
        agents,
        modes,
        waits,
        placements,
        rate_hz: a.rate,
        ticks,
        quick: q,
        out,
        run_id,
        baseline,
        round_trips: if q { 3000 } else { 20_000 },
    })
}

/// The scenario of a benchmark with n agents: the lattice at the bench rate.
fn bench_scenario(n: usize, rate: f64, ticks: u64) -> Result<Scenario, Failure> {
    let dt = 1.0 / rate;
    let box_size = (13.0 * (n as f64).sqrt()).max(30.0);
    let sets = vec![
        format!("initial.count={n}"),
        format!("initial.box_size={box_size:?}"),
        format!("run.dt={dt:?}"),
        format!("run.duration={:?}", ticks as f64 * dt),
        "run.record_every=100".to_string(),
    ];
    let mut s = load::parse("lattice-50", &sets)?;
    // The duration went through floating point: fix the tick count exactly.
    s.ticks = ticks;
    Ok(s)
}

/// CPU seconds (user + system) of a reaped child.
#[derive(Default, Clone, Copy)]
struct Cpu {
    world: f64,
    navigator: f64,
    agents: f64,
}

fn reap_with_rusage(swarm: &mut Swarm, cpu: &mut Cpu) -> Vec<(Role, ExitStatus)> {
    let mut ended = Vec::new();
    for p in swarm.procs.iter_mut().filter(|p| p.status.is_none()) {
        let mut status: libc::c_int = 0;
        // SAFETY: an all-zero rusage is a valid value for wait4 to overwrite.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: wait4 on our own child's pid with valid out-pointers; WNOHANG never blocks.
        let r = unsafe { libc::wait4(p.pid as i32, &mut status, libc::WNOHANG, &mut ru) };
        if r == p.pid as i32 {
            let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            let c = secs(ru.ru_utime) + secs(ru.ru_stime);
            match p.role {
                Role::World => cpu.world += c,
                Role::Navigator => cpu.navigator += c,
                Role::Agent(_) => cpu.agents += c,
            }
            let st = ExitStatus::from_raw(status);
            p.status = Some(st);
            ended.push((p.role, st));
        }
    }
    ended
}

/// What one configuration measured.
struct Measured {
    world: Value,
    summary: Value,
    cpu: Cpu,
    wall_s: f64,
}

/// Run one configuration of the swarm; the world writes `bench_base`.json/.hlog.
fn run_config(
    run_id: &str,
    s: &Scenario,
    mode: &str,
    wait: &str,
    placement: &Placement,
    dir: &Path,
    bench_base: &Path,
) -> Result<Measured> {
    let scenario_file = prepare_out(dir, s)?;
    let cfg = LaunchConfig {
        run_id: run_id.to_string(),
        scenario_file,
        out: dir.to_path_buf(),
        n: s.n(),
        mode: mode.to_string(),
        wait: wait.to_string(),
        placement: placement.clone(),
        log_level: None,
        start_timeout: 60.0,
        world_args: vec![
            "--watchdog".into(),
            "0".into(),
            "--bench".into(),
            bench_base.display().to_string(),
        ],
        agent_args: Vec::new(),
    };
    let start = Instant::now();
    let mut cpu = Cpu::default();
    let mut swarm = Swarm::start(cfg)?;
    // Generous: start-up of n processes plus ten times the nominal duration.
    // Start-up (n processes) may take long on a loaded machine; then ten times the nominal.
    let limit = Duration::from_secs(90) + Duration::from_secs_f64(10.0 * s.ticks as f64 * s.dt);
    let mut last_progress = String::from("no progress line");
    let mut world: Option<ExitStatus> = None;
    let mut failure: Option<String> = None;
    loop {
        if let Some(l) = swarm.poll_progress() {
            last_progress = l;
        }
        for (role, st) in reap_with_rusage(&mut swarm, &mut cpu) {
            if role == Role::World {
                world = Some(st);
                if !st.success() {
                    failure = Some(format!("world {}", launch::describe(st)));
                }
            } else if world.is_none() && !st.success() {
                failure = Some(format!("{} {}", role.label(), launch::describe(st)));
            }
        }
        if world.is_some() && swarm.alive() == 0 {
            break;
        }
        if world.is_some() {
            // The others end on the world's stop; stragglers are handled below.
            break;
        }
        if let Some(sig) = transport::signals::received() {
            failure = Some(format!("stopped by {}", transport::signals::name(sig)));
        } else if start.elapsed() > limit {
            failure = Some(format!(
                "still running after {:.0} s (world's last line: {last_progress})",
                limit.as_secs_f64()
            ));
        }
        if failure.is_some() && world.is_none() {
            let _ = swarm.signal(Role::World, nix::sys::signal::Signal::SIGTERM);
            let t = Instant::now();
            while t.elapsed() < Duration::from_millis(1500) && world.is_none() {
                for (role, st) in reap_with_rusage(&mut swarm, &mut cpu) {
                    if role == Role::World {
                        world = Some(st);
                    }
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // Stragglers: give them a moment to see the stop, then SIGTERM/SIGKILL.
    let t = Instant::now();
    let mut termed = false;
    while swarm.alive() > 0 && t.elapsed() < Duration::from_secs(3) {
        reap_with_rusage(&mut swarm, &mut cpu);
        if !termed && t.elapsed() > Duration::from_secs(1) {
            // An agent that waits for a reference the ended navigator never sends.
            termed = true;
            for p in swarm.procs.iter().filter(|p| p.status.is_none()) {
                let _ = nix::sys::signal::kill(
                    nix::unistd::Pid::from_raw(p.pid as i32),
                    nix::sys::signal::Signal::SIGTERM,
                );
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if swarm.alive() > 0 {
        swarm.stop_all(Duration::from_secs(1));
    }
    drop(swarm);
    let _ = transport::clean::clean_run(run_id);
    let wall_s = start.elapsed().as_secs_f64();
    if let Some(f) = failure {
        bail!("{f} (logs in {})", dir.join("logs").display());
    }
    let wj = bench_base.with_extension("json");
    let world: Value = serde_json::from_str(
        &std::fs::read_to_string(&wj).with_context(|| format!("reading {}", wj.display()))?,
    )
    .with_context(|| format!("parsing {}", wj.display()))?;
    let summary: Value = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    Ok(Measured {
        world,
        summary,
        cpu,
        wall_s,
    })
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn hop(h: &Value) -> Value {
    json!({
        "p50_us": h["p50_us"], "p90_us": h["p90_us"], "p99_us": h["p99_us"],
        "p999_us": h["p999_us"], "max_us": h["max_us"], "count": h["count"],
    })
}

/// The target checks of one result: (name, met, detail).
fn targets(r: &Value, rate: f64, ticks: u64) -> Vec<Value> {
    let n = r["agents"].as_u64().unwrap_or(0);
    let mut t = Vec::new();
    let p50 = f(&r["tick_p50_us"]);
    let p99 = f(&r["tick_p99_us"]);
    let bound = f(&r["floor"]["bound_us"]);
    match r["mode"].as_str() {
        Some("lockstep") => {
            if n == 6 {
                let tps = f(&r["ticks_per_s"]);
                t.push(
                    json!({"target": "lockstep n=6: >= 25000 ticks/s", "met": tps >= 25_000.0,
                    "detail": format!("{tps:.0} ticks/s")}),
                );
            }
            if [6, 24, 96].contains(&n) {
                t.push(json!({"target": format!("lockstep n={n}: p50 <= compute + 1.5 n one-way IPC"),
                    "met": p50 <= bound, "detail": format!("p50 {p50:.1} us vs bound {bound:.1} us")}));
            }
        }
        Some("realtime") => {
            if n == 6 && (rate - 1000.0).abs() < 1e-9 {
                let misses = r["deadline_misses"].as_u64().unwrap_or(0);
                let long_enough = ticks as f64 / rate >= 60.0;
                t.push(json!({"target": "realtime 1 kHz n=6 60 s: 0 misses, p99 < 200 us",
                    "met": misses == 0 && p99 < 200.0 && long_enough,
                    "detail": format!("{misses} misses, p99 {p99:.1} us over {:.0} s{}", ticks as f64 / rate,
                        if long_enough { "" } else { " (needs --duration 60)" })}));
            }
            if n == 384 && (rate - 100.0).abs() < 1e-9 {
                let rate_pct = 100.0 * f(&r["deadline_miss_rate"]);
                t.push(json!({"target": "realtime 100 Hz n=384: miss rate < 0.1 %",
                    "met": rate_pct < 0.1, "detail": format!("{rate_pct:.3} % of ticks missed")}));
            }
        }
        _ => {}
    }
    t
}

fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    json!({
        "cpu_model": cpu,
        "cores": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "kernel": kernel,
        "loadavg_start": loadavg(),
    })
}

fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn label(n: usize, mode: &str, wait: &str, placement: &str) -> String {
    format!("n{n}-{mode}-{}-{placement}", wait.replace(':', "_"))
}

fn results_empty(doc: &Value) -> bool {
    doc["results"].as_array().is_none_or(|r| r.is_empty())
}

pub fn bench(a: &BenchArgs) -> CmdResult {
    let st = settings(a)?;
    transport::signals::install();
    let out = &st.out;
    std::fs::create_dir_all(out.join("hlog"))
        .with_context(|| format!("creating {}", out.join("hlog").display()))?;
    let total = st.agents.len() * st.modes.len() * st.waits.len() * st.placements.len();
    eprintln!(
        "swarm bench: {total} configuration(s), {} ticks each at {} Hz, out {}",
        st.ticks,
        st.rate_hz,
        out.display()
    );
    let mach = machine();
    let started = Instant::now();

    // Floors first: compute per n, IPC per (wait, placement) plus block and spin.
    let mut compute = BTreeMap::new();
    let mut scenarios = BTreeMap::new();
    for &n in &st.agents {
        let s = bench_scenario(n, st.rate_hz, st.ticks)?;
        let us = compute_floor_us(&s, if st.quick { 1000 } else { 5000 });
        eprintln!("  floor: compute n={n}: {us:.2} us/tick");
        compute.insert(n, us);
        scenarios.insert(n, s);
    }
    let mut ipc: Vec<IpcFloor> = Vec::new();
    let mut k = 0;
    for p in &st.placements {
        let mut ws: Vec<String> = vec!["block".into(), "spin".into()];
        for w in &st.waits {
            if !ws.contains(w) {
                ws.push(w.clone());
            }
        }
        for w in ws {
            if transport::signals::stop_requested() {
                return Ok(exit::INTERRUPTED);
            }
            let id = format!("{}-f{k}", st.run_id);
            k += 1;
            let fl = ipc_floor(&id, &w, p, st.round_trips)
                .with_context(|| format!("IPC floor ({w}, {})", p.name))?;
            eprintln!(
                "  floor: IPC round trip {w:>6} {:<9} p50 {:.1} us",
                p.name,
                fl.p50_us()
            );
            ipc.push(fl);
        }
    }
    let find_ipc = |w: &str, p: &str| ipc.iter().find(|f| f.wait == w && f.placement == p);

    let mut results = Vec::new();
    let mut failed: Vec<Value> = Vec::new();
    let mut k = 0;
    for &n in &st.agents {
        for mode in &st.modes {
            for w in &st.waits {
                for p in &st.placements {
                    if transport::signals::stop_requested() {
                        return Ok(exit::INTERRUPTED);
                    }
                    k += 1;
                    let lab = label(n, mode, w, &p.name);
                    eprintln!("  [{k}/{total}] {lab} ...");
                    let dir = out.join("runs").join(&lab);
                    let base = out.join("hlog").join(&lab);
                    let id = format!("{}-c{k}", st.run_id);
                    let m = match run_config(&id, &scenarios[&n], mode, w, p, &dir, &base) {
                        Ok(m) => m,
                        Err(e) => {
                            if transport::signals::stop_requested() {
                                return Ok(exit::INTERRUPTED);
                            }
                            eprintln!("swarm bench: configuration {lab} failed: {e:#}");
                            failed.push(json!({
                                "label": lab, "agents": n, "mode": mode, "wait": w,
                                "placement": p.name, "error": format!("{e:#}"),
                            }));
                            continue;
                        }
                    };
                    let h = &m.world["histograms"];
                    let cfloor = compute[&n];
                    let one_way = find_ipc(w, &p.name).map_or(f64::NAN, IpcFloor::one_way_us);
                    let bound = cfloor + 1.5 * n as f64 * one_way;
                    let p50 = f(&h["tick"]["p50_us"]);
                    let recorded = m.world["ticks"].as_u64().unwrap_or(0);
                    let misses = m.world["deadline_misses"].as_u64().unwrap_or(0);
                    let mut r = json!({
                        "label": lab,
                        "agents": n, "mode": mode, "wait": w, "placement": p.name,
                        "rate_hz": st.rate_hz, "ticks": recorded,
                        "warmup_ticks": m.world["warmup_ticks"],
                        "ticks_per_s": m.world["ticks_per_s"],
                        "tick_p50_us": h["tick"]["p50_us"], "tick_p90_us": h["tick"]["p90_us"],
                        "tick_p99_us": h["tick"]["p99_us"], "tick_p999_us": h["tick"]["p999_us"],
                        "tick_max_us": h["tick"]["max_us"], "tick_mean_us": h["tick"]["mean_us"],
                        "deadline_misses": misses,
                        "deadline_miss_rate": if recorded > 0 { misses as f64 / recorded as f64 } else { 0.0 },
                        "agent_deadline_misses": m.summary["deadline_misses"],
                        "jitter": if mode == "realtime" { hop(&h["jitter"]) } else { Value::Null },
                        "hops": { "deliver": hop(&h["deliver"]), "compute": hop(&h["compute"]), "return": hop(&h["return"]) },
                        "cpu_s": { "world": m.cpu.world, "navigator": m.cpu.navigator,
                                   "agents_total": m.cpu.agents, "agent_mean": m.cpu.agents / n as f64 },
                        "wall_s": m.wall_s,
                        "floor": { "compute_tick_us": cfloor, "ipc_one_way_p50_us": one_way, "bound_us": bound },
                        "ratio": { "to_compute": p50 / cfloor, "to_ipc_one_way": p50 / one_way, "to_bound": p50 / bound },
                        "hlog": format!("hlog/{lab}.hlog"),
                        "distribution": h["tick"]["curve"],
                    });
                    let t = targets(&r, st.rate_hz, st.ticks);
                    r["targets"] = Value::Array(t);
                    results.push(r);
                }
            }
        }
    }

    let mut machine = mach;
    machine["loadavg_end"] = json!(loadavg());
    let floors = json!({
        "compute_tick_us": compute.iter().map(|(n, v)| (n.to_string(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "ipc_rtt_block_p50_us": find_ipc("block", &st.placements[0].name).map(IpcFloor::p50_us),
        "ipc_rtt_spin_p50_us": find_ipc("spin", &st.placements[0].name).map(IpcFloor::p50_us),
        "ipc_placement": st.placements[0].name,
        "ipc": ipc.iter().map(IpcFloor::to_json).collect::<Vec<_>>(),
    });
    let doc = json!({
        "machine": machine,
        "config": {
            "agents": st.agents, "modes": st.modes, "waits": st.waits,
            "placements": st.placements.iter().map(|p| p.name.clone()).collect::<Vec<_>>(),
            "rate_hz": st.rate_hz, "ticks": st.ticks, "quick": st.quick,
            "scenario": "lattice-50 with initial.count=n, box 13 sqrt(n) m",
            "ipc_round_trips": st.round_trips,
            "wall_s": started.elapsed().as_secs_f64(),
        },
        "floors": floors,
        "results": results,
        "failed": failed,
    });
    let path = out.join("bench.json");
    std::fs::write(&path, serde_json::to_string_pretty(&doc)?)
        .with_context(|| format!("writing {}", path.display()))?;
    let plots = if results_empty(&doc) {
        Vec::new()
    } else {
        crate::bench_report::plots(&doc, out)?
    };
    print!("{}", crate::bench_report::table(&doc));
    if let Some(b) = &st.baseline {
        print!("{}", crate::bench_report::compare(&doc, b));
    }
    println!("  bench.json     {}", path.display());
    for p in plots {
        println!("  plot           {}", p.display());
    }
    println!("  histograms     {}", out.join("hlog").display());
    if !failed.is_empty() {
        eprintln!(
            "swarm bench: {} configuration(s) failed (see `failed` in bench.json)",
            failed.len()
        );
        return Ok(exit::FAILED);
    }
    Ok(exit::OK)
}
