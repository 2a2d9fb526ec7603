//! The Zenoh key expressions of a run's links: host `h`'s traffic goes down (host 0 ->
//! host h: clock, perceptions, welcome) and up (host h -> host 0: ready, commands) under
//! `swarm/<run id>/link/<h>/`. One publisher per direction and host keeps every item in
//! the order it was sent.

/// Host 0 -> host `h`.
pub fn down(run_id: &str, host: u32) -> String {
    format!("swarm/{run_id}/link/{host}/down")
}

/// Host `h` -> host 0.
pub fn up(run_id: &str, host: u32) -> String {
    format!("swarm/{run_id}/link/{host}/up")
}

/// Every host's up key (what host 0 subscribes to).
pub fn every_up(run_id: &str) -> String {
    format!("swarm/{run_id}/link/*/up")
}

#[cfg(test)]
mod tests {
    #[test]
    fn keys_are_per_run_and_host() {
        assert_eq!(super::down("r1", 2), "swarm/r1/link/2/down");
        assert_eq!(super::up("r1", 2), "swarm/r1/link/2/up");
        assert_eq!(super::every_up("r1"), "swarm/r1/link/*/up");
    }
}
