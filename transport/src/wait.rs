//! Wait strategies: block on an iceoryx2 event, spin (poll + yield), spin for a
//! bounded window and then block, or block until shortly before the next sample is due
//! and spin around it (paced). What they cost is measured by `swarm bench`.

use crate::error::WaitError;
use crate::port::Listener;
use anyhow::{anyhow, Result};
use iceoryx2::port::listener::ListenerWaitError;
use std::str::FromStr;
use std::time::Duration;

/// How a process waits for its next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wait {
    /// Sleep on an event until a peer notifies.
    Block,
    /// Poll, yielding the core between polls (never sleeps).
    Spin,
    /// Poll for `spin`, then block.
    Hybrid { spin: Duration },
    /// For samples that come in a burst once a period (a realtime tick's perceptions):
    /// block until `lead` before the next burst is due (the last burst's start plus the
    /// last period between two), poll from then until `lead` after, then block; within a
    /// burst, poll until `lead` after its last sample. A notification ends every block
    /// early, so a burst that comes early or late costs one wake-up, as with `block`.
    /// Samples less than `lead` apart (lockstep) are one burst: polled for as `hybrid`.
    Paced { lead: Duration },
}

/// The default spin window of `hybrid`.
pub const HYBRID_SPIN: Duration = Duration::from_micros(50);

/// The default lead of `paced`: above the timer wake-up p99 of the machines measured
/// (90-190 us on a 2-vCPU VM; docs/performance.md).
pub const PACED_LEAD: Duration = Duration::from_micros(200);

impl FromStr for Wait {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "block" => Ok(Wait::Block),
            "spin" => Ok(Wait::Spin),
            "hybrid" => Ok(Wait::Hybrid { spin: HYBRID_SPIN }),
            "paced" => Ok(Wait::Paced { lead: PACED_LEAD }),
            other => {
                let micros = |kind: &str, us: &str| {
                    us.parse::<u64>()
                        .map(Duration::from_micros)
                        .map_err(|_| anyhow!("wait `{other}`: expected {kind}:<microseconds>"))
                };
                if let Some(us) = other.strip_prefix("hybrid:") {
                    Ok(Wait::Hybrid {
                        spin: micros("hybrid", us)?,
                    })
                } else if let Some(us) = other.strip_prefix("paced:") {
                    Ok(Wait::Paced {
                        lead: micros("paced", us)?,
                    })
                } else {
                    Err(anyhow!(
                        "unknown wait strategy `{other}` (block, spin, hybrid, hybrid:<us>, \
                         paced or paced:<us>)"
                    ))
                }
            }
        }
    }
}

impl std::fmt::Display for Wait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Wait::Block => write!(f, "block"),
            Wait::Spin => write!(f, "spin"),
            Wait::Hybrid { spin } if *spin == HYBRID_SPIN => write!(f, "hybrid"),
            Wait::Hybrid { spin } => write!(f, "hybrid:{}", spin.as_micros()),
            Wait::Paced { lead } if *lead == PACED_LEAD => write!(f, "paced"),
            Wait::Paced { lead } => write!(f, "paced:{}", lead.as_micros()),
        }
    }
}

impl Wait {
    /// Do peers of a process with this strategy need an event notification?
    pub fn needs_notify(&self) -> bool {
        !matches!(self, Wait::Spin)
    }

    /// The strategy for a process off the tick's critical path (the navigator, which
    /// runs ticks ahead): `paced` blocks there; the others stay as they are.
    pub fn off_tick_path(self) -> Wait {
        match self {
            Wait::Paced { .. } => Wait::Block,
            w => w,
        }
    }
}

/// The result of a wait.
#[derive(Debug, PartialEq, Eq)]
pub enum Waited<T> {
    Got(T),
    /// The deadline passed first.
    Timeout,
    /// SIGINT/SIGTERM arrived.
    Stopped,
}

/// Waits with one strategy on one listener.
pub struct Waiter {
    pub strategy: Wait,
    listener: Listener,
    /// `paced`: when the waits got their values.
    pace: std::cell::Cell<Pace>,
}

/// When `paced` waits got their values (monotonic ns; 0: not yet).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Pace {
    /// The first arrival of the burst before the last.
    before: u64,
    /// The first arrival of the last burst.
    start: u64,
    /// The last arrival.
    last: u64,
}

/// When a wait polls (monotonic ns): until `tail`, and from `from` until `until`; it
/// blocks the rest of the time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    pub tail: u64,
    pub from: u64,
    pub until: u64,
}

