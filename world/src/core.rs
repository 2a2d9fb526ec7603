//! The tick core: one tick of the world, the same code in the in-process simulator
//! and in the world process, so a lockstep run equals the simulation by construction.
//!
//! A tick is: [`TickCore::perceive`] (the sensing filter on the current state) ->
//! [`TickCore::offer`] each command (validation, rejection reasons) ->
//! [`TickCore::miss_unanswered`] at a realtime deadline -> [`TickCore::close`] (the
//! watchdog, the monitor, the records) -> [`TickCore::step`] (integration). The
//! simulator and the world differ only in how commands arrive and how time passes.

use crate::monitor::{Monitor, SafetyReport};
use crate::record::RunSink;
use contract::events::Event;
use contract::run_folder::TickRecord;
use shared::control::{step, RefState};
use shared::neighbours::Perception;
use shared::scenario::Scenario;
use shared::Vec3;

/// How commands are judged and what an agent that stays silent gets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandRules {
    /// A command with `|u|` above this is rejected as absurd.
    pub max_command: f64,
    /// Ticks without a valid command before an agent is declared lost and gets the
    /// braking failsafe; `None`: never (the simulator, lockstep).
    pub watchdog_ticks: Option<u64>,
    /// The failsafe brakes with `u = -v / brake_tau`.
    pub brake_tau: f64,
}

impl Default for CommandRules {
    fn default() -> Self {
        Self {
            max_command: 1e6,
            watchdog_ticks: None,
            brake_tau: 1.0,
        }
    }
}

/// One agent's command bookkeeping across ticks.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AgentSlot {
    /// The last valid command: held when the next one is missing or rejected.
    pub held: Vec3,
    /// A command of the current tick has arrived (valid or not).
    pub answered: bool,
    /// The last tick with a valid command.
    pub last_valid_tick: Option<u64>,
    /// While the watchdog holds the agent lost: the tick it was declared lost.
    pub lost_since: Option<u64>,
    /// Deadline misses so far.
    pub misses: u64,
    /// The publisher that speaks for this agent: the first to send a command for it
    /// ([`TickCore::offer_from`]); released when that publisher is gone.
    pub speaker: Option<Speaker>,
}

/// The sender of a command: the raw value of its iceoryx2 publisher id, unique on the
/// machine for the publisher's lifetime.
pub type Speaker = u128;

/// What became of one offered command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Offer {
    /// Valid: it is this agent's command for the tick.
    Used,
    /// The agent's answer for the tick, but invalid: the last valid command is held.
    Rejected(String),
    /// Not an answer for this tick: an unknown agent id or a future tick (logged).
    Refused(String),
    /// A command of an earlier tick, arriving after its deadline (dropped).
    Late,
    /// A second command of the same agent for the tick (dropped).
    Duplicate,
}

/// The world's state and bookkeeping, one tick at a time.
pub struct TickCore {
    /// Positions, velocities and the commands integrated at the current tick.
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub u: Vec<Vec3>,
    /// The safety filters' reports on the current tick's valid commands.
    pub reports: Vec<SafetyReport>,
    pub slots: Vec<AgentSlot>,
    pub monitor: Monitor,
    /// Commands rejected so far (invalid, unknown agent, future tick).
    pub rejected: u64,
    /// Commands that arrived after their tick was over.
    pub late: u64,
    perception: Perception,
    rules: CommandRules,
    dimensions: usize,
    r_sense: f64,
    dt: f64,
    last_tick: u64,
    tick: u64,
    t: f64,
    answered: usize,
}

impl TickCore {
    /// The state at tick 0 of `s`.
    pub fn new(s: &Scenario, rules: CommandRules) -> Self {
        let n = s.n();
        let mut monitor = Monitor::new(s.params, s.offsets.clone(), s.record_every, s.ticks);
        if s.safety.is_some() {
            monitor.watch_safety(n);
        }
        Self {
            x: s.positions.clone(),
            v: s.velocities.clone(),
            u: vec![Vec3::zeros(); n],
            reports: vec![SafetyReport::default(); n],
            slots: vec![AgentSlot::default(); n],
            monitor,
            rejected: 0,
            late: 0,
            perception: Perception::default(),
            rules,
            dimensions: s.dimensions,
            r_sense: s.params.r_sense,
            dt: s.dt,
            last_tick: s.ticks,
            tick: 0,
            t: 0.0,
            answered: 0,
        }
    }

    /// Begin `tick` at time `t`: the sensing filter on the current state, every agent's
    /// neighbour list with it.
    pub fn perceive(&mut self, tick: u64, t: f64) -> &Perception {
        self.perceive_pairs(tick, t);
        self.fill_lists();
        &self.perception
    }

