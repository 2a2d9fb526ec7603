//! Keeping the kernel's movable threads off the CPUs a realtime run is pinned to: for
//! the run, the launcher narrows the CPU mask of every kernel thread that lets it (and
//! the unbound workqueues' mask) to the other CPUs, and gives each its mask back at the
//! end. On a 2-vCPU VM a memory-reclaim thread (`kdamond`) runs about 1 ms every half
//! second and 3-4 ms every 5-10 s, unpreemptible (the kernel is built without
//! preemption), and each of its runs on the swarm's CPU costs a 1 kHz tick its deadline.

use anyhow::{Context, Result};
use nix::errno::Errno;
use nix::fcntl::{Flock, FlockArg};
use nix::sched::{sched_getaffinity, sched_setaffinity};
use nix::unistd::Pid;
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};
use transport::time::{cpu_set, cpus_in};

/// `PF_KTHREAD` in the flags field of /proc/PID/stat.
const PF_KTHREAD: u64 = 0x0020_0000;

/// The unbound workqueues' CPU mask (hex).
const WORKQUEUE_MASK: &str = "/sys/devices/virtual/workqueue/cpumask";

/// Where the launcher keeps the masks it changed while a run lasts, so that a launcher
/// killed before it could restore them (SIGKILL) is put right by the next one. Its lock
/// also keeps two runs from steering at once (the second runs beside the first's).
fn state_file() -> PathBuf {
    std::env::temp_dir().join("swarm-kernel-threads")
}

/// The CPUs no role of a run may leave: `None` when a role is not pinned (the kernel may
/// put it anywhere, so no CPU is the swarm's alone) or when the roles' CPUs are all of
/// `online`.
pub fn swarm_cpus(roles: &[Option<&str>], online: &[usize]) -> Option<Vec<usize>> {
    let mut cpus = Vec::new();
    for r in roles {
        cpus.extend(transport::time::parse_cpus((*r)?).ok()?);
    }
    cpus.sort_unstable();
    cpus.dedup();
    online.iter().any(|c| !cpus.contains(c)).then_some(cpus)
}

/// A thread's mask without `swarm`, if it allows one of them and some other CPU too.
pub fn narrowed(mask: &[usize], swarm: &[usize]) -> Option<Vec<usize>> {
    let rest: Vec<usize> = mask
        .iter()
        .copied()
        .filter(|c| !swarm.contains(c))
        .collect();
    (rest.len() < mask.len() && !rest.is_empty()).then_some(rest)
}

/// The command name and flags of a /proc/PID/stat line (the name is in parentheses and
/// may hold spaces and parentheses itself).
pub fn comm_and_flags(stat: &str) -> Option<(String, u64)> {
    let (open, close) = (stat.find('(')?, stat.rfind(')')?);
    let comm = stat.get(open + 1..close)?.to_string();
    // After the name: state, ppid, pgrp, session, tty_nr, tpgid, flags.
    let flags = stat
        .get(close + 1..)?
        .split_whitespace()
        .nth(6)?
        .parse()
        .ok()?;
    Some((comm, flags))
}

/// A CPU list as a hex mask (`/sys/.../cpumask`'s format); `None` past 64 CPUs.
pub fn hex_mask(cpus: &[usize]) -> Option<String> {
    let mut bits = 0u64;
    for &c in cpus {
        bits |= 1u64.checked_shl(u32::try_from(c).ok()?)?;
    }
    Some(format!("{bits:x}"))
}

/// One kernel thread whose mask was narrowed.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Moved {
    pid: u32,
    comm: String,
    mask: Vec<usize>,
}

impl Moved {
    fn line(&self) -> String {
        let cpus: Vec<String> = self.mask.iter().map(usize::to_string).collect();
        format!("{} {} {}", self.pid, cpus.join(","), self.comm)
    }

    fn parse(line: &str) -> Option<Self> {
        let mut f = line.splitn(3, ' ');
        let pid = f.next()?.parse().ok()?;
        let mask = transport::time::parse_cpus(f.next()?).ok()?;
        let comm = f.next()?.to_string();
        Some(Moved { pid, comm, mask })
    }

