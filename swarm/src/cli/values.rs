//! The typed values of the command line and their parsers: durations, seconds, run ids,
//! wait strategies, log levels, the live view's address. clap calls them, so a bad value exits 2 naming its
//! option before anything starts.

use crate::duration::parse_duration;
use launch::{RunId, WaitChoice};
use transport::wait::Wait;

/// `--duration`: a length of run in seconds, > 0 (given as 90s, 30m, 1h30m or seconds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seconds(pub f64);

/// `--duration`: 90s, 30m, 1h30m or plain seconds, > 0.
pub fn duration(s: &str) -> Result<Seconds, String> {
    let v = parse_duration(s).map_err(|e| e.to_string())?;
    if v <= 0.0 {
        return Err("--duration must be > 0".into());
    }
    Ok(Seconds(v))
}

/// Seconds >= 0 (as a number or with units: 2s, 500ms).
pub fn seconds_or_zero(s: &str) -> Result<f64, String> {
    parse_duration(s).map_err(|e| e.to_string())
}

/// Seconds > 0 (as a number or with units: 2s, 500ms).
pub fn seconds(s: &str) -> Result<f64, String> {
    match seconds_or_zero(s)? {
        v if v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` must be more than 0 seconds")),
    }
}

pub fn run_id(s: &str) -> Result<RunId, String> {
    RunId::parse(s).map_err(|e| e.to_string())
}

/// A run id that gets `-c<k>` / `-f<k>` appended.
pub fn run_id_prefix(s: &str) -> Result<RunId, String> {
    RunId::parse_prefix(s).map_err(|e| e.to_string())
}

pub fn wait(s: &str) -> Result<Wait, String> {
    s.parse().map_err(|e: anyhow::Error| e.to_string())
}

pub fn per_process(s: &str) -> Result<launch::PerProcess, String> {
    s.parse()
}

pub fn wait_choice(s: &str) -> Result<WaitChoice, String> {
    s.parse().map_err(|e: anyhow::Error| e.to_string())
}

/// A tracing filter (`info`, `debug`, `swarm_world=trace,info`), checked here so that a
/// typo is not found by every child process at once.
pub fn log_level(s: &str) -> Result<String, String> {
    tracing_subscriber::EnvFilter::try_new(s)
        .map(|_| s.to_string())
        .map_err(|e| format!("log level `{s}`: {e}"))
}

/// `--foxglove ADDR`: an IP address and a port other than 0 (the address the launcher
/// prints is the one the viewer serves on).
pub fn live_addr(s: &str) -> Result<std::net::SocketAddr, String> {
    let a: std::net::SocketAddr = s
        .parse()
        .map_err(|_| format!("`{s}` is not an address like 127.0.0.1:8765"))?;
    if a.port() == 0 {
        return Err(format!("`{s}`: give a port other than 0"));
    }
    Ok(a)
}

/// One range of agent ids `A-B` (or `A`).
pub fn agent_range(s: &str) -> Result<std::ops::RangeInclusive<u32>, String> {
    match launch::hosts::parse_ranges(s)?.as_slice() {
        [r] => Ok(r.clone()),
        _ => Err(format!("`{s}`: expected one range of agent ids A-B")),
    }
}

/// A Zenoh endpoint `tcp/HOST:PORT` (what the link is built to speak).
pub fn endpoint(s: &str) -> Result<String, String> {
    launch::hosts::check_endpoint(s).map(|()| s.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_checked_when_parsed() {
        assert_eq!(duration("1h30m"), Ok(Seconds(5400.0)));
        assert_eq!(duration("90"), Ok(Seconds(90.0)));
        assert!(duration("0")
            .unwrap_err()
            .contains("--duration must be > 0"));
        assert!(duration("2x").unwrap_err().contains("unknown unit `x`"));
        assert_eq!(seconds_or_zero("0"), Ok(0.0));
        assert_eq!(seconds("500ms"), Ok(0.5));
        for bad in ["0", "nan", "inf", "-1", ""] {
            assert!(seconds(bad).is_err(), "{bad}");
        }
        assert!(seconds_or_zero("nan").is_err());
        assert!(wait("hybrid:20").is_ok() && wait("auto").is_err());
        assert_eq!(wait_choice("auto"), Ok(WaitChoice::Auto));
        assert!(log_level("debug").is_ok());
        assert_eq!(live_addr("0.0.0.0:9000").unwrap().port(), 9000);
        assert!(live_addr("127.0.0.1:0")
            .unwrap_err()
            .contains("other than 0"));
        assert!(live_addr("paper-triangle")
            .unwrap_err()
            .contains("not an address"));
        assert!(log_level("world=loud").is_err());
        assert!(run_id("Bad_Id").unwrap_err().contains("run id `Bad_Id`"));
        assert!(run_id_prefix(&"a".repeat(35)).is_err() && run_id(&"a".repeat(35)).is_ok());
    }
}
