//! The processes of a run (world, navigator, one per agent, and the live viewer if one
//! was asked for) and how a process's end is described in messages.

use std::os::unix::process::ExitStatusExt;
use std::process::ExitStatus;

/// Which process of the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    World,
    Navigator,
    Agent(u32),
    /// The live Foxglove view (`swarm-viewer`): off the tick path, never needed by the run.
    Viewer,
    /// The link of host `h` (`swarm-link`, `swarm run --hosts`): joins host `h`'s iceoryx2
    /// domain to the others over Zenoh.
    Link(u32),
}

impl Role {
    /// `world`, `navigator`, `agent`, `viewer` or `link` (as in `processes.json` and the events).
    pub fn name(self) -> &'static str {
        match self {
            Role::World => "world",
            Role::Navigator => "navigator",
            Role::Agent(_) => "agent",
            Role::Viewer => "viewer",
            Role::Link(_) => "link",
        }
    }

    /// The agent id, for an agent; the host, for a link.
    pub fn id(self) -> Option<u32> {
        match self {
            Role::Agent(i) | Role::Link(i) => Some(i),
            _ => None,
        }
    }

    /// `world`, `navigator`, `agent 3`, `viewer` or `link 1`.
    pub fn label(self) -> String {
        match self {
            Role::Agent(i) => format!("agent {i}"),
            Role::Link(h) => format!("link {h}"),
            r => r.name().to_string(),
        }
    }
}

/// "exited with code 3" / "killed by SIGKILL".
pub fn describe(status: ExitStatus) -> String {
    if let Some(c) = status.code() {
        format!("exited with code {c}")
    } else if let Some(s) = status.signal() {
        format!("killed by {}", transport::signals::name(s))
    } else {
        "ended".into()
    }
}

/// [`describe`], and for a process that exited with an error code, the cause it printed
/// into `log` (its stderr goes there): "exited with code 1: <cause>".
pub fn describe_with_log(status: ExitStatus, log: &std::path::Path) -> String {
    let what = describe(status);
    if status.code().is_none_or(|c| c == 0) {
        return what;
    }
    match last_error_in(log) {
        Some(cause) => format!("{what}: {cause}"),
        None => what,
    }
}

/// The last failure printed into the log file at `path` (its last 64 KiB are read).
fn last_error_in(path: &std::path::Path) -> Option<String> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(path).ok()?;
    let len = f.metadata().ok()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(64 * 1024)))
        .ok()?;
    let mut bytes = Vec::new();
    f.read_to_end(&mut bytes).ok()?;
    let text = String::from_utf8_lossy(&bytes);
    transport::exit::last_error(&text).map(String::from)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_and_ends_read_as_in_messages() {
        assert_eq!(Role::Agent(3).label(), "agent 3");
        assert_eq!(Role::Navigator.label(), "navigator");
        assert_eq!(Role::Viewer.label(), "viewer");
        assert_eq!(
            (Role::Link(1).label(), Role::Link(1).id()),
            ("link 1".into(), Some(1))
        );
        assert_eq!(Role::Viewer.id(), None);
        assert_eq!(Role::Agent(3).id(), Some(3));
        assert_eq!(Role::World.id(), None);
        assert_eq!(describe(ExitStatus::from_raw(3 << 8)), "exited with code 3");
        assert_eq!(describe(ExitStatus::from_raw(9)), "killed by SIGKILL");
    }

    #[test]
    fn an_error_exit_is_described_with_the_cause_the_process_printed() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("world.log");
        std::fs::write(
            &log,
            "2026-12-24T00:40:54Z  WARN skipping\nswarm-world: error: cannot hold 100000 Hz\n",
        )
        .unwrap();
        let failed = ExitStatus::from_raw(1 << 8);
        assert_eq!(
            describe_with_log(failed, &log),
            "exited with code 1: cannot hold 100000 Hz"
        );
        // A clean exit or a signal says nothing more; nor does a log without the line.
        assert_eq!(
            describe_with_log(ExitStatus::from_raw(0), &log),
            "exited with code 0"
        );
        assert_eq!(
            describe_with_log(ExitStatus::from_raw(9), &log),
            "killed by SIGKILL"
        );
        assert_eq!(
            describe_with_log(failed, &dir.path().join("none.log")),
            "exited with code 1"
        );
    }
}
