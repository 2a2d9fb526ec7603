//! The multi-process swarm through the real binaries: lockstep equals the simulator
//! byte for byte, realtime behaves, and every way a run can end leaves nothing behind.

use nix::sys::signal::Signal;
use std::path::Path;
use std::time::Duration;
use tempfile::TempDir;
use tests::{
    arg, assert_clean, cmd, json, read, run_id, shm_files, sim_folder, swarm, tmp, wait_until,
    Output, Proc, WATCHDOG,
};

/// `swarm run` of `scenario` with `extra` args into `out` under run id `id`.
fn run_args<'a>(scenario: &'a str, out: &'a str, id: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    // Figures are tested in plots.rs; here they would only load the machine.
    let mut v = vec!["run", scenario, "--out", out, "--run-id", id, "--no-plots"];
    v.extend_from_slice(extra);
    v
}

/// Run lockstep, then `swarm sim` of the resolved scenario it wrote; assert the files match.
fn lockstep_matches_sim(scenario: &str, duration: &str) -> serde_json::Value {
    lockstep_in_processes_matches_sim(scenario, duration, 1)
}

/// The same with `k` agents per process.
fn lockstep_in_processes_matches_sim(
    scenario: &str,
    duration: &str,
    k: usize,
) -> serde_json::Value {
    let d = tmp();
    let (run, sim) = (d.path().join("run"), d.path().join("sim"));
    let id = run_id("eq");
    let k_arg = k.to_string();
    swarm(
        &run_args(
            scenario,
            &arg(&run),
            &id,
            &["--duration", duration, "--agents-per-process", &k_arg],
        ),
        WATCHDOG,
    )
    .ok();
    assert_clean(&id);
    sim_folder(&sim, &arg(&run.join("scenario.toml")), &[]);
    let (a, b) = (
        read(&run.join("trajectory.csv")),
        read(&sim.join("trajectory.csv")),
    );
    assert!(
        a.lines().count() > 100,
        "trajectory too short: {} lines",
        a.lines().count()
    );
    assert!(
        a == b,
        "{scenario}: trajectory.csv of the lockstep run differs from swarm sim"
    );
    assert!(
        read(&run.join("metrics.csv")) == read(&sim.join("metrics.csv")),
        "{scenario}: metrics.csv differs"
    );
    let s = json(&run.join("summary.json"));
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["deadline_misses"], 0);
    assert_eq!(s["interrupted"], false);
    let n = s["agents"].as_u64().unwrap() as usize;
    assert_eq!(
        s["processes"].as_array().unwrap().len(),
        n.div_ceil(k) + 2,
        "world, navigator and one process per {k} agents"
    );
    s
}

#[test]
fn lockstep_paper_triangle_equals_sim_over_the_full_100_s() {
    let s = lockstep_matches_sim("paper-triangle", "100");
    assert_eq!(s["ticks"], 10_000);
    assert_eq!(s["final_laplacian_rank"], 5);
    assert!(s["final_velocity_error"].as_f64().unwrap() < 1e-3);
}

#[test]
fn lockstep_paper_hexagon_equals_sim() {
    lockstep_matches_sim("paper-hexagon", "20");
}

#[test]
fn lockstep_paper_hexagon_no_potential_equals_sim() {
    lockstep_matches_sim("paper-hexagon-no-potential", "20");
}

#[test]
fn lockstep_octahedron_helix_3d_equals_sim() {
    let s = lockstep_matches_sim("octahedron-helix", "20");
    assert_eq!(s["dimensions"], 3);
}

#[test]
fn lockstep_cube_figure_eight_3d_equals_sim() {
    lockstep_matches_sim("cube-figure-eight", "10");
}

#[test]
fn lockstep_soak_circle_equals_sim() {
    lockstep_matches_sim("soak-circle", "10");
}

#[test]
fn lockstep_fifty_agent_processes_equal_sim() {
    let s = lockstep_matches_sim("lattice-50", "5");
    assert_eq!(s["agents"], 50);
}

