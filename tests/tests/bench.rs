//! `swarm bench`: a tiny real run writes bench.json with the keys outside checks read,
//! sane values, parseable HdrHistogram logs and the plots; bad options exit 2 naming the
//! option; a baseline comparison prints the change. No timing is asserted.

use base64::Engine;
use tests::{arg, assert_clean, json, run_id, swarm, tmp, WATCHDOG};

/// `swarm bench ARGS.. --out OUT --run-id ID`, started.
fn start_bench(out: &std::path::Path, id: &str, args: &[&str]) -> tests::Proc {
    let out = arg(out);
    let mut all = vec!["bench"];
    all.extend_from_slice(args);
    all.extend(["--out", &out, "--run-id", id]);
    tests::Proc::spawn(tests::cmd("swarm", &all))
}

/// `swarm bench ARGS.. --out OUT --run-id ID`, to its end.
fn bench(out: &std::path::Path, id: &str, args: &[&str]) -> tests::Output {
    start_bench(out, id, args).wait(WATCHDOG)
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("`{k}` is not a number in {v}"))
}

#[test]
fn tiny_bench_writes_every_key_histogram_log_and_plot() {
    let dir = tmp();
    let out = dir.path().join("bench");
    let id = run_id("bench");
    let o = bench(
        &out,
        &id,
        &[
            "--agents",
            "2,3",
            "--modes",
            "lockstep,realtime",
            "--wait",
            "block",
            "--ticks",
            "200",
        ],
    );
    o.ok();
    for id in [format!("{id}-c1"), format!("{id}-c4"), format!("{id}-f0")] {
        assert_clean(&id);
    }
    // The table names every figure with its floors.
    for word in [
        "floors",
        "compute (in-process sim)",
        "IPC round trip",
        "x bound",
        "deliver",
        "targets:",
    ] {
        assert!(
            o.stdout.contains(word),
            "`{word}` missing from\n{}",
            o.stdout
        );
    }
    // The floor passes beside each of the four configurations; the paced one (the ticks
    // at the period) beside the two realtime ones only: lockstep ticks wait for no period.
    let floor_lines: Vec<&str> = o
        .stderr
        .lines()
        .filter(|l| l.contains("floor: compute CPU before / after"))
        .collect();
    assert_eq!(floor_lines.len(), 4, "{}", o.stderr);
    let paced = floor_lines
        .iter()
        .filter(|l| l.contains(", at the tick's period "))
        .count();
    assert_eq!(paced, 2, "{}", o.stderr);
    let b = json(&out.join("bench.json"));
    let m = &b["machine"];
    assert!(!m["cpu_model"].as_str().unwrap().is_empty());
    assert!(m["cores"].as_u64().unwrap() >= 1);
    assert!(!m["kernel"].as_str().unwrap().is_empty());
    let f = &b["floors"];
    for n in ["2", "3"] {
        let c = num(&f["compute_tick_us"], n);
        assert!(c > 0.0 && c < 1e6, "compute floor n={n}: {c}");
    }
    let (blk, spin) = (
        num(f, "ipc_rtt_block_p50_us"),
        num(f, "ipc_rtt_spin_p50_us"),
    );
    assert!(blk > 0.0 && spin > 0.0, "{f}");
    let results = b["results"].as_array().unwrap();
    assert_eq!(results.len(), 4, "2 agent counts x 2 modes");
    let mut seen = Vec::new();
    for r in results {
        let n = r["agents"].as_u64().unwrap();
        let mode = r["mode"].as_str().unwrap().to_string();
        seen.push((n, mode.clone()));
        assert_eq!(r["wait"], "block");
        assert_eq!(r["placement"], "default");
        assert_eq!(num(r, "rate_hz"), 1000.0);
        // 201 ticks (0..=200) less the 10 warm-up ticks.
        assert_eq!(r["ticks"].as_u64().unwrap(), 191, "{r}");
        let (p50, p99, p999, max) = (
            num(r, "tick_p50_us"),
            num(r, "tick_p99_us"),
            num(r, "tick_p999_us"),
            num(r, "tick_max_us"),
        );
        assert!(p50 > 0.0 && p50 <= p99 && p99 <= p999 && p999 <= max, "{r}");
        assert!(num(r, "ticks_per_s") > 0.0);
        let misses = r["deadline_misses"].as_u64().unwrap();
        if mode == "lockstep" {
            assert_eq!(misses, 0, "lockstep never misses");
        } else {
            assert!(misses <= 191);
        }
        for hop in ["deliver", "compute", "return"] {
            let h = &r["hops"][hop];
            let count = h["count"].as_u64().unwrap();
            if mode == "lockstep" {
                assert_eq!(count, 191 * n, "{hop}: every command of every tick: {h}");
            } else {
                assert!(count >= 1 && count <= 191 * n, "{hop}: {h}");
            }
            assert!(num(h, "p50_us") <= num(h, "max_us"));
        }
        let cpu = &r["cpu_s"];
        assert!(
            num(cpu, "world") > 0.0 && num(cpu, "agents_total") > 0.0,
            "{cpu}"
        );
        assert!(
            (num(&r["floor"], "compute_tick_us") - num(&f["compute_tick_us"], &n.to_string()))
                .abs()
                < 1e-9
        );
        // The HdrHistogram log parses and holds the five histograms, the tick one with every tick.
        let hlog = out.join(r["hlog"].as_str().unwrap());
        let text = std::fs::read(&hlog).unwrap();
        let mut tags = Vec::new();
        for e in hdrhistogram::serialization::interval_log::IntervalLogIterator::new(&text) {
            if let hdrhistogram::serialization::interval_log::LogEntry::Interval(h) = e.unwrap() {
                let tag = h.tag().unwrap().as_str().to_string();
                let bytes = base64::engine::general_purpose::STANDARD
                    .decode(h.encoded_histogram())
                    .unwrap();
                let hist: hdrhistogram::Histogram<u64> =
                    hdrhistogram::serialization::Deserializer::new()
                        .deserialize(&mut &bytes[..])
                        .unwrap();
                if tag == "tick" {
                    assert_eq!(hist.len(), 191);
                    assert!((hist.max() as f64 / 1e3 - max).abs() <= max * 0.01 + 0.01);
                }
                tags.push(tag);
            }
        }
        assert_eq!(tags, ["tick", "deliver", "compute", "return", "jitter"]);
    }
    seen.sort();
    assert_eq!(
        seen,
        [
            (2, "lockstep".into()),
            (2, "realtime".into()),
            (3, "lockstep".into()),
            (3, "realtime".into())
        ]
    );
    for png in ["tick_latency_vs_n.png", "latency_distribution.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
    }

    // The same folder as a baseline: every configuration is matched.
    let again = dir.path().join("again");
    let base = out.join("bench.json");
    let o = bench(
        &again,
        &run_id("bench"),
        &[
            "--agents",
            "2",
            "--modes",
            "lockstep",
            "--wait",
            "block",
            "--ticks",
            "100",
            "--baseline",
            &arg(&base),
        ],
    );
    o.ok();
    assert!(
        o.stdout.contains("change against the baseline"),
        "{}",
        o.stdout
    );
    assert!(
        o.stdout.contains("n=2    lockstep block   default"),
        "{}",
        o.stdout
    );
    assert!(!o
        .stdout
        .contains("no configuration of this run is in the baseline"));
}

