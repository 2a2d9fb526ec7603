//! `swarm soak` through the real binaries: a one-minute soak with every fault kind
//! recovers from all of them; a NaN (or infinite, or absurd) command never reaches the
//! integrator; the log stays readable after SIGKILL of the world and of the launcher.
//! The one-hour soak is `scripts/soak-1h.sh`, not part of the test run.

use nix::sys::signal::Signal;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::Duration;
use tests::{arg, assert_clean, cmd, json, read, run_id, swarm, tmp, wait_until, Proc};

/// A soak may take its duration plus start, stop and check time; generous for a loaded box.
const SOAK_WATCHDOG: Duration = Duration::from_secs(300);

const KINDS: [&str; 6] = [
    "kill-agent",
    "stall-agent",
    "slow-agent",
    "corrupt-command",
    "kill-navigator",
    "kill-world",
];

/// Every line of a JSON-lines file but a torn last one; panics on a bad inner line.
fn events(dir: &Path) -> Vec<Value> {
    let text = read(&dir.join("events.jsonl"));
    let complete = text.ends_with('\n') || text.is_empty();
    let lines: Vec<&str> = text.lines().collect();
    let keep = if complete {
        lines.len()
    } else {
        lines.len() - 1
    };
    lines[..keep]
        .iter()
        .map(|l| {
            serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("events.jsonl: unreadable line {l:?}: {e}"))
        })
        .collect()
}

/// The ticks of a CSV file's whole lines (first column), skipping the header.
fn csv_ticks(path: &Path) -> Vec<u64> {
    let text = read(path);
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().skip(1).collect();
    let keep = if complete {
        lines.len()
    } else {
        lines.len().saturating_sub(1)
    };
    lines[..keep]
        .iter()
        .map(|l| {
            l.split(',')
                .next()
                .and_then(|t| t.parse().ok())
                .unwrap_or_else(|| panic!("{}: bad line {l:?}", path.display()))
        })
        .collect()
}

/// Assert the recorded ticks are 0, k, 2k, ... each exactly once, with no gap.
fn assert_contiguous(ticks: &[u64], every: u64) {
    assert!(!ticks.is_empty(), "no tick recorded");
    for (i, t) in ticks.iter().enumerate() {
        assert_eq!(*t, i as u64 * every, "tick {i} of the log is {t}");
    }
}

#[test]
fn one_minute_soak_with_every_fault_kind_recovers_from_all() {
    let d = tmp();
    let out = d.path().join("soak");
    let id = run_id("soak");
    let o = swarm(
        &[
            "soak",
            "soak-circle",
            "--duration",
            "60s",
            "--chaos",
            "all",
            "--seed",
            "11",
            "--record-every",
            "1",
            "--out",
            &arg(&out),
            "--run-id",
            &id,
        ],
        SOAK_WATCHDOG,
    );
    o.ok();
    assert_clean(&id);
    let r = json(&out.join("soak.json"));
    assert_eq!(r["ok"], true, "{r:#}");
    for k in KINDS {
        let injected = r["faults_injected"][k].as_u64().unwrap_or(0);
        assert!(injected >= 1, "{k} was not injected: {r:#}");
        assert_eq!(
            r["faults_recovered"][k].as_u64(),
            Some(injected),
            "{k}: recovered != injected"
        );
    }
    assert_eq!(r["world_killed"], true);
    assert_eq!(r["ticks_missing"], 0);
    assert_eq!(r["ticks_duplicated"], 0);
    assert_eq!(r["shm_files_end"], 0);
    assert_eq!(r["non_finite_in_state"], 0);
    assert!(r["rejected_commands"].as_u64().unwrap() >= 1, "{r:#}");
    assert!(r["failsafe_engaged"].as_u64().unwrap() >= 1, "{r:#}");
    assert_eq!(r["failsafe_engaged"], r["failsafe_released"]);
    for role in ["world", "navigator", "agent", "launcher"] {
        assert!(r["rss_start_kb"][role].as_u64().unwrap() > 0, "{role}");
        assert!(r["rss_end_kb"][role].as_u64().unwrap() > 0, "{role}");
    }
    assert!(
        o.stdout.contains("[ok] every fault recovered"),
        "{}",
        o.stdout
    );
    assert!(
        o.stderr.contains("soak: ") && o.stderr.contains("faults"),
        "no progress line: {}",
        o.stderr
    );

    // The log after the world's SIGKILL: every whole line readable, ticks contiguous.
    let ev = events(&out);
    let faults: BTreeSet<&str> = ev
        .iter()
        .filter(|e| e["kind"] == "fault")
        .map(|e| e["fault"].as_str().unwrap())
        .collect();
    assert_eq!(faults, KINDS.into_iter().collect());
    let restarted: BTreeSet<&str> = ev
        .iter()
        .filter(|e| e["kind"] == "process_start")
        .map(|e| e["role"].as_str().unwrap())
        .collect();
    assert_eq!(restarted, ["agent", "navigator"].into_iter().collect());
    let ticks = csv_ticks(&out.join("metrics.csv"));
    assert_contiguous(&ticks, 1);
    assert_eq!(r["ticks_recorded"].as_u64(), Some(ticks.len() as u64));
    // The world was killed: the launcher says so, and there is no summary of its own.
    assert!(o.stdout.contains("world killed"), "{}", o.stdout);
}