#[test]
fn lockstep_fifty_agents_eight_to_a_process_equal_sim() {
    let s = lockstep_in_processes_matches_sim("lattice-50", "5", 8);
    assert_eq!(s["agents"], 50);
}

/// Four agents to a process read their perceptions out of one group sample (0-3, 4-5):
/// an agent that took another's part (own state, neighbours) would steer by the wrong
/// formation offset and leave the simulator's trajectory.
#[test]
fn lockstep_3d_four_agents_to_a_process_equal_sim() {
    let s = lockstep_in_processes_matches_sim("octahedron-helix", "10", 4);
    assert_eq!(s["agents"], 6);
    assert_eq!(s["dimensions"], 3);
}

/// A realtime run; retried (up to 5 times: a loaded 2-core machine can miss even 50 ms
/// deadlines) until one has no deadline miss, which must then equal the lockstep
/// simulation of the same scenario.
#[test]
fn realtime_without_misses_equals_lockstep() {
    let d = tmp();
    let sim = d.path().join("sim");
    for attempt in 0..5 {
        let run = d.path().join(format!("rt{attempt}"));
        let id = run_id("rt");
        // 20 Hz for 5 s: 100 ticks with 50 ms deadlines.
        let out = arg(&run);
        let args = run_args(
            "paper-triangle",
            &out,
            &id,
            &[
                "--mode",
                "realtime",
                "--duration",
                "5",
                "--set",
                "run.dt=0.05",
            ],
        );
        let o = swarm(&args, WATCHDOG);
        o.ok();
        assert_clean(&id);
        let s = json(&run.join("summary.json"));
        assert_eq!(s["mode"], "realtime");
        assert_eq!(s["ticks"], 100);
        if s["deadline_misses"] != 0 {
            eprintln!(
                "attempt {attempt}: {} deadline misses on a loaded machine; retrying",
                s["deadline_misses"]
            );
            continue;
        }
        sim_folder(&sim, &arg(&run.join("scenario.toml")), &[]);
        assert!(
            read(&run.join("trajectory.csv")) == read(&sim.join("trajectory.csv")),
            "a realtime run without misses differs from lockstep"
        );
        return;
    }
    panic!("five realtime runs at 20 Hz all missed deadlines");
}

/// At 1 kHz `auto` puts the agents in one process per core the world leaves free, and
/// under SCHED_FIFO (`--rt`, where this user may) paces their waits (pinned apart from
/// the world: `launch::auto`'s tests); without it they block. At 100 Hz (the test above
/// and `processes_are_distinct_and_alive_during_the_run`) a process per agent blocks.
/// `swarm run paper-triangle` in realtime at 1 kHz for `duration` s with `extra` (run id
/// `tag-...`): its folder, what it printed and its summary, once it ended well and clean.
fn khz_run(tag: &str, duration: &str, extra: &[&str]) -> (TempDir, Output, serde_json::Value) {
    let d = tmp();
    let id = run_id(tag);
    let out = arg(d.path());
    let mut rest = vec![
        "--mode",
        "realtime",
        "--duration",
        duration,
        "--set",
        "run.dt=0.001",
    ];
    rest.extend_from_slice(extra);
    let o = swarm(&run_args("paper-triangle", &out, &id, &rest), WATCHDOG);
    o.ok();
    assert_clean(&id);
    let s = json(&d.path().join("summary.json"));
    (d, o, s)
}

#[test]
fn a_1_khz_realtime_run_puts_its_agents_in_a_process_beside_the_world() {
    let (d, _, s) = khz_run("khz", "2", &["--rt", "--json"]);
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let fifo = s["realtime_scheduling"] == "fifo";
    let k = match cores {
        1 => 1,
        c => 6usize.div_ceil(c - 1),
    };
    let wait = if fifo && cores >= 2 { "paced" } else { "block" };
    assert_eq!(
        (s["wait"].as_str(), s["agents_per_process"].as_u64()),
        (Some(wait), Some(k as u64)),
        "{s}"
    );
    assert_eq!(
        s["processes"].as_array().unwrap().len(),
        2 + 6usize.div_ceil(k)
    );
    assert_eq!(s["ticks_completed"], 2001);
    assert_eq!(assert_trajectory_whole(d.path(), 6), 2001);
}