    /// Give the thread its mask back, if it is still the same kernel thread.
    fn restore(&self) {
        let still = std::fs::read_to_string(format!("/proc/{}/stat", self.pid))
            .ok()
            .and_then(|s| comm_and_flags(&s))
            .is_some_and(|(comm, flags)| comm == self.comm && flags & PF_KTHREAD != 0);
        if still {
            if let Ok(set) = cpu_set(&self.mask) {
                let _ = sched_setaffinity(Pid::from_raw(self.pid as i32), &set);
            }
        }
    }
}

/// The kernel's threads kept off the swarm's CPUs while this lasts; dropping it gives
/// them their masks back.
pub struct Steered {
    moved: Vec<Moved>,
    /// The unbound workqueues' mask before, when it was narrowed.
    workqueue: Option<String>,
    lock: Flock<File>,
}

/// What steering came to.
pub enum Steering {
    /// Threads moved (possibly none that could be).
    Steered(Steered),
    /// Not done, and why (no permission, another run holds them, ...).
    Left(String),
}

impl Steering {
    /// The one line the launcher prints.
    pub fn line(&self, cpus: &[usize]) -> String {
        let list: Vec<String> = cpus.iter().map(usize::to_string).collect();
        let list = list.join(",");
        match self {
            Steering::Steered(s) => {
                let mut names: Vec<&str> = s.moved.iter().map(|m| m.comm.as_str()).collect();
                names.sort_unstable();
                names.dedup();
                let shown = names.iter().take(6).copied().collect::<Vec<_>>().join(", ");
                let more = names.len().saturating_sub(6);
                format!(
                    "swarm: kept {} kernel thread(s) ({shown}{}){} off CPU {list} for the run (--leave-kernel-threads: don't)",
                    s.moved.len(),
                    if more > 0 { format!(", {more} more") } else { String::new() },
                    if s.workqueue.is_some() { " and the unbound workqueues" } else { "" },
                )
            }
            Steering::Left(why) => {
                format!("swarm: the kernel's threads may run on CPU {list} beside the swarm: {why}")
            }
        }
    }

    /// The names of the threads moved, for `summary.json` (`None`: not steered).
    pub fn names(&self) -> Option<Vec<String>> {
        match self {
            Steering::Steered(s) => Some(s.moved.iter().map(|m| m.comm.clone()).collect()),
            Steering::Left(_) => None,
        }
    }
}

/// Keep every movable kernel thread off `cpus` (a run's own), where this process may.
pub fn steer(cpus: &[usize]) -> Steering {
    match try_steer(cpus, &state_file()) {
        Ok(s) => s,
        Err(e) => Steering::Left(format!("{e:#}")),
    }
}

fn try_steer(cpus: &[usize], state: &Path) -> Result<Steering> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(state)
        .with_context(|| format!("opening {}", state.display()))?;
    let mut lock = match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
        Ok(l) => l,
        Err((_, Errno::EWOULDBLOCK)) => {
            return Ok(Steering::Left(
                "another swarm run is keeping them off its CPUs".into(),
            ))
        }
        Err((_, e)) => return Err(e).context("locking the kernel threads' state"),
    };
    // A launcher that died steering left its masks here: put them back first.
    let mut old = String::new();
    lock.read_to_string(&mut old)?;
    restore_lines(&old);

    let mut moved = Vec::new();
    let mut denied = None;
    for entry in std::fs::read_dir("/proc")?.flatten() {
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u32>().ok())
        else {
            continue;
        };
        let Some((comm, flags)) = std::fs::read_to_string(entry.path().join("stat"))
            .ok()
            .and_then(|s| comm_and_flags(&s))
        else {
            continue;
        };
        if flags & PF_KTHREAD == 0 {
            continue;
        }
        let p = Pid::from_raw(pid as i32);
        let Ok(mask) = sched_getaffinity(p).map(|s| cpus_in(&s)) else {
            continue;
        };
        let Some(rest) = narrowed(&mask, cpus) else {
            continue;
        };
        let Ok(set) = cpu_set(&rest) else {
            continue;
        };
        match sched_setaffinity(p, &set) {
            Ok(()) => moved.push(Moved { pid, comm, mask }),
            // Per-CPU threads and the workqueues' own workers refuse (EINVAL).
            Err(Errno::EINVAL) | Err(Errno::ESRCH) => {}
            Err(e) => {
                denied = Some(e);
                break;
            }
        }
    }
    if let Some(e) = denied {
        for m in &moved {
            m.restore();
        }
        return Ok(Steering::Left(format!("moving a kernel thread: {e}")));
    }
    let workqueue = narrow_workqueues(cpus);
    let mut text: String = moved.iter().map(|m| m.line() + "\n").collect();
    if let Some(w) = &workqueue {
        text.push_str(&format!("workqueue {w}\n"));
    }
    // Dropped on an error below, it puts every mask back at once.
    let mut steered = Steered {
        moved,
        workqueue,
        lock,
    };
    steered.lock.set_len(0)?;
    steered.lock.rewind()?;
    steered.lock.write_all(text.as_bytes())?;
    Ok(Steering::Steered(steered))
}

