//! The world loop: owns the true state, publishes perceptions (the sensing filter
//! applied), collects commands, integrates, detects contacts and records the run.
//! Lockstep waits for every command; realtime ticks on the wall clock and holds the
//! last command of an agent that missed its deadline.

use crate::ports::WorldPorts;
use anyhow::{anyhow, Context, Result};
use shared::control::{step, RefState};
use contract::events::Event;
use contract::summary::Summary;
use contract::names::ServiceNames;
use shared::neighbours::Perception;
use contract::run_folder::TickRecord;
use crate::record::RunSink;
use shared::scenario::Scenario;
use contract::wire::{Clock, Command, NeighbourSample, PerceptionHeader, Reference};
use shared::Vec3;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use transport::time::mono_ns;
use transport::wait::{Wait, Waited, Waiter};

use crate::record::RunWriter;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Lockstep,
    Realtime,
}

impl std::str::FromStr for Mode {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            o => Err(anyhow!("unknown mode `{o}` (lockstep or realtime)")),
        }
    }
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// Validated settings of one world run.
pub struct WorldSettings {
    pub run_id: String,
    pub scenario: Scenario,
    pub out: PathBuf,
    pub mode: Mode,
    pub wait: Wait,
    pub start_timeout: Duration,
    pub progress: bool,
    /// Realtime: an agent without a valid command for this long gets the failsafe.
    pub watchdog: Option<Duration>,
    /// Failsafe braking `u = -v / tau`.
    pub brake_tau: f64,
    /// A command with `|u|` above this is rejected as absurd.
    pub max_command: f64,
}

/// Hooks for the latency benchmark; the default does nothing.
pub trait TickObserver {
    /// A command of the current tick arrived at `recv_ns`.
    fn on_command(&mut self, _cmd: &Command, _recv_ns: u64) {}
    /// Tick done: scheduled/actual start, last perception sent, last command in.
    fn on_tick(
        &mut self,
        _tick: u64,
        _start_ns: u64,
        _published_ns: u64,
        _complete_ns: Option<u64>,
    ) {
    }
}

pub struct NoObserver;
impl TickObserver for NoObserver {}

/// Why a command was not used.
fn validate(c: &Command, dims: usize, max: f64) -> Result<Vec3, String> {
    let u = Vec3::from(c.u);
    if !u.iter().all(|x| x.is_finite()) {
        return Err(format!("non-finite command {:?}", c.u));
    }
    if u.norm() > max {
        return Err(format!("absurd command |u| = {:e} > {max:e}", u.norm()));
    }
    if dims == 2 && u.z != 0.0 {
        return Err(format!("non-zero z = {} in a 2-D run", u.z));
    }
    Ok(u)
}

/// The outcome of a world run.
pub struct WorldOutcome {
    pub summary: Summary,
    pub interrupted: bool,
}