    /// Begin `tick` at time `t`: the sensing filter's pairs and counts only; the records
    /// are placed where the caller wants them ([`TickCore::place`]) or listed on demand
    /// ([`TickCore::fill_lists`]).
    pub fn perceive_pairs(&mut self, tick: u64, t: f64) {
        self.tick = tick;
        self.t = t;
        self.answered = 0;
        self.slots.iter_mut().for_each(|s| s.answered = false);
        self.reports.fill(SafetyReport::default());
        self.perception.find(&self.x, self.r_sense);
    }

    /// Every agent's neighbour list of the tick ([`Perception::neighbours`]), filled in
    /// once a tick.
    pub fn fill_lists(&mut self) {
        self.perception.fill_records(&self.x, &self.v);
    }

    /// Hands the tick's neighbour records of `agents` to `put` ([`Perception::place`]).
    pub fn place(
        &mut self,
        agents: std::ops::Range<usize>,
        put: impl FnMut(usize, usize, shared::control::Neighbour),
    ) {
        self.perception.place(&self.x, &self.v, agents, put);
    }

    /// The tick begun last ([`TickCore::perceive_pairs`]).
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The tick's perception: its pairs and counts, and its lists once filled in.
    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    /// A command `u` from `agent` computed for `cmd_tick`, with its safety filter's
    /// `report` (recorded when the command is used, never trusted for the contact check).
    pub fn offer(&mut self, agent: u32, cmd_tick: u64, u: [f64; 3], report: SafetyReport) -> Offer {
        let (tick, t) = (self.tick, self.t);
        let Some(slot) = self.slots.get_mut(agent as usize) else {
            return self.refuse(agent, format!("unknown agent id {agent}"));
        };
        if cmd_tick < tick {
            self.late += 1;
            return Offer::Late;
        }
        if cmd_tick > tick {
            return self.refuse(agent, format!("command for future tick {cmd_tick}"));
        }
        if slot.answered {
            return Offer::Duplicate;
        }
        slot.answered = true;
        self.answered += 1;
        let id = agent as usize;
        match validate(Vec3::from(u), self.dimensions, self.rules.max_command) {
            Ok(u) => {
                self.u[id] = u;
                self.reports[id] = report;
                slot.held = u;
                slot.last_valid_tick = Some(tick);
                Offer::Used
            }
            Err(reason) => {
                self.u[id] = slot.held;
                self.rejected += 1;
                tracing::warn!(agent, tick, %reason, "command rejected; holding the last valid one");
                self.monitor.push_event(Event::RejectedCommand {
                    tick,
                    t,
                    agent,
                    reason: reason.clone(),
                });
                Offer::Rejected(reason)
            }
        }
    }

    /// A command `u` for `agent` computed for `cmd_tick`, sent by publisher `speaker`.
    ///
    /// The first publisher to send a command for an agent is bound to it; a command for
    /// that agent from any other publisher is refused ("agent 3 is bound to another
    /// publisher") and changes nothing, unless `connected(bound)` says the bound
    /// publisher is gone: then `speaker` takes its place (a restarted agent). Everything
    /// else is [`TickCore::offer`].
    pub fn offer_from(
        &mut self,
        agent: u32,
        speaker: Speaker,
        cmd_tick: u64,
        u: [f64; 3],
        report: SafetyReport,
        connected: &mut dyn FnMut(Speaker) -> bool,
    ) -> Offer {
        let tick = self.tick;
        if let Some(slot) = self.slots.get_mut(agent as usize) {
            match slot.speaker {
                Some(bound) if bound == speaker => {}
                Some(bound) if connected(bound) => {
                    return self.refuse(
                        agent,
                        format!("agent {agent} is bound to another publisher"),
                    );
                }
                previous => {
                    slot.speaker = Some(speaker);
                    if let Some(bound) = previous {
                        tracing::info!(agent, tick, old = %format!("{bound:x}"), new = %format!("{speaker:x}"), "the agent's publisher is gone; re-bound to a new one");
                    } else {
                        tracing::debug!(agent, tick, publisher = %format!("{speaker:x}"), "bound");
                    }
                }
            }
        }
        self.offer(agent, cmd_tick, u, report)
    }

    fn refuse(&mut self, agent: u32, reason: String) -> Offer {
        self.rejected += 1;
        self.monitor.push_event(Event::RejectedCommand {
            tick: self.tick,
            t: self.t,
            agent,
            reason: reason.clone(),
        });
        Offer::Refused(reason)
    }

    /// Has every agent answered the current tick?
    pub fn all_answered(&self) -> bool {
        self.answered == self.slots.len()
    }