#[test]
fn a_nan_command_is_rejected_and_never_reaches_the_integrator() {
    let d = tmp();
    let out = d.path().join("soak");
    let id = run_id("nan");
    swarm(
        &[
            "soak",
            "--duration",
            "14s",
            "--chaos",
            "corrupt-command=1s",
            "--seed",
            "2",
            "--record-every",
            "1",
            "--out",
            &arg(&out),
            "--run-id",
            &id,
        ],
        SOAK_WATCHDOG,
    )
    .ok();
    assert_clean(&id);
    let r = json(&out.join("soak.json"));
    assert_eq!(r["ok"], true, "{r:#}");
    let injected = r["faults_injected"]["corrupt-command"].as_u64().unwrap();
    assert!(injected >= 3, "{r:#}");
    assert_eq!(r["rejected_commands"].as_u64(), Some(injected));

    // u of (tick, agent) as the trajectory recorded it: the command that was integrated.
    let traj = read(&out.join("trajectory.csv"));
    let mut u: BTreeMap<(u64, u64), [String; 3]> = BTreeMap::new();
    for l in traj.lines().skip(1) {
        let c: Vec<&str> = l.split(',').collect();
        for v in &c[3..] {
            let x: f64 = v.parse().unwrap();
            assert!(x.is_finite() && x.abs() < 1e6, "non-finite state: {l}");
        }
        u.insert(
            (c[0].parse().unwrap(), c[2].parse().unwrap()),
            [c[9].into(), c[10].into(), c[11].into()],
        );
    }
    let rejected: Vec<Value> = events(&out)
        .into_iter()
        .filter(|e| e["kind"] == "rejected_command")
        .collect();
    // Each agent's corrupt commands are NaN, then +inf, then 1e300, in turn; the fault
    // event says which one comes, the world's rejection what it got.
    let faults: Vec<Value> = events(&out)
        .into_iter()
        .filter(|e| e["kind"] == "fault")
        .collect();
    assert_eq!(faults.len() as u64, injected);
    assert!(faults[0]["detail"].as_str().unwrap().ends_with("NaN"));
    for f in &faults {
        let agent: u64 = f["target"].as_str().unwrap()[6..].parse().unwrap();
        let value = f["detail"].as_str().unwrap().rsplit(' ').next().unwrap();
        let want = match value {
            "NaN" => "non-finite command [NaN",
            "inf" => "non-finite command [inf",
            "1e300" => "absurd command",
            v => panic!("unexpected corrupt value {v}"),
        };
        let hit = rejected.iter().find(|e| {
            e["agent"].as_u64() == Some(agent)
                && e["tick"].as_u64() >= f["tick"].as_u64()
                && e["tick"].as_u64().unwrap() <= f["tick"].as_u64().unwrap() + 100
        });
        let hit = hit.unwrap_or_else(|| panic!("no rejection after {f}"));
        assert!(
            hit["reason"].as_str().unwrap().starts_with(want),
            "{f} -> {hit}"
        );
    }
    for e in &rejected {
        let (tick, agent) = (e["tick"].as_u64().unwrap(), e["agent"].as_u64().unwrap());
        // The world held the last valid command: the same bits as the tick before.
        assert_eq!(
            u[&(tick, agent)],
            u[&(tick - 1, agent)],
            "agent {agent} at tick {tick}: the rejected command was not replaced by the held one"
        );
    }
}

#[test]
fn the_log_stays_readable_after_sigkill_of_the_launcher() {
    let d = tmp();
    let out = d.path().join("soak");
    let id = run_id("kl");
    let p = Proc::spawn(cmd(
        "swarm",
        &[
            "soak",
            "--duration",
            "120s",
            "--chaos",
            "corrupt-command=1s",
            "--out",
            &arg(&out),
            "--run-id",
            &id,
        ],
    ));
    let metrics = out.join("metrics.csv");
    let started = wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(&metrics).is_ok_and(|t| t.lines().count() > 60)
            && std::fs::read_to_string(out.join("events.jsonl"))
                .is_ok_and(|t| t.contains("\"fault\":\"corrupt-command\""))
    });
    assert!(started, "the soak did not get going");
    let procs: Vec<u32> = json(&out.join("processes.json"))
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pid"].as_u64().unwrap() as u32)
        .collect();
    // Only the launcher: its children learn of its death by themselves.
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(p.pid()), Signal::SIGKILL).unwrap();
    let o = p.wait(Duration::from_secs(30));
    assert_eq!(o.status.code(), None, "the launcher was killed");
    let gone = wait_until(Duration::from_secs(30), || {
        procs.iter().all(|&pid| !tests::alive(pid))
    });
    assert!(gone, "children of a killed launcher remain");
    // The world stopped on its own (SIGTERM from the parent-death signal) and wrote its files.
    let s = json(&out.join("summary.json"));
    assert_eq!(s["interrupted"], true);
    let ticks = csv_ticks(&metrics);
    assert_contiguous(&ticks, 10);
    let ev = events(&out);
    assert!(ev.iter().any(|e| e["kind"] == "fault"));
    assert!(ev.iter().any(|e| e["kind"] == "rejected_command"));
    assert!(out.join("chaos-plan.json").exists());
    // Every child dropped its own iceoryx2 resources; only the run's machine-wide
    // management file waits for `swarm clean` (the launcher would have removed it).
    let left = tests::shm_files(&id);
    assert!(
        left.iter().all(|f| f.ends_with(".global_mgmt")),
        "a killed launcher's children left {left:?}"
    );
    swarm(&["clean", &id], Duration::from_secs(60)).ok();
    assert_clean(&id);
}

