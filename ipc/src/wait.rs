//! Wait strategies: block on an iceoryx2 event, spin (poll + yield), or spin for a
//! bounded window and then block. What they cost is measured by `swarm bench`.

use crate::Ipc;
use anyhow::{anyhow, Result};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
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
    listener: Listener<Ipc>,
}

/// The longest single block, so stop requests are seen promptly.
const SLICE: Duration = Duration::from_millis(50);

impl Waiter {
    pub fn new(strategy: Wait, listener: Listener<Ipc>) -> Self {
        Self { strategy, listener }
    }

    /// Wait until `poll` yields a value, `deadline_ns` (monotonic) passes, or a stop.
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
                slice = slice.min(Duration::from_nanos(d - now));
            }
            match self.listener.timed_wait(|_| {}, slice) {
                // A signal (a soak's SIGUSR1/SIGUSR2, SIGCONT after a stall) cut the
                // sleep short: poll again; SIGINT/SIGTERM are seen by the check above.
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(anyhow!("waiting on event: {e:?}")),
            }
        }
    }
}
