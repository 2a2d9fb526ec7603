//! One state sample of the world as the live server's [`Frame`]: positions,
//! velocities and commands per agent, the navigator from the tick's reference, the
//! last recorded metrics and the run's figures so far. Pure data, no I/O.

use contract::wire::{AgentState, WorldState};
use shared::scenario::Scenario;
use viz::live::{Frame, Status};
use viz::run_log::MetricsMessage;

/// The frame of the sample with header `h` and agents `agents` of scenario `sc`.
pub fn frame(sc: &Scenario, h: &WorldState, agents: &[AgentState]) -> Frame {
    let metrics = (h.has_metrics != 0).then(|| MetricsMessage {
        tick: h.metrics_tick,
        // The same time the run folder gives that tick.
        t: sc.time(h.metrics_tick),
        min_distance: h.metrics_min_distance,
        laplacian_rank: u32::try_from(h.metrics_laplacian_rank).unwrap_or(u32::MAX),
        lambda2: h.metrics_lambda2,
        max_velocity_error: h.metrics_max_velocity_error,
        max_formation_error: h.metrics_max_formation_error,
        energy: h.metrics_energy,
    });
    Frame {
        tick: h.tick,
        t: h.t,
        positions: agents.iter().map(|a| a.x).collect(),
        velocities: agents.iter().map(|a| a.v).collect(),
        commands: agents.iter().map(|a| a.u).collect(),
        navigator: Some((h.reference.x, h.reference.v)),
        metrics,
        status: Some(Status {
            tick: h.tick,
            last_tick: h.last_tick,
            t: h.t,
            min_distance_so_far: h.min_distance_so_far,
            min_distance_tick: h.min_distance_tick,
            contacts: h.contacts,
            deadline_misses: h.deadline_misses,
            rejected_commands: h.rejected_commands,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::wire::Reference;

    fn scenario() -> Scenario {
        let text = shared::scenario::builtin("paper-triangle").unwrap();
        Scenario::parse(text, &[]).unwrap()
    }

    #[test]
    fn a_sample_becomes_the_frame_of_its_tick() {
        let sc = scenario();
        let h = WorldState {
            tick: 42,
            last_tick: 1000,
            t: sc.time(42),
            agents: 2,
            has_metrics: 1,
            reference: Reference {
                tick: 42,
                x: [1.0, 2.0, 0.0],
                v: [0.5, 0.0, 0.0],
                f: [0.0; 3],
            },
            min_distance_so_far: 3.5,
            min_distance_tick: 7,
            contacts: 2,
            deadline_misses: 5,
            rejected_commands: 1,
            metrics_tick: 40,
            metrics_min_distance: 4.0,
            metrics_laplacian_rank: 1,
            metrics_lambda2: 0.25,
            metrics_max_velocity_error: 0.1,
            metrics_max_formation_error: 0.2,
            metrics_energy: 9.0,
            published_ns: 0,
        };
        let agents = [
            AgentState {
                x: [0.0, 1.0, 0.0],
                v: [1.0, 0.0, 0.0],
                u: [0.1, 0.2, 0.0],
            },
            AgentState {
                x: [3.0, 4.0, 0.0],
                v: [0.0, 1.0, 0.0],
                u: [-0.1, 0.0, 0.0],
            },
        ];
        let f = frame(&sc, &h, &agents);
        assert_eq!((f.tick, f.t), (42, sc.time(42)));
        assert_eq!(f.positions, [[0.0, 1.0, 0.0], [3.0, 4.0, 0.0]]);
        assert_eq!(f.velocities, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        assert_eq!(f.commands, [[0.1, 0.2, 0.0], [-0.1, 0.0, 0.0]]);
        assert_eq!(f.navigator, Some(([1.0, 2.0, 0.0], [0.5, 0.0, 0.0])));
        let m = f.metrics.unwrap();
        assert_eq!((m.tick, m.t), (40, sc.time(40)));
        assert_eq!(m.laplacian_rank, 1);
        assert_eq!(
            [
                m.min_distance,
                m.lambda2,
                m.max_velocity_error,
                m.max_formation_error,
                m.energy
            ],
            [4.0, 0.25, 0.1, 0.2, 9.0]
        );
        let st = f.status.unwrap();
        assert_eq!((st.tick, st.last_tick, st.contacts), (42, 1000, 2));
        assert_eq!((st.min_distance_so_far, st.min_distance_tick), (3.5, 7));
        assert_eq!((st.deadline_misses, st.rejected_commands), (5, 1));

        // Before the first recorded tick there are no metrics to plot.
        let early = WorldState {
            has_metrics: 0,
            ..h
        };
        assert_eq!(frame(&sc, &early, &agents).metrics, None);
    }
}