#[test]
fn bad_soak_arguments_are_refused_with_exit_2() {
    for (args, msg) in [
        (
            vec!["--chaos", "kill-everything"],
            "unknown fault `kill-everything`",
        ),
        (vec!["--duration", "2x"], "unknown unit `x`"),
        (vec!["--duration", "0"], "--duration must be > 0"),
        (vec!["--rate=-5"], "--rate -5"),
        (vec!["--chaos", "kill-world=5s"], "kill-world ends the run"),
        (
            vec!["--chaos", "kill-link=5s"],
            "--chaos `kill-link=5s`: kill-link needs a run over hosts (--hosts 2 or more)",
        ),
    ] {
        let mut a = vec!["soak"];
        a.extend(args);
        let o = swarm(&a, Duration::from_secs(60));
        o.expect_code(2);
        assert!(o.stderr.contains(msg), "{a:?}: {}", o.stderr);
    }
}

#[test]
fn an_agent_dying_unplanned_is_restarted_and_fails_the_soak() {
    let d = tmp();
    let out = d.path().join("soak");
    let id = run_id("unpl");
    let p = Proc::spawn(cmd(
        "swarm",
        &[
            "soak",
            "--duration",
            "15s",
            "--out",
            &arg(&out),
            "--run-id",
            &id,
        ],
    ));
    // Past tick 500 (5 s): after the soak's first memory and /dev/shm sample at 3 s, which
    // a kill at that very moment would make one agent's files short.
    let started = wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(out.join("metrics.csv")).is_ok_and(|t| t.lines().count() > 50)
    });
    assert!(started, "the soak did not get going");
    let agent = json(&out.join("processes.json"))
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["role"] == "agent" && p["id"] == 4)
        .map(|p| p["pid"].as_u64().unwrap() as i32)
        .unwrap();
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(agent), Signal::SIGKILL).unwrap();
    let o = p.wait(SOAK_WATCHDOG);
    o.expect_code(1);
    assert_clean(&id);
    let r = json(&out.join("soak.json"));
    assert_eq!(r["ok"], false);
    let failed: Vec<&str> = r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["ok"] == false)
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(failed, vec!["no process died unplanned"], "{r:#}");
    let why = r["unplanned_exits"][0].as_str().unwrap();
    assert!(
        why.starts_with(&format!("agent 4 (pid {agent}) killed by SIGKILL")),
        "{why}"
    );
    // It was restarted all the same, and the run completed.
    assert_eq!(r["process_restarts"], 1);
    assert_eq!(r["ticks_missing"], 0);
    assert!(
        o.stdout.contains("[FAIL] no process died unplanned"),
        "{}",
        o.stdout
    );
}

#[test]
fn sigint_stops_a_soak_with_exit_130_and_a_report() {
    let d = tmp();
    let out = d.path().join("soak");
    let id = run_id("int");
    let p = Proc::spawn(cmd(
        "swarm",
        &[
            "soak",
            "--duration",
            "120s",
            "--chaos",
            "stall-agent=3s",
            "--out",
            &arg(&out),
            "--run-id",
            &id,
        ],
    ));
    // Stop it in the middle of a stall: the stopped agent must be resumed to stop.
    let stalled = wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(out.join("events.jsonl"))
            .is_ok_and(|t| t.contains("begin: SIGSTOP"))
    });
    assert!(stalled, "no stall was injected");
    p.signal(Signal::SIGINT);
    let o = p.wait(SOAK_WATCHDOG);
    o.expect_code(130);
    assert_clean(&id);
    let r = json(&out.join("soak.json"));
    assert_eq!(r["interrupted"], true);
    assert_eq!(r["ok"], false);
    assert_eq!(r["ticks_missing"], 0);
    assert!(o.stdout.contains("[interrupted]"), "{}", o.stdout);
    assert!(o.stderr.contains("soak interrupted"), "{}", o.stderr);
}
