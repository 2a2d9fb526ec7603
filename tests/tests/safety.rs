//! The safety filter through the real binaries: contact-free and within `a_max` from the
//! files alone, its figures in the run folder, lockstep equal to `swarm sim` with it, and
//! the scenario checks that refuse what it cannot save.

use std::path::Path;
use tests::{arg, assert_clean, json, read, run_id, sim_folder, swarm, tmp, WATCHDOG};

/// The rows of a CSV file as numbers, after its header (checked against `header`).
fn rows(path: &Path, header: &str) -> Vec<Vec<f64>> {
    let text = read(path);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{}", path.display());
    lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect()
}

const SAFETY_HEADER: &str =
    "tick,t,max_correction,mean_correction,active_constraints,infeasible_agents";

#[test]
fn the_filtered_hexagon_makes_no_contact_and_never_commands_more_than_max_accel() {
    let d = tmp();
    let out = d.path().join("hex");
    sim_folder(&out, "paper-hexagon", &["--set", "control.safety=cbf"]);
    let s = json(&out.join("summary.json"));
    assert_eq!(s["collisions"], 0);
    assert!(s["min_distance"].as_f64().unwrap() > 6.25, "{s}");
    assert_eq!(s["safety"], "cbf");
    let traj = rows(
        &out.join("trajectory.csv"),
        "tick,t,agent,x,y,z,vx,vy,vz,ux,uy,uz",
    );
    assert_eq!(traj.len(), 6 * 10_001);
    let max_u = traj
        .iter()
        .map(|r| (r[9] * r[9] + r[10] * r[10] + r[11] * r[11]).sqrt())
        .fold(0.0, f64::max);
    assert!(max_u <= 20.0 + 1e-9, "commanded |u| = {max_u} > a_max");
    // The filter is at work: the nominal command asks for more than a_max at the start.
    assert!(max_u > 19.9, "{max_u}");

    // safety.csv: one row a recorded tick; the summary's totals are its column figures.
    let safety = rows(&out.join("safety.csv"), SAFETY_HEADER);
    assert_eq!(safety.len(), 10_001);
    let max_c = safety.iter().map(|r| r[2]).fold(0.0, f64::max);
    assert!(max_c > 0.0);
    assert_eq!(s["max_correction"].as_f64().unwrap(), max_c);
    for r in &safety {
        assert!(r[3] <= r[2] && r[3] >= 0.0, "mean above max: {r:?}");
        assert!(r[5] <= 6.0, "{r:?}");
    }
    let infeasible_ticks = safety.iter().filter(|r| r[5] > 0.0).count() as u64;
    assert_eq!(s["infeasible_ticks"].as_u64().unwrap(), infeasible_ticks);
    let events = read(&out.join("events.jsonl"));
    let entries = events
        .lines()
        .filter(|l| l.contains("\"kind\":\"safety_infeasible\""))
        .count();
    // Entries, not ticks: at least one per stretch of infeasible ticks, at most one a tick.
    assert!(
        infeasible_ticks > 0,
        "the hexagon's start is expected to squeeze an agent"
    );
    assert!(
        entries >= 1 && entries as u64 <= infeasible_ticks,
        "{entries}"
    );
}

#[test]
fn without_the_filter_the_run_folder_has_no_safety_figures() {
    let d = tmp();
    let out = d.path().join("tri");
    sim_folder(&out, "paper-triangle", &["--duration", "2"]);
    assert!(!out.join("safety.csv").exists());
    let s = json(&out.join("summary.json"));
    for key in ["safety", "max_correction", "infeasible_ticks"] {
        assert!(s.get(key).is_none(), "{key} in {s}");
    }
    assert!(!read(&out.join("events.jsonl")).contains("safety_infeasible"));
}

#[test]
fn lockstep_with_the_filter_equals_the_simulator_byte_for_byte() {
    let d = tmp();
    let (run, sim) = (d.path().join("run"), d.path().join("sim"));
    let id = run_id("safe");
    swarm(
        &[
            "run",
            "paper-hexagon",
            "--set",
            "control.safety=cbf",
            "--duration",
            "20",
            "--out",
            &arg(&run),
            "--run-id",
            &id,
            "--no-plots",
        ],
        WATCHDOG,
    )
    .ok();
    assert_clean(&id);
    sim_folder(&sim, &arg(&run.join("scenario.toml")), &[]);
    for f in [
        "trajectory.csv",
        "metrics.csv",
        "safety.csv",
        "events.jsonl",
    ] {
        let (a, b) = (read(&run.join(f)), read(&sim.join(f)));
        assert!(a.lines().count() > 1 || f == "events.jsonl", "{f} empty");
        assert!(a == b, "{f} of the lockstep run differs from swarm sim");
    }
    let safety = read(&run.join("safety.csv"));
    assert_eq!(safety.lines().count(), 2_002);
    let (r, s) = (
        json(&run.join("summary.json")),
        json(&sim.join("summary.json")),
    );
    assert_eq!(r["mode"], "lockstep");
    assert_eq!(r["max_correction"], s["max_correction"]);
    assert_eq!(r["infeasible_ticks"], s["infeasible_ticks"]);
}

/// `swarm check` on scenario `text`; returns (code, stderr).
fn check(text: &str, set: &[&str]) -> (i32, String) {
    let d = tmp();
    let p = d.path().join("s.toml");
    std::fs::write(&p, text).unwrap();
    let p = arg(&p);
    let mut args = vec!["check", p.as_str()];
    for s in set {
        args.extend(["--set", s]);
    }
    let o = swarm(&args, WATCHDOG);
    (o.code(), o.stderr)
}

