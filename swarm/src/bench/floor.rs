//! The floors `swarm bench` divides by, measured in the same run on the same machine:
//! the compute floor (the in-process simulator's time per tick for the same n, back to
//! back and, for realtime, at the tick's period as the world meets it) and the
//! IPC floor (a raw iceoryx2 round trip between this process and a `swarm ipc-pong`
//! child, with the same wait strategy and placement as the swarm), and for placement
//! `remote` the Zenoh floor (a ping-pong over Zenoh alone).

use anyhow::{anyhow, bail, Context, Result};
use contract::bench::IpcRoundTrip;
use hdrhistogram::Histogram;
use launch::{Placement, RunId};
use shared::scenario::Scenario;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use transport::wait::Wait;
use world::record::NullSink;

/// The in-process simulator's mean time per tick (us) over one pass.
#[derive(Debug, Clone, Copy)]
pub struct ComputeFloor {
    /// Wall-clock (what a lockstep tick's latency is compared with).
    pub wall_us: f64,
    /// The CPU time of the thread that ran it (what the swarm's CPU per agent-tick is
    /// compared with: the host's steal and preemption left out of both).
    pub cpu_us: f64,
}

/// The in-process simulator's mean time per tick for `s` (at most `max_ticks` ticks).
pub fn compute_floor(s: &Scenario, max_ticks: u64) -> ComputeFloor {
    let mut s = s.clone();
    s.ticks = s.ticks.min(max_ticks).max(1);
    // One untimed pass warms caches and the allocator.
    let mut warm = s.clone();
    warm.ticks = warm.ticks.min(50);
    let _ = world::sim::simulate(&warm, &mut NullSink);
    let (t0, cpu0) = (Instant::now(), transport::time::thread_cpu_ns());
    let _ = world::sim::simulate(&s, &mut NullSink);
    let cpu_ns = transport::time::thread_cpu_ns().saturating_sub(cpu0);
    let ticks = (s.ticks + 1) as f64;
    ComputeFloor {
        wall_us: t0.elapsed().as_secs_f64() * 1e6 / ticks,
        cpu_us: cpu_ns as f64 / 1e3 / ticks,
    }
}

/// How long the paced pass of [`paced_floor`] ticks, its bounds in ticks, and the longest
/// period it sleeps (a CPU idle that long is as idle as it gets; a 10 s period would
/// make the pass minutes long).
pub const PACED_FLOOR_WALL: Duration = Duration::from_millis(1500);
const PACED_FLOOR_TICKS: std::ops::RangeInclusive<u64> = 10..=1500;
const PACED_FLOOR_MAX_PERIOD_S: f64 = 0.1;

/// The in-process simulator's CPU time per tick (us) when it ticks at `s.dt` (at most
/// 100 ms), sleeping to each tick's start the way a realtime world does (`spin_start`
/// before it, then spinning: [`world::runtime::spin_start_for`] of the configuration's
/// wait), for about `wall`. Against [`compute_floor`]'s back-to-back pass this is what a
/// CPU left idle between ticks costs the same work on this machine, before any process
/// or IPC.
pub fn paced_floor(s: &Scenario, spin_start: Duration, wall: Duration) -> f64 {
    let period = s.dt.min(PACED_FLOOR_MAX_PERIOD_S);
    let dt_ns = (period * 1e9).round().max(1.0) as u64;
    let ticks = ((wall.as_secs_f64() / period).round() as u64)
        .clamp(*PACED_FLOOR_TICKS.start(), *PACED_FLOOR_TICKS.end());
    let mut s = s.clone();
    s.ticks = s.ticks.max(ticks + 50);
    let mut sim = world::sim::Sim::new(&s, None);
    // Untimed, back to back: the buffers grow in the first ticks.
    for _ in 0..50 {
        sim.tick(&mut NullSink);
    }
    let start_ns = transport::time::mono_ns() + dt_ns;
    let mut cpu_ns = 0;
    for k in 0..ticks {
        transport::time::sleep_until_ns_then_spin(start_ns + k * dt_ns, spin_start);
        let cpu0 = transport::time::thread_cpu_ns();
        sim.tick(&mut NullSink);
        cpu_ns += transport::time::thread_cpu_ns().saturating_sub(cpu0);
    }
    cpu_ns as f64 / 1e3 / ticks as f64
}

/// One measured round-trip distribution.
pub struct IpcFloor {
    pub wait: Wait,
    pub placement: String,
    pub rtt: Histogram<u64>,
}

impl IpcFloor {
    pub fn p50_us(&self) -> f64 {
        self.row().rtt_p50_us
    }
    /// Half the median round trip: the one-way floor.
    pub fn one_way_us(&self) -> f64 {
        self.p50_us() / 2.0
    }
    /// Its row in `bench.json`.
    pub fn row(&self) -> IpcRoundTrip {
        row(&self.wait.to_string(), &self.placement, &self.rtt)
    }
}

/// A round-trip distribution's row in `bench.json`.
fn row(wait: &str, placement: &str, rtt: &Histogram<u64>) -> IpcRoundTrip {
    let s = contract::bench::HistogramStats::of(rtt);
    IpcRoundTrip {
        wait: wait.into(),
        placement: placement.into(),
        round_trips: s.count,
        rtt_p50_us: s.p50_us,
        rtt_p90_us: s.p90_us,
        rtt_p99_us: s.p99_us,
        rtt_p999_us: s.p999_us,
        rtt_max_us: s.max_us,
        one_way_p50_us: s.p50_us / 2.0,
    }
}

