//! The stop sequence: the one place the processes of a run are stopped, whether the run
//! completed, failed, was interrupted or never fully started.

use crate::role::Role;
use crate::swarm::Swarm;
use nix::sys::signal::Signal;
use std::time::Duration;

/// How long the world may take to stop on SIGTERM (it writes what it has and tells the
/// others the run is over).
pub const WORLD_GRACE: Duration = Duration::from_millis(1500);
/// How long the others may take to see the world's stop and end by themselves, after a
/// complete run and after a run stopped early.
pub const PEERS_GRACE: Duration = Duration::from_secs(2);
pub const PEERS_GRACE_EARLY: Duration = Duration::from_millis(300);
/// How long a straggler may take on SIGTERM before SIGKILL, and after SIGKILL.
pub const TERM_GRACE: Duration = Duration::from_secs(1);
pub const KILL_GRACE: Duration = Duration::from_secs(5);

impl Swarm {
    /// Stop every process of the run and reap it:
    /// 1. a world still running gets SIGTERM and up to [`WORLD_GRACE`];
    /// 2. the others end by themselves on the world's stop ([`PEERS_GRACE`], or
    ///    [`PEERS_GRACE_EARLY`] when the run is stopped `early`);
    /// 3. stragglers (say an agent waiting for a reference the ended navigator never
    ///    sends) get SIGTERM, then SIGKILL.
    pub fn stop(&mut self, early: bool) {
        if self.pid_of(Role::World).is_some() {
            let _ = self.signal(Role::World, Signal::SIGTERM);
            self.wait_until(WORLD_GRACE, |s| s.pid_of(Role::World).is_none());
        }
        let peers = if early {
            PEERS_GRACE_EARLY
        } else {
            PEERS_GRACE
        };
        if self.wait_until(peers, |s| s.alive() == 0) {
            return;
        }
        self.signal_all(Signal::SIGTERM);
        if self.wait_until(TERM_GRACE, |s| s.alive() == 0) {
            return;
        }
        for (role, pid) in self.running_labels() {
            tracing::warn!(role, pid, "did not stop on SIGTERM; killing");
        }
        self.signal_all(Signal::SIGKILL);
        self.wait_until(KILL_GRACE, |s| s.alive() == 0);
    }
}
