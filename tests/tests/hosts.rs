//! A run spread over two hosts on one machine (`swarm run --hosts 2`): two iceoryx2
//! domains joined by their links over Zenoh on loopback TCP. Lockstep across the domains
//! equals the simulator byte for byte, the links are supervised like every process, and
//! nothing is left on either domain. Built only with the `zenoh` feature.
#![cfg(feature = "zenoh")]

use std::path::Path;
use std::time::Duration;
use tests::{arg, assert_clean, json, read, run_id, sim_folder, swarm, tmp, WATCHDOG};

/// `swarm sim` of `run`'s scenario into `sim`: its trajectory.csv must equal the run's,
/// which holds a header and `agents` x `ticks` rows.
fn assert_equals_sim(run: &Path, sim: &Path, agents: usize, ticks: usize) {
    sim_folder(sim, &arg(&run.join("scenario.toml")), &[]);
    let (a, b) = (
        read(&run.join("trajectory.csv")),
        read(&sim.join("trajectory.csv")),
    );
    assert_eq!(
        a.lines().count(),
        1 + agents * ticks,
        "a header and {agents} agents x {ticks} ticks"
    );
    assert!(
        a == b,
        "trajectory.csv across two hosts differs from swarm sim"
    );
}

#[test]
fn lockstep_across_two_domains_equals_sim() {
    // The launcher starts it; built from the current source like the others.
    tests::bin("swarm-link");
    let d = tmp();
    let (run, sim) = (d.path().join("run"), d.path().join("sim"));
    let id = run_id("hosts");
    let out = swarm(
        &[
            "run",
            "paper-triangle",
            "--hosts",
            "2",
            "--duration",
            "20",
            "--out",
            &arg(&run),
            "--run-id",
            &id,
            "--no-plots",
        ],
        WATCHDOG,
    );
    out.ok();
    assert!(
        out.stdout
            .contains("processes      10 (world, navigator, 2 links, 6 agents)"),
        "{}",
        out.stdout
    );
    assert_clean(&id);
    assert_equals_sim(&run, &sim, 6, 2001);
    let s = json(&run.join("summary.json"));
    assert_eq!(s["deadline_misses"], 0);
    assert_eq!(s["interrupted"], false);
    let procs = s["processes"].as_array().unwrap();
    let links: Vec<_> = procs.iter().filter(|p| p["role"] == "link").collect();
    assert_eq!(links.len(), 2, "{procs:?}");
    assert_eq!(
        (links[0]["id"].as_u64(), links[1]["id"].as_u64()),
        (Some(0), Some(1))
    );
    // Agents 3-5 ran in domain 1: their logs say so, and host 1's link stood in for the world.
    let far = read(&run.join("logs/link-1.log"));
    assert!(far.contains("host 0 stands in for the agents"), "{far}");
    let home = read(&run.join("logs/link-0.log"));
    assert!(
        home.contains("the world's stop went to every far host"),
        "{home}"
    );
}

/// Two agents to a process over two hosts: on host 0 agents 0-1 read their group's one
/// perception sample (and send one command sample), agent 2 its own; host 1's processes
/// (3-4, 5) get each agent's perception through the links. Lockstep still equals the
/// simulator byte for byte.
#[test]
fn lockstep_across_two_domains_with_two_agents_to_a_process_equals_sim() {
    tests::bin("swarm-link");
    let d = tmp();
    let (run, sim) = (d.path().join("run"), d.path().join("sim"));
    let id = run_id("hosts-k2");
    let out = swarm(
        &[
            "run",
            "paper-triangle",
            "--hosts",
            "2",
            "--agents-per-process",
            "2",
            "--duration",
            "10",
            "--out",
            &arg(&run),
            "--run-id",
            &id,
            "--no-plots",
        ],
        WATCHDOG,
    );
    out.ok();
    assert_clean(&id);
    assert_equals_sim(&run, &sim, 6, 1001);
    let s = json(&run.join("summary.json"));
    assert_eq!(s["deadline_misses"], 0);
    for (log, how) in [
        ("agent-0", "perception=\"group\""),
        ("agent-2", "perception=\"own\""),
        ("agent-3", "perception=\"own\""),
        ("agent-5", "perception=\"own\""),
    ] {
        let text = read(&run.join(format!("logs/{log}.log")));
        assert!(text.contains(how), "{log}: {how} not in\n{text}");
    }
}

