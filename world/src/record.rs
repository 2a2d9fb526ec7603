//! The run folder on disk, and the sink every tick's records go to: `scenario.toml`,
//! `trajectory.csv`, `reference.csv`, `metrics.csv`, `events.jsonl`, `summary.json`,
//! and `safety.csv` when the safety filter is on (names and columns: `contract::run_folder`). Whole lines only, flushed every
//! [`FLUSH_EVERY`], so a reader after any crash sees at most one torn last line.

use anyhow::{Context, Result};
use contract::events::Event;
use contract::run_folder::{self as folder, TickRecord};
use contract::summary::Summary;
use shared::scenario::Scenario;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How often buffered records reach the files.
pub const FLUSH_EVERY: Duration = Duration::from_millis(500);

/// Where a run's records go (files, memory, nowhere).
pub trait RunSink {
    fn record(&mut self, rec: &TickRecord<'_>);
    fn event(&mut self, e: &Event);
    /// Called after every tick; return false to stop the run early.
    fn tick_done(&mut self, _tick: u64) -> bool {
        true
    }
}

/// A sink that keeps nothing (sweeps).
pub struct NullSink;

impl RunSink for NullSink {
    fn record(&mut self, _: &TickRecord<'_>) {}
    fn event(&mut self, _: &Event) {}
}

/// Writes one run folder.
pub struct RunWriter {
    dir: PathBuf,
    trajectory: BufWriter<File>,
    reference: BufWriter<File>,
    metrics: BufWriter<File>,
    events: BufWriter<File>,
    /// `safety.csv`, with `control.safety = "cbf"` only.
    safety: Option<BufWriter<File>>,
    buf: String,
    last_flush: Instant,
    error: Option<anyhow::Error>,
}

/// A CSV file with its header line.
fn create(dir: &Path, csv: folder::Csv) -> Result<BufWriter<File>> {
    let path = csv.path(dir);
    let f = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::with_capacity(1 << 16, f);
    writeln!(w, "{}", csv.header).with_context(|| format!("writing {}", path.display()))?;
    Ok(w)
}

/// The files a tick's records go to.
#[derive(Debug, Clone, Copy)]
enum Stream {
    Trajectory,
    Reference,
    Metrics,
    Events,
    Safety,
}

/// A file that other processes may append whole lines to while we do (`swarm soak`
/// logs its faults here): O_APPEND, so every `write()` lands at the end, never over
/// another writer's line. Our buffer only ever hands whole lines to `write()`.
fn create_append(dir: &Path, name: &str) -> Result<BufWriter<File>> {
    let path = dir.join(name);
    let f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .with_context(|| format!("creating {}", path.display()))?;
    f.set_len(0)
        .with_context(|| format!("truncating {}", path.display()))?;
    Ok(BufWriter::with_capacity(1 << 16, f))
}

impl RunWriter {
    /// Create `dir` (and parents) and the files, with the resolved scenario.
    pub fn create(dir: &Path, scenario: &Scenario) -> Result<Self> {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating run folder {}", dir.display()))?;
        // Via a rename: other processes may be reading the same file right now.
        let st = dir.join(folder::SCENARIO_FILE);
        let tmp = dir.join(format!(".{}.{}", folder::SCENARIO_FILE, std::process::id()));
        std::fs::write(&tmp, scenario.resolved_toml())
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &st).with_context(|| format!("writing {}", st.display()))?;
        let mut w = Self {
            dir: dir.to_path_buf(),
            trajectory: create(dir, folder::TRAJECTORY)?,
            reference: create(dir, folder::REFERENCE)?,
            metrics: create(dir, folder::METRICS)?,
            events: create_append(dir, folder::EVENTS_FILE)?,
            safety: match scenario.safety {
                Some(_) => Some(create(dir, folder::SAFETY)?),
                None => None,
            },
            buf: String::with_capacity(1 << 14),
            last_flush: Instant::now(),
            error: None,
        };
        w.flush()?;
        Ok(w)
    }

    /// Push everything buffered to the files.
    pub fn flush(&mut self) -> Result<()> {
        for w in [
            &mut self.trajectory,
            &mut self.reference,
            &mut self.metrics,
            &mut self.events,
        ]
        .into_iter()
        .chain(self.safety.as_mut())
        {
            w.flush()
                .with_context(|| format!("writing to {}", self.dir.display()))?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Flush if the last flush is older than [`FLUSH_EVERY`].
    pub fn maybe_flush(&mut self) {
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            if let Err(e) = self.flush() {
                self.error.get_or_insert(e);
            }
        }
    }

    /// Hand the buffered text to one file. A write error is kept (the first one) and
    /// reported by [`RunWriter::finish`]; later writes are still attempted.
    fn put(&mut self, stream: Stream) {
        let w = match stream {
            Stream::Trajectory => &mut self.trajectory,
            Stream::Reference => &mut self.reference,
            Stream::Metrics => &mut self.metrics,
            Stream::Events => &mut self.events,
            Stream::Safety => match self.safety.as_mut() {
                Some(w) => w,
                None => {
                    self.buf.clear();
                    return;
                }
            },
        };
        if let Err(e) = w.write_all(self.buf.as_bytes()) {
            self.error.get_or_insert(
                anyhow::Error::new(e).context(format!("writing to {}", self.dir.display())),
            );
        }
        self.buf.clear();
    }

    /// Flush and write `summary.json` (atomically: a reader never sees half of it).
    pub fn finish(mut self, summary: &Summary) -> Result<()> {
        self.flush()?;
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        write_summary(&self.dir, summary)
    }
}

/// Write `summary.json` via a temporary file and a rename.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let path = dir.join(folder::SUMMARY_FILE);
    let tmp = dir.join(format!("{}.tmp", folder::SUMMARY_FILE));
    let text = serde_json::to_string_pretty(summary)? + "\n";
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

impl RunSink for RunWriter {
    fn record(&mut self, rec: &TickRecord<'_>) {
        folder::trajectory_rows(&mut self.buf, rec);
        self.put(Stream::Trajectory);
        folder::reference_row(&mut self.buf, rec);
        self.put(Stream::Reference);
        folder::metrics_row(&mut self.buf, rec);
        self.put(Stream::Metrics);
        if let Some(s) = rec.safety {
            folder::safety_row(&mut self.buf, s);
            self.put(Stream::Safety);
        }
    }

    fn event(&mut self, e: &Event) {
        self.buf.push_str(&e.to_json());
        self.buf.push('\n');
        self.put(Stream::Events);
    }

    fn tick_done(&mut self, _tick: u64) -> bool {
        self.maybe_flush();
        true
    }
}
