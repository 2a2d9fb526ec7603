//! Events of a run, one JSON object a line in `events.jsonl`.

use serde::{Deserialize, Serialize};

/// Something that happened at a tick, worth a line in the log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// A pair entered `d <= 2 r_in`.
    Contact {
        tick: u64,
        t: f64,
        i: u32,
        j: u32,
        distance: f64,
    },
    /// Agent's safety filter found no command within `a_max` that meets every
    /// constraint (entering that state: once until it is feasible again).
    SafetyInfeasible {
        tick: u64,
        t: f64,
        agent: u32,
    },
    /// The sensing graph fell apart (`lambda2 = 0`).
    ConnectivityLost {
        tick: u64,
        t: f64,
    },
    ConnectivityRegained {
        tick: u64,
        t: f64,
    },
    /// Realtime: agent's command of `tick` missed its deadline; the last command was held.
    DeadlineMiss {
        tick: u64,
        t: f64,
        agent: u32,
    },
    /// Realtime: the world began `tick` more than a tick period after it was due (the
    /// machine or the world stalled), so it skipped the tick's exchange: no perception
    /// went out, every agent's command was held (a `deadline_miss` each) and the tick was
    /// integrated at once, to catch up instead of running late ticks back to back.
    TickSkipped {
        tick: u64,
        t: f64,
        /// How late the tick began, ms.
        late_ms: f64,
    },
    /// A command that was not used: non-finite, absurd, or of the wrong tick.
    RejectedCommand {
        tick: u64,
        t: f64,
        agent: u32,
        reason: String,
    },
    /// The watchdog declared an agent lost and gave it the failsafe (braking) command.
    AgentLost {
        tick: u64,
        t: f64,
        agent: u32,
    },
    AgentRecovered {
        tick: u64,
        t: f64,
        agent: u32,
        lost_ticks: u64,
    },
    /// A process of the run ended (launcher's view).
    ProcessExit {
        tick: u64,
        t: f64,
        role: String,
        id: Option<u32>,
        pid: u32,
        status: String,
    },
    /// A fault was injected (soak).
    Fault {
        tick: u64,
        t: f64,
        fault: String,
        target: String,
        detail: String,
    },
    /// A process was (re)started (soak).
    ProcessStart {
        tick: u64,
        t: f64,
        role: String,
        id: Option<u32>,
        pid: u32,
    },
    /// The run ended early.
    Interrupted {
        tick: u64,
        t: f64,
        reason: String,
    },
}

impl Event {
    pub fn tick(&self) -> u64 {
        match self {
            Event::Contact { tick, .. }
            | Event::SafetyInfeasible { tick, .. }
            | Event::ConnectivityLost { tick, .. }
            | Event::ConnectivityRegained { tick, .. }
            | Event::DeadlineMiss { tick, .. }
            | Event::TickSkipped { tick, .. }
            | Event::RejectedCommand { tick, .. }
            | Event::AgentLost { tick, .. }
            | Event::AgentRecovered { tick, .. }
            | Event::ProcessExit { tick, .. }
            | Event::Fault { tick, .. }
            | Event::ProcessStart { tick, .. }
            | Event::Interrupted { tick, .. } => *tick,
        }
    }

    /// The JSON line (without newline).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("events always serialise")
    }
}