#[test]
fn a_realtime_bench_reports_the_machine_probe_steal_unexplained_misses_and_pss() {
    let dir = tmp();
    let out = dir.path().join("bench");
    let id = run_id("bench-probe");
    // 1.5 s of ticks: long enough for the world's first progress report (tick 0's time).
    let o = bench(
        &out,
        &id,
        &[
            "--agents",
            "2",
            "--modes",
            "realtime",
            "--wait",
            "block",
            "--ticks",
            "1500",
            "--rt",
            "--placement",
            "split",
        ],
    );
    o.ok();
    assert_clean(&format!("{id}-c1"));
    let b = json(&out.join("bench.json"));
    let sched = b["config"]["realtime_scheduling"]
        .as_str()
        .unwrap()
        .to_string();
    // --rt is in force where the machine allows it, and one line says which.
    if sched == "fifo" {
        assert!(
            o.stderr
                .contains("swarm: --rt: SCHED_FIFO world 80 > agents 70 > navigator 60"),
            "{}",
            o.stderr
        );
    } else {
        assert_eq!(sched, "none");
        assert!(
            o.stderr.contains("swarm: --rt not in force"),
            "{}",
            o.stderr
        );
    }
    let f = &b["floors"];
    let (p50, p99, max) = (
        num(f, "timer_wake_p50_us"),
        num(f, "timer_wake_p99_us"),
        num(f, "timer_wake_max_us"),
    );
    assert!(p50 > 0.0 && p50 <= p99 && p99 <= max, "{f}");
    let r = &b["results"][0];
    // 1501 ticks less 75 of warm-up.
    let ticks = r["ticks"].as_u64().unwrap();
    assert_eq!(ticks, 1426, "{r}");
    let p = &r["probe"];
    // A thread per CPU and phase (at 1 ms: ahead of the world's wake-up and after the
    // tick's start), also after the IPC floor of `split` pinned the bench to CPU 0 for
    // its ping.
    let threads = p["threads"].as_u64().unwrap();
    assert_eq!(threads, 2 * b["machine"]["cores"].as_u64().unwrap(), "{p}");
    // Each thread wakes once a period over the recorded ticks (fewer if it was stalled).
    let wakes = p["wakes"].as_u64().unwrap();
    assert!(wakes >= 1 && wakes <= threads * ticks, "{p}");
    // This configuration is the only one: the floors are its probe's.
    assert_eq!(num(p, "p99_us"), p99);
    assert_eq!(num(p, "max_us"), max);
    assert!(p["stalls"].as_u64().unwrap() <= wakes);
    assert_eq!(
        p["fifo_priority"].as_u64(),
        (sched == "fifo").then_some(90),
        "{p}"
    );
    let steal = num(r, "steal_percent");
    assert!((0.0..=100.0).contains(&steal), "{r}");
    let misses = r["deadline_misses"].as_u64().unwrap();
    let unexplained = r["misses_unexplained"].as_u64().unwrap();
    assert!(unexplained <= misses, "{r}");
    let listed = r["unexplained_ticks"].as_array().map_or(0, Vec::len);
    assert_eq!(listed as u64, unexplained, "{r}");
    // Half-period stalls explain at least what whole ones do.
    assert!(
        r["misses_without_half_stall"].as_u64().unwrap() <= unexplained,
        "{r}"
    );
    let pss = &r["pss_kb"];
    assert_eq!(pss["agent_processes"], 2, "{pss}");
    for role in ["world", "navigator", "agents_total"] {
        let kb = pss[role].as_u64().unwrap();
        assert!(kb > 100 && kb < 4 << 20, "{role}: {pss}");
    }
    for word in [
        "timer wake-up (machine probe",
        "machine probe (timer wake-up lateness",
        "unexpl",
    ] {
        assert!(
            o.stdout.contains(word),
            "`{word}` missing from\n{}",
            o.stdout
        );
    }
}