/// Without `--rt`, the paper's six agents at 1 kHz block in one process, and `auto` runs
/// the swarm on CPU 0 with the kernel's movable threads kept off it for the run (as
/// root; another run steering at the same moment leaves them to it), then gives them
/// their CPUs back; `--leave-kernel-threads` leaves them where they are.
#[test]
fn a_1_khz_run_without_rt_runs_on_one_cpu_with_the_kernel_threads_kept_off_it() {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let root = nix::unistd::geteuid().is_root();
    for attempt in 1..=5 {
        let (_d, o, s) = khz_run("kthr", "0.5", &[]);
        assert_eq!(s["wait"], "block", "{s}");
        if cores < 2 {
            assert_eq!(s["placement"], "default", "{s}");
            return;
        }
        assert_eq!(s["placement"], "one-core", "{s}");
        let err = &o.stderr;
        if err.contains("another swarm run is keeping them off its CPUs") {
            eprintln!("attempt {attempt}: another run was steering; retrying");
            continue;
        }
        if !root {
            assert!(err.contains("beside the swarm"), "{err}");
            assert!(s.get("kernel_threads_moved").is_none(), "{s}");
            return;
        }
        let line = err
            .lines()
            .find(|l| l.starts_with("swarm: kept "))
            .unwrap_or_else(|| panic!("no steering line in {err}"));
        assert!(line.ends_with("off CPU 0 for the run (--leave-kernel-threads: don't)"));
        let moved = s["kernel_threads_moved"]
            .as_array()
            .expect("the threads moved");
        assert!(!moved.is_empty(), "{s}");
        assert!(line.starts_with(&format!("swarm: kept {} kernel thread(s)", moved.len())));

        let (_d, o, s) = khz_run("kthl", "0.2", &["--leave-kernel-threads"]);
        assert!(!o.stderr.contains("kernel thread"), "{}", o.stderr);
        assert!(s.get("kernel_threads_moved").is_none(), "{s}");
        assert_eq!(s["placement"], "one-core", "{s}");
        return;
    }
    panic!("five runs found another run steering the kernel threads");
}

/// The CPUs a thread may run on, from its /proc status (`Cpus_allowed_list`).
fn cpus_allowed(task: &Path) -> Vec<usize> {
    let status = read(&task.join("status"));
    let line = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .unwrap_or_else(|| panic!("no Cpus_allowed_list in {}", task.display()));
    transport::time::parse_cpus(line.trim()).unwrap()
}

/// A run on CPU 0 alone (`one-core`, what `auto` picks at 1 kHz without `--rt`) has the
/// launcher's threads on the other CPUs while it lasts, the world on CPU 0.
#[test]
fn the_launcher_keeps_off_the_cpu_of_a_one_core_run() {
    let allowed = transport::time::allowed_cpus().unwrap();
    if allowed.len() < 2 || allowed[0] != 0 {
        eprintln!("CPUs {allowed:?}: no other CPU to keep the launcher on");
        return;
    }
    let d = tmp();
    let id = run_id("aside");
    let p = start_realtime_with(
        d.path(),
        &id,
        "3",
        &["--set", "run.dt=0.001", "--leave-kernel-threads"],
    );
    let tasks = Path::new("/proc").join(p.pid().to_string()).join("task");
    let threads: Vec<(String, Vec<usize>)> = std::fs::read_dir(&tasks)
        .unwrap()
        .flatten()
        .map(|t| {
            (
                t.file_name().to_string_lossy().into(),
                cpus_allowed(&t.path()),
            )
        })
        .collect();
    let world = pids(d.path())
        .into_iter()
        .find(|(label, _)| label == "world")
        .expect("the world's pid")
        .1;
    let world_cpus = cpus_allowed(&Path::new("/proc").join(world.to_string()));
    p.wait(WATCHDOG).ok();
    assert_clean(&id);
    let s = json(&d.path().join("summary.json"));
    assert_eq!(s["placement"], "one-core", "{s}");
    assert_eq!(world_cpus, [0]);
    // The supervising thread and the one reading the world's reports, at least.
    assert!(threads.len() >= 2, "{threads:?}");
    for (tid, cpus) in &threads {
        assert_eq!(cpus, &allowed[1..], "launcher thread {tid}: {threads:?}");
    }
}

