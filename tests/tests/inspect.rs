//! A live run seen through iceoryx2's own command-line tool (`iox2`, iceoryx2-cli 0.10):
//! started in the run folder, where the launcher wrote the run's iceoryx2 config as
//! `config/iceoryx2.toml`, `iox2 service list` and `iox2 node list` show the run's
//! services and its world, navigator and agent nodes; started anywhere else they show
//! none of it.
//!
//! The tool comes from `scripts/iox2-cli` (`.tools/bin`, or the folder in $SWARM_TOOLS);
//! without it the test prints `SKIPPED: ...` and returns, or fails where
//! $SWARM_REQUIRE_TOOLS is set (`.ci/run`).

use contract::names::ServiceNames;
use contract::run_folder::IOX2_CONFIG_FILE;
use nix::sys::signal::Signal;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;
use tests::{arg, assert_clean, cmd, json, read, run_id, tmp, wait_until, Proc, WATCHDOG};

/// Agents of `paper-triangle`.
const N: u32 = 6;

/// The folder holding `iox2` and its subcommands, or `None` after saying why the test
/// is skipped.
fn iox2_bin(test: &str) -> Option<PathBuf> {
    let tools = std::env::var_os("SWARM_TOOLS")
        .map(PathBuf::from)
        .unwrap_or_else(|| tests::root().join(".tools"));
    let bin = tools.join("bin");
    let ok = bin.join("iox2").exists() && bin.join("iox2-service").exists();
    let why = format!(
        "no iceoryx2-cli at {} (run scripts/iox2-cli)",
        bin.display()
    );
    tests::tool_or_skip(test, bin, ok, &why)
}

/// `iox2 ARGS -f JSON` started in `cwd` with `bin` on PATH (iox2 finds its subcommands
/// there), parsed.
fn iox2(bin: &Path, cwd: &Path, args: &[&str]) -> Value {
    let path = std::env::join_paths(std::iter::once(bin.to_path_buf()).chain(
        std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()),
    ))
    .unwrap();
    let o = Command::new(bin.join("iox2"))
        .args(args)
        .args(["-f", "JSON"])
        .current_dir(cwd)
        .env("PATH", path)
        .env("IOX2_LOG_LEVEL", "error")
        .output()
        .expect("running iox2");
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(
        o.status.success(),
        "iox2 {args:?} in {}: {}\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        cwd.display(),
        o.status
    );
    serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("iox2 {args:?}: not JSON ({e}):\n{stdout}\n{stderr}"))
}

/// `iox2 service list`: service name -> messaging pattern.
fn services(bin: &Path, cwd: &Path) -> BTreeMap<String, String> {
    let v = iox2(bin, cwd, &["service", "list"]);
    v.as_array()
        .unwrap_or_else(|| panic!("service list: not an array: {v}"))
        .iter()
        .map(|s| {
            let (pattern, name) = s
                .as_object()
                .and_then(|o| o.iter().next())
                .unwrap_or_else(|| panic!("service list entry {s}"));
            (name.as_str().unwrap().to_string(), pattern.clone())
        })
        .collect()
}

/// `iox2 node list`: node name -> (state, pid).
fn nodes(bin: &Path, cwd: &Path) -> BTreeMap<String, (String, Option<u64>)> {
    let v = iox2(bin, cwd, &["node", "list"]);
    let details = v["details"]
        .as_array()
        .unwrap_or_else(|| panic!("node list: no details: {v}"));
    assert_eq!(v["num"].as_u64(), Some(details.len() as u64), "{v}");
    details
        .iter()
        .map(|d| {
            (
                d["name"].as_str().unwrap_or("").to_string(),
                (
                    d["state"].as_str().unwrap_or("").to_string(),
                    d["pid"].as_u64(),
                ),
            )
        })
        .collect()
}

/// The processes of `processes.json`, named as their iceoryx2 nodes: `world`,
/// `navigator`, `agent-<i>`.
fn node_names_and_pids(dir: &Path) -> BTreeMap<String, u64> {
    json(&dir.join("processes.json"))
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let role = p["role"].as_str().unwrap();
            let name = match p["id"].as_u64() {
                Some(i) => format!("{role}-{i}"),
                None => role.to_string(),
            };
            (name, p["pid"].as_u64().unwrap())
        })
        .collect()
}

#[test]
fn iox2_lists_the_services_and_nodes_of_a_live_run_from_its_folder() {
    let Some(bin) = iox2_bin("iox2_lists_the_services_and_nodes_of_a_live_run_from_its_folder")
    else {
        return;
    };
    let d = tmp();
    let dir = d.path().join("run");
    let id = run_id("iox2");
    let out = arg(&dir);
    let args = [
        "run",
        "paper-triangle",
        "--mode",
        "realtime",
        "--duration",
        "120",
        "--out",
        &out,
        "--run-id",
        &id,
        "--no-plots",
    ];
    let p = Proc::spawn(cmd("swarm", &args));

    // Every process is up once the world ticks: it waits for all of them first.
    let traj = dir.join("trajectory.csv");
    let going = wait_until(Duration::from_secs(120), || {
        std::fs::read_to_string(&traj).is_ok_and(|t| t.lines().count() > N as usize * 10)
    });
    assert!(going, "the run did not reach tick 10");

    let config = read(&dir.join(IOX2_CONFIG_FILE));
    assert!(
        config.contains(&format!("prefix = \"iox2_swarm_{id}_\"")),
        "{config}"
    );

    let names = ServiceNames::new(&id);
    let mut expected = vec![
        (names.commands(), "PublishSubscribe"),
        (names.clock(), "PublishSubscribe"),
        (names.reference(), "PublishSubscribe"),
        (names.world_wake(), "Event"),
        (names.navigator_wake(), "Event"),
    ];
    for i in 0..N {
        expected.push((names.perception(i), "PublishSubscribe"));
        expected.push((names.agent_wake(i), "Event"));
    }
    let listed = services(&bin, &dir);
    for (name, pattern) in &expected {
        assert_eq!(
            listed.get(name).map(String::as_str),
            Some(*pattern),
            "{name} in {listed:?}"
        );
    }
    let own = format!("swarm/{id}/");
    assert!(
        listed.keys().all(|n| n.starts_with(&own)),
        "services of another run: {listed:?}"
    );

    let procs = node_names_and_pids(&dir);
    assert_eq!(procs.len(), 2 + N as usize, "{procs:?}");
    let listed = nodes(&bin, &dir);
    for (name, pid) in &procs {
        assert_eq!(
            listed.get(name),
            Some(&("Alive".to_string(), Some(*pid))),
            "node {name} (pid {pid}) in {listed:?}"
        );
    }
    assert_eq!(listed.len(), procs.len(), "{listed:?}");

    // Anywhere else, iceoryx2's default config: the per-run prefix hides the run.
    let elsewhere = services(&bin, d.path());
    assert!(
        elsewhere.keys().all(|n| !n.contains(&id)),
        "without the run's config: {elsewhere:?}"
    );

    p.signal(Signal::SIGINT);
    p.wait(WATCHDOG).expect_code(130);
    assert_clean(&id);
    // The run's nodes are gone from iceoryx2's view too.
    assert!(nodes(&bin, &dir).is_empty());
    assert!(services(&bin, &dir).is_empty());
}