#[test]
fn a_bad_host_count_or_endpoint_is_refused_before_anything_starts() {
    let id = run_id("hosts-bad");
    let out = swarm(
        &["run", "paper-triangle", "--hosts", "7", "--run-id", &id],
        Duration::from_secs(60),
    );
    out.expect_code(2);
    assert!(
        out.stderr
            .contains("--hosts 7: more hosts than the scenario's 6 agents"),
        "{}",
        out.stderr
    );
    let out = swarm(
        &[
            "run",
            "--hosts",
            "2",
            "--link-endpoint",
            "udp/127.0.0.1:1",
            "--run-id",
            &id,
        ],
        Duration::from_secs(60),
    );
    out.expect_code(2);
    assert!(
        out.stderr.contains("expected tcp/HOST:PORT"),
        "{}",
        out.stderr
    );
    let out = swarm(
        &[
            "run",
            "--link-endpoint",
            "tcp/127.0.0.1:7447",
            "--run-id",
            &id,
        ],
        Duration::from_secs(60),
    );
    out.expect_code(2);
    assert!(
        out.stderr
            .contains("--link-endpoint and --remote-hosts need --hosts 2 or more"),
        "{}",
        out.stderr
    );
    assert_clean(&id);
}

#[test]
fn a_second_machine_joins_with_swarm_host_and_the_run_still_equals_sim() {
    tests::bin("swarm-link");
    let d = tmp();
    let (run, far, sim) = (
        d.path().join("run"),
        d.path().join("far"),
        d.path().join("sim"),
    );
    let id = run_id("hosts-join");
    let endpoint = launch::hosts::free_loopback_endpoint().unwrap();
    let home = tests::Proc::spawn(tests::cmd(
        "swarm",
        &[
            "run",
            "paper-triangle",
            "--hosts",
            "2",
            "--remote-hosts",
            "--link-endpoint",
            &endpoint,
            "--duration",
            "10",
            "--out",
            &arg(&run),
            "--run-id",
            &id,
            "--no-plots",
        ],
    ));
    // The scenario is written before anything starts; "the other machine" copies it.
    assert!(
        tests::wait_until(Duration::from_secs(60), || run
            .join("scenario.toml")
            .exists()),
        "no scenario.toml from host 0"
    );
    std::fs::create_dir_all(&far).unwrap();
    let copy = far.join("scenario.toml");
    std::fs::copy(run.join("scenario.toml"), &copy).unwrap();
    let host = swarm(
        &[
            "host",
            "--connect",
            &endpoint,
            "--run-id",
            &id,
            "--scenario",
            &arg(&copy),
            "--host",
            "1",
            "--agents",
            "3-5",
            "--out",
            &arg(&far.join("run")),
        ],
        WATCHDOG,
    );
    host.ok();
    assert!(
        host.stdout
            .contains("host 1: agents 3-5 ran until the run's stop"),
        "{}",
        host.stdout
    );
    let home = home.wait(WATCHDOG);
    home.ok();
    assert!(
        home.stderr.contains(&format!(
            "swarm host --connect {endpoint} --run-id {id} --scenario scenario.toml --host 1 --agents 3-5"
        )),
        "{}",
        home.stderr
    );
    assert!(
        home.stdout.contains(
            "processes      6 (world, navigator, 1 link, 3 agents) + 3 agents on the other hosts"
        ),
        "{}",
        home.stdout
    );
    assert_clean(&id);
    assert_equals_sim(&run, &sim, 6, 1001);
    assert!(far.join("run/logs/agent-4.log").exists());
}

#[test]
fn swarm_host_refuses_bad_input_before_starting() {
    let d = tmp();
    let copy = d.path().join("scenario.toml");
    std::fs::write(&copy, "not = [a scenario").unwrap();
    let id = run_id("hosts-host-bad");
    let out = swarm(
        &[
            "host",
            "--connect",
            "tcp/127.0.0.1:1",
            "--run-id",
            &id,
            "--scenario",
            &arg(&copy),
            "--agents",
            "3-5",
        ],
        Duration::from_secs(60),
    );
    out.expect_code(2);
    assert!(out.stderr.contains("scenario"), "{}", out.stderr);
    swarm(
        &[
            "sim",
            "--no-plots",
            "--duration",
            "1",
            "--out",
            &arg(&d.path().join("s")),
        ],
        WATCHDOG,
    )
    .ok();
    let good = arg(&d.path().join("s/scenario.toml"));
    let out = swarm(
        &[
            "host",
            "--connect",
            "tcp/127.0.0.1:1",
            "--run-id",
            &id,
            "--scenario",
            &good,
            "--agents",
            "3-9",
        ],
        Duration::from_secs(60),
    );
    out.expect_code(2);
    assert!(
        out.stderr
            .contains("--agents 3-9: the scenario has 6 agents (0..5)"),
        "{}",
        out.stderr
    );
    let out = swarm(
        &[
            "host",
            "--connect",
            "tcp/127.0.0.1:1",
            "--run-id",
            &id,
            "--scenario",
            &good,
            "--agents",
            "0-2",
        ],
        Duration::from_secs(60),
    );
    out.expect_code(2);
    assert!(
        out.stderr.contains("agent 0 runs on host 0"),
        "{}",
        out.stderr
    );
    assert_clean(&id);
}

