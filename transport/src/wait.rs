//! Wait strategies: block on an iceoryx2 event, spin (poll + yield), or spin for a
//! bounded window and then block. What they cost is measured by `swarm bench`.

use crate::error::WaitError;
use crate::port::Listener;
use anyhow::{anyhow, Result};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::FileDescriptorBased;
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
}

/// The default spin window of `hybrid`.
pub const HYBRID_SPIN: Duration = Duration::from_micros(50);

impl FromStr for Wait {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "block" => Ok(Wait::Block),
            "spin" => Ok(Wait::Spin),
            "hybrid" => Ok(Wait::Hybrid { spin: HYBRID_SPIN }),
            other => {
                if let Some(us) = other.strip_prefix("hybrid:") {
                    let us: u64 = us
                        .parse()
                        .map_err(|_| anyhow!("wait `{other}`: expected hybrid:<microseconds>"))?;
                    Ok(Wait::Hybrid {
                        spin: Duration::from_micros(us),
                    })
                } else {
                    Err(anyhow!(
                        "unknown wait strategy `{other}` (block, spin, hybrid or hybrid:<us>)"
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
        }
    }
}

impl Wait {
    /// Do peers of a process with this strategy need an event notification?
    pub fn needs_notify(&self) -> bool {
        !matches!(self, Wait::Spin)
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
}

/// The longest single block, so stop requests are seen promptly.
const SLICE: Duration = Duration::from_millis(50);

/// The shortest block.
const MIN_SLICE: Duration = Duration::from_micros(1);

impl Waiter {
    pub fn new(strategy: Wait, listener: Listener) -> Self {
        Self { strategy, listener }
    }

    /// Sleep until the listener's socket has a notification or `slice` passes, then drain it.
    ///
    /// Not `Listener::timed_wait`: iceoryx2 0.10 implements it with SO_RCVTIMEO, which the
    /// kernel rounds up to whole jiffies (measured here: any timeout from 1 us to 1 ms
    /// sleeps 8 ms), so a realtime world overslept every deadline with a late agent.
    /// `ppoll` on the same descriptor honours the timeout to the microsecond.
    fn block(&self, slice: Duration) -> Result<(), WaitError> {
        // SAFETY: the descriptor stays open while `self.listener` lives; it is only polled.
        let fd = unsafe { self.listener.inner.file_descriptor().native_handle() };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: slice.as_secs() as libc::time_t,
            tv_nsec: slice.subsec_nanos() as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
        let r = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let cause = std::io::Error::last_os_error();
            if cause.kind() != std::io::ErrorKind::Interrupted {
                return Err(WaitError::Poll {
                    service: self.listener.service().to_string(),
                    cause,
                });
            }
        }
        match self.listener.inner.try_wait(|_| {}) {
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
        let spin_until = match self.strategy {
            Wait::Block => 0,
            Wait::Spin => u64::MAX,
            Wait::Hybrid { spin } => crate::time::mono_ns() + spin.as_nanos() as u64,
        };
        loop {
            if let Some(t) = poll()? {
                return Ok(Waited::Got(t));
            }
            if crate::signals::stop_requested() {
                return Ok(Waited::Stopped);
            }
            let now = crate::time::mono_ns();
            if deadline_ns.is_some_and(|d| now >= d) {
                return Ok(Waited::Timeout);
            }
            if now < spin_until {
                std::hint::spin_loop();
                std::thread::yield_now();
                continue;
            }
            let mut slice = SLICE;
            if let Some(d) = deadline_ns {
                // At least 1 us. (With `Listener::timed_wait` a timeout under 1 us became a
                // `timeval` of 0, and SO_RCVTIMEO = 0 blocks forever: hung realtime worlds.)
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