#[test]
fn bad_bench_options_exit_2_naming_the_option() {
    let dir = tmp();
    let out = arg(&dir.path().join("b"));
    for (args, needle) in [
        (vec!["--agents", "6,x"], "--agents"),
        (vec!["--agents", "1"], "--agents"),
        (vec!["--modes", "fast"], "--modes"),
        (vec!["--wait", "sleepy"], "--wait"),
        (vec!["--placement", "moon"], "--placement"),
        (vec!["--rate=-5"], "--rate"),
        (vec!["--rate", "abc"], "--rate"),
        (vec!["--ticks", "5"], "--ticks"),
        (vec!["--repeat", "0"], "--repeat"),
        (vec!["--duration", "0"], "--duration"),
        (vec!["--ticks", "100", "--duration", "1"], "--duration"),
        (vec!["--baseline", "/nonexistent/bench.json"], "--baseline"),
        (
            vec!["--rt", "--wait", "block,spin"],
            "--rt with --wait spin",
        ),
    ] {
        let mut a = vec!["bench", "--out", &out];
        a.extend(args.iter().copied());
        let o = swarm(&a, WATCHDOG);
        o.expect_code(2);
        assert!(
            o.stderr.contains(needle),
            "{args:?}: stderr lacks `{needle}`:\n{}",
            o.stderr
        );
        assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    }
    assert!(
        !dir.path().join("b").exists(),
        "bad input must not start a run"
    );
}