impl Plan {
    const BLOCK: Plan = Plan {
        tail: 0,
        from: 0,
        until: 0,
    };

    fn polls_at(&self, now: u64) -> bool {
        now < self.tail || (self.from <= now && now < self.until)
    }
}

impl Pace {
    /// A wait got its value at `now`; one more than `lead` after the last starts a burst.
    pub fn got(&mut self, now: u64, lead: u64) {
        if self.last == 0 || now.saturating_sub(self.last) > lead {
            self.before = self.start;
            self.start = now;
        }
        self.last = now;
    }

    /// A wait beginning at `now`: poll for the rest of the last burst (a quarter of
    /// `lead` after its last sample), then sleep until `lead` before the next is due and
    /// poll until `lead` after. Before a period is known, and while the samples come
    /// less than `lead` apart, poll for `lead` (as `hybrid`).
    pub fn plan(&self, now: u64, lead: u64) -> Plan {
        let tail = self.last + lead / 4;
        if self.before == 0 || self.start - self.before <= lead {
            return Plan {
                tail: now + lead,
                ..Plan::BLOCK
            };
        }
        let due = self.start + (self.start - self.before);
        Plan {
            tail,
            from: due.saturating_sub(lead),
            until: due + lead,
        }
    }
}

/// The longest single block, so stop requests are seen promptly.
const SLICE: Duration = Duration::from_millis(50);

/// The shortest block.
const MIN_SLICE: Duration = Duration::from_micros(1);

impl Waiter {
    pub fn new(strategy: Wait, listener: Listener) -> Self {
        Self {
            strategy,
            listener,
            pace: std::cell::Cell::new(Pace::default()),
        }
    }

    /// Sleep until the listener has a notification or `slice` passes, then drain it.
    ///
    /// The listener sleeps on a futex in the event's shared memory (`crate::futex`),
    /// with a relative monotonic timeout honoured to the microsecond.
    fn block(&self, slice: Duration) -> Result<(), WaitError> {
        match self.listener.inner.timed_wait(|_| {}, slice) {
            // A signal (a soak's SIGUSR1/SIGUSR2, SIGCONT after a stall) cut the call
            // short: the caller polls again; SIGINT/SIGTERM are seen by its stop check.
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
            Err(cause) => Err(WaitError::Drain {
                service: self.listener.service().to_string(),
                cause,
            }),
        }
    }

