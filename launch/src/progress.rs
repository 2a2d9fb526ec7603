//! The world's reports as the launcher receives them: its stdout read on a thread, each
//! line parsed as a typed [`Ready`] or [`Progress`]; anything else is logged and dropped.

use contract::progress::{Progress, Ready};
use std::io::{BufRead, BufReader, Read};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;

/// The reports of one world process.
pub struct ProgressFeed {
    rx: Receiver<Progress>,
    ready: Arc<AtomicBool>,
}

impl ProgressFeed {
    /// Read `stdout` (the world's) until it closes.
    pub fn new(stdout: impl Read + Send + 'static) -> Self {
        let (tx, rx) = channel();
        let ready = Arc::new(AtomicBool::new(false));
        let seen = ready.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if Ready::from_line(&line).is_some() {
                    seen.store(true, Ordering::Release);
                    continue;
                }
                match Progress::from_line(&line) {
                    Some(p) => {
                        if tx.send(p).is_err() {
                            break;
                        }
                    }
                    None => tracing::debug!(%line, "world stdout: not a progress report"),
                }
            }
        });
        ProgressFeed { rx, ready }
    }

    /// Has the world reported that its services exist?
    pub fn ready(&self) -> bool {
        self.ready.load(Ordering::Acquire)
    }

    /// The newest report that arrived since the last call, if any.
    pub fn newest(&self) -> Option<Progress> {
        self.rx.try_iter().last()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn only_the_newest_report_is_kept_and_other_lines_are_skipped() {
        let p = |tick| Progress {
            tick,
            ticks: 10,
            misses: 0,
            min_distance: Some(7.0),
            contacts: 0,
            rejected: 0,
            start_ns: 5,
        };
        let text = format!("{}\nprogress tick=2\n{}\n", p(1).to_line(), p(3).to_line());
        let feed = ProgressFeed::new(std::io::Cursor::new(text.into_bytes()));
        let t = Instant::now();
        let mut got = Vec::new();
        while got.last() != Some(&p(3)) && t.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
            got.extend(feed.newest());
        }
        // Both reports, or only the newest if both had arrived at the first look.
        assert!(got == [p(1), p(3)] || got == [p(3)], "{got:?}");
        assert_eq!(feed.newest(), None);
    }
}