#[test]
fn a_slow_agent_misses_deadlines_and_the_run_still_completes() {
    let d = tmp();
    let run = d.path().join("slow");
    let id = run_id("slow");
    // Agent 2 takes 30 ms per command; the tick is 10 ms.
    let o = swarm(
        &run_args(
            "paper-triangle",
            &arg(&run),
            &id,
            &[
                "--mode",
                "realtime",
                "--duration",
                "1",
                "--agent-delay",
                "2:30000",
            ],
        ),
        WATCHDOG,
    );
    o.ok();
    assert_clean(&id);
    let s = json(&run.join("summary.json"));
    assert_eq!(s["ticks"], 100);
    let per = &s["deadline_misses_per_agent"];
    let slow = per["2"]
        .as_u64()
        .or_else(|| per[2].as_u64())
        .unwrap_or_else(|| panic!("no misses of agent 2 in {per}"));
    assert!(
        slow >= 30,
        "agent 2 missed only {slow} of 100 deadlines at 3x the tick"
    );
    assert!(s["deadline_misses"].as_u64().unwrap() >= slow);
    let events = read(&run.join("events.jsonl"));
    assert!(
        events
            .lines()
            .any(|l| l.contains("\"deadline_miss\"") && l.contains("\"agent\":2")),
        "no deadline_miss event of agent 2"
    );
    // Every tick is still recorded once per agent.
    let traj = read(&run.join("trajectory.csv"));
    assert_eq!(traj.lines().count(), 6 * 101 + 1);
}

/// Pids of processes.json by role label (`world`, `navigator`, `agent-3`).
fn pids(dir: &Path) -> Vec<(String, u32)> {
    let v = json(&dir.join("processes.json"));
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let role = p["role"].as_str().unwrap().to_string();
            let label = match p["id"].as_u64() {
                Some(i) => format!("{role}-{i}"),
                None => role,
            };
            (label, p["pid"].as_u64().unwrap() as u32)
        })
        .collect()
}

/// Start a realtime run of `secs` seconds and wait until it has recorded tick 50.
fn start_realtime(dir: &Path, id: &str, secs: &str) -> Proc {
    start_realtime_with(dir, id, secs, &[])
}

/// [`start_realtime`] with `extra` options.
fn start_realtime_with(dir: &Path, id: &str, secs: &str, extra: &[&str]) -> Proc {
    let mut rest = vec!["--mode", "realtime", "--duration", secs];
    rest.extend_from_slice(extra);
    let p = Proc::spawn(cmd(
        "swarm",
        &run_args("paper-triangle", &arg(dir), id, &rest),
    ));
    let traj = dir.join("trajectory.csv");
    let going = wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(&traj)
            .map(|t| t.lines().count() > 6 * 50)
            .unwrap_or(false)
    });
    assert!(going, "the run did not reach tick 50");
    p
}

/// Lines of a CSV file: complete (newline-terminated, 12 fields), ticks contiguous from 0.
fn assert_trajectory_whole(dir: &Path, agents: usize) -> usize {
    let t = read(&dir.join("trajectory.csv"));
    assert!(t.ends_with('\n'), "torn last line in trajectory.csv");
    let rows: Vec<&str> = t.lines().skip(1).collect();
    assert_eq!(rows.len() % agents, 0, "a tick with some agents missing");
    for (k, r) in rows.iter().enumerate() {
        let f: Vec<&str> = r.split(',').collect();
        assert_eq!(f.len(), 12, "row {k}: {r}");
        assert_eq!(
            f[0].parse::<usize>().unwrap(),
            k / agents,
            "row {k}: ticks not contiguous"
        );
        assert_eq!(f[2].parse::<usize>().unwrap(), k % agents);
    }
    rows.len() / agents
}

