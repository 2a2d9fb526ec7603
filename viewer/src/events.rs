//! Following `events.jsonl` while the world appends to it: every whole new line, once,
//! with its time. The world writes whole lines and flushes them every half second, so
//! a line without its `\n` yet is kept until the rest arrives.

use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::PathBuf;

/// The part of a growing file already read.
pub struct EventTail {
    path: PathBuf,
    offset: u64,
    partial: Vec<u8>,
}

/// One event line: its text (a JSON object) and its time `t` (s).
#[derive(Debug, Clone, PartialEq)]
pub struct EventLine {
    pub json: String,
    pub t: f64,
}

impl EventTail {
    pub fn new(path: PathBuf) -> Self {
        Self {
            path,
            offset: 0,
            partial: Vec::new(),
        }
    }

    /// The whole lines added since the last call (none while the file does not
    /// exist). A line that is not a JSON object with a numeric `t` is skipped with a
    /// warning. A file that shrank was started again: it is read from its start.
    pub fn poll(&mut self) -> io::Result<Vec<EventLine>> {
        let mut f = match File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e),
        };
        let len = f.metadata()?.len();
        if len < self.offset {
            self.offset = 0;
            self.partial.clear();
        }
        if len == self.offset {
            return Ok(Vec::new());
        }
        f.seek(SeekFrom::Start(self.offset))?;
        let mut bytes = std::mem::take(&mut self.partial);
        let read = f.take(len - self.offset).read_to_end(&mut bytes)?;
        self.offset += read as u64;
        let whole = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        self.partial = bytes.split_off(whole);
        let mut out = Vec::new();
        for line in bytes.split(|&b| b == b'\n').filter(|l| !l.is_empty()) {
            let text = String::from_utf8_lossy(line).into_owned();
            match serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .and_then(|v| v.get("t").and_then(serde_json::Value::as_f64))
            {
                Some(t) => out.push(EventLine { json: text, t }),
                None => tracing::warn!(line = %text, "skipping an event line without a time"),
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn whole_lines_come_once_and_a_torn_one_when_it_is_complete() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("events.jsonl");
        let mut tail = EventTail::new(path.clone());
        assert!(tail.poll().unwrap().is_empty(), "no file yet");

        let mut f = std::fs::File::create(&path).unwrap();
        write!(
            f,
            "{{\"kind\":\"contact\",\"tick\":3,\"t\":0.03}}\n{{\"kind\":\"dead"
        )
        .unwrap();
        f.flush().unwrap();
        let got = tail.poll().unwrap();
        assert_eq!(
            got,
            [EventLine {
                json: r#"{"kind":"contact","tick":3,"t":0.03}"#.into(),
                t: 0.03
            }]
        );
        assert!(tail.poll().unwrap().is_empty(), "nothing new");

        writeln!(f, "line_miss\",\"tick\":5,\"t\":0.05,\"agent\":1}}").unwrap();
        writeln!(f, "not json").unwrap();
        f.flush().unwrap();
        let got = tail.poll().unwrap();
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(
            got[0].json,
            r#"{"kind":"deadline_miss","tick":5,"t":0.05,"agent":1}"#
        );
        assert_eq!(got[0].t, 0.05);

        // Truncated and written again (a new run in the same folder): from the start.
        let mut f = std::fs::File::create(&path).unwrap();
        writeln!(f, "{{\"kind\":\"contact\",\"tick\":1,\"t\":0.01}}").unwrap();
        f.flush().unwrap();
        let got = tail.poll().unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].t, 0.01);
    }
}
