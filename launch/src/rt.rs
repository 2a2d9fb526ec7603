//! `--rt`: whether a run's processes get SCHED_FIFO (world > agents > navigator) and
//! locked memory, decided once by the launcher from what it may do itself (its children
//! inherit its capabilities and limits), with a one-line message either way.

use transport::rt::{decide, Capability, Decision, RtPriorities, PRIORITIES};
use transport::wait::Wait;

/// What every child of a run is told to apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtPlan {
    pub priorities: RtPriorities,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` in each child.
    pub mlock: bool,
}

/// `--rt` with these waits: never with `spin`, whose polling never lets a lower priority
/// (the navigator, the launcher) run on its CPU.
pub fn check_waits(waits: &[Wait]) -> Result<(), String> {
    if waits.contains(&Wait::Spin) {
        return Err(
            "--rt with --wait spin: a SCHED_FIFO process that polls never lets a lower \
                    priority (the navigator, the launcher) run on its CPU; use block, hybrid \
                    or auto"
                .into(),
        );
    }
    Ok(())
}

/// The plan of a decision, and the line that says it.
pub fn plan_of(d: &Decision) -> (Option<RtPlan>, String) {
    match d {
        Decision::Fifo {
            priorities: p,
            mlock,
            note,
        } => (
            Some(RtPlan {
                priorities: *p,
                mlock: *mlock,
            }),
            format!(
                "swarm: --rt: SCHED_FIFO world {} > agents {} > navigator {}, {}",
                p.world,
                p.agents,
                p.navigator,
                note.as_deref().unwrap_or("memory locked")
            ),
        ),
        Decision::Fallback { reason } => (
            None,
            format!("swarm: --rt not in force, running with normal scheduling: {reason}"),
        ),
    }
}

/// `--rt` asked for (`requested`) with `waits`: the plan where this machine allows it,
/// its one-line message on stderr. Err: the waits rule it out (bad input).
pub fn plan(requested: bool, waits: &[Wait]) -> Result<Option<RtPlan>, String> {
    if !requested {
        return Ok(None);
    }
    check_waits(waits)?;
    let c = Capability::of_this_process(transport::rt::highest(&PRIORITIES));
    let (p, line) = plan_of(&decide(&c, PRIORITIES));
    eprintln!("{line}");
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fallback_is_no_plan_and_one_line_with_its_reason() {
        let (p, line) = plan_of(&Decision::Fallback {
            reason: "no CAP_SYS_NICE".into(),
        });
        assert_eq!(p, None);
        assert_eq!(
            line,
            "swarm: --rt not in force, running with normal scheduling: no CAP_SYS_NICE"
        );
        let (p, line) = plan_of(&Decision::Fifo {
            priorities: PRIORITIES,
            mlock: true,
            note: None,
        });
        assert_eq!(
            p,
            Some(RtPlan {
                priorities: PRIORITIES,
                mlock: true
            })
        );
        assert_eq!(
            line,
            "swarm: --rt: SCHED_FIFO world 80 > agents 70 > navigator 60, memory locked"
        );
    }

    #[test]
    fn spin_is_refused_and_the_others_pass() {
        let e = check_waits(&[Wait::Block, Wait::Spin]).unwrap_err();
        assert!(e.starts_with("--rt with --wait spin"), "{e}");
        assert!(check_waits(&[
            Wait::Block,
            Wait::Hybrid {
                spin: transport::wait::HYBRID_SPIN
            }
        ])
        .is_ok());
        assert_eq!(plan(false, &[Wait::Spin]), Ok(None));
    }
}
