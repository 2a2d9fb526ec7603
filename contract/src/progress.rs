//! The world's reports to the launcher, one JSON object a line on the world's stdout:
//! [`Ready`] once its services exist, then [`Progress`] about twice a second. Typed on
//! both ends, never parsed as free text.

use serde::{Deserialize, Serialize};

/// Where a run stands after `tick`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// The last completed tick.
    pub tick: u64,
    /// The run's last tick (inclusive).
    pub ticks: u64,
    /// Deadline misses so far, all agents.
    pub misses: u64,
    /// Smallest pairwise distance so far (m); `null` before the first tick.
    pub min_distance: Option<f64>,
    /// Contact entries so far.
    pub contacts: u64,
    /// Commands rejected so far.
    pub rejected: u64,
    /// CLOCK_MONOTONIC ns of tick 0's scheduled start (realtime) or its start (lockstep).
    pub start_ns: u64,
}

impl Progress {
    /// The line the world prints (without newline).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("progress always serialises")
    }

    /// A line of the world's stdout, if it is a progress report.
    pub fn from_line(line: &str) -> Option<Self> {
        serde_json::from_str(line).ok()
    }
}

/// The world has created every service of the run: the other processes can open them
/// now, without retrying.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ready {
    /// How many services the world created.
    pub ready_services: u64,
}

impl Ready {
    /// The line the world prints (without newline).
    pub fn to_line(&self) -> String {
        serde_json::to_string(self).expect("ready always serialises")
    }

    /// A line of the world's stdout, if it is the ready report.
    pub fn from_line(line: &str) -> Option<Self> {
        serde_json::from_str(line).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_progress_line_round_trips_and_other_lines_are_not_progress() {
        let p = Progress {
            tick: 7,
            ticks: 100,
            misses: 1,
            min_distance: Some(6.5),
            contacts: 0,
            rejected: 2,
            start_ns: 123,
        };
        assert_eq!(Progress::from_line(&p.to_line()), Some(p));
        assert_eq!(Progress::from_line("progress tick=7"), None);
        let none = Progress {
            min_distance: None,
            ..p
        };
        assert!(none.to_line().contains("\"min_distance\":null"));
    }
}