#[test]
fn processes_are_distinct_and_alive_during_the_run() {
    let d = tmp();
    let id = run_id("pids");
    let p = start_realtime(d.path(), &id, "3");
    let list = pids(d.path());
    assert_eq!(list.len(), 8);
    let mut seen: Vec<u32> = list.iter().map(|(_, pid)| *pid).collect();
    seen.sort();
    seen.dedup();
    assert_eq!(seen.len(), 8, "pids are not distinct: {list:?}");
    for (label, pid) in &list {
        assert!(
            tests::alive(*pid),
            "{label} (pid {pid}) not alive during the run"
        );
        let exe = std::fs::read_link(format!("/proc/{pid}/exe")).unwrap();
        let want = if label.starts_with("agent") {
            "swarm-agent"
        } else if label == "world" {
            "swarm-world"
        } else {
            "swarm-navigator"
        };
        assert!(exe.ends_with(want), "{label} runs {}", exe.display());
    }
    p.wait(WATCHDOG).ok();
    let s = json(&d.path().join("summary.json"));
    let in_summary: Vec<u64> = s["processes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pid"].as_u64().unwrap())
        .collect();
    assert_eq!(in_summary.len(), 8);
    for (_, pid) in &list {
        assert!(in_summary.contains(&u64::from(*pid)));
    }
    assert_clean(&id);
}

fn interrupted_by(sig: Signal) {
    let d = tmp();
    let id = run_id("int");
    let p = start_realtime(d.path(), &id, "60");
    let children = pids(d.path());
    p.signal(sig);
    let o = p.wait(Duration::from_secs(60));
    o.expect_code(130);
    for (label, pid) in &children {
        assert!(
            !tests::alive(*pid),
            "{label} (pid {pid}) outlived the launcher"
        );
    }
    assert_clean(&id);
    let s = json(&d.path().join("summary.json"));
    assert_eq!(s["interrupted"], true);
    let ticks = assert_trajectory_whole(d.path(), 6);
    // start_realtime saw at least 50 ticks on disk before the signal.
    assert!((50..6001).contains(&ticks), "{ticks} ticks recorded");
    // Metrics end on the same tick as the trajectory.
    let m = read(&d.path().join("metrics.csv"));
    assert!(m.ends_with('\n'));
    assert_eq!(m.lines().count() - 1, ticks);
}

#[test]
fn sigint_stops_every_process_and_keeps_the_files() {
    interrupted_by(Signal::SIGINT);
}

#[test]
fn sigterm_stops_every_process_and_keeps_the_files() {
    interrupted_by(Signal::SIGTERM);
}

fn child_killed(victim: &str, want_in_message: &str) {
    let d = tmp();
    let id = run_id("kill");
    let p = start_realtime(d.path(), &id, "60");
    let list = pids(d.path());
    let pid = list
        .iter()
        .find(|(l, _)| l == victim)
        .map(|(_, pid)| *pid)
        .unwrap();
    nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), Signal::SIGKILL).unwrap();
    let o = p.wait(Duration::from_secs(60));
    o.expect_code(1);
    assert!(
        o.stderr.contains(want_in_message) && o.stderr.contains("SIGKILL"),
        "stderr does not report the death: {}",
        o.stderr
    );
    assert!(
        o.stderr.contains(&pid.to_string()),
        "stderr lacks the pid {pid}: {}",
        o.stderr
    );
    for (label, pid) in &list {
        assert!(!tests::alive(*pid), "{label} (pid {pid}) outlived the run");
    }
    assert_clean(&id);
    let s = json(&d.path().join("summary.json"));
    assert_eq!(s["interrupted"], true);
    let reason = s["interrupt_reason"].as_str().unwrap_or("");
    assert!(
        reason.contains(want_in_message),
        "interrupt_reason: {reason}"
    );
    assert_trajectory_whole(d.path(), 6);
}

#[test]
fn sigkill_of_an_agent_stops_the_run_and_names_it() {
    child_killed("agent-3", "agent 3");
}

#[test]
fn sigkill_of_the_navigator_stops_the_run_and_names_it() {
    child_killed("navigator", "navigator");
}

