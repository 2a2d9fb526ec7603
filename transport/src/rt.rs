//! Real-time scheduling (`--rt`): the SCHED_FIFO priority of each role, what this
//! process may do (a SCHED_FIFO trial, its capabilities and limits), the decision from
//! that (SCHED_FIFO with or without locked memory, or a fallback with its reason), and
//! applying it to the calling thread and process.

use anyhow::{anyhow, Result};
pub use contract::summary::RtPriorities;

/// World > agents > navigator: the world's tick start and deadline come first, then the
/// agents' commands; the navigator runs ticks ahead and can wait.
pub const PRIORITIES: RtPriorities = RtPriorities {
    world: 80,
    agents: 70,
    navigator: 60,
};

/// The machine probe of `swarm bench`: above every role, as `cyclictest` runs, so that it
/// measures the machine's timer wake-ups and not the swarm's load.
pub const PROBE_PRIORITY: u8 = 90;

/// The highest of the three.
pub fn highest(p: &RtPriorities) -> u8 {
    p.world.max(p.agents).max(p.navigator)
}

/// What the scheduling of a process is, as it runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InForce {
    /// SCHED_FIFO at this priority; `None`: the normal scheduler.
    pub fifo_priority: Option<u8>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub memory_locked: bool,
}

/// What this process may do about real-time scheduling.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Capability {
    /// CAP_SYS_NICE in the effective set: any SCHED_FIFO priority.
    pub cap_sys_nice: bool,
    /// CAP_IPC_LOCK in the effective set: lock any amount of memory.
    pub cap_ipc_lock: bool,
    /// RLIMIT_RTPRIO (soft): the highest SCHED_FIFO priority allowed without
    /// CAP_SYS_NICE; `None`: unlimited.
    pub rtprio_limit: Option<u64>,
    /// RLIMIT_MEMLOCK (soft, bytes); `None`: unlimited.
    pub memlock_limit: Option<u64>,
    /// Setting SCHED_FIFO at the highest priority wanted on a short-lived thread: the
    /// kernel's own answer (a cgroup without real-time CPU time refuses even root).
    pub fifo_trial: Result<(), String>,
}

/// The decision for a run's processes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    /// SCHED_FIFO at `priorities`; `mlock`: lock memory too. `note`: why memory is not
    /// locked.
    Fifo {
        priorities: RtPriorities,
        mlock: bool,
        note: Option<String>,
    },
    /// The normal scheduler, and why.
    Fallback { reason: String },
}

fn limit_text(l: Option<u64>) -> String {
    l.map_or("unlimited".into(), |v| v.to_string())
}

/// Decide from `c` (made up in the tests, [`Capability::of_this_process`] otherwise).
pub fn decide(c: &Capability, priorities: RtPriorities) -> Decision {
    let highest = highest(&priorities);
    if let Err(e) = &c.fifo_trial {
        let allowed = c.cap_sys_nice || c.rtprio_limit.is_none_or(|l| l >= u64::from(highest));
        let reason = if allowed {
            format!(
                "setting SCHED_FIFO failed ({e}) although the limits allow it: the cgroup may \
                 give real-time tasks no CPU time (cpu.rt_runtime_us)"
            )
        } else {
            format!(
                "SCHED_FIFO priority {highest} needs CAP_SYS_NICE or RLIMIT_RTPRIO >= {highest} \
                 (ulimit -r is {})",
                limit_text(c.rtprio_limit)
            )
        };
        return Decision::Fallback { reason };
    }
    let mlock = c.cap_ipc_lock || c.memlock_limit.is_none();
    let note = (!mlock).then(|| {
        format!(
            "memory not locked: mlockall needs CAP_IPC_LOCK or an unlimited RLIMIT_MEMLOCK \
             (ulimit -l is {} kB)",
            c.memlock_limit.map_or(0, |b| b / 1024)
        )
    });
    Decision::Fifo {
        priorities,
        mlock,
        note,
    }
}

/// Bit `cap` of the effective capability set (`CapEff:` of /proc/self/status).
fn has_capability(status: &str, cap: u32) -> bool {
    status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())
        .is_some_and(|mask| mask & (1u64 << cap) != 0)
}

fn soft_limit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes the limit into the valid struct it is given.
    if unsafe { libc::getrlimit(resource, &mut r) } != 0 || r.rlim_cur == libc::RLIM_INFINITY {
        return None;
    }
    Some(r.rlim_cur)
}

impl Capability {
    /// This process's, with a SCHED_FIFO trial at `highest` on a thread that ends at once
    /// (the process itself is not changed).
    pub fn of_this_process(highest: u8) -> Capability {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let fifo_trial = std::thread::spawn(move || set_fifo(highest).map_err(|e| e.to_string()))
            .join()
            .unwrap_or_else(|_| Err("the trial thread panicked".into()));
        Capability {
            cap_sys_nice: has_capability(&status, 23),
            cap_ipc_lock: has_capability(&status, 14),
            rtprio_limit: soft_limit(libc::RLIMIT_RTPRIO),
            memlock_limit: soft_limit(libc::RLIMIT_MEMLOCK),
            fifo_trial,
        }
    }
}

