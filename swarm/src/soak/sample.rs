//! The soak's resource samples: resident memory per role and the number of the run's
//! /dev/shm files, first after the warm-up, then every few seconds while the swarm is
//! whole; and how much memory growth is allowed.

use contract::soak::Rss;
use launch::procfs::rss_kb;
use launch::{Role, RunId, Swarm};
use std::time::{Duration, Instant};

/// How often memory and /dev/shm are sampled.
pub const SAMPLE_EVERY: Duration = Duration::from_secs(5);

/// The first and the latest sample.
#[derive(Debug, Default)]
pub struct Samples {
    pub rss_start: Option<Rss>,
    pub rss_end: Option<Rss>,
    pub shm_start: Option<usize>,
    pub shm_running_end: Option<usize>,
    last: Option<Instant>,
}

impl Samples {
    /// Whether a sample is due at run second `now`; the first one from `first_at` on.
    pub fn due(&self, now: f64, first_at: f64) -> bool {
        match self.last {
            None => now >= first_at,
            Some(t) => t.elapsed() >= SAMPLE_EVERY,
        }
    }

    /// Sample the swarm's memory and the run's /dev/shm files now.
    pub fn take(&mut self, swarm: &Swarm, run_id: &RunId) {
        let of = |r: Role| swarm.pid_of(r).and_then(rss_kb).unwrap_or(0);
        let rss = Rss {
            world: of(Role::World),
            navigator: of(Role::Navigator),
            agent: (0..swarm.cfg.n as u32)
                .map(|i| of(Role::Agent(i)))
                .max()
                .unwrap_or(0),
            launcher: rss_kb(std::process::id()).unwrap_or(0),
        };
        let shm = transport::clean::shm_files_of_run(run_id.as_str()).len();
        if self.last.is_none() {
            self.rss_start = Some(rss.clone());
            self.shm_start = Some(shm);
        }
        self.rss_end = Some(rss);
        self.shm_running_end = Some(shm);
        self.last = Some(Instant::now());
    }
}

/// Memory may settle in (page cache of the iceoryx2 segments, buffers) but not keep
/// growing: the end may exceed the start by a quarter or 8 MB, whichever is more.
pub fn rss_grew(start: u64, end: u64) -> bool {
    end > start + (start / 4).max(8 * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_may_settle_but_not_grow() {
        assert!(!rss_grew(100_000, 125_000));
        assert!(rss_grew(100_000, 125_001));
        // Small processes get 8 MB of room.
        assert!(!rss_grew(4_000, 12_192));
        assert!(rss_grew(4_000, 12_193));
    }

    #[test]
    fn the_first_sample_waits_for_the_warm_up() {
        let s = Samples::default();
        assert!(!s.due(2.9, 3.0));
        assert!(s.due(3.0, 3.0));
    }
}