#[test]
fn two_swarms_at_once_do_not_interfere() {
    let d = tmp();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let (ia, ib) = (run_id("two"), run_id("two"));
    let pa = Proc::spawn(cmd(
        "swarm",
        &run_args("paper-triangle", &arg(&a), &ia, &["--duration", "30"]),
    ));
    let pb = Proc::spawn(cmd(
        "swarm",
        &run_args("paper-hexagon", &arg(&b), &ib, &["--duration", "30"]),
    ));
    pa.wait(WATCHDOG).ok();
    pb.wait(WATCHDOG).ok();
    assert_clean(&ia);
    assert_clean(&ib);
    for (dir, name) in [(&a, "paper-triangle"), (&b, "paper-hexagon")] {
        let sim = d.path().join(format!("sim-{name}"));
        sim_folder(&sim, name, &["--duration", "30"]);
        assert!(
            read(&dir.join("trajectory.csv")) == read(&sim.join("trajectory.csv")),
            "{name} run next to another differs from sim"
        );
    }
}

/// Start a realtime run and kill the launcher and all its children at once: a crash
/// that leaves the run's shared-memory files behind. Returns the run id.
fn crash_a_run(dir: &Path) -> String {
    let id = run_id("stale");
    let p = start_realtime(dir, &id, "60");
    let _ = nix::sys::signal::killpg(nix::unistd::Pid::from_raw(p.pid()), Signal::SIGKILL);
    let _ = p.wait(Duration::from_secs(30));
    assert!(wait_until(Duration::from_secs(10), || {
        tests::processes_mentioning(&id).is_empty()
    }));
    assert!(
        !shm_files(&id).is_empty(),
        "a SIGKILLed run should leave files for this test to be meaningful"
    );
    id
}

#[test]
fn swarm_clean_rejects_a_bad_run_id() {
    let o = swarm(&["clean", "Bad_Id"], WATCHDOG);
    o.expect_code(2);
    assert!(o.stderr.contains("run id `Bad_Id`"), "{}", o.stderr);
}

#[test]
fn swarm_clean_removes_a_crashed_runs_resources() {
    let d = tmp();
    let id = crash_a_run(&d.path().join("crash"));
    let o = swarm(&["clean", &id], WATCHDOG);
    o.ok();
    assert!(
        o.stdout.contains(&format!("run {id}: removed")),
        "swarm clean did not report {id}: {}",
        o.stdout
    );
    assert!(
        shm_files(&id).is_empty(),
        "swarm clean left {:?}",
        shm_files(&id)
    );
}

#[test]
fn a_crashed_runs_resources_are_cleaned_at_the_next_start() {
    let d = tmp();
    let id = crash_a_run(&d.path().join("crash"));
    let next = run_id("next");
    let o = swarm(
        &run_args(
            "paper-triangle",
            &arg(&d.path().join("next")),
            &next,
            &["--duration", "1"],
        ),
        WATCHDOG,
    );
    o.ok();
    // Every run cleans stale runs at its start, so a concurrent test's run may have been
    // first; either way a start removed them.
    assert!(
        shm_files(&id).is_empty(),
        "stale files remain: {:?}",
        shm_files(&id)
    );
    if !o.stderr.contains(&format!("cleaned stale run {id}")) {
        eprintln!("run {id} was cleaned by another run's start first");
    }
    assert_clean(&next);
}

