//! Service names: the one place where every iceoryx2 service name of a run is built.
//!
//! All services of a run live under `swarm/<run_id>/`, so two swarms on one machine
//! never meet.

/// The names of one run's services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    prefix: String,
}

impl ServiceNames {
    /// Names under `swarm/<run_id>/`. `run_id` must be non-empty and free of `/`.
    pub fn new(run_id: &str) -> Self {
        Self {
            prefix: format!("swarm/{run_id}"),
        }
    }

    /// Pub-sub, world → agent `id`: the agent's perception.
    pub fn perception(&self, id: u32) -> String {
        format!("{}/agent/{id}/perception", self.prefix)
    }

    /// Pub-sub, world → the agent process hosting agents `first..`: their perceptions in
    /// one sample a tick (the swarm's own processes only; see `wire::GroupPerceptionHeader`).
    pub fn group_perception(&self, first: u32) -> String {
        format!("{}/group/{first}/perception", self.prefix)
    }

    /// Event, world and navigator → agent `id`: "something for you arrived".
    pub fn agent_wake(&self, id: u32) -> String {
        format!("{}/agent/{id}/wake", self.prefix)
    }

    /// Pub-sub, every agent → world: commands.
    pub fn commands(&self) -> String {
        format!("{}/commands", self.prefix)
    }

    /// Pub-sub, the swarm's own agent processes → world: each process's commands of a
    /// tick in one sample (a slice of `wire::Command`).
    pub fn group_commands(&self) -> String {
        format!("{}/group/commands", self.prefix)
    }

    /// Event, the swarm's own agent processes and navigator → world: "a command (or a
    /// reference) arrived". Its listener sleeps on a futex (the runtime's service type).
    pub fn world_wake(&self) -> String {
        format!("{}/world/wake", self.prefix)
    }

    /// Event, external agents → world: "a command arrived", as iceoryx2's standard `ipc`
    /// event (what iceoryx2's language bindings speak); the world relays it to its own.
    pub fn world_wake_external(&self) -> String {
        format!("{}/world/wake-external", self.prefix)
    }

    /// Pub-sub, navigator → agents and world: the reference.
    pub fn reference(&self) -> String {
        format!("{}/reference", self.prefix)
    }

    /// Pub-sub, world → navigator (and anyone): the clock.
    pub fn clock(&self) -> String {
        format!("{}/clock", self.prefix)
    }

    /// Event, world → navigator: "the clock advanced".
    pub fn navigator_wake(&self) -> String {
        format!("{}/navigator/wake", self.prefix)
    }

    /// Pub-sub, world → viewers: the swarm's state, for watching (samples may be lost).
    pub fn state(&self) -> String {
        format!("{}/state", self.prefix)
    }

    /// Pub-sub and event of the IPC floor benchmark (`swarm bench`): `ping` or `pong`.
    pub fn floor(&self, leg: &str) -> String {
        format!("{}/floor/{leg}", self.prefix)
    }

    /// Event of the IPC floor benchmark: "a `leg` sample arrived".
    pub fn floor_wake(&self, leg: &str) -> String {
        format!("{}/floor/{leg}/wake", self.prefix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_under_the_run_prefix_and_distinct() {
        let n = ServiceNames::new("r1");
        let all = [
            n.perception(0),
            n.perception(1),
            n.group_perception(0),
            n.group_perception(1),
            n.agent_wake(0),
            n.commands(),
            n.group_commands(),
            n.world_wake(),
            n.world_wake_external(),
            n.reference(),
            n.clock(),
            n.navigator_wake(),
            n.state(),
            n.floor("ping"),
            n.floor("pong"),
            n.floor_wake("ping"),
            n.floor_wake("pong"),
        ];
        for s in &all {
            assert!(s.starts_with("swarm/r1/"), "{s}");
        }
        let set: std::collections::BTreeSet<_> = all.iter().collect();
        assert_eq!(set.len(), all.len());
        assert_ne!(ServiceNames::new("r2").commands(), n.commands());
    }
}