/// `--agents-per-process 1,4`: each K is its own configuration, labelled and recorded,
/// and its run hosts the agents K to a process.
#[test]
fn agents_per_process_values_are_configurations_side_by_side() {
    let dir = tmp();
    let out = dir.path().join("bench");
    let id = run_id("bench-k");
    let o = bench(
        &out,
        &id,
        &[
            "--agents",
            "8",
            "--agents-per-process",
            "4,1",
            "--modes",
            "lockstep",
            "--wait",
            "block",
            "--ticks",
            "100",
        ],
    );
    o.ok();
    for id in [format!("{id}-c1"), format!("{id}-c2"), format!("{id}-f0")] {
        assert_clean(&id);
    }
    let doc = json(&out.join("bench.json"));
    let results = doc["results"].as_array().unwrap();
    let got: Vec<(&str, u64)> = results
        .iter()
        .map(|r| {
            // Absent when 1 (one process per agent, as in bench.json files before K).
            let k = r["agents_per_process"].as_u64().unwrap_or(1);
            (r["label"].as_str().unwrap(), k)
        })
        .collect();
    assert_eq!(
        got,
        [
            ("n8-lockstep-block-default", 1),
            ("n8-k4-lockstep-block-default", 4)
        ]
    );
    assert!(
        results[0].get("agents_per_process").is_none(),
        "{}",
        results[0]
    );
    // The K = 4 run started two agent processes (ids 0 and 4), the K = 1 run eight.
    let agent_processes = |label: &str| {
        let p = json(&out.join("runs").join(label).join("processes.json"));
        let ids: Vec<u64> = p
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| p["role"] == "agent")
            .map(|p| p["id"].as_u64().unwrap())
            .collect();
        ids
    };
    assert_eq!(agent_processes("n8-k4-lockstep-block-default"), [0, 4]);
    assert_eq!(agent_processes("n8-lockstep-block-default").len(), 8);
    assert!(o.stdout.contains("     8/4 lockstep block"), "{}", o.stdout);
}