    /// The deadline passed: every agent that did not answer keeps its last valid
    /// command, and the miss is counted and logged.
    pub fn miss_unanswered(&mut self) {
        let (tick, t) = (self.tick, self.t);
        for (i, slot) in self.slots.iter_mut().enumerate() {
            if !slot.answered {
                slot.misses += 1;
                self.u[i] = slot.held;
                self.monitor.push_event(Event::DeadlineMiss {
                    tick,
                    t,
                    agent: i as u32,
                });
            }
        }
    }

    /// Deadline misses so far, per agent.
    pub fn misses(&self) -> Vec<u64> {
        self.slots.iter().map(|s| s.misses).collect()
    }

    /// Close the tick: the watchdog's failsafe, the monitor on this tick's state with
    /// reference `r`, the records and events of the tick to `sink`.
    pub fn close(&mut self, r: &RefState, sink: &mut dyn RunSink) {
        self.watchdog();
        let (tick, t) = (self.tick, self.t);
        let metrics = self
            .monitor
            .observe(tick, t, &self.x, &self.v, r, &self.perception);
        let safety = self.monitor.observe_safety(tick, t, &self.reports);
        if let Some(m) = metrics {
            sink.record(&TickRecord {
                tick,
                t,
                x: &self.x,
                v: &self.v,
                u: &self.u,
                reference: r,
                metrics: &m,
                safety: safety.as_ref(),
            });
        }
        for e in self.monitor.drain_events() {
            sink.event(&e);
        }
    }

    /// Braking failsafe for agents without a valid command for too long.
    fn watchdog(&mut self) {
        let Some(limit) = self.rules.watchdog_ticks else {
            return;
        };
        let (tick, t) = (self.tick, self.t);
        for (i, slot) in self.slots.iter_mut().enumerate() {
            let agent = i as u32;
            let valid_now = slot.last_valid_tick == Some(tick);
            let silent = tick - slot.last_valid_tick.unwrap_or(0);
            match slot.lost_since {
                None if !valid_now && silent >= limit => {
                    slot.lost_since = Some(tick);
                    tracing::warn!(agent, tick, "agent lost: failsafe braking");
                    self.monitor.push_event(Event::AgentLost { tick, t, agent });
                }
                Some(since) if valid_now => {
                    slot.lost_since = None;
                    self.monitor.push_event(Event::AgentRecovered {
                        tick,
                        t,
                        agent,
                        lost_ticks: tick - since,
                    });
                }
                _ => {}
            }
            if slot.lost_since.is_some() {
                self.u[i] = -self.v[i] / self.rules.brake_tau;
            }
        }
    }

    /// Integrate the tick's commands over `dt` (nothing after the last tick).
    pub fn step(&mut self) {
        if self.tick >= self.last_tick {
            return;
        }
        for i in 0..self.x.len() {
            step(&mut self.x[i], &mut self.v[i], self.u[i], self.dt);
        }
    }
}