#[test]
fn a_realtime_run_over_two_hosts_stops_on_sigterm_links_included() {
    use nix::sys::signal::Signal;
    let d = tmp();
    let dir = d.path().join("run");
    let id = run_id("hosts-term");
    let p = tests::Proc::spawn(tests::cmd(
        "swarm",
        &[
            "run",
            "paper-triangle",
            "--hosts",
            "2",
            "--mode",
            "realtime",
            "--duration",
            "60",
            "--out",
            &arg(&dir),
            "--run-id",
            &id,
            "--no-plots",
        ],
    ));
    let traj = dir.join("trajectory.csv");
    let going = tests::wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(&traj).is_ok_and(|t| t.lines().count() > 6 * 50)
    });
    assert!(going, "the run did not reach tick 50");
    let links: Vec<u32> = tests::processes_mentioning(&id)
        .into_iter()
        .filter(|&pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains("swarm-link"))
        })
        .collect();
    assert_eq!(links.len(), 2, "a link per host");
    p.signal(Signal::SIGTERM);
    let o = p.wait(Duration::from_secs(60));
    o.expect_code(130);
    // The world's stop went through both links: nobody had to be killed.
    let home = read(&dir.join("logs/link-0.log"));
    assert!(
        home.contains("the world's stop went to every far host"),
        "{home}"
    );
    let far = read(&dir.join("logs/link-1.log"));
    assert!(
        far.contains("the world's stop reached the agents deserted=true"),
        "{far}"
    );
    for pid in links {
        assert!(!tests::alive(pid), "link (pid {pid}) outlived the launcher");
    }
    assert_clean(&id);
    let s = json(&dir.join("summary.json"));
    assert_eq!(s["interrupted"], true);
}

