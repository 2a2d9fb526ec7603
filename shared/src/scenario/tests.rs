//! Tests of scenario parsing, validation and resolution.

use super::*;
use crate::potential::Barrier;

#[test]
fn every_builtin_is_valid_and_its_resolution_round_trips() {
    for (name, text) in BUILTINS {
        let s = Scenario::parse(text, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(&s.name, name);
        let again = Scenario::parse(&s.resolved_toml(), &[]).unwrap();
        assert_eq!(again, s, "{name}");
    }
}

#[test]
fn errors_name_the_key_and_line() {
    let src = builtin("paper-triangle")
        .unwrap()
        .replace("body_radius = 3.0", "body_radius = 5.5");
    let e = Scenario::parse(&src, &[]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("agent.body_radius"));
    let line = src.lines().position(|l| l.contains("body_radius")).unwrap() + 1;
    assert_eq!(e.line, Some(line));
    assert!(e.to_string().contains("must be smaller than"), "{e}");
}

#[test]
fn overrides_apply_and_validate() {
    let src = builtin("paper-triangle").unwrap();
    let s = Scenario::parse(
        src,
        &["run.duration=2".into(), "control.barrier=paper".into()],
    )
    .unwrap();
    assert_eq!(s.ticks, 200);
    assert_eq!(s.params.barrier, Barrier::Paper);
    let e = Scenario::parse(src, &["run.dt=-1".into()]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("run.dt"));
}

#[test]
fn safety_keys_default_to_the_paper_and_resolve_explicitly() {
    let src = builtin("paper-hexagon").unwrap();
    let s = Scenario::parse(src, &[]).unwrap();
    assert_eq!(s.safety, None);
    let cbf = Scenario::parse(src, &["control.safety=cbf".into()]).unwrap();
    let want = CbfParams::new(20.0, 6.25, 0.003, 10.0);
    assert_eq!(cbf.safety, Some(want));
    let text = cbf.resolved_toml();
    assert!(text.contains("safety = \"cbf\""), "{text}");
    assert!(text.contains("safety_distance = 6.25"), "{text}");
    assert_eq!(Scenario::parse(&text, &[]).unwrap(), cbf);
    // Explicit values survive the round trip as well.
    let custom = Scenario::parse(
        src,
        &[
            "control.safety=cbf".into(),
            "control.max_accel=12.5".into(),
            "control.safety_distance=6.1".into(),
            "control.safety_gamma=0.02".into(),
        ],
    )
    .unwrap();
    assert_eq!(custom.safety, Some(CbfParams::new(12.5, 6.1, 0.02, 10.0)));
    assert_eq!(
        Scenario::parse(&custom.resolved_toml(), &[]).unwrap(),
        custom
    );
}

#[test]
fn bad_safety_keys_name_the_key_and_line() {
    let base = builtin("paper-triangle").unwrap();
    for (line, key, message) in [
        ("max_accel = -1.0", "control.max_accel", "must be > 0"),
        ("max_accel = nan", "control.max_accel", "finite"),
        ("safety_gamma = 0.0", "control.safety_gamma", "must be > 0"),
        (
            "safety_distance = 5.5",
            "control.safety_distance",
            "[2 r_in, R)",
        ),
        (
            "safety_distance = 10.0",
            "control.safety_distance",
            "[2 r_in, R)",
        ),
    ] {
        let src = base.replace(
            "contact_margin = 0.001",
            &format!("contact_margin = 0.001\n{line}"),
        );
        let e = Scenario::parse(&src, &[]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some(key), "{line}: {e}");
        let want_line = src.lines().position(|l| l == line).unwrap() + 1;
        assert_eq!(e.line, Some(want_line), "{line}: {e}");
        assert!(e.to_string().contains(message), "{line}: {e}");
    }
    let src = base.replace(
        "contact_margin = 0.001",
        "contact_margin = 0.001\nsafety = \"maybe\"",
    );
    let e = Scenario::parse(&src, &[]).unwrap_err();
    assert!(e.to_string().contains("cbf"), "{e}");
}

#[test]
fn the_filter_refuses_a_start_no_command_can_save() {
    let src = builtin("paper-hexagon").unwrap();
    // Agents 4 and 5 start 6.708 m apart; close them at 6 m/s each along their line.
    let dp = Vec3::new(10.0 - 7.0, 20.0 - 26.0, 0.0).normalize();
    let (v4, v5) = (-dp * 6.0, dp * 6.0);
    let vel = format!(
        "initial.velocities=[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [{}, {}], [{}, {}]]",
        v4.x, v4.y, v5.x, v5.y
    );
    // Without the filter the paper's scenario accepts it.
    assert!(Scenario::parse(src, std::slice::from_ref(&vel)).is_ok());
    let e = Scenario::parse(src, &[vel, "control.safety=cbf".into()]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("initial.velocities"), "{e}");
    assert!(e.to_string().contains("agents 4 and 5"), "{e}");
    assert!(e.to_string().contains("h_ij"), "{e}");
    // Inside D_s already.
    let e = Scenario::parse(
        src,
        &[
            "control.safety=cbf".into(),
            "control.safety_distance=6.8".into(),
        ],
    )
    .unwrap_err();
    assert_eq!(e.key.as_deref(), Some("initial.positions"), "{e}");
    assert!(e.to_string().contains("agents 4 and 5 start"), "{e}");
    // Every draw of the paper's scenarios is admissible with the defaults.
    for seed in 1..=200 {
        for name in ["paper-triangle", "paper-hexagon"] {
            let o = [
                "control.safety=cbf".to_string(),
                format!("initial.seed={seed}"),
            ];
            Scenario::parse(builtin(name).unwrap(), &o)
                .unwrap_or_else(|e| panic!("{name} seed {seed}: {e}"));
        }
    }
}

#[test]
fn random_placement_keeps_its_separation() {
    let s = Scenario::parse(builtin("lattice-50").unwrap(), &[]).unwrap();
    assert_eq!(s.n(), 50);
    let mut min = f64::INFINITY;
    for i in 0..s.n() {
        for j in i + 1..s.n() {
            min = min.min((s.positions[i] - s.positions[j]).norm());
        }
    }
    assert!(min >= 8.0, "{min}");
}