/// Why a command cannot be used, if it cannot.
fn validate(u: Vec3, dimensions: usize, max: f64) -> Result<Vec3, String> {
    if !u.iter().all(|x| x.is_finite()) {
        return Err(format!("non-finite command {:?}", [u.x, u.y, u.z]));
    }
    if u.norm() > max {
        return Err(format!("absurd command |u| = {:e} > {max:e}", u.norm()));
    }
    if dimensions == 2 && u.z != 0.0 {
        return Err(format!("non-zero z = {} in a 2-D run", u.z));
    }
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::NullSink;
    use shared::scenario::builtin;

    impl TickCore {
        fn offer_plain(&mut self, agent: u32, tick: u64, u: [f64; 3]) -> Offer {
            self.offer(agent, tick, u, SafetyReport::default())
        }
    }

    fn core(rules: CommandRules) -> TickCore {
        let s = Scenario::parse(builtin("paper-triangle").unwrap(), &[]).unwrap();
        TickCore::new(&s, rules)
    }

    #[test]
    fn an_invalid_command_is_rejected_with_its_reason_and_the_last_valid_one_held() {
        let mut c = core(CommandRules::default());
        c.perceive(0, 0.0);
        assert_eq!(c.offer_plain(1, 0, [1.0, 2.0, 0.0]), Offer::Used);
        c.perceive(1, 0.01);
        let Offer::Rejected(why) = c.offer_plain(1, 1, [f64::NAN, 0.0, 0.0]) else {
            panic!("NaN accepted")
        };
        assert!(why.starts_with("non-finite"), "{why}");
        assert_eq!(c.u[1], Vec3::new(1.0, 2.0, 0.0));
        let Offer::Rejected(why) = c.offer_plain(2, 1, [0.0, 0.0, 0.5]) else {
            panic!("z accepted in 2-D")
        };
        assert_eq!(why, "non-zero z = 0.5 in a 2-D run");
        assert!(matches!(
            c.offer_plain(3, 1, [1e300, 0.0, 0.0]),
            Offer::Rejected(_)
        ));
        assert!(matches!(c.offer_plain(9, 1, [0.0; 3]), Offer::Refused(_)));
        assert!(matches!(c.offer_plain(4, 2, [0.0; 3]), Offer::Refused(_)));
        assert_eq!(c.offer_plain(5, 0, [0.0; 3]), Offer::Late);
        assert_eq!(c.offer_plain(1, 1, [0.0; 3]), Offer::Duplicate);
        assert_eq!(c.rejected, 5);
        assert_eq!(c.late, 1);
    }

    #[test]
    fn a_silent_agent_misses_then_brakes_then_recovers() {
        let rules = CommandRules {
            watchdog_ticks: Some(3),
            ..CommandRules::default()
        };
        let mut c = core(rules);
        let r = RefState {
            x: Vec3::zeros(),
            v: Vec3::zeros(),
            f: Vec3::zeros(),
        };
        let mut lost_at = None;
        for tick in 0..6 {
            c.perceive(tick, tick as f64 * 0.01);
            for a in 1..6 {
                c.offer_plain(a, tick, [0.0; 3]);
            }
            assert!(!c.all_answered());
            c.miss_unanswered();
            c.close(&r, &mut NullSink);
            if lost_at.is_none() && c.slots[0].lost_since.is_some() {
                lost_at = Some(tick);
                assert_eq!(c.u[0], -c.v[0] / rules.brake_tau);
            }
            c.step();
        }
        assert_eq!(lost_at, Some(3));
        assert_eq!(c.slots[0].misses, 6);
        c.perceive(6, 0.06);
        c.offer_plain(0, 6, [0.5, 0.0, 0.0]);
        c.close(&r, &mut NullSink);
        assert_eq!(c.slots[0].lost_since, None);
        assert_eq!(c.u[0], Vec3::new(0.5, 0.0, 0.0));
    }

    #[test]
    fn an_agent_is_bound_to_its_first_publisher_until_that_publisher_is_gone() {
        let mut c = core(CommandRules::default());
        let (agent, impostor, restarted) = (0xa, 0xb, 0xc);
        let mut live = vec![agent, impostor];
        c.perceive(0, 0.0);
        let up = |live: &[Speaker]| {
            let l = live.to_vec();
            move |p: Speaker| l.contains(&p)
        };
        assert_eq!(
            c.offer_from(
                3,
                agent,
                0,
                [1.0, 0.0, 0.0],
                SafetyReport::default(),
                &mut up(&live)
            ),
            Offer::Used
        );
        c.perceive(1, 0.01);
        let refused = c.offer_from(
            3,
            impostor,
            1,
            [9.0, 9.0, 0.0],
            SafetyReport::default(),
            &mut up(&live),
        );
        assert_eq!(
            refused,
            Offer::Refused("agent 3 is bound to another publisher".into())
        );
        // The impostor's command neither answers for agent 3 nor changes its command.
        assert!(!c.slots[3].answered);
        assert_eq!(c.u[3], Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(
            c.offer_from(
                3,
                agent,
                1,
                [2.0, 0.0, 0.0],
                SafetyReport::default(),
                &mut up(&live)
            ),
            Offer::Used
        );
        assert_eq!(c.u[3], Vec3::new(2.0, 0.0, 0.0));
        let events: Vec<Event> = c.monitor.drain_events().collect();
        assert_eq!(
            events,
            vec![Event::RejectedCommand {
                tick: 1,
                t: 0.01,
                agent: 3,
                reason: "agent 3 is bound to another publisher".into()
            }]
        );
        // The agent's process dies; its restart binds, and the impostor is still refused.
        live.retain(|&p| p != agent);
        live.push(restarted);
        c.perceive(2, 0.02);
        assert_eq!(
            c.offer_from(
                3,
                restarted,
                2,
                [3.0, 0.0, 0.0],
                SafetyReport::default(),
                &mut up(&live)
            ),
            Offer::Used
        );
        assert_eq!(c.slots[3].speaker, Some(restarted));
        assert!(matches!(
            c.offer_from(
                3,
                impostor,
                2,
                [0.0; 3],
                SafetyReport::default(),
                &mut up(&live)
            ),
            Offer::Refused(_)
        ));
        // One publisher may speak for several agents (a bridge for a group of vehicles).
        assert_eq!(
            c.offer_from(
                4,
                restarted,
                2,
                [0.5, 0.0, 0.0],
                SafetyReport::default(),
                &mut up(&live)
            ),
            Offer::Used
        );
        assert_eq!(c.rejected, 2);
    }
}