pub fn run(s: &WorldSettings, observer: &mut dyn TickObserver) -> Result<WorldOutcome> {
    let sc = &s.scenario;
    let n = sc.n();
    let names = ServiceNames::new(&s.run_id);
    let mut ports = WorldPorts::create(&s.run_id, &names, n)?;
    tracing::info!(agents = n, mode = s.mode.name(), wait = %s.wait, "services created; waiting for peers");
    let mut writer = RunWriter::create(&s.out, sc)?;
    ports.wait_for_peers(s.start_timeout)?;
    tracing::info!("all peers connected");
    let waiter = Waiter::new(s.wait, ports.wake.take().expect("listener present"));
    let notify = s.wait.needs_notify();

    let mut x = sc.positions.clone();
    let mut v = sc.velocities.clone();
    let mut u = vec![Vec3::zeros(); n];
    let mut held = vec![Vec3::zeros(); n];
    let mut got: Vec<bool> = vec![false; n];
    let mut last_valid_tick: Vec<Option<u64>> = vec![None; n];
    let mut lost = vec![false; n];
    let mut lost_since = vec![0u64; n];
    let mut misses = vec![0u64; n];
    let mut rejected = 0u64;
    let mut late = 0u64;
    let mut refs: BTreeMap<u64, Reference> = BTreeMap::new();
    let mut last_ref: Option<Reference> = None;
    let mut perception = Perception::default();
    let mut monitor =
        crate::monitor::Monitor::new(sc.params, sc.offsets.clone(), sc.record_every, sc.ticks);
    let dt_ns = (sc.dt * 1e9).round() as u64;
    let start_wall = Instant::now();
    let start_ns = mono_ns() + 2_000_000;
    let mut interrupted = None::<String>;
    let mut last_progress = Instant::now();
    let mut completed: Option<u64> = None;

    'ticks: for tick in 0..=sc.ticks {
        let t = sc.time(tick);
        let tick_start = match s.mode {
            Mode::Realtime => {
                let due = start_ns + tick * dt_ns;
                transport::time::sleep_until_ns(due);
                due
            }
            Mode::Lockstep => mono_ns(),
        };
        if transport::signals::stop_requested() {
            interrupted = Some(format!(
                "{} before tick {tick}",
                transport::signals::name(transport::signals::received().unwrap_or(15))
            ));
            break 'ticks;
        }
        ports
            .clock
            .send_copy(Clock {
                tick,
                last_tick: sc.ticks,
                stop: 0,
                _reserved: 0,
            })
            .map_err(|e| anyhow!("clock: {e:?}"))?;
        if notify {
            let _ = ports.navigator_wake.notify();
        }
        // The sensing filter, then one perception per agent straight into shared memory.
        perception.update(&x, &v, sc.params.r_sense);
        let mut published_ns = 0;
        for (i, a) in ports.agents.iter().enumerate() {
            let list = &perception.lists[i];
            let mut sample = a
                .publisher
                .loan_slice_uninit(list.len())
                .map_err(|e| anyhow!("loaning perception of agent {i}: {e:?}"))?;
            published_ns = mono_ns();
            *sample.user_header_mut() = PerceptionHeader {
                tick,
                agent: i as u32,
                neighbours: list.len() as u32,
                x: x[i].into(),
                v: v[i].into(),
                published_ns,
                tick_start_ns: tick_start,
            };
            let sample = sample.write_from_fn(|k| {
                let nb = &list[k];
                NeighbourSample {
                    id: nb.id,
                    _reserved: 0,
                    rel_x: nb.rel_x.into(),
                    rel_v: nb.rel_v.into(),
                }
            });
            sample
                .send()
                .map_err(|e| anyhow!("sending perception of agent {i}: {e:?}"))?;
            if notify {
                let _ = a.wake.notify();
            }
        }

        // Collect the commands of this tick.
        got.iter_mut().for_each(|g| *g = false);
        let mut count = 0usize;
        let mut complete_ns = None;
        let deadline = match s.mode {
            Mode::Realtime => Some(tick_start + dt_ns),
            Mode::Lockstep => None,
        };
        let outcome = waiter.wait(deadline, || {
            while let Some(sample) = ports.commands.receive().map_err(|e| anyhow!("receiving commands: {e:?}"))? {
                let c = *sample.payload();
                let recv = mono_ns();
                let id = c.agent as usize;
                if id >= n {
                    rejected += 1;
                    monitor.push_event(Event::RejectedCommand { tick, t, agent: c.agent, reason: format!("unknown agent id {}", c.agent) });
                    continue;
                }
                if c.tick < tick {
                    late += 1;
                    continue;
                }
                if c.tick > tick {
                    rejected += 1;
                    monitor.push_event(Event::RejectedCommand { tick, t, agent: c.agent, reason: format!("command for future tick {}", c.tick) });
                    continue;
                }
                if got[id] {
                    continue;
                }
                got[id] = true;
                count += 1;
                observer.on_command(&c, recv);
                match validate(&c, sc.dimensions, s.max_command) {
                    Ok(cmd) => {
                        u[id] = cmd;
                        held[id] = cmd;
                        last_valid_tick[id] = Some(tick);
                    }
                    Err(reason) => {
                        rejected += 1;
                        tracing::warn!(agent = id, tick, %reason, "command rejected; holding the last valid one");
                        monitor.push_event(Event::RejectedCommand { tick, t, agent: c.agent, reason });
                        u[id] = held[id];
                    }
                }
                if count == n {
                    complete_ns = Some(recv);
                    return Ok(Some(()));
                }
            }
            Ok(None)
        })?;
        match outcome {
            Waited::Got(()) => {}
            Waited::Stopped => {
                interrupted = Some(format!(
                    "{} during tick {tick}",
                    transport::signals::name(transport::signals::received().unwrap_or(15))
                ));
                break 'ticks;
            }
            Waited::Timeout => {
                for i in (0..n).filter(|&i| !got[i]) {
                    misses[i] += 1;
                    u[i] = held[i];
                    monitor.push_event(Event::DeadlineMiss {
                        tick,
                        t,
                        agent: i as u32,
                    });
                }
            }
        }
        // Watchdog: braking failsafe for agents without a valid command for too long.
        if let (Mode::Realtime, Some(wd)) = (s.mode, s.watchdog) {
            let limit = (wd.as_secs_f64() / sc.dt).ceil() as u64;
            for i in 0..n {
                let silent = tick - last_valid_tick[i].unwrap_or(0);
                let valid_now = last_valid_tick[i] == Some(tick);
                if !lost[i] && !valid_now && silent >= limit {
                    lost[i] = true;
                    lost_since[i] = tick;
                    tracing::warn!(agent = i, tick, "agent lost: failsafe braking");
                    monitor.push_event(Event::AgentLost {
                        tick,
                        t,
                        agent: i as u32,
                    });
                } else if lost[i] && valid_now {
                    lost[i] = false;
                    monitor.push_event(Event::AgentRecovered {
                        tick,
                        t,
                        agent: i as u32,
                        lost_ticks: tick - lost_since[i],
                    });
                }
                if lost[i] {
                    u[i] = -v[i] / s.brake_tau;
                }
            }
        }
        observer.on_tick(tick, tick_start, published_ns, complete_ns);

        // The reference of this tick (the agents have used it; it is here by now).
        let mut pause = Duration::from_micros(20);
        let r = loop {
            while let Some(sample) = ports
                .reference
                .receive()
                .map_err(|e| anyhow!("receiving reference: {e:?}"))?
            {
                let r = *sample.payload();
                if r.tick >= tick {
                    refs.insert(r.tick, r);
                }
            }
            if let Some(r) = refs.remove(&tick) {
                break Some(r);
            }
            if s.mode == Mode::Realtime && mono_ns() >= tick_start + dt_ns {
                break None;
            }
            if transport::signals::stop_requested() {
                interrupted = Some(format!(
                    "{} during tick {tick}",
                    transport::signals::name(transport::signals::received().unwrap_or(15))
                ));
                break 'ticks;
            }
            std::thread::sleep(pause);
            // Back off: hundreds of processes polling every 20 us for a late reference
            // starve the navigator that would publish it.
            pause = (pause * 2).min(Duration::from_millis(1));
        };
        refs.retain(|&k, _| k > tick);
        let r = match r.or(last_ref) {
            Some(r) => r,
            None => sc.trajectory.eval(t).into_wire(tick),
        };
        last_ref = Some(r);
        let rs = RefState {
            x: Vec3::from(r.x),
            v: Vec3::from(r.v),
            f: Vec3::from(r.f),
        };

        if let Some(m) = monitor.observe(tick, t, &x, &v, &rs, &perception) {
            writer.record(&TickRecord {
                tick,
                t,
                x: &x,
                v: &v,
                u: &u,
                reference: &rs,
                metrics: &m,
            });
        }
        for e in monitor.drain_events() {
            writer.event(&e);
        }
        writer.tick_done(tick);
        completed = Some(tick);
        if s.progress && last_progress.elapsed() >= Duration::from_millis(500) {
            last_progress = Instant::now();
            let total: u64 = misses.iter().sum();
            let md = monitor.min.map_or(f64::INFINITY, |m| m.0);
            let mut o = std::io::stdout().lock();
            let _ = writeln!(
                o,
                "{}",
                contract::progress::Progress {
                    tick,
                    ticks: sc.ticks,
                    misses: total,
                    min_distance: Some(md).filter(|d| d.is_finite()),
                    contacts: monitor.collisions,
                    rejected,
                    start_ns,
                }
                .to_line()
            );
            let _ = o.flush();
        }
        if tick < sc.ticks {
            for i in 0..n {
                step(&mut x[i], &mut v[i], u[i], sc.dt);
            }
        }
    }

    // Tell everyone the run is over.
    let last = completed.unwrap_or(0);
    let _ = ports.clock.send_copy(Clock {
        tick: last,
        last_tick: sc.ticks,
        stop: 1,
        _reserved: 0,
    });
    let _ = ports.navigator_wake.notify();
    for a in &ports.agents {
        let _ = a.wake.notify();
    }
    if let Some(reason) = &interrupted {
        tracing::warn!(%reason, "run interrupted");
        writer.event(&Event::Interrupted {
            tick: last,
            t: sc.time(last),
            reason: reason.clone(),
        });
    }
    let mut summary = monitor.summary(sc, s.mode.name());
    summary.wall_seconds = start_wall.elapsed().as_secs_f64();
    summary.deadline_misses = Some(misses.iter().sum());
    summary.deadline_misses_per_agent = Some(misses);
    summary.rejected_commands = Some(rejected);
    summary.interrupted = Some(interrupted.is_some());
    summary.interrupt_reason = interrupted.clone();
    tracing::info!(late, "run finished");
    writer
        .finish(&summary)
        .context("finishing the run folder")?;
    Ok(WorldOutcome {
        summary,
        interrupted: interrupted.is_some(),
    })
}

/// Wire form of a reference computed locally (only when the navigator sent none).
trait IntoWire {
    fn into_wire(self, tick: u64) -> Reference;
}

impl IntoWire for RefState {
    fn into_wire(self, tick: u64) -> Reference {
        Reference {
            tick,
            x: self.x.into(),
            v: self.v.into(),
            f: self.f.into(),
        }
    }
}