/// Two agents 6.5 m apart closing head-on at 12 m/s: `h = sqrt(80 * 0.25) - 12 < 0`.
const HEAD_ON: &str = r#"
name = "head-on"
[formation]
offsets = [[15.0, 0.0], [-15.0, 0.0]]
[navigator]
trajectory = "hover"
[initial]
positions = [[-3.25, 0.0], [3.25, 0.0]]
velocities = [[6.0, 0.0], [-6.0, 0.0]]
"#;

#[test]
fn check_refuses_a_start_the_filter_cannot_save_naming_the_pair() {
    let (code, err) = check(HEAD_ON, &[]);
    assert_eq!(
        code, 0,
        "without the filter the start is the user's business: {err}"
    );
    let (code, err) = check(HEAD_ON, &["control.safety=cbf"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("`initial.velocities`"), "{err}");
    assert!(err.contains("agents 0 and 1"), "{err}");
    assert!(err.contains("h_ij"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn broken_safety_keys_exit_2_naming_the_key() {
    for (set, key) in [
        ("control.max_accel=-1", "control.max_accel"),
        ("control.safety=maybe", "control.safety"),
        ("control.safety_gamma=0", "control.safety_gamma"),
        ("control.safety_distance=5", "control.safety_distance"),
    ] {
        let o = swarm(&["check", "paper-triangle", "--set", set], WATCHDOG);
        o.expect_code(2);
        assert!(
            o.stderr.contains(&format!("`{key}`")),
            "{set}: {}",
            o.stderr
        );
        assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    }
}

#[test]
fn the_safe_builtins_make_no_contact() {
    let d = tmp();
    for name in ["paper-hexagon-safe", "lattice-1000-safe"] {
        let out = d.path().join(name);
        sim_folder(&out, name, &[]);
        let s = json(&out.join("summary.json"));
        assert_eq!(s["safety"], "cbf", "{name}");
        assert_eq!(s["collisions"], 0, "{name}");
        assert!(s["min_distance"].as_f64().unwrap() > 6.0, "{name}: {s}");
    }
    let s = json(&d.path().join("lattice-1000-safe/summary.json"));
    assert_eq!(s["agents"], 1000);
    // The hexagon is the paper's with the filter: the same trajectory as the override.
    let over = d.path().join("override");
    sim_folder(&over, "paper-hexagon", &["--set", "control.safety=cbf"]);
    assert!(
        read(&over.join("trajectory.csv"))
            == read(&d.path().join("paper-hexagon-safe/trajectory.csv")),
        "paper-hexagon-safe differs from paper-hexagon with control.safety=cbf"
    );
}

#[test]
fn plot_draws_safety_png_only_when_the_run_has_safety_csv() {
    let d = tmp();
    for (name, wanted) in [("paper-hexagon-safe", true), ("paper-hexagon", false)] {
        let out = d.path().join(name);
        sim_folder(&out, name, &["--duration", "10"]);
        swarm(&["plot", &arg(&out)], WATCHDOG).ok();
        let png = out.join("safety.png");
        assert_eq!(png.exists(), wanted, "{name}");
        if wanted {
            let bytes = std::fs::read(&png).unwrap();
            assert_eq!(&bytes[1..4], b"PNG");
            assert!(bytes.len() > 20_000, "{} bytes", bytes.len());
        }
        assert!(out.join("distances.png").exists(), "{name}");
    }
}

#[test]
fn sweep_compares_the_filter_with_none_on_the_same_seeds() {
    let d = tmp();
    let out = d.path().join("sweep");
    swarm(
        &[
            "sweep",
            "paper-hexagon",
            "--seeds",
            "4",
            "--duration",
            "60",
            "--compare-safety",
            "--jobs",
            "2",
            "--out",
            &arg(&out),
        ],
        WATCHDOG,
    )
    .ok();
    let s = json(&out.join("sweep.json"));
    let (cbf, none) = (&s, &s["compared"]);
    assert_eq!(cbf["safety"], "cbf");
    assert_eq!(none["safety"], "none");
    let seeds = |a: &serde_json::Value| -> Vec<u64> {
        a["draws"]
            .as_array()
            .unwrap()
            .iter()
            .map(|d| d["seed"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(seeds(cbf), vec![1, 2, 3, 4]);
    assert_eq!(seeds(none), seeds(cbf));
    // The hexagon's start order forces contacts without the filter, none with it.
    assert_eq!(cbf["draws_with_contact"], 0);
    assert_eq!(none["draws_with_contact"], 4);
    assert!(cbf["d_min"]["min"].as_f64().unwrap() > 6.25);
    assert!(cbf["max_command"].as_f64().unwrap() <= 20.0 + 1e-9);
    assert!(none["max_command"].as_f64().unwrap() > 20.0);
    for a in [cbf, none] {
        assert_eq!(a["converged"], 4, "{a}");
        let t = a["convergence_time"]["max"].as_f64().unwrap();
        assert!(t > 0.0 && t < 60.0, "{t}");
    }
    assert!(none.get("draws_with_infeasible").is_none());
    assert!(cbf["draws_with_infeasible"].as_u64().is_some());
    assert!(out.join("sweep.png").exists());
    let csv = read(&out.join("sweep.csv"));
    assert_eq!(csv.lines().count(), 1 + 8);
}
