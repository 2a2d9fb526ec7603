//! The launcher refuses bad input itself, before it starts anything: every option of
//! `run`, `soak` and `bench` is checked by `swarm` (exit 2, the option named; no process,
//! no /dev/shm file, no run folder), and a path that is no scenario file is refused at
//! once instead of read without bound.

use std::time::{Duration, Instant};
use tests::{arg, processes_mentioning, run_id, shm_files, swarm, tmp, WATCHDOG};

#[test]
fn a_path_that_is_no_scenario_file_is_refused_at_once() {
    let d = tmp();
    let big = d.path().join("big.toml");
    std::fs::write(&big, "#".repeat((1 << 20) + 1)).unwrap();
    let out = arg(&d.path().join("out"));
    for args in [
        vec!["check", "/dev/zero"],
        vec!["check", big.to_str().unwrap()],
        vec!["sim", "/dev/zero", "--out", &out],
        vec!["run", "/dev/zero", "--out", &out],
        vec!["soak", "/dev/zero", "--out", &out],
    ] {
        let t = Instant::now();
        let o = swarm(&args, Duration::from_secs(30));
        let took = t.elapsed();
        o.expect_code(2);
        assert!(
            o.stderr
                .contains("is larger than 1 MiB: not a scenario file"),
            "{args:?}: {}",
            o.stderr
        );
        // Spawning the binary included, on a loaded machine; it used to read for ever.
        assert!(took < Duration::from_secs(2), "{args:?} took {took:?}");
    }
    assert!(!d.path().join("out").exists());
}

/// Run `swarm ARGS --out OUT --run-id ID`: exit 2 naming `needle`, nothing started.
fn refused(args: &[&str], needle: &str) {
    let d = tmp();
    let out = d.path().join("out");
    let id = run_id("refused");
    let mut a = args.to_vec();
    let out_arg = arg(&out);
    if args[0] != "bench" {
        a.extend(["--run-id", &id]);
    }
    a.extend(["--out", &out_arg]);
    let o = swarm(&a, WATCHDOG);
    o.expect_code(2);
    assert!(
        o.stderr.contains(needle),
        "{a:?}: stderr lacks `{needle}`:\n{}",
        o.stderr
    );
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert!(!out.exists(), "{a:?}: a run folder was made");
    assert!(shm_files(&id).is_empty(), "{a:?}: {:?}", shm_files(&id));
    assert!(processes_mentioning(&id).is_empty(), "{a:?}");
}

#[test]
fn every_run_option_is_checked_before_any_process_starts() {
    for (args, needle) in [
        (vec!["--watchdog", "nan"], "--watchdog"),
        (vec!["--watchdog=-1"], "--watchdog"),
        (vec!["--start-timeout", "0"], "--start-timeout"),
        (vec!["--start-timeout", "inf"], "--start-timeout"),
        (vec!["--brake-tau", "0"], "--brake-tau"),
        (vec!["--brake-tau", "nan"], "--brake-tau"),
        (vec!["--log-level", "world=loud"], "--log-level"),
        (vec!["--wait", "hybrid:x"], "--wait"),
        (vec!["--wait", "sleepy"], "--wait"),
        (vec!["--placement", "moon"], "--placement"),
        (vec!["--mode", "fast"], "--mode"),
        (vec!["--on-agent-exit", "retry"], "--on-agent-exit"),
        (vec!["--duration", "0"], "--duration"),
        (vec!["--duration", "2x"], "--duration"),
        (vec!["--agent-delay", "7:100"], "--agent-delay"),
        (vec!["--set", "control.bump_h=2"], "control.bump_h"),
    ] {
        let mut a = vec!["run", "paper-triangle"];
        a.extend(args);
        refused(&a, needle);
    }
    let long = "a".repeat(41);
    let mut a = vec!["run", "paper-triangle", "--out", "/nonexistent/x"];
    a.extend(["--run-id", &long]);
    let o = swarm(&a, WATCHDOG);
    o.expect_code(2);
    assert!(
        o.stderr.contains("--run-id") && o.stderr.contains("1-40"),
        "{}",
        o.stderr
    );
}

#[test]
fn every_soak_and_bench_option_is_checked_before_any_process_starts() {
    for (args, needle) in [
        (vec!["--watchdog", "0"], "--watchdog must be > 0"),
        (vec!["--brake-tau", "0"], "--brake-tau"),
        (vec!["--start-timeout", "nan"], "--start-timeout"),
        (vec!["--stall-for", "soon"], "--stall-for"),
        (vec!["--log-level", "world=loud"], "--log-level"),
        (vec!["--rate", "1e9"], "--rate 1000000000"),
    ] {
        let mut a = vec!["soak", "--duration", "20s"];
        a.extend(args);
        refused(&a, needle);
    }
    // A bench prefix leaves room for the -cK / -fK it appends.
    let prefix = "b".repeat(35);
    refused(&["bench", "--run-id", &prefix], "--run-id");
    refused(&["bench", "--placement", "default,moon"], "--placement");
    refused(
        &["bench", "--modes", "lockstep,", "--ticks", "100"],
        "--modes",
    );
}

/// `auto` counts the agent processes as the launcher starts them: six agents to a process
/// with agent 3 external are two processes (0-2 and 4-5). At 1 kHz under SCHED_FIFO it
/// paces one agent process on the core the world leaves free, but two would take turns
/// polling there, so on two cores they block.
#[test]
fn auto_waits_count_a_group_cut_by_an_external_agent_as_two_processes() {
    let d = tmp();
    let run = |id: &str, extra: &[&str]| {
        let out = arg(&d.path().join(id));
        let mut args = vec![
            "run",
            "--mode",
            "realtime",
            "--set",
            "run.dt=0.001",
            "--agents-per-process",
            "6",
            "--rt",
            "--duration",
            "0.2",
            "--start-timeout",
            "2",
            "--run-id",
            id,
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        swarm(&args, WATCHDOG)
    };
    let (one, two) = (run_id("auto-one"), run_id("auto-two"));
    let alone = run(&one, &[]);
    alone.ok();
    // The external agent never comes: the run fails, but it has said how it waits.
    let cut = run(&two, &["--external", "3"]);
    cut.expect_code(1);
    let fifo = alone.stderr.contains("--rt: SCHED_FIFO");
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    // A finished run's summary says `wait  <w>, ...`; the launch line on stderr `(wait <w>: ...`.
    let waits = |o: &tests::Output| {
        ["paced", "block"]
            .into_iter()
            .find(|w| {
                o.stderr.contains(&format!("(wait {w}:"))
                    || o.stdout.contains(&format!("  wait           {w},"))
            })
            .unwrap_or_else(|| panic!("no wait line in\n{}\n{}", o.stdout, o.stderr))
    };
    assert_eq!(
        waits(&alone),
        if fifo && cores >= 2 { "paced" } else { "block" }
    );
    assert_eq!(
        waits(&cut),
        if fifo && cores >= 3 { "paced" } else { "block" }
    );
    tests::assert_clean(&one);
    tests::assert_clean(&two);
}
