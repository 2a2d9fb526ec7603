//! The in-process reference simulator: the world's tick core with the agents' control
//! law called in place of processes, so every lockstep run agrees with it bit for bit.

use crate::core::{CommandRules, TickCore};
use crate::monitor::{Monitor, SafetyReport};
use crate::record::RunSink;
use shared::control::control_terms;
use shared::safety::safe_control;
use shared::safety::Filtered;
use shared::scenario::Scenario;
use shared::Vec3;

/// Run the scenario; records go to `sink`. Returns the monitor holding the figures.
/// The agents are function calls here; everything else is the world's tick core.
pub fn simulate(s: &Scenario, sink: &mut dyn RunSink) -> Monitor {
    simulate_with(s, sink, None)
}

/// [`simulate`], with agent `stalled` (if any) ignoring its control law and braking to a
/// hover, `u = -2 v` within `a_max` (the safety filter's, else 20 m/s^2): a neighbour
/// that does not do its share (`swarm sweep --stall`).
pub fn simulate_with(s: &Scenario, sink: &mut dyn RunSink, stalled: Option<usize>) -> Monitor {
    let mut sim = Sim::new(s, stalled);
    while sim.next_tick() <= s.ticks && sim.tick(sink) {}
    sim.core.monitor
}

/// The simulator between ticks: the tick core and every agent's last command.
pub struct Sim<'s> {
    s: &'s Scenario,
    pub core: TickCore,
    u: Vec<Filtered>,
    stalled: Option<usize>,
    brake_limit: f64,
    next: u64,
}

impl<'s> Sim<'s> {
    /// At tick 0 of `s`, agent `stalled` (if any) braking instead of its control law.
    pub fn new(s: &'s Scenario, stalled: Option<usize>) -> Self {
        Self {
            s,
            core: TickCore::new(s, CommandRules::default()),
            u: vec![Filtered::unfiltered(Vec3::zeros()); s.n()],
            stalled,
            brake_limit: s.safety.as_ref().map_or(20.0, |c| c.max_accel),
            next: 0,
        }
    }

    /// The tick [`Sim::tick`] runs next.
    pub fn next_tick(&self) -> u64 {
        self.next
    }

    /// One tick: perceive, every agent's command, close (records to `sink`), step.
    /// Returns false, without stepping, when `sink` asks to stop.
    pub fn tick(&mut self, sink: &mut dyn RunSink) -> bool {
        let (s, tick) = (self.s, self.next);
        let t = s.time(tick);
        let r = s.trajectory.eval(t);
        let core = &mut self.core;
        core.perceive(tick, t);
        let perception = core.perception();
        for (i, ui) in self.u.iter_mut().enumerate() {
            let (l, o, p) = (perception.neighbours(i), &s.offsets, &s.params);
            *ui = if self.stalled == Some(i) {
                Filtered::unfiltered(hover_brake(core.v[i], self.brake_limit))
            } else {
                let u_nom = control_terms(i, core.x[i], core.v[i], l, o, &r, p).total();
                safe_control(u_nom, i, core.v[i], l, s.safety.as_ref())
            };
        }
        for (i, f) in self.u.iter().enumerate() {
            core.offer(i as u32, tick, f.u.into(), report(f));
        }
        core.close(&r, sink);
        if !sink.tick_done(tick) {
            return false;
        }
        core.step();
        self.next += 1;
        true
    }
}

/// A stalled agent's command: brake to a hover with `-2 v`, at most `limit`.
fn hover_brake(v: Vec3, limit: f64) -> Vec3 {
    let b = -v * 2.0;
    let norm = b.norm();
    if norm > limit {
        b * (limit / norm)
    } else {
        b
    }
}

/// The report an agent sends with its command: the wire's precision (`u16` counts).
fn report(f: &Filtered) -> SafetyReport {
    SafetyReport {
        correction: f.correction,
        active: f.active.min(u32::from(u16::MAX)),
        infeasible: f.infeasible,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::NullSink;
    use shared::scenario::{builtin, Scenario};

    fn run(name: &str, overrides: &[&str]) -> contract::summary::Summary {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let s = Scenario::parse(builtin(name).unwrap(), &o).unwrap();
        simulate(&s, &mut NullSink).summary(&s, "sim")
    }

    #[test]
    fn paper_triangle_reaches_the_equilibrium_distances() {
        let sum = run("paper-triangle", &[]);
        let a = 8.0;
        let mut d = sum.final_distances.clone();
        d.sort_by(f64::total_cmp);
        // 9 edges at a, 3 at sqrt(3) a, 3 at 2a (the equilibrium sqrt(3) a = 13.856, not the paper's 13.68: docs/model.md).
        let want: Vec<f64> = [vec![a; 9], vec![3f64.sqrt() * a; 3], vec![2.0 * a; 3]].concat();
        for (g, w) in d.iter().zip(&want) {
            assert!((g - w).abs() < 1e-3, "{d:?}");
        }
        assert_eq!(sum.final_laplacian_rank, 5);
        assert!(
            sum.final_velocity_error < 1e-3,
            "{}",
            sum.final_velocity_error
        );
        assert!(sum.min_distance > 6.0, "{}", sum.min_distance);
        assert_eq!(sum.collisions, 0);
        assert!(sum.energy_final < sum.energy_initial);
    }

    #[test]
    fn hexagon_without_potential_collides() {
        let sum = run("paper-hexagon-no-potential", &[]);
        assert!(sum.min_distance < 6.0, "{}", sum.min_distance);
        assert!(sum.collisions > 0);
    }

    #[test]
    fn the_safety_filter_keeps_the_paper_scenarios_contact_free_and_converging() {
        for name in ["paper-triangle", "paper-hexagon"] {
            let sum = run(name, &["control.safety=cbf"]);
            assert_eq!(sum.collisions, 0, "{name}");
            assert!(sum.min_distance > 6.25, "{name}: {}", sum.min_distance);
            assert!(
                sum.final_formation_error < 1e-2,
                "{name}: {}",
                sum.final_formation_error
            );
        }
        // Without the filter the hexagon's start order forces contacts.
        assert!(run("paper-hexagon", &[]).collisions > 0);
    }

    #[test]
    fn a_symmetric_swap_does_not_stand_off() {
        // Two agents at rest swap places along one line: every term of the nominal
        // command is on that line, so the filter alone would stop them face to face at
        // D_s; the keep-right tie-break lets them pass.
        let text = r#"
            name = "swap"
            [formation]
            offsets = [[15.0, 0.0], [-15.0, 0.0]]
            [navigator]
            trajectory = "hover"
            [initial]
            positions = [[-15.0, 0.0], [15.0, 0.0]]
            [control]
            safety = "cbf"
        "#;
        let s = Scenario::parse(text, &[]).unwrap();
        let sum = simulate(&s, &mut NullSink).summary(&s, "sim");
        assert_eq!(sum.collisions, 0);
        assert!(sum.min_distance > 6.25, "{}", sum.min_distance);
        assert!(
            sum.final_formation_error < 1e-2,
            "{}",
            sum.final_formation_error
        );
    }

    #[test]
    fn octahedron_converges_in_3d() {
        let sum = run("octahedron-helix", &[]);
        assert!(
            sum.final_formation_error < 1e-2,
            "{}",
            sum.final_formation_error
        );
        assert!(
            sum.final_velocity_error < 1e-2,
            "{}",
            sum.final_velocity_error
        );
        assert_eq!(sum.final_laplacian_rank, 5);
    }
}