/// A histogram of round trips (ns).
fn histogram(rtt_ns: impl IntoIterator<Item = u64>) -> Result<Histogram<u64>> {
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .map_err(|e| anyhow!("histogram: {e}"))?;
    for v in rtt_ns {
        h.saturating_record(v);
    }
    Ok(h)
}

/// The Zenoh floor of placement `remote`: a ping-pong of a 1 KiB message between two
/// `swarm-zenoh-floor` processes over loopback TCP, their sessions made as the links'
/// (`link::floor`); the row has wait `zenoh` and placement `remote`.
pub fn zenoh_floor(run_id: &RunId, round_trips: u64) -> Result<IpcRoundTrip> {
    let exe = launch::spawn::binary("swarm-zenoh-floor")?;
    let endpoint = launch::hosts::free_loopback_endpoint()
        .map_err(|e| anyhow!("finding a free loopback port: {e}"))?;
    let id = run_id.as_str();
    let rt = round_trips.to_string();
    let mut ping = Command::new(&exe)
        .args([
            "ping",
            "--listen",
            &endpoint,
            "--run-id",
            id,
            "--round-trips",
            &rt,
        ])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .context("starting the Zenoh floor's ping process")?;
    let mut pong = match Command::new(&exe)
        .args(["pong", "--connect", &endpoint, "--run-id", id])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
    {
        Ok(p) => p,
        Err(e) => {
            let _ = ping.kill();
            let _ = ping.wait();
            return Err(e).context("starting the Zenoh floor's pong process");
        }
    };
    let out = ping.wait_with_output();
    // The pong ends on the ping's stop, or on its own 20 s timeout; never left behind.
    let deadline = Instant::now() + Duration::from_secs(3);
    while matches!(pong.try_wait(), Ok(None)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = pong.kill();
    let _ = pong.wait();
    let out = out.context("waiting for the Zenoh floor's ping process")?;
    if !out.status.success() {
        bail!(
            "the Zenoh floor's ping process {}",
            launch::describe(out.status)
        );
    }
    let rtt: Vec<u64> =
        serde_json::from_slice(&out.stdout).context("reading the Zenoh floor's round trips")?;
    Ok(row("zenoh", "remote", &histogram(rtt)?))
}

/// Measure the round trip with `wait` under `placement` (ping where the world goes,
/// pong where the agents go). `run_id` must be unused; its files are removed after.
pub fn ipc_floor(
    run_id: &RunId,
    wait: Wait,
    placement: &Placement,
    round_trips: u64,
) -> Result<IpcFloor> {
    let exe = std::env::current_exe().context("locating the swarm executable")?;
    let mut cmd = Command::new(exe);
    let wait_arg = wait.to_string();
    cmd.args(["ipc-pong", "--run-id", run_id.as_str(), "--wait", &wait_arg])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    if let Some(c) = &placement.agents {
        cmd.args(["--cpus", c]);
    }
    let mut child = cmd
        .spawn()
        .context("starting the IPC floor's pong process")?;
    // The CPUs this thread had, given back after the ping: the probe starts a thread on
    // each of them, and `auto` counts them.
    let before = transport::time::allowed_cpus()?;
    if let Some(c) = &placement.world {
        transport::time::pin(&transport::time::parse_cpus(c)?)?;
    }
    let result = transport::floor::ping(
        run_id.as_str(),
        wait,
        round_trips / 10 + 10,
        round_trips,
        Duration::from_secs(20),
    );
    transport::time::pin(&before)?;
    // The pong ends on the stop sample; make sure of it.
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut ended = false;
    while Instant::now() < deadline {
        if child.try_wait()?.is_some() {
            ended = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    if !ended {
        let _ = child.kill();
        let _ = child.wait();
    }
    let _ = transport::clean::clean_run(run_id.as_str());
    Ok(IpcFloor {
        wait,
        placement: placement.name.clone(),
        rtt: histogram(result?)?,
    })
}

/// `swarm ipc-pong`: the peer process of the IPC floor.
pub fn pong(a: &crate::cli::IpcPongArgs) -> crate::CmdResult {
    transport::signals::install();
    transport::node::quiet_iceoryx();
    if let Some(c) = &a.cpus {
        transport::time::pin(&transport::time::parse_cpus(c).map_err(crate::Failure::bad_input)?)?;
    }
    transport::floor::pong(a.run_id.as_str(), a.wait, Duration::from_secs(20))?;
    Ok(crate::exit::OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paced_floor_ticks_at_the_period_and_times_the_ticks_alone() {
        let mut s = shared::scenario::grow::lattice(24, 1.0);
        s.dt = 0.004;
        // 0.2 s at 4 ms: 50 ticks, the sleeps between them not counted.
        let t0 = Instant::now();
        let us = paced_floor(&s, Duration::ZERO, Duration::from_millis(200));
        let wall = t0.elapsed();
        assert!(
            wall >= Duration::from_millis(196),
            "ticked faster than the period: {wall:?}"
        );
        assert!(us > 0.0 && us < 4_000.0, "CPU per tick {us} us");
        // Below 10 ticks' worth it still ticks 10 times.
        let t0 = Instant::now();
        let _ = paced_floor(&s, Duration::ZERO, Duration::from_millis(1));
        let wall = t0.elapsed();
        assert!(wall >= Duration::from_millis(9 * 4), "{wall:?}");
        // A period of 10 s sleeps 100 ms: 0.2 s is two ticks' worth, ten are ticked.
        s.dt = 10.0;
        let t0 = Instant::now();
        let us = paced_floor(&s, Duration::ZERO, Duration::from_millis(200));
        let wall = t0.elapsed();
        assert!(us > 0.0, "{us}");
        assert!(
            wall >= Duration::from_millis(900) && wall < Duration::from_secs(5),
            "{wall:?}"
        );
    }
}
