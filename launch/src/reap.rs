//! Reaping ended processes with `wait4`, which also gives the CPU time each used: the
//! CPU accounting per role that `swarm bench` reports.

use crate::role::Role;
use std::os::unix::process::ExitStatusExt;
use std::process::ExitStatus;

/// CPU seconds (user + system) of the reaped processes, per role.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct Cpu {
    pub world: f64,
    pub navigator: f64,
    /// All agents together (restarted ones included).
    pub agents: f64,
    /// The live viewer, if there was one.
    pub viewer: f64,
    /// The hosts' links, if the run spans hosts.
    pub links: f64,
}

impl Cpu {
    pub fn add(&mut self, role: Role, seconds: f64) {
        match role {
            Role::World => self.world += seconds,
            Role::Navigator => self.navigator += seconds,
            Role::Agent(_) => self.agents += seconds,
            Role::Viewer => self.viewer += seconds,
            Role::Link(_) => self.links += seconds,
        }
    }
}

/// If child `pid` has ended: its status and the CPU seconds it used. Never blocks.
pub fn try_reap(pid: u32) -> Option<(ExitStatus, f64)> {
    let mut status: libc::c_int = 0;
    // SAFETY: an all-zero rusage is a valid value for wait4 to overwrite.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: wait4 on our own child's pid with valid out-pointers; WNOHANG never blocks.
    let r = unsafe { libc::wait4(pid as i32, &mut status, libc::WNOHANG, &mut ru) };
    if r == pid as i32 {
        let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        return Some((
            ExitStatus::from_raw(status),
            secs(ru.ru_utime) + secs(ru.ru_stime),
        ));
    }
    if r < 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ECHILD) {
        // Not (or no longer) our child: nothing will ever report its end.
        tracing::warn!(pid, "wait4: no such child; counted as ended");
        return Some((ExitStatus::from_raw(255 << 8), 0.0));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn a_busy_child_is_reaped_once_with_its_cpu_time() {
        let pid = std::process::Command::new("sh")
            .args([
                "-c",
                "i=0; while [ $i -lt 100000 ]; do i=$((i+1)); done; exit 3",
            ])
            .spawn()
            .unwrap()
            .id();
        let t = Instant::now();
        let (status, cpu) = loop {
            if let Some(r) = try_reap(pid) {
                break r;
            }
            assert!(t.elapsed() < Duration::from_secs(60), "child never ended");
            std::thread::sleep(Duration::from_millis(5));
        };
        assert_eq!(status.code(), Some(3));
        assert!(cpu > 0.0, "{cpu}");
        let mut total = Cpu::default();
        total.add(Role::Agent(1), cpu);
        total.add(Role::Agent(2), 1.0);
        assert_eq!(total.agents, cpu + 1.0);
        assert_eq!(total.world, 0.0);
    }
}
