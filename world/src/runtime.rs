//! The world loop: owns the true state, publishes perceptions (the sensing filter
//! applied), collects commands, integrates, detects contacts and records the run.
//! Lockstep waits for every command; realtime ticks on the wall clock and holds the
//! last command of an agent that missed its deadline.

use crate::behind::Behind;
use crate::core::{CommandRules, Offer, TickCore};
use crate::monitor::SafetyReport;
use crate::ports::{StatePort, WorldPorts};
use crate::publish::{publish_plan, Prepared, Unit};
use crate::record::RunSink;
use anyhow::{anyhow, bail, Context, Result};
use contract::events::Event;
use contract::names::ServiceNames;
use contract::progress::{Progress, Ready};
use contract::summary::Summary;
use contract::wire::{Clock, Command, Reference};
use iceoryx2::prelude::{CallbackProgression, PortFactory};
use iceoryx2::service::dynamic_config::publish_subscribe::PublisherDetails;
use shared::control::RefState;
use shared::scenario::Scenario;
use shared::Vec3;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use transport::services::REFERENCE_LEAD;
use transport::time::mono_ns;
use transport::wait::{Wait, Waited, Waiter};

use crate::record::RunWriter;

/// The safety filter's report carried by a command.
fn report_of(c: &Command) -> SafetyReport {
    SafetyReport {
        correction: c.correction,
        active: u32::from(c.active),
        infeasible: c.infeasible != 0,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_world_spins_into_fast_ticks_and_into_paced_ones_and_sleeps_into_the_rest() {
        use super::{spin_start_for, Duration, Wait};
        use transport::wait::PACED_LEAD;
        let paced = Wait::Paced {
            lead: Duration::from_micros(120),
        };
        assert_eq!(spin_start_for(paced, 0.01), Duration::from_micros(120));
        assert_eq!(spin_start_for(Wait::Block, 0.001), PACED_LEAD);
        assert_eq!(spin_start_for(Wait::Block, 0.002), PACED_LEAD);
        assert_eq!(spin_start_for(Wait::Block, 0.0025), Duration::ZERO);
        assert_eq!(spin_start_for(Wait::Spin, 0.01), Duration::ZERO);
    }
}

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
    /// Agents that share one process, as contiguous id ranges: such a process listens on
    /// the wake event of its first agent, so it is woken once a tick, not once an agent,
    /// and reads the group's one perception sample (or, behind host 0's link, each
    /// agent's own). Agents in no range run alone.
    pub hosts: Vec<std::ops::RangeInclusive<u32>>,
    /// The agents of processes outside the runtime (`swarm run --external`).
    pub external: Vec<u32>,
    /// Realtime: sleep until this long before a tick is due, then spin to its start
    /// (0: sleep to the start).
    pub spin_start: Duration,
    /// Publish the state for viewers (`swarm-viewer`) on the run's state service.
    pub state: bool,
    /// The process's scheduling (`--rt-priority`, `--mlock`), for the summary.
    pub rt: transport::rt::InForce,
}

