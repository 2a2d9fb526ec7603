//! The run folder on disk, and the sink every tick's records go to: `scenario.toml`, `trajectory.csv`, `reference.csv`,
//! `metrics.csv`, `events.jsonl`, `summary.json`. Whole lines only, flushed at least
//! once a second, so a reader after any crash sees at most one torn last line.

use anyhow::{Context, Result};
use contract::events::Event;
use contract::summary::Summary;
use contract::run_folder::{self as record, TickRecord};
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
    buf: String,
    last_flush: Instant,
    error: Option<anyhow::Error>,
}

fn create(dir: &Path, name: &str, header: Option<&str>) -> Result<BufWriter<File>> {
    let path = dir.join(name);
    let f = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = BufWriter::with_capacity(1 << 16, f);
    if let Some(h) = header {
        writeln!(w, "{h}").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(w)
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
        let st = dir.join("scenario.toml");
        let tmp = dir.join(format!(".scenario.toml.{}", std::process::id()));
        std::fs::write(&tmp, scenario.resolved_toml())
            .with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &st).with_context(|| format!("writing {}", st.display()))?;
        let mut w = Self {
            dir: dir.to_path_buf(),
            trajectory: create(dir, "trajectory.csv", Some(record::TRAJECTORY_HEADER))?,
            reference: create(dir, "reference.csv", Some(record::REFERENCE_HEADER))?,
            metrics: create(dir, "metrics.csv", Some(record::METRICS_HEADER))?,
            events: create_append(dir, "events.jsonl")?,
            buf: String::with_capacity(1 << 14),
            last_flush: Instant::now(),
            error: None,
        };
        w.flush()?;
        Ok(w)
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Push everything buffered to the files.
    pub fn flush(&mut self) -> Result<()> {
        for w in [
            &mut self.trajectory,
            &mut self.reference,
            &mut self.metrics,
            &mut self.events,
        ] {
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

    /// The first write error, if any (writes go on being attempted).
    pub fn take_error(&mut self) -> Option<anyhow::Error> {
        self.error.take()
    }

    fn put(&mut self, which: u8) {
        let w = match which {
            0 => &mut self.trajectory,
            1 => &mut self.reference,
            2 => &mut self.metrics,
            _ => &mut self.events,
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
    let tmp = dir.join("summary.json.tmp");
    let text = serde_json::to_string_pretty(summary)? + "\n";
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, dir.join("summary.json"))
        .with_context(|| format!("writing {}/summary.json", dir.display()))?;
    Ok(())
}

impl RunSink for RunWriter {
    fn record(&mut self, rec: &TickRecord<'_>) {
        record::trajectory_rows(&mut self.buf, rec);
        self.put(0);
        record::reference_row(&mut self.buf, rec);
        self.put(1);
        record::metrics_row(&mut self.buf, rec);
        self.put(2);
    }

    fn event(&mut self, e: &Event) {
        self.buf.push_str(&e.to_json());
        self.buf.push('\n');
        self.put(3);
    }

    fn tick_done(&mut self, _tick: u64) -> bool {
        self.maybe_flush();
        true
    }
}
