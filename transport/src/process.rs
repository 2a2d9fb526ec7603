//! Whether a process is alive, read from /proc (the one test every supervisor and
//! check of the swarm uses).

/// The fields of `/proc/PID/stat` after the command name, from the state (field 3) on:
/// the name is in parentheses and may hold any byte, so the fields start after the last
/// `)`. `None` if the process does not exist.
pub fn stat_fields(pid: u32) -> Option<Vec<String>> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = s.rsplit(')').next().unwrap_or("");
    Some(rest.split_whitespace().map(str::to_string).collect())
}

/// Whether process `pid` exists and is not a zombie (an exited, unreaped child is gone).
pub fn alive(pid: u32) -> bool {
    stat_fields(pid).is_some_and(|f| f.first().is_some_and(|state| state != "Z"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    #[test]
    fn this_process_is_alive() {
        assert!(alive(std::process::id()));
    }

    #[test]
    fn a_killed_child_is_gone_before_and_after_it_is_reaped() {
        let mut child = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let pid = child.id();
        assert!(alive(pid), "a sleeping child is alive");
        child.kill().unwrap();
        // Until `wait`, the killed child is a zombie: it must count as gone.
        let start = Instant::now();
        while alive(pid) && start.elapsed() < Duration::from_secs(5) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let zombie_gone = !alive(pid);
        child.wait().unwrap();
        assert!(zombie_gone, "a zombie counted as alive");
        assert!(!alive(pid), "a reaped child counted as alive");
    }
}
