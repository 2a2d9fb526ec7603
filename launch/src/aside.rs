//! The launcher's own thread kept aside, on the CPUs a pinned run leaves free, while it
//! supervises: its rounds (every 10 ms: reaping, progress, faults) then never take the
//! swarm's CPU from a tick.

use crate::kthreads::narrowed;
use transport::time::{allowed_cpus, pin};

/// The calling thread moved off the swarm's CPUs; dropping it gives the thread its mask
/// back (the bench's floors run after on the CPUs they had).
#[derive(Debug)]
pub struct Aside {
    before: Vec<usize>,
}

/// Move the calling thread off `swarm` (the CPUs every role of the run is pinned to), if
/// its mask allows one of them and another CPU; `None` (the thread left as it was)
/// otherwise.
pub fn step_aside(swarm: &[usize]) -> Option<Aside> {
    let before = allowed_cpus().ok()?;
    let on = narrowed(&before, swarm)?;
    pin(&on).ok()?;
    Some(Aside { before })
}

impl Drop for Aside {
    fn drop(&mut self) {
        let _ = pin(&self.before);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stepping_aside_moves_the_thread_and_dropping_it_moves_it_back() {
        let allowed = transport::time::allowed_cpus().unwrap();
        if allowed.len() < 2 {
            eprintln!("one CPU allowed: nothing to step aside to");
            return;
        }
        // On a thread of its own: the test harness's threads keep their masks.
        std::thread::spawn(move || {
            let swarm = [allowed[0]];
            let a = step_aside(&swarm).expect("a second CPU to step aside to");
            assert_eq!(transport::time::allowed_cpus().unwrap(), allowed[1..]);
            drop(a);
            assert_eq!(transport::time::allowed_cpus().unwrap(), allowed);
            // Pinned to the swarm's CPU alone, there is nowhere to go.
            transport::time::pin(&swarm).unwrap();
            assert!(step_aside(&swarm).is_none());
            assert_eq!(transport::time::allowed_cpus().unwrap(), swarm);
        })
        .join()
        .unwrap();
    }
}
