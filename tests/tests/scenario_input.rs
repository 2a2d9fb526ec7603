//! Scenario files through the real `swarm` binary: every kind of bad input exits 2
//! with a message naming the key (and the line), and good input is repeatable.

use tests::{arg, read, swarm, tmp, WATCHDOG};

/// The resolved paper-triangle as `swarm check --resolved` prints it.
fn base() -> String {
    let o = swarm(&["check", "paper-triangle", "--resolved"], WATCHDOG);
    o.ok();
    o.stdout
}

/// Write `text` as a scenario file and run `swarm check` on it; returns (code, stderr).
fn check(text: &str) -> (i32, String) {
    let d = tmp();
    let p = d.path().join("s.toml");
    std::fs::write(&p, text).unwrap();
    let o = swarm(&["check", &arg(&p)], WATCHDOG);
    (o.code(), o.stderr)
}

/// Replace exactly one occurrence of `from` in the base scenario.
fn edited(from: &str, to: &str) -> String {
    let b = base();
    assert_eq!(
        b.matches(from).count(),
        1,
        "`{from}` must occur once in the base scenario"
    );
    b.replacen(from, to, 1)
}

/// The 1-based line of the first line starting with `prefix` in `text`.
fn line_of(text: &str, prefix: &str) -> usize {
    text.lines()
        .position(|l| l.starts_with(prefix))
        .expect("line present")
        + 1
}