/// `swarm soak --hosts 2 --chaos kill-link`: a link (host 0's or host 1's, as the seed
/// draws) is killed and kept down past the watchdog, so host 1's agents miss their
/// deadlines and get the failsafe; the new link joins again, the agents recover, and
/// nothing is left behind. Kept down 1.9 s: the new far link starts right when its agents
/// look for the world a second time (every second without a perception).
#[test]
fn a_soak_over_two_hosts_recovers_every_killed_link() {
    tests::bin("swarm-link");
    let d = tmp();
    let run = d.path().join("soak");
    let id = run_id("hosts-kl");
    let out = swarm(
        &[
            "soak",
            "--hosts",
            "2",
            "--chaos",
            "kill-link=6s",
            "--seed",
            "6",
            "--link-down-for",
            "1.9s",
            "--watchdog",
            "0.5",
            "--duration",
            "20",
            "--out",
            &arg(&run),
            "--run-id",
            &id,
            "--no-plots",
            "--json",
        ],
        WATCHDOG,
    );
    out.ok();
    let r: serde_json::Value = serde_json::from_str(&out.stdout).expect("the report");
    assert_eq!(r["ok"], true, "{}", out.stdout);
    let kills = r["faults_injected"]["kill-link"].as_u64().unwrap();
    assert!(kills >= 2, "{}", r["faults_injected"]);
    assert_eq!(r["faults_planned"]["kill-link"], kills);
    assert_eq!(r["faults_recovered"]["kill-link"], kills);
    assert_eq!(r["process_restarts"], kills);
    // Host 1 runs agents 3-5: each kill braked all three, and each was released.
    assert_eq!(r["failsafe_engaged"], 3 * kills, "{}", out.stdout);
    assert_eq!(r["failsafe_released"], 3 * kills);
    assert!(r["deadline_misses"].as_u64().unwrap() >= 3 * 50 * kills);
    assert_eq!(r["shm_files_end"], 0);
    // Each kill: the link's end, then (1.5 s later) a new one, and only far agents missed.
    let events = read(&run.join("events.jsonl"));
    let lines: Vec<serde_json::Value> = events
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let link = |kind: &str| {
        lines
            .iter()
            .filter(|e| e["kind"] == kind && e["role"] == "link")
            .map(|e| (e["id"].as_u64().unwrap(), e["t"].as_f64().unwrap()))
            .collect::<Vec<_>>()
    };
    let (ends, starts) = (link("process_exit"), link("process_start"));
    assert_eq!((ends.len(), starts.len()), (kills as usize, kills as usize));
    // Seed 6 kills host 1's link, then host 0's (its plan says so before tick 0).
    let plan = json(&run.join("chaos-plan.json"));
    let hosts: std::collections::BTreeSet<u64> = plan["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["host"].as_u64().unwrap())
        .collect();
    assert_eq!(hosts, [0, 1].into(), "{plan}");
    for (e, s) in ends.iter().zip(&starts) {
        assert_eq!(e.0, s.0, "the link killed is the one started again");
        assert!(s.1 - e.1 >= 1.8, "kept down 1.9 s: {e:?} -> {s:?}");
    }
    let missed: std::collections::BTreeSet<u64> = lines
        .iter()
        .filter(|e| e["kind"] == "deadline_miss")
        .map(|e| e["agent"].as_u64().unwrap())
        .collect();
    assert!(missed.is_superset(&[3, 4, 5].into()), "{missed:?}");
    assert_clean(&id);
}

/// `swarm bench --placement remote`: the swarm over two hosts beside the local one, the
/// Zenoh-only floor measured in the same run, and what the links add read from host 0's
/// link into the result.
#[test]
fn bench_with_placement_remote_measures_the_links_against_a_zenoh_floor() {
    tests::bin("swarm-link");
    tests::bin("swarm-zenoh-floor");
    let d = tmp();
    let out = d.path().join("bench");
    let id = run_id("hosts-bench");
    let o = swarm(
        &[
            "bench",
            "--agents",
            "6",
            "--modes",
            "lockstep,realtime",
            "--wait",
            "block",
            "--rate",
            "100",
            "--ticks",
            "300",
            "--placement",
            "default,remote",
            "--out",
            &arg(&out),
            "--run-id",
            &id,
        ],
        WATCHDOG,
    );
    o.ok();
    for word in [
        "Zenoh round trip (1 KiB, loopback TCP)",
        "links p50/p99 (us)",
    ] {
        assert!(o.stdout.contains(word), "`{word}` missing:\n{}", o.stdout);
    }
    let b = json(&out.join("bench.json"));
    let z = &b["floors"]["zenoh"];
    assert_eq!(
        (z["wait"].as_str(), z["placement"].as_str()),
        (Some("zenoh"), Some("remote"))
    );
    let rt = z["round_trips"].as_u64().unwrap();
    assert!(rt >= 1000, "{z}");
    let p50 = z["rtt_p50_us"].as_f64().unwrap();
    assert!(p50 > 0.0 && p50 <= z["rtt_p99_us"].as_f64().unwrap(), "{z}");
    assert!((z["one_way_p50_us"].as_f64().unwrap() - p50 / 2.0).abs() < 1e-9);
    let results = b["results"].as_array().unwrap();
    assert_eq!(results.len(), 4, "2 modes x 2 placements");
    for r in results {
        let remote = r["placement"] == "remote";
        assert_eq!(r["link"].is_object(), remote, "{r}");
        assert_eq!(r["cpu_s"]["links"].is_number(), remote, "{r}");
        if !remote {
            continue;
        }
        assert!(r["cpu_s"]["links"].as_f64().unwrap() > 0.0);
        let l = &r["link"];
        // 301 ticks of 3 far and 3 local agents, every command seen by host 0's link.
        let (far, local) = (
            l["far_deliver"]["count"].as_u64().unwrap(),
            l["local_deliver"]["count"].as_u64().unwrap(),
        );
        if r["mode"] == "lockstep" {
            assert_eq!((far, local), (3 * 301, 3 * 301), "{l}");
            assert_eq!(l["far_return"]["count"].as_u64().unwrap(), 3 * 301);
        } else {
            assert!(far >= 3 * 250 && local >= 3 * 250, "{l}");
        }
        // The far way crosses two links and Zenoh: slower than the local one.
        let p50 = |k: &str| l[k]["p50_us"].as_f64().unwrap();
        assert!(p50("far_deliver") > p50("local_deliver"), "{l}");
        assert!(p50("far_return") > 0.0);
    }
    for k in 1..=4 {
        assert_clean(&format!("{id}-c{k}"));
    }
    assert_clean(&format!("{id}-z0"));
}