/// Realtime for 3 s: the CPU every process spent per agent-tick while the swarm ticked,
/// beside the compute floor per agent-tick of the same run, and its target.
#[test]
fn a_slow_agent_s_late_commands_are_kept_with_where_their_deadline_passed() {
    let dir = tmp();
    let out = dir.path().join("bench");
    let id = run_id("bench-late");
    // Agent 1 sleeps 15 ms before each command, at ticks of 10 ms: every command it
    // sends is late, and the deadline passes while it computes (or, if it took the
    // perception up only after the deadline, on the way in).
    let o = bench(
        &out,
        &id,
        &[
            "--agents",
            "2",
            "--modes",
            "realtime",
            "--wait",
            "block",
            "--rate",
            "100",
            "--ticks",
            "300",
            "--agent-delay",
            "1:15000",
        ],
    );
    o.ok();
    assert!(o.stdout.contains("late commands"), "{}", o.stdout);
    let b = json(&out.join("bench.json"));
    let r = &b["results"][0];
    let late = &r["late_commands"];
    let count = |part: &str, k: &str| late[part][k].as_u64().unwrap();
    let all: u64 = ["start", "deliver", "compute", "return"]
        .iter()
        .map(|k| count("all", k))
        .sum();
    assert!(count("all", "compute") > 50, "{late}");
    assert_eq!(count("all", "return"), 0, "{late}");
    for k in ["start", "deliver", "compute", "return"] {
        assert!(count("unexplained", k) <= count("all", k), "{late}");
    }
    // At most one late command per agent-tick missed.
    assert!(all <= r["agent_deadline_misses"].as_u64().unwrap(), "{r}");
    // The world's own record: agent 1 only, each after the 10 ms deadline and sent at
    // least 15 ms after it held its perception.
    let label = r["label"].as_str().unwrap();
    let w = json(&out.join("hlog").join(format!("{label}.json")));
    let cmds = w["late_commands"].as_array().unwrap();
    assert_eq!(cmds.len() as u64, all, "{w}");
    for c in cmds {
        assert_eq!(c["agent"], 1, "{c}");
        assert!(num(c, "arrived_us") > 10_000.0, "{c}");
        assert!(num(c, "sent_us") >= num(c, "received_us") + 14_900.0, "{c}");
    }
    // Every recorded missed tick is in the world's record of how it began them, and the
    // world itself began most of them on time (it is the agent that is slow).
    let missed = w["missed_ticks"].as_array().unwrap();
    assert_eq!(
        missed.len() as u64,
        r["deadline_misses"].as_u64().unwrap(),
        "{r}"
    );
    let m = &r["missed_ticks"]["all"];
    let starts: u64 = ["overran", "woke_late", "on_time"]
        .iter()
        .map(|k| m[k].as_u64().unwrap())
        .sum();
    assert_eq!(starts, missed.len() as u64, "{m}");
    assert!(m["on_time"].as_u64().unwrap() * 2 > starts, "{m}");
    // Every unexplained tick is listed with the latest wake-up of each probe thread near
    // it, and none of those came a whole period (10 ms) late: that would explain it.
    let listed = r["unexplained_ticks"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(
        listed.len() as u64,
        r["misses_unexplained"].as_u64().unwrap(),
        "{r}"
    );
    let threads = r["probe"]["threads"].as_u64().unwrap() as usize;
    for u in &listed {
        let worst = u["probe_worst_us"].as_array().unwrap();
        assert_eq!(worst.len(), threads, "{u}");
        assert!(worst.iter().all(|w| w.as_f64().unwrap() < 10_000.0), "{u}");
    }
    assert!(
        o.stdout
            .contains("missed ticks by how the world began them"),
        "{}",
        o.stdout
    );
    assert_clean(&format!("{id}-c1"));
}

#[test]
fn realtime_bench_reports_cpu_per_agent_tick_beside_its_floor() {
    let dir = tmp();
    let out = dir.path().join("bench");
    let id = run_id("bench-cpu");
    let o = bench(
        &out,
        &id,
        &[
            "--agents", "6", "--modes", "realtime", "--wait", "block", "--rate", "100", "--ticks",
            "300",
        ],
    );
    o.ok();
    assert!(
        o.stdout.contains("CPU per agent-tick while ticking"),
        "{}",
        o.stdout
    );
    let b = json(&out.join("bench.json"));
    let r = &b["results"][0];
    let c = &r["cpu_per_agent_tick"];
    // Progress reports come every 0.5 s: samples from after the warm-up (tick 15) to
    // before the end (tick 300) span at least 150 ticks.
    let ticks = c["ticks"].as_u64().unwrap();
    assert!((150..=285).contains(&ticks), "{c}");
    // Ticks of 10 ms are probed every 1 ms, by one thread per CPU (ahead of the world's
    // wake-ups only: a second thread's after the tick's start would preempt the work):
    // about ten wake-ups a thread a recorded tick (285 of them), fewer only for stalls.
    let p = &b["results"][0]["probe"];
    assert_eq!(p["threads"], b["machine"]["cores"], "{p}");
    let per_thread = p["wakes"].as_u64().unwrap() / p["threads"].as_u64().unwrap();
    assert!((1000..=2860).contains(&per_thread), "{p}");
    let (all, world, agents, floor) = (
        num(c, "all_us"),
        num(c, "world_us"),
        num(c, "agents_us"),
        num(c, "floor_us"),
    );
    assert!(all > 0.0 && world > 0.0 && agents > 0.0, "{c}");
    assert!(world + agents <= all + 1e-9, "{c}");
    // The floor: the simulator's CPU per agent-tick in a pass before the configuration
    // and one after, their mean; each near the wall-clock pass at the bench's start (the
    // host's speed moves, not fourfold).
    let (before, after) = (num(c, "floor_before_us"), num(c, "floor_after_us"));
    assert!((floor - (before + after) / 2.0).abs() < 1e-9, "{c}");
    let wall = num(&b["floors"]["compute_tick_us"], "6") / 6.0;
    for pass in [before, after] {
        assert!(pass > wall / 4.0 && pass < wall * 4.0, "{c} against {wall}");
    }
    assert!((num(c, "to_floor") - all / floor).abs() < 1e-6, "{c}");
    // The paced floor: the same ticks at the 10 ms period, each after a sleep. A tick of
    // six agents is a few microseconds, and after a sleep the CPU comes to it cold: seen
    // 6.7 times dearer than back to back here, but the same work, not a hundredfold.
    let paced = num(c, "floor_paced_us");
    assert!(
        paced > wall / 4.0 && paced < wall * 100.0,
        "{c} against {wall}"
    );
    assert!((num(c, "to_paced_floor") - all / paced).abs() < 1e-6, "{c}");
    assert!(o.stdout.contains("x paced"), "{}", o.stdout);
    // Every tick wakes the world and each of the six agent processes at least once.
    let (runs, world_runs) = (num(c, "runs_per_tick"), num(c, "world_runs_per_tick"));
    assert!(
        (6.0..100.0).contains(&runs) && (0.9..20.0).contains(&world_runs),
        "{c}"
    );
    // The wake-ups' share at the probe's CPU per wake-up.
    let per_wake = num(p, "cpu_per_wake_us");
    assert!(per_wake > 0.0 && per_wake < 5000.0, "{p}");
    assert!(
        (num(c, "wakes_us") - runs * per_wake / 6.0).abs() < 1e-6,
        "{c}"
    );
    assert!(o.stdout.contains("runs/tick"), "{}", o.stdout);
    let t = r["targets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["target"] == "realtime: CPU per agent-tick <= 3x the compute floor")
        .expect("the CPU target");
    assert_eq!(t["met"], all / floor <= 3.0, "{t}");
    let detail = t["detail"].as_str().unwrap();
    assert!(
        detail.contains(&format!("{:.1}x the paced floor", all / paced)),
        "{t}"
    );
    assert_clean(&format!("{id}-c1"));
}

/// An output folder whose bench.json is a folder, or that is a file, is refused before
/// the first floor: nothing measured is lost at the end for a place to put it.
#[test]
fn an_output_folder_the_bench_cannot_write_exits_2_before_it_measures() {
    let dir = tmp();
    let out = dir.path().join("b");
    std::fs::create_dir_all(out.join("bench.json")).unwrap();
    let o = bench(
        &out,
        &run_id("bench-out"),
        &["--agents", "2", "--ticks", "100"],
    );
    o.expect_code(2);
    assert!(
        o.stderr
            .contains("bench.json there is a folder; the run writes a file of that name"),
        "{}",
        o.stderr
    );
    assert!(!out.join("hlog").exists(), "it measured: {}", o.stderr);

    let file = dir.path().join("f");
    std::fs::write(&file, "not a folder").unwrap();
    let o = bench(
        &file,
        &run_id("bench-out"),
        &["--agents", "2", "--ticks", "100"],
    );
    o.expect_code(2);
    assert!(o.stderr.contains("cannot make the folder"), "{}", o.stderr);
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "not a folder");
}

/// SIGINT during the second configuration, after its first progress line: exit 130, and
/// bench.json keeps the first configuration's result and names the one cut short.
#[test]
fn an_interrupted_bench_keeps_what_it_measured() {
    let dir = tmp();
    let out = dir.path().join("b");
    let id = run_id("bench-int");
    let p = start_bench(
        &out,
        &id,
        &[
            "--agents",
            "2",
            "--modes",
            "lockstep,realtime",
            "--wait",
            "block",
            "--ticks",
            "30000",
        ],
    );
    let second = out.join("runs").join("n2-realtime-block-default");
    let started = tests::wait_until(WATCHDOG, || second.join("processes.json").exists());
    assert!(started, "the second configuration did not start");
    // Off a terminal the ticks done are a line every 5 s: one at least.
    std::thread::sleep(std::time::Duration::from_secs(6));
    p.signal(nix::sys::signal::Signal::SIGINT);
    let o = p.wait(WATCHDOG);
    o.expect_code(130);
    assert!(
        o.stderr
            .contains("stopped by a signal; 1 configuration(s) not measured"),
        "{}",
        o.stderr
    );
    let progress = o
        .stderr
        .lines()
        .find(|l| l.starts_with("      ticks: ") && l.contains("/30000 ("));
    assert!(progress.is_some(), "no progress line in {}", o.stderr);
    let doc = json(&out.join("bench.json"));
    let labels: Vec<&str> = doc["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["n2-lockstep-block-default"]);
    assert_eq!(
        doc["not_run"],
        serde_json::json!(["n2-realtime-block-default"])
    );
    assert_eq!(doc["failed"], serde_json::json!([]));
    for id in [format!("{id}-c1"), format!("{id}-c2"), format!("{id}-f0")] {
        assert_clean(&id);
    }
}

/// `--repeat 2`: the configuration measured twice, in rounds, each round its own labelled
/// result, and each target counted over the two.
#[test]
fn a_repeated_configuration_runs_in_rounds_and_its_targets_are_counted() {
    let dir = tmp();
    let out = dir.path().join("bench");
    let id = run_id("bench-rep");
    let o = bench(
        &out,
        &id,
        &[
            "--agents", "6", "--modes", "lockstep", "--wait", "block", "--ticks", "100",
            "--repeat", "2",
        ],
    );
    o.ok();
    for id in [format!("{id}-c1"), format!("{id}-c2"), format!("{id}-f0")] {
        assert_clean(&id);
    }
    let doc = json(&out.join("bench.json"));
    assert_eq!(doc["config"]["rounds"], 2);
    let results = doc["results"].as_array().unwrap();
    let got: Vec<(&str, u64)> = results
        .iter()
        .map(|r| (r["label"].as_str().unwrap(), r["round"].as_u64().unwrap()))
        .collect();
    assert_eq!(
        got,
        [
            ("n6-lockstep-block-default-r1", 1),
            ("n6-lockstep-block-default-r2", 2)
        ]
    );
    for (label, _) in &got {
        assert!(out.join("runs").join(label).join("summary.json").exists());
    }
    assert!(
        o.stderr.contains("[2/2] n6-lockstep-block-default-r2 ..."),
        "{}",
        o.stderr
    );
    // The ticks/s target over both rounds, as many met as bench.json says.
    let target = "lockstep n=6: >= 25000 ticks/s";
    let met = results
        .iter()
        .filter(|r| {
            r["targets"]
                .as_array()
                .unwrap()
                .iter()
                .any(|t| t["target"] == target && t["met"] == true)
        })
        .count();
    let block = o
        .stdout
        .split("targets over the 2 rounds:\n")
        .nth(1)
        .unwrap_or_else(|| panic!("no rounds block in {}", o.stdout));
    let line = format!("  [met in {met} of 2] {target} (n6-lockstep-block-default)");
    assert!(
        block.lines().any(|l| l.starts_with(&line)),
        "no `{line}` in {block}"
    );
}