/// The unbound workqueues' mask narrowed to the CPUs besides `cpus`; the mask before.
fn narrow_workqueues(cpus: &[usize]) -> Option<String> {
    let before = std::fs::read_to_string(WORKQUEUE_MASK).ok()?;
    let before = before.trim().to_string();
    let bits = u64::from_str_radix(&before.replace(',', ""), 16).ok()?;
    let mask: Vec<usize> = (0..64).filter(|c| bits >> c & 1 == 1).collect();
    let rest = narrowed(&mask, cpus)?;
    std::fs::write(WORKQUEUE_MASK, hex_mask(&rest)?).ok()?;
    Some(before)
}

/// Put back every mask listed in a state file's text.
fn restore_lines(text: &str) {
    for l in text.lines() {
        if let Some(w) = l.strip_prefix("workqueue ") {
            let _ = std::fs::write(WORKQUEUE_MASK, w);
        } else if let Some(m) = Moved::parse(l) {
            m.restore();
        }
    }
}

impl Drop for Steered {
    fn drop(&mut self) {
        for m in &self.moved {
            m.restore();
        }
        if let Some(w) = &self.workqueue {
            let _ = std::fs::write(WORKQUEUE_MASK, w);
        }
        let _ = self.lock.set_len(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_threads_allowed_on_the_swarms_cpu_and_another_are_narrowed() {
        assert_eq!(narrowed(&[0, 1], &[0]), Some(vec![1]));
        assert_eq!(narrowed(&[0, 1, 2, 3], &[1, 2]), Some(vec![0, 3]));
        // Already off it, or bound to it alone (a per-CPU thread): left as it is.
        assert_eq!(narrowed(&[1], &[0]), None);
        assert_eq!(narrowed(&[0], &[0]), None);
    }

    #[test]
    fn the_swarms_cpus_are_those_of_pinned_roles_that_leave_one_free() {
        let online = [0, 1];
        assert_eq!(
            swarm_cpus(&[Some("0"), Some("0"), Some("0")], &online),
            Some(vec![0])
        );
        // `split` takes both; `default` pins nobody.
        assert_eq!(
            swarm_cpus(&[Some("0"), Some("0"), Some("1")], &online),
            None
        );
        assert_eq!(swarm_cpus(&[None, None, None], &online), None);
        assert_eq!(swarm_cpus(&[Some("0"), None], &online), None);
        assert_eq!(
            swarm_cpus(&[Some("1-2"), Some("2")], &[0, 1, 2, 3]),
            Some(vec![1, 2])
        );
    }

    #[test]
    fn a_stat_line_gives_its_name_and_flags_whatever_the_name_holds() {
        let line = "343 (kdamond.0) S 2 0 0 0 -1 2129984 0 0 0 0 0 12 0 0 20 0";
        assert_eq!(
            comm_and_flags(line),
            Some(("kdamond.0".to_string(), 2_129_984))
        );
        assert_ne!(2_129_984 & PF_KTHREAD, 0);
        let odd = "77 (a (b) c) R 1 77 77 0 -1 4194560 0";
        assert_eq!(
            comm_and_flags(odd),
            Some(("a (b) c".to_string(), 4_194_560))
        );
        assert_eq!(4_194_560 & PF_KTHREAD, 0);
        assert_eq!(comm_and_flags("garbage"), None);
    }

    #[test]
    fn masks_are_hex_and_state_lines_read_back() {
        assert_eq!(hex_mask(&[0]).as_deref(), Some("1"));
        assert_eq!(hex_mask(&[0, 1, 5]).as_deref(), Some("23"));
        assert_eq!(hex_mask(&[64]), None);
        let m = Moved {
            pid: 343,
            comm: "kdamond 0".into(),
            mask: vec![0, 1],
        };
        assert_eq!(m.line(), "343 0,1 kdamond 0");
        assert_eq!(Moved::parse(&m.line()), Some(m));
        assert_eq!(Moved::parse("workqueue 3"), None);
    }

    /// Every kernel thread's mask, by pid.
    fn kernel_masks() -> std::collections::BTreeMap<u32, (String, Vec<usize>)> {
        let mut m = std::collections::BTreeMap::new();
        for e in std::fs::read_dir("/proc").unwrap().flatten() {
            let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
                continue;
            };
            let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
            if let Some((comm, flags)) = comm_and_flags(&stat) {
                if flags & PF_KTHREAD != 0 {
                    if let Ok(s) = sched_getaffinity(Pid::from_raw(pid as i32)) {
                        m.insert(pid, (comm, cpus_in(&s)));
                    }
                }
            }
        }
        m
    }

    #[test]
    fn steered_threads_leave_the_cpu_and_get_their_masks_back() {
        let online = transport::time::allowed_cpus().unwrap();
        if online.len() < 2 || !nix::unistd::geteuid().is_root() {
            eprintln!("skipped: needs root and 2 CPUs");
            return;
        }
        let cpu = [online[0]];
        // A run of the swarm may hold the lock meanwhile: wait for it.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
        let (before, s) = loop {
            let before = kernel_masks();
            match steer(&cpu) {
                Steering::Steered(s) => break (before, s),
                Steering::Left(why) if why.starts_with("another swarm run") => {
                    assert!(std::time::Instant::now() < deadline, "the lock stayed held");
                    std::thread::sleep(std::time::Duration::from_millis(200));
                }
                Steering::Left(why) => panic!("not steered: {why}"),
            }
        };
        assert!(!s.moved.is_empty(), "no kernel thread could be moved");
        let during = kernel_masks();
        for m in &s.moved {
            let (_, mask) = &during[&m.pid];
            assert!(
                !mask.contains(&cpu[0]),
                "{} still on CPU {}",
                m.comm,
                cpu[0]
            );
            assert_eq!(&before[&m.pid].1, &m.mask, "{}'s saved mask", m.comm);
        }
        let moved = s.moved.clone();
        drop(s);
        let after = kernel_masks();
        for m in &moved {
            if let Some((comm, mask)) = after.get(&m.pid) {
                assert_eq!((comm, mask), (&m.comm, &m.mask), "restored");
            }
        }
        assert_eq!(std::fs::read_to_string(state_file()).unwrap(), "");
    }

    #[test]
    fn a_second_steering_while_one_holds_the_lock_is_left_with_its_reason() {
        let dir = tempfile::tempdir().unwrap();
        let state = dir.path().join("state");
        let held = Flock::lock(
            std::fs::File::create(&state).unwrap(),
            FlockArg::LockExclusiveNonblock,
        )
        .map_err(|(_, e)| e)
        .unwrap();
        match try_steer(&[0], &state).unwrap() {
            Steering::Left(why) => {
                assert_eq!(why, "another swarm run is keeping them off its CPUs")
            }
            Steering::Steered(_) => panic!("steered while another run held the lock"),
        }
        drop(held);
    }
}