/// Put the calling thread under SCHED_FIFO at `priority` (1..=99). Threads it starts
/// afterwards inherit the policy, so called at start-up it places the whole process.
pub fn set_fifo(priority: u8) -> Result<()> {
    anyhow::ensure!(
        (1..=99).contains(&priority),
        "SCHED_FIFO priority {priority}: must be 1..=99"
    );
    let p = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: pid 0 is the calling thread; `p` is a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
        return Err(anyhow!(
            "sched_setscheduler(SCHED_FIFO, {priority}): {}",
            std::io::Error::last_os_error()
        ));
    }
    Ok(())
}

/// Lock every page of the process in memory, those mapped now and later: no page fault
/// on the tick path.
pub fn lock_memory() -> Result<()> {
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
        return Err(anyhow!(
            "mlockall(MCL_CURRENT | MCL_FUTURE): {}",
            std::io::Error::last_os_error()
        ));
    }
    Ok(())
}

/// The calling thread's SCHED_FIFO priority, if it has that policy.
pub fn fifo_priority_of_this_thread() -> Option<u8> {
    // SAFETY: pid 0 is the calling thread.
    let policy = unsafe { libc::sched_getscheduler(0) };
    if policy != libc::SCHED_FIFO {
        return None;
    }
    let mut p = libc::sched_param { sched_priority: 0 };
    // SAFETY: `p` is a valid out-pointer.
    if unsafe { libc::sched_getparam(0, &mut p) } != 0 {
        return None;
    }
    u8::try_from(p.sched_priority).ok()
}

/// Apply `fifo_priority` and `mlock` to this process at start-up (a child of a run told
/// so by its launcher, which checked the capability first): an error if either fails.
pub fn apply(fifo_priority: Option<u8>, mlock: bool) -> Result<InForce> {
    let mut f = InForce::default();
    if let Some(p) = fifo_priority {
        set_fifo(p)?;
        f.fifo_priority = Some(p);
    }
    if mlock {
        lock_memory()?;
        f.memory_locked = true;
    }
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unprivileged() -> Capability {
        Capability {
            cap_sys_nice: false,
            cap_ipc_lock: false,
            rtprio_limit: Some(0),
            memlock_limit: Some(8 << 20),
            fifo_trial: Err("Operation not permitted (os error 1)".into()),
        }
    }

    #[test]
    fn without_the_capability_the_run_falls_back_and_says_why() {
        let d = decide(&unprivileged(), PRIORITIES);
        assert_eq!(
            d,
            Decision::Fallback {
                reason: "SCHED_FIFO priority 80 needs CAP_SYS_NICE or RLIMIT_RTPRIO >= 80 \
                         (ulimit -r is 0)"
                    .into()
            }
        );
        // Limits that allow it and a kernel that still refuses: the cgroup is named.
        let c = Capability {
            rtprio_limit: Some(99),
            ..unprivileged()
        };
        let Decision::Fallback { reason } = decide(&c, PRIORITIES) else {
            panic!("a refused trial never gives FIFO");
        };
        assert!(reason.contains("cpu.rt_runtime_us"), "{reason}");
    }

    #[test]
    fn a_granted_trial_gives_fifo_and_memory_is_locked_only_where_allowed() {
        let rtprio_user = Capability {
            rtprio_limit: Some(95),
            fifo_trial: Ok(()),
            ..unprivileged()
        };
        assert_eq!(
            decide(&rtprio_user, PRIORITIES),
            Decision::Fifo {
                priorities: PRIORITIES,
                mlock: false,
                note: Some(
                    "memory not locked: mlockall needs CAP_IPC_LOCK or an unlimited \
                     RLIMIT_MEMLOCK (ulimit -l is 8192 kB)"
                        .into()
                ),
            }
        );
        let root = Capability {
            cap_sys_nice: true,
            cap_ipc_lock: true,
            ..rtprio_user.clone()
        };
        assert_eq!(
            decide(&root, PRIORITIES),
            Decision::Fifo {
                priorities: PRIORITIES,
                mlock: true,
                note: None
            }
        );
        let unlimited = Capability {
            memlock_limit: None,
            ..rtprio_user
        };
        assert!(matches!(
            decide(&unlimited, PRIORITIES),
            Decision::Fifo { mlock: true, .. }
        ));
    }

    #[test]
    fn capabilities_are_read_from_the_effective_set() {
        let s = "Name:\tx\nCapEff:\t0000000000804000\n";
        assert!(has_capability(s, 23) && has_capability(s, 14));
        assert!(!has_capability(s, 21));
        assert!(!has_capability("CapEff:\tzz\n", 23));
        assert_eq!(highest(&PRIORITIES), 80);
        assert!(PROBE_PRIORITY > highest(&PRIORITIES));
    }

    #[test]
    fn a_thread_given_fifo_reports_it_where_the_machine_allows() {
        let c = Capability::of_this_process(highest(&PRIORITIES));
        let got = std::thread::spawn(|| set_fifo(10).map(|()| fifo_priority_of_this_thread()))
            .join()
            .unwrap();
        match (&c.fifo_trial, got) {
            (Ok(()), Ok(p)) => assert_eq!(p, Some(10)),
            (Err(_), Err(e)) => assert!(e.to_string().contains("sched_setscheduler"), "{e}"),
            (t, g) => panic!("trial {t:?} but setting gave {g:?}"),
        }
        // The trial left this thread as it was.
        assert_eq!(fifo_priority_of_this_thread(), None);
        assert!(set_fifo(0).is_err() && set_fifo(100).is_err());
    }
}