fn assert_rejected(text: &str, key: &str, line_prefix: Option<&str>, words: &str) {
    let (code, err) = check(text);
    assert_eq!(code, 2, "wanted exit 2 for `{key}`; stderr: {err}");
    assert!(
        err.contains(&format!("`{key}`")),
        "message does not name `{key}`: {err}"
    );
    assert!(err.contains(words), "message lacks `{words}`: {err}");
    if let Some(p) = line_prefix {
        let want = format!("line {}:", line_of(text, p));
        assert!(err.contains(&want), "message lacks `{want}`: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn the_base_scenario_is_valid() {
    let (code, err) = check(&base());
    assert_eq!(code, 0, "{err}");
}

#[test]
fn unknown_key_is_named_with_its_line() {
    let t = edited("body_radius = 3.0", "body_radiu = 3.0");
    assert_rejected(&t, "agent.body_radiu", Some("body_radiu"), "unknown field");
}

#[test]
fn wrong_type_is_named_with_its_line() {
    let t = edited("k = 0.02", "k = \"strong\"");
    assert_rejected(&t, "control.k", Some("k = "), "invalid type");
}

#[test]
fn body_radius_must_be_below_avoidance_radius() {
    let t = edited("body_radius = 3.0", "body_radius = 5.0");
    assert_rejected(
        &t,
        "agent.body_radius",
        Some("body_radius"),
        "avoidance_radius",
    );
}

#[test]
fn sensing_radius_must_exceed_the_sum_of_radii() {
    let t = edited("sensing_radius = 10.0", "sensing_radius = 8.0");
    assert_rejected(&t, "agent.sensing_radius", Some("sensing_radius"), "");
}

#[test]
fn bump_h_must_lie_in_the_open_unit_interval() {
    for h in ["0.0", "1.0", "1.5", "-0.2"] {
        let t = edited("bump_h = 0.9", &format!("bump_h = {h}"));
        assert_rejected(&t, "control.bump_h", Some("bump_h"), "");
    }
}

#[test]
fn non_finite_numbers_are_rejected() {
    let t = edited("k = 0.02", "k = nan");
    assert_rejected(&t, "control.k", Some("k = "), "finite");
    let t = edited("dt = 0.01", "dt = inf");
    assert_rejected(&t, "run.dt", Some("dt = "), "");
    let t = edited("positions = [[5.0, -15.0]", "positions = [[nan, -15.0]");
    assert_rejected(&t, "initial.positions", Some("positions"), "finite");
}

#[test]
fn dt_must_be_positive() {
    for dt in ["0.0", "-0.01"] {
        let t = edited("dt = 0.01", &format!("dt = {dt}"));
        assert_rejected(&t, "run.dt", Some("dt = "), "");
    }
}

#[test]
fn vectors_of_the_wrong_dimension_are_rejected() {
    let t = edited(
        "positions = [[5.0, -15.0]",
        "positions = [[5.0, -15.0, 1.0]",
    );
    assert_rejected(&t, "initial.positions", Some("positions"), "2");
}

#[test]
fn counts_must_match_the_formation() {
    // Five positions and five velocities for a six-agent formation.
    let t = edited(", [7.0, 26.0]]", "]").replacen(
        ", [-0.06697137464999159, 0.3088365485348312]]",
        "]",
        1,
    );
    assert_rejected(
        &t,
        "formation.offsets",
        Some("offsets"),
        "6 offsets for 5 agents",
    );
    // Six positions, five velocities.
    let t = edited(", [-0.06697137464999159, 0.3088365485348312]]", "]");
    assert_rejected(
        &t,
        "initial.velocities",
        Some("velocities"),
        "5 velocities for 6 agents",
    );
}

#[test]
fn agents_may_not_start_within_two_body_radii() {
    // Agent 1 moved to 5 m from agent 0 (2 r_in = 6 m).
    let t = edited("[8.0, -8.0]", "[5.0, -10.0]");
    assert_rejected(&t, "initial.positions", Some("positions"), "agents 0 and 1");
}

#[test]
fn a_broken_file_and_a_missing_scenario_are_clear_errors() {
    let (code, err) = check("name = \"x\"\n[agent\nbody_radius = 3.0\n");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("line 2:"), "{err}");
    let o = swarm(&["sim", "no-such-scenario"], WATCHDOG);
    o.expect_code(2);
    assert!(
        o.stderr.contains("no-such-scenario") && o.stderr.contains("paper-triangle"),
        "{}",
        o.stderr
    );
}

#[test]
fn set_overrides_are_validated_like_the_file() {
    let o = swarm(
        &["check", "paper-triangle", "--set", "control.bump_h=2"],
        WATCHDOG,
    );
    o.expect_code(2);
    assert!(o.stderr.contains("`control.bump_h`"), "{}", o.stderr);
    let o = swarm(
        &["check", "paper-triangle", "--set", "control.nonsense=1"],
        WATCHDOG,
    );
    o.expect_code(2);
    assert!(o.stderr.contains("nonsense"), "{}", o.stderr);
}

#[test]
fn sim_is_repeatable_from_its_resolved_scenario() {
    let d = tmp();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    swarm(
        &[
            "sim",
            "paper-triangle",
            "--duration",
            "5",
            "--out",
            &arg(&a),
        ],
        WATCHDOG,
    )
    .ok();
    // The resolved scenario written by the first run reproduces it exactly.
    let resolved = a.join("scenario.toml");
    swarm(&["sim", &arg(&resolved), "--out", &arg(&b)], WATCHDOG).ok();
    let (ta, tb) = (
        read(&a.join("trajectory.csv")),
        read(&b.join("trajectory.csv")),
    );
    assert_eq!(
        ta.lines().count(),
        6 * 501 + 1,
        "ticks 0..=500 for 6 agents plus the header"
    );
    assert!(
        ta == tb,
        "trajectory.csv differs between a run and the rerun of its resolved scenario"
    );
    assert_eq!(read(&a.join("metrics.csv")), read(&b.join("metrics.csv")));
    assert_eq!(read(&resolved), read(&b.join("scenario.toml")));
}

/// `swarm sim --record-every K` changes the run: the run folder's scenario.toml must
/// say so, or rerunning it records every tick instead.
#[test]
fn sim_record_every_is_in_the_resolved_scenario() {
    let d = tmp();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    let sim = |args: &[&str]| swarm(args, WATCHDOG).ok().stdout.clone();
    sim(&[
        "sim",
        "--duration",
        "5",
        "--record-every",
        "10",
        "--no-plots",
        "--out",
        &arg(&a),
    ]);
    let resolved = a.join("scenario.toml");
    assert!(
        read(&resolved).contains("record_every = 10"),
        "{}",
        read(&resolved)
    );
    sim(&["sim", &arg(&resolved), "--no-plots", "--out", &arg(&b)]);
    let ta = read(&a.join("trajectory.csv"));
    // Ticks 0, 10, ..., 500 for 6 agents plus the header.
    assert_eq!(ta.lines().count(), 6 * 51 + 1);
    assert!(ta == read(&b.join("trajectory.csv")), "the rerun differs");
}

#[test]
fn built_ins_are_listed_and_all_valid() {
    let o = swarm(&["scenarios"], WATCHDOG);
    o.ok();
    for name in [
        "paper-triangle",
        "paper-hexagon",
        "paper-hexagon-no-potential",
        "octahedron-helix",
    ] {
        assert!(
            o.stdout.contains(name),
            "`swarm scenarios` lacks {name}: {}",
            o.stdout
        );
        swarm(&["check", name], WATCHDOG).ok();
    }
}
