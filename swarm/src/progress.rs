//! A progress line on stderr for long work: rewritten in place on a terminal,
//! a plain line every few seconds otherwise.

use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

pub struct Progress {
    label: String,
    start: Instant,
    last: Instant,
    tty: bool,
    every: Duration,
    shown: bool,
}

impl Progress {
    pub fn new(label: &str) -> Self {
        let tty = std::io::stderr().is_terminal();
        let now = Instant::now();
        Self {
            label: label.to_string(),
            start: now,
            last: now,
            tty,
            every: if tty {
                Duration::from_millis(200)
            } else {
                Duration::from_secs(5)
            },
            shown: false,
        }
    }

    /// Show `done / total` (plus `extra`) if it is time to.
    pub fn update(&mut self, done: u64, total: u64, extra: &str) {
        if self.last.elapsed() < self.every {
            return;
        }
        self.last = Instant::now();
        let pct = if total > 0 {
            100.0 * done as f64 / total as f64
        } else {
            100.0
        };
        let line = format!(
            "{}: {done}/{total} ({pct:.0}%) {:.1} s {extra}",
            self.label,
            self.start.elapsed().as_secs_f64()
        );
        let mut e = std::io::stderr();
        if self.tty {
            let _ = write!(e, "\r\x1b[2K{line}");
        } else {
            let _ = writeln!(e, "{line}");
        }
        self.shown = true;
    }

    /// Clear the line (terminal) before the final output.
    pub fn finish(&mut self) {
        if self.tty && self.shown {
            let _ = write!(std::io::stderr(), "\r\x1b[2K");
        }
    }
}