/// A world stopped for 1.2 s (SIGSTOP: what a stall of the machine does to it) skips the
/// ticks it fell behind by instead of running them late back to back: each is a
/// `tick_skipped` event, counted in summary.json, every agent misses it, and the run
/// still records every tick. The stall is longer than the second a world may stay behind
/// (`world::behind::BEHIND_LIMIT`): it catches up at once after it, so the run goes on.
#[test]
fn a_world_that_falls_behind_skips_the_late_ticks_and_says_so() {
    let d = tmp();
    let id = run_id("skip");
    let p = start_realtime(d.path(), &id, "3");
    let world = pids(d.path())
        .into_iter()
        .find(|(label, _)| label == "world")
        .expect("the world in processes.json")
        .1;
    let world = nix::unistd::Pid::from_raw(world as i32);
    nix::sys::signal::kill(world, Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    nix::sys::signal::kill(world, Signal::SIGCONT).unwrap();
    let o = p.wait(WATCHDOG);
    o.ok();
    let events = read(&d.path().join("events.jsonl"));
    let skipped: Vec<(u64, f64)> = events
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["kind"] == "tick_skipped")
        .map(|e| (e["tick"].as_u64().unwrap(), e["late_ms"].as_f64().unwrap()))
        .collect();
    // The stop is at least 120 periods: one run of at least 100 consecutive skipped ticks,
    // the first of them begun more than a period (10 ms) late.
    let mut longest = (0, 0);
    let mut run = (0, 0);
    for (k, &(tick, _)) in skipped.iter().enumerate() {
        run = match k > 0 && skipped[k - 1].0 + 1 == tick {
            true => (run.0, run.1 + 1),
            false => (k, 1),
        };
        if run.1 > longest.1 {
            longest = run;
        }
    }
    assert!(
        longest.1 >= 100,
        "longest run of skipped ticks {longest:?} in {skipped:?}"
    );
    assert!(skipped[longest.0].1 > 10.0, "{skipped:?}");
    let summary = json(&d.path().join("summary.json"));
    assert_eq!(
        summary["ticks_skipped"].as_u64(),
        Some(skipped.len() as u64)
    );
    let misses = summary["deadline_misses"].as_u64().unwrap();
    assert!(misses >= 6 * skipped.len() as u64, "{misses} misses");
    assert!(
        o.stdout
            .contains(&format!("  ticks skipped  {}", skipped.len())),
        "{}",
        o.stdout
    );
    assert_eq!(assert_trajectory_whole(d.path(), 6), 301);
    assert_clean(&id);
}

/// A rate no machine holds (1 MHz: a tick's work alone is longer than its period) is not
/// run for its whole duration with every tick skipped and exit 0: after a second behind
/// the world stops the run, and the launcher says why (the rate, the agents, what to
/// change), exits 1 and keeps the run folder, its summary saying the same.
#[test]
fn a_rate_the_machine_cannot_hold_stops_the_run_and_says_why() {
    let d = tmp();
    let id = run_id("cannot-hold");
    let out = arg(d.path());
    let o = swarm(
        &run_args(
            "paper-triangle",
            &out,
            &id,
            &[
                "--mode",
                "realtime",
                "--set",
                "run.dt=0.000001",
                "--set",
                "run.record_every=1000",
                "--duration",
                "30",
            ],
        ),
        WATCHDOG,
    );
    o.expect_code(1);
    let why = "this machine cannot hold 1000000 Hz with 6 agents: the world has been more than a tick behind for";
    assert!(
        o.stderr.contains("swarm: run stopped: world (pid ") && o.stderr.contains(why),
        "{}",
        o.stderr
    );
    assert!(
        o.stderr
            .contains("lower the rate (run.dt) or the number of agents"),
        "{}",
        o.stderr
    );
    let summary = json(&d.path().join("summary.json"));
    assert_eq!(summary["interrupted"], true);
    let reason = summary["interrupt_reason"].as_str().unwrap();
    assert!(reason.contains(why), "{reason}");
    // Every tick it ran was skipped, and it stopped long before the 30,000,000th.
    let skipped = summary["ticks_skipped"].as_u64().unwrap();
    let events = read(&d.path().join("events.jsonl"));
    let last: serde_json::Value = serde_json::from_str(events.lines().last().unwrap()).unwrap();
    assert_eq!(last["kind"], "interrupted");
    assert!(last["reason"].as_str().unwrap().starts_with(why), "{last}");
    let stopped_at = last["tick"].as_u64().unwrap();
    assert!(stopped_at < 30_000_000, "{stopped_at}");
    assert!(
        skipped >= stopped_at.saturating_sub(1_000),
        "{skipped} of {stopped_at}"
    );
    assert_clean(&id);
}