/// Hooks for the latency benchmark; the default does nothing.
pub trait TickObserver {
    /// A command of the current tick arrived at `recv_ns`.
    fn on_command(&mut self, _cmd: &Command, _recv_ns: u64) {}
    /// A command of an earlier tick arrived at `recv_ns` (after its deadline).
    fn on_late_command(&mut self, _cmd: &Command, _recv_ns: u64) {}
    /// Tick `tick` begins: the world's work of the previous one ended at
    /// `previous_end_ns` (none before the first), and it came out of its wait for this
    /// one's start at `woke_ns`.
    fn on_tick_start(&mut self, _tick: u64, _previous_end_ns: Option<u64>, _woke_ns: u64) {}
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

/// The outcome of a world run.
pub struct WorldOutcome {
    pub summary: Summary,
    pub interrupted: bool,
}

/// How long before a realtime tick of `dt_s` is due the world wakes and spins, unless
/// told otherwise (`swarm-world --spin-start-us`): the lead of `paced`; for the other
/// waits `paced`'s default lead where ticks are fast (`launch::auto::FAST_TICK_S`: there
/// a timer wake-up's lateness is a large share of the period), else none (it sleeps to
/// the tick's start).
pub fn spin_start_for(wait: Wait, dt_s: f64) -> Duration {
    match wait {
        Wait::Paced { lead } => lead,
        _ if dt_s <= launch::auto::FAST_TICK_S => transport::wait::PACED_LEAD,
        _ => Duration::ZERO,
    }
}

pub fn run(s: &WorldSettings, observer: &mut dyn TickObserver) -> Result<WorldOutcome> {
    let sc = &s.scenario;
    let n = sc.n();
    let names = ServiceNames::new(&s.run_id);
    let mut ports = WorldPorts::create(&s.run_id, &names, n, &s.hosts, &s.external)?;
    let mut state = if s.state {
        Some(StatePort::create(&ports.node, &names, n)?)
    } else {
        None
    };
    tracing::info!(agents = n, mode = s.mode.name(), wait = %s.wait, "services created; waiting for peers");
    if s.progress {
        let ready = Ready {
            ready_services: ports.services() as u64,
        };
        let mut o = std::io::stdout().lock();
        let _ = writeln!(o, "{}", ready.to_line());
        let _ = o.flush();
    }
    let mut writer = RunWriter::create(&s.out, sc)?;
    ports.wait_for_peers(s.start_timeout)?;
    tracing::info!("all peers connected");
    let waiter = Waiter::new(s.wait, ports.wake.take().expect("listener present"));
    let notify = s.wait.needs_notify();
    let rules = CommandRules {
        max_command: s.max_command,
        watchdog_ticks: match (s.mode, s.watchdog) {
            (Mode::Realtime, Some(wd)) => Some((wd.as_secs_f64() / sc.dt).ceil() as u64),
            _ => None,
        },
        brake_tau: s.brake_tau,
    };
    let mut core = TickCore::new(sc, rules);
    let plan = publish_plan(n, &s.hosts);
    // Each tick's perceptions are written as soon as its state is known (tick 0's now,
    // every later one's right after the integration before it) and sent at its start.
    let mut next = Prepared::default();
    prepare(&ports, &mut core, &plan, 0, sc.time(0), &mut next)?;
    let mut references = References::default();
    let dt_ns = (sc.dt * 1e9).round() as u64;
    let start_wall = Instant::now();
    let mut interrupted = None::<String>;
    let mut last_progress = Instant::now();
    let mut completed: Option<u64> = None;
    let stopped = |when: &str, tick: u64| {
        let sig = transport::signals::received().unwrap_or(15);
        format!("{} {when} tick {tick}", transport::signals::name(sig))
    };

    // Tick 0's reference before the clock starts: the navigator publishes a few ticks
    // ahead of every clock sample, so later ticks find theirs already here.
    send_clock(&ports, 0, sc.ticks, false, notify)?;
    let start_deadline = mono_ns() + s.start_timeout.as_nanos() as u64;
    match waiter.wait(Some(start_deadline), || references.take(&ports, 0))? {
        Waited::Got(_) => {}
        Waited::Timeout => bail!(
            "no reference for tick 0 from the navigator within {:.0} s",
            s.start_timeout.as_secs_f64()
        ),
        Waited::Stopped => interrupted = Some(stopped("before", 0)),
    }
    // Realtime ticks start on multiples of the period on CLOCK_MONOTONIC, which is where
    // `swarm bench`'s machine probe times its own wake-ups (`spin_start_for` before them).
    let start_ns = (mono_ns() + 2_000_000).next_multiple_of(dt_ns.max(1));
    let realtime = s.mode == Mode::Realtime;
    let mut ticks_skipped = 0u64;
    let mut behind = Behind::default();
    // Set when the world stops a run it cannot hold (`crate::behind`): `interrupted`
    // holds why, and the world fails once the run folder is written.
    let mut cannot_hold = false;
    // When the world's work of the previous tick was done.
    let mut previous_end_ns: Option<u64> = None;
    let cpu_times = transport::steal::CpuTimes::read();

    for tick in 0..=sc.ticks {
        if interrupted.is_some() {
            break;
        }
        let t = sc.time(tick);
        let tick_start = match s.mode {
            Mode::Realtime => {
                let due = start_ns + tick * dt_ns;
                transport::time::sleep_until_ns_then_spin(due, s.spin_start);
                due
            }
            Mode::Lockstep => mono_ns(),
        };
        let woke_ns = mono_ns();
        observer.on_tick_start(tick, previous_end_ns, woke_ns);
        if transport::signals::stop_requested() {
            interrupted = Some(stopped("before", tick));
            break;
        }
        // Realtime: a tick begun more than a period late has no window left for the
        // agents; skip its exchange (every agent's command held) to catch up.
        let late_ns = match s.mode {
            Mode::Realtime => woke_ns.saturating_sub(tick_start),
            Mode::Lockstep => 0,
        };
        let skip = late_ns > dt_ns;
        // The navigator is woken when its references run low: in lockstep before the
        // world waits for this tick's; in realtime, where it runs ticks ahead, once the
        // perceptions are out (woken before, it can take the world's CPU from it just as
        // the tick begins).
        let wake_navigator = !skip && notify && references.runs_low(tick, sc.ticks);
        if !skip {
            send_clock(&ports, tick, sc.ticks, false, wake_navigator && !realtime)?;
        }
        // This tick's reference: lockstep waits for it; realtime holds the last one
        // while the navigator is late (it is normally published ticks ahead).
        let reference = match s.mode {
            Mode::Lockstep => match waiter.wait(None, || references.take(&ports, tick))? {
                Waited::Got(r) => r,
                _ => {
                    interrupted = Some(stopped("during", tick));
                    break;
                }
            },
            Mode::Realtime => references.take_or_hold(&ports, tick)?.unwrap_or_else(|| {
                // Only when the navigator never delivered one (tick 0 is waited for).
                sc.trajectory.eval(t).into_wire(tick)
            }),
        };
        if next.tick() != Some(tick) {
            bail!("the perceptions of tick {tick} were not written");
        }
        let (published_ns, complete_ns) = if skip {
            let late_ms = late_ns as f64 / 1e6;
            if behind.in_a_row() == 0 {
                tracing::warn!(
                    tick,
                    late_ms,
                    "the world is more than a tick behind: skipping"
                );
            }
            if let Some((skipping, in_a_row)) = behind.skipped(woke_ns) {
                // This tick is closed as any skipped one; the loop ends before the next.
                interrupted = Some(crate::behind::cannot_hold(sc.dt, n, skipping, in_a_row));
                cannot_hold = true;
            }
            ticks_skipped += 1;
            writer.event(&Event::TickSkipped { tick, t, late_ms });
            core.miss_unanswered();
            // Its perceptions go back unsent.
            next.release();
            (mono_ns(), None)
        } else {
            behind.caught_up();
            let published_ns = next.send(&ports, &reference, tick_start, notify)?;
            if wake_navigator && realtime {
                let _ = ports.navigator_wake.notify();
            }

            // Collect the commands of this tick.
            let mut complete_ns = None;
            let deadline = match s.mode {
                Mode::Realtime => Some(tick_start + dt_ns),
                Mode::Lockstep => None,
            };
            let outcome = waiter.wait(deadline, || {
                // Agents alone and host 0's link: a sample per command.
                while let Some(sample) = ports.commands.receive()? {
                    let speaker = sample.header().publisher_id().value();
                    let recv = mono_ns();
                    offer(&mut core, &ports, observer, sample.payload(), speaker, recv);
                    if core.all_answered() {
                        complete_ns = Some(recv);
                        return Ok(Some(()));
                    }
                }
                // The swarm's own agent processes: a sample per process and tick.
                while let Some(sample) = ports.group_commands.receive()? {
                    let speaker = sample.header().publisher_id().value();
                    let recv = mono_ns();
                    for c in sample.payload() {
                        offer(&mut core, &ports, observer, c, speaker, recv);
                    }
                    if core.all_answered() {
                        complete_ns = Some(recv);
                        return Ok(Some(()));
                    }
                }
                Ok(None)
            })?;
            match outcome {
                Waited::Got(()) => {}
                Waited::Stopped => {
                    interrupted = Some(stopped("during", tick));
                    break;
                }
                Waited::Timeout => core.miss_unanswered(),
            }
            (published_ns, complete_ns)
        };
        observer.on_tick(tick, tick_start, published_ns, complete_ns);
        core.close(&reference.state(), &mut writer);
        writer.tick_done(tick);
        if let Some(state) = state.as_mut() {
            state.offer(&core, tick, t, sc.ticks, &reference);
        }
        completed = Some(tick);
        if s.progress && last_progress.elapsed() >= Duration::from_millis(500) {
            last_progress = Instant::now();
            let p = Progress {
                tick,
                ticks: sc.ticks,
                misses: core.slots.iter().map(|a| a.misses).sum(),
                min_distance: core.monitor.min.map(|m| m.0),
                contacts: core.monitor.collisions,
                rejected: core.rejected,
                start_ns,
            };
            let mut o = std::io::stdout().lock();
            let _ = writeln!(o, "{}", p.to_line());
            let _ = o.flush();
        }
        core.step();
        if tick < sc.ticks && interrupted.is_none() {
            prepare(
                &ports,
                &mut core,
                &plan,
                tick + 1,
                sc.time(tick + 1),
                &mut next,
            )?;
        }
        previous_end_ns = Some(mono_ns());
    }

    // Tell everyone the run is over.
    let last = completed.unwrap_or(0);
    let _ = send_clock(&ports, last, sc.ticks, true, true);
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
    let mut summary = core.monitor.summary(sc, s.mode.name());
    summary.wall_seconds = start_wall.elapsed().as_secs_f64();
    let misses = core.misses();
    summary.deadline_misses = Some(misses.iter().sum());
    summary.deadline_misses_per_agent = Some(misses);
    if s.mode == Mode::Realtime {
        summary.ticks_skipped = Some(ticks_skipped);
    }
    summary.rejected_commands = Some(core.rejected);
    summary.interrupted = Some(interrupted.is_some());
    summary.interrupt_reason = interrupted.clone();
    if s.mode == Mode::Realtime {
        summary.steal_percent = transport::steal::steal_percent_since(cpu_times);
    }
    let fifo = s.rt.fifo_priority;
    summary.realtime_scheduling = Some(if fifo.is_some() { "fifo" } else { "none" }.into());
    summary.rt_priorities = fifo.map(|world| transport::rt::RtPriorities {
        world,
        ..transport::rt::PRIORITIES
    });
    summary.memory_locked = fifo.map(|_| s.rt.memory_locked);
    summary.wait = Some(s.wait.to_string());
    tracing::info!(
        late = core.late,
        held_references = references.held,
        "run finished"
    );
    if let Some(state) = &state {
        state.report(completed.map_or(0, |k| k + 1));
    }
    writer
        .finish(&summary)
        .context("finishing the run folder")?;
    match interrupted {
        // Everything is written; the run failed.
        Some(reason) if cannot_hold => bail!(reason),
        _ => Ok(WorldOutcome {
            summary,
            interrupted: interrupted.is_some(),
        }),
    }
}

/// Begin `tick` at time `t` in `core` (the sensing filter on its state) and write its
/// perceptions `into` the run's buffer.
fn prepare(
    ports: &WorldPorts,
    core: &mut TickCore,
    plan: &[Unit],
    tick: u64,
    t: f64,
    into: &mut Prepared,
) -> Result<()> {
    core.perceive_pairs(tick, t);
    into.write(ports, core, plan)
}

/// Judge command `c` from publisher `speaker`, received at `recv` (the latency benchmark
/// sees every command that answers the tick).
fn offer(
    core: &mut TickCore,
    ports: &WorldPorts,
    observer: &mut dyn TickObserver,
    c: &Command,
    speaker: u128,
    recv: u64,
) {
    let mut connected = |p| command_publisher_connected(ports, p);
    match core.offer_from(c.agent, speaker, c.tick, c.u, report_of(c), &mut connected) {
        Offer::Used | Offer::Rejected(_) => observer.on_command(c, recv),
        Offer::Late => observer.on_late_command(c, recv),
        Offer::Refused(_) | Offer::Duplicate => {}
    }
}

/// Is publisher `id` (the raw value of an iceoryx2 `UniquePublisherId`) still connected to
/// the commands or the group commands service? A publisher that was dropped is gone at once; one of a killed process when
/// the first node is created or service opened after its death (iceoryx2 cleans dead
/// nodes then: a restarted agent does both before it publishes).
fn command_publisher_connected(ports: &WorldPorts, id: u128) -> bool {
    has_publisher(id, |f| {
        ports.commands_service.dynamic_config().list_publishers(f);
    }) || has_publisher(id, |f| {
        ports
            .group_commands_service
            .dynamic_config()
            .list_publishers(f);
    })
}

/// Does `list` (a service's `list_publishers`) name publisher `id`?
fn has_publisher(
    id: u128,
    list: impl FnOnce(&mut dyn FnMut(&PublisherDetails) -> CallbackProgression),
) -> bool {
    let mut found = false;
    list(&mut |p: &PublisherDetails| {
        found = p.publisher_id.value() == id;
        if found {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    found
}

/// Publish the clock (and wake the navigator if `wake_navigator`).
fn send_clock(
    ports: &WorldPorts,
    tick: u64,
    last_tick: u64,
    stop: bool,
    wake_navigator: bool,
) -> Result<()> {
    ports.clock.send_copy(Clock {
        tick,
        last_tick,
        stop: u32::from(stop),
        _reserved: 0,
    })?;
    if wake_navigator {
        let _ = ports.navigator_wake.notify();
    }
    Ok(())
}

/// The navigator's references as they arrive (it publishes ticks ahead, a batch each time
/// it is woken).
#[derive(Default)]
struct References {
    ahead: BTreeMap<u64, Reference>,
    last: Option<Reference>,
    /// The furthest tick a reference arrived for.
    newest: Option<u64>,
    /// Ticks that went out with an earlier tick's reference (a late navigator).
    held: u64,
}

impl References {
    fn drain(&mut self, ports: &WorldPorts, tick: u64) -> Result<()> {
        while let Some(sample) = ports.reference.receive()? {
            let r = *sample.payload();
            self.newest = self.newest.max(Some(r.tick));
            if r.tick >= tick {
                self.ahead.insert(r.tick, r);
            }
        }
        Ok(())
    }

    /// Whether the navigator should be woken at `tick` (of `last_tick`): fewer than
    /// [`REFERENCE_LEAD`] ticks of references lie ahead.
    fn runs_low(&self, tick: u64, last_tick: u64) -> bool {
        self.newest
            .is_none_or(|t| t < (tick + REFERENCE_LEAD).min(last_tick))
    }

    /// The reference of `tick`, if it is here.
    fn take(&mut self, ports: &WorldPorts, tick: u64) -> Result<Option<Reference>> {
        if self.last.is_some_and(|l| l.tick == tick) {
            return Ok(self.last);
        }
        self.drain(ports, tick)?;
        self.ahead.retain(|&k, _| k >= tick);
        let r = self.ahead.remove(&tick);
        if r.is_some() {
            self.last = r;
        }
        Ok(r)
    }

    /// The reference of `tick`, or else the last one there was.
    fn take_or_hold(&mut self, ports: &WorldPorts, tick: u64) -> Result<Option<Reference>> {
        if let Some(r) = self.take(ports, tick)? {
            return Ok(Some(r));
        }
        if self.held == 0 || self.last.is_some_and(|l| l.tick + 1 == tick) {
            tracing::warn!(tick, last = ?self.last.map(|l| l.tick), "no reference for this tick yet; holding the last one");
        }
        self.held += 1;
        Ok(self.last)
    }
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

trait State {
    fn state(&self) -> RefState;
}

impl State for Reference {
    fn state(&self) -> RefState {
        RefState {
            x: Vec3::from(self.x),
            v: Vec3::from(self.v),
            f: Vec3::from(self.f),
        }
    }
}