    /// Wait until `poll` yields a value, `deadline_ns` (monotonic) passes, or a stop.
    /// An error of `poll` is returned as it is; a failing sleep is a [`WaitError`].
    pub fn wait<T>(
        &self,
        deadline_ns: Option<u64>,
        mut poll: impl FnMut() -> Result<Option<T>>,
    ) -> Result<Waited<T>> {
        let start = crate::time::mono_ns();
        let plan = match self.strategy {
            Wait::Block => Plan::BLOCK,
            Wait::Spin => Plan {
                tail: u64::MAX,
                ..Plan::BLOCK
            },
            Wait::Hybrid { spin } => Plan {
                tail: start + spin.as_nanos() as u64,
                ..Plan::BLOCK
            },
            Wait::Paced { lead } => self.pace.get().plan(start, lead.as_nanos() as u64),
        };
        loop {
            if let Some(t) = poll()? {
                if let Wait::Paced { lead } = self.strategy {
                    let mut p = self.pace.get();
                    p.got(crate::time::mono_ns(), lead.as_nanos() as u64);
                    self.pace.set(p);
                }
                return Ok(Waited::Got(t));
            }
            if crate::signals::stop_requested() {
                return Ok(Waited::Stopped);
            }
            let now = crate::time::mono_ns();
            if deadline_ns.is_some_and(|d| now >= d) {
                return Ok(Waited::Timeout);
            }
            if plan.polls_at(now) {
                std::hint::spin_loop();
                std::thread::yield_now();
                continue;
            }
            let mut slice = SLICE;
            if now < plan.from {
                // Paced, before the next burst: sleep to its window (or a notification).
                slice = slice.min(Duration::from_nanos(plan.from - now));
            }
            if let Some(d) = deadline_ns {
                // At least 1 us: a zero timeout is a plain poll, and with the socket events
                // of before a timeout under 1 us became SO_RCVTIMEO = 0, which blocks forever
                // (hung realtime worlds); the test below holds the rule.
                slice = slice.min(Duration::from_nanos(d - now)).max(MIN_SLICE);
            }
            self.block(slice)?;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::mono_ns;
    use std::sync::mpsc::channel;

    #[test]
    fn paced_sleeps_to_shortly_before_the_next_burst_and_polls_within_one() {
        let (ms, us) = (1_000_000u64, 1_000u64);
        let lead = 200 * us;
        let hybrid = |now: u64| Plan {
            tail: now + lead,
            from: 0,
            until: 0,
        };
        let mut p = Pace::default();
        // Nothing yet: poll `lead` from the start of the wait.
        assert_eq!(p.plan(10 * ms, lead), hybrid(10 * ms));
        // A burst of three perceptions at 10 ms, another of two at 11 ms.
        for t in [10 * ms, 10 * ms + 2 * us, 10 * ms + 4 * us] {
            p.got(t, lead);
        }
        assert_eq!(p.plan(10 * ms + 5 * us, lead), hybrid(10 * ms + 5 * us));
        for t in [11 * ms, 11 * ms + 3 * us] {
            p.got(t, lead);
        }
        // Poll 50 us past the last (the rest of the burst), sleep to 12 ms - lead, poll
        // to 12 ms + lead.
        let plan = p.plan(11 * ms + 5 * us, lead);
        assert_eq!(
            plan,
            Plan {
                tail: 11 * ms + 53 * us,
                from: 12 * ms - lead,
                until: 12 * ms + lead
            }
        );
        assert!(plan.polls_at(11 * ms + 52 * us) && !plan.polls_at(11 * ms + 54 * us));
        assert!(!plan.polls_at(12 * ms - lead - us) && plan.polls_at(12 * ms - lead));
        assert!(plan.polls_at(12 * ms + lead - us) && !plan.polls_at(12 * ms + lead));
        // Lockstep: samples 50 us apart are one burst, polled for as hybrid does.
        let mut q = Pace::default();
        for k in 0..100 {
            q.got(ms + k * 50 * us, lead);
            let now = ms + k * 50 * us + 10 * us;
            assert_eq!(q.plan(now, lead), hybrid(now));
        }
    }

    #[test]
    fn paced_parses_and_prints_with_its_lead() {
        assert_eq!(
            "paced".parse::<Wait>().unwrap(),
            Wait::Paced { lead: PACED_LEAD }
        );
        let w: Wait = "paced:120".parse().unwrap();
        assert_eq!(
            w,
            Wait::Paced {
                lead: Duration::from_micros(120)
            }
        );
        assert_eq!(
            (w.to_string(), Wait::Paced { lead: PACED_LEAD }.to_string()),
            ("paced:120".into(), "paced".into())
        );
        let e = "paced:x".parse::<Wait>().unwrap_err().to_string();
        assert_eq!(e, "wait `paced:x`: expected paced:<microseconds>");
        assert_eq!(w.off_tick_path(), Wait::Block);
        assert_eq!(Wait::Spin.off_tick_path(), Wait::Spin);
    }

    #[test]
    fn a_deadline_under_a_microsecond_away_times_out_instead_of_blocking_forever() {
        let run_id = format!("u-wait-{}", std::process::id());
        let (tx, rx) = channel();
        let id = run_id.clone();
        std::thread::spawn(move || {
            let timeouts = {
                let node = crate::node::create_node(&id, "wait-test").unwrap();
                let name = contract::names::ServiceNames::new(&id).world_wake();
                let limits = crate::services::EventLimits {
                    notifiers: 1,
                    listeners: 1,
                    nodes: 1,
                };
                let svc =
                    crate::services::event_named(&node, &name, &limits, crate::services::Create)
                        .unwrap();
                let waiter = Waiter::new(Wait::Block, crate::port::listener(&svc).unwrap());
                let mut timeouts = 0;
                // Deadlines 100..1000 ns ahead: some land under 1 us when the block starts.
                for k in 0..400u64 {
                    let d = mono_ns() + 100 + (k % 10) * 100;
                    if waiter.wait(Some(d), || Ok(None::<()>)).unwrap() == Waited::Timeout {
                        timeouts += 1;
                    }
                }
                timeouts
            }; // the node and its ports are gone before the result is sent
            tx.send(timeouts).unwrap();
        });
        let got = rx.recv_timeout(Duration::from_secs(30));
        let _ = crate::clean::clean_run(&run_id);
        assert_eq!(
            got,
            Ok(400),
            "a wait with a sub-microsecond timeout blocked"
        );
    }
}
