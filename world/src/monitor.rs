//! The run observer shared by the simulator and the world: per-tick contacts,
//! connectivity, the running minimum distance, metrics on recorded ticks, and the
//! summary at the end; with the safety filter on, its figures over the agents' reports
//! ([`SafetyWatch`]).

use contract::events::Event;
use contract::run_folder::SafetyTick;
use contract::summary::Summary;
use shared::control::RefState;
use shared::metrics::{self, TickMetrics};
use shared::neighbours::Perception;
use shared::potential::ControlParams;
use shared::Vec3;
use std::collections::BTreeSet;

/// Watches a run tick by tick.
#[derive(Debug)]
pub struct Monitor {
    params: ControlParams,
    offsets: Vec<Vec3>,
    record_every: u64,
    last_tick: u64,
    in_contact: BTreeSet<(usize, usize)>,
    connected: Option<bool>,
    events: Vec<Event>,
    /// Smallest distance so far: (distance, tick, t, i, j).
    pub min: Option<(f64, u64, f64, usize, usize)>,
    pub collisions: u64,
    pub energy_initial: Option<f64>,
    /// Metrics and pair distances of the last observed tick.
    pub last: Option<(u64, TickMetrics)>,
    pub last_pairs_all: Vec<f64>,
    pub ticks_observed: u64,
    /// With `control.safety = "cbf"`: the filter's figures.
    pub safety: Option<SafetyWatch>,
}

/// What an agent's safety filter said about its command of one tick (all zero without
/// the filter, or when no valid command arrived). Only recorded: the contact check
/// trusts nothing an agent says.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyReport {
    /// `|u - u_nominal|`, m/s^2.
    pub correction: f64,
    /// Constraints binding (or, when infeasible, violated) at the command.
    pub active: u32,
    /// The filter found no command within `a_max` meeting every constraint.
    pub infeasible: bool,
}

/// The safety filter's figures across ticks: the per-tick row, entries into an
/// infeasible solve (one event each, like contacts), and the run's totals.
#[derive(Debug, Clone, Default)]
pub struct SafetyWatch {
    infeasible_now: Vec<bool>,
    /// Largest correction of any agent so far (non-finite reports are ignored).
    pub max_correction: f64,
    /// Ticks with at least one infeasible agent.
    pub infeasible_ticks: u64,
}

impl SafetyWatch {
    pub fn new(n: usize) -> Self {
        Self {
            infeasible_now: vec![false; n],
            ..Self::default()
        }
    }

    /// The reports of `tick`: the tick's row; an event for each agent entering an
    /// infeasible solve goes to `events`.
    pub fn observe(
        &mut self,
        tick: u64,
        t: f64,
        reports: &[SafetyReport],
        events: &mut Vec<Event>,
    ) -> SafetyTick {
        let mut row = SafetyTick {
            tick,
            t,
            ..SafetyTick::default()
        };
        let mut sum = 0.0;
        for (i, r) in reports.iter().enumerate() {
            let c = if r.correction.is_finite() {
                r.correction.max(0.0)
            } else {
                0.0
            };
            row.max_correction = row.max_correction.max(c);
            sum += c;
            row.active_constraints += u64::from(r.active);
            row.infeasible_agents += u64::from(r.infeasible);
            if let Some(was) = self.infeasible_now.get_mut(i) {
                if r.infeasible && !*was {
                    events.push(Event::SafetyInfeasible {
                        tick,
                        t,
                        agent: i as u32,
                    });
                }
                *was = r.infeasible;
            }
        }
        if !reports.is_empty() {
            row.mean_correction = sum / reports.len() as f64;
        }
        self.max_correction = self.max_correction.max(row.max_correction);
        self.infeasible_ticks += u64::from(row.infeasible_agents > 0);
        row
    }
}

impl Monitor {
    pub fn new(
        params: ControlParams,
        offsets: Vec<Vec3>,
        record_every: u64,
        last_tick: u64,
    ) -> Self {
        Self {
            params,
            offsets,
            record_every: record_every.max(1),
            last_tick,
            in_contact: BTreeSet::new(),
            connected: None,
            events: Vec::new(),
            min: None,
            collisions: 0,
            energy_initial: None,
            last: None,
            last_pairs_all: Vec::new(),
            ticks_observed: 0,
            safety: None,
        }
    }

    /// Also keep the safety filter's figures, for `n` agents.
    pub fn watch_safety(&mut self, n: usize) {
        self.safety = Some(SafetyWatch::new(n));
    }

    /// The safety filter's row of `tick` from the agents' reports (`None` when the filter
    /// is off); infeasible entries become events.
    pub fn observe_safety(
        &mut self,
        tick: u64,
        t: f64,
        reports: &[SafetyReport],
    ) -> Option<SafetyTick> {
        let w = self.safety.as_mut()?;
        Some(w.observe(tick, t, reports, &mut self.events))
    }

    /// Is `tick` written to the output files?
    pub fn is_recorded(&self, tick: u64) -> bool {
        tick.is_multiple_of(self.record_every) || tick == self.last_tick
    }

    /// Observe the state of `tick`; returns the metrics when the tick is recorded.
    /// `perception` must hold this state's neighbour lists.
    pub fn observe(
        &mut self,
        tick: u64,
        t: f64,
        x: &[Vec3],
        v: &[Vec3],
        r: &RefState,
        perception: &Perception,
    ) -> Option<TickMetrics> {
        let n = x.len();
        self.ticks_observed += 1;
        let pairs = perception.pairs();
        // Smallest distance this tick; beyond R only a full scan knows it.
        let mut tick_min: Option<(f64, usize, usize)> = None;
        for &(i, j, d) in pairs {
            if tick_min.is_none_or(|m| d < m.0) {
                tick_min = Some((d, i, j));
            }
        }
        if tick_min.is_none() && n >= 2 {
            // `norm` is `sqrt(norm_squared)`, and a rounded sqrt never decreases, so only
            // a smaller square can give a smaller distance: the same first minimum as
            // comparing every distance, with a root only for the candidates.
            let mut best_sq = f64::INFINITY;
            for i in 0..n {
                for j in i + 1..n {
                    let sq = (x[j] - x[i]).norm_squared();
                    if sq < best_sq || tick_min.is_none() {
                        let d = sq.sqrt();
                        if tick_min.is_none_or(|m| d < m.0) {
                            tick_min = Some((d, i, j));
                            best_sq = sq;
                        }
                    }
                }
            }
        }
        if let Some((d, i, j)) = tick_min {
            if self.min.is_none_or(|m| d < m.0) {
                self.min = Some((d, tick, t, i, j));
            }
        }
        // Contacts: each entry into d <= 2 r_in counts once.
        let c = self.params.c();
        let now: BTreeSet<(usize, usize)> = pairs
            .iter()
            .filter(|p| p.2 <= c)
            .map(|p| (p.0, p.1))
            .collect();
        // `pairs` ascend by (i, j), as the set does: walk the two together.
        let mut before = self.in_contact.iter().peekable();
        for &(i, j, d) in pairs {
            if d <= c {
                while before.next_if(|&&q| q < (i, j)).is_some() {}
                if before.next_if_eq(&&(i, j)).is_none() {
                    self.collisions += 1;
                    self.events.push(Event::Contact {
                        tick,
                        t,
                        i: i as u32,
                        j: j as u32,
                        distance: d,
                    });
                }
            }
        }
        self.in_contact = now;
        // Connectivity (a_ij > 0 iff d < R).
        let connected = metrics::is_connected(pairs, n);
        match (self.connected, connected) {
            (Some(true), false) => self.events.push(Event::ConnectivityLost { tick, t }),
            (Some(false), true) => self.events.push(Event::ConnectivityRegained { tick, t }),
            (None, false) => self.events.push(Event::ConnectivityLost { tick, t }),
            _ => {}
        }
        self.connected = Some(connected);

        if !self.is_recorded(tick) {
            return None;
        }
        let (rank, lambda2) = metrics::laplacian_spectrum(pairs, n, &self.params);
        let m = TickMetrics {
            min_distance: tick_min.map_or(f64::INFINITY, |m| m.0),
            laplacian_rank: rank,
            lambda2,
            max_velocity_error: metrics::velocity_error(v, r),
            max_formation_error: metrics::formation_error(x, &self.offsets, r),
            energy: metrics::energy(x, v, &self.offsets, r, pairs, &self.params),
        };
        if self.energy_initial.is_none() {
            self.energy_initial = Some(m.energy);
        }
        self.last = Some((tick, m));
        if tick == self.last_tick || self.last_pairs_all.is_empty() {
            self.last_pairs_all.clear();
            for i in 0..n {
                for j in i + 1..n {
                    self.last_pairs_all.push((x[j] - x[i]).norm());
                }
            }
        }
        Some(m)
    }

    /// Events produced since the last call.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, Event> {
        self.events.drain(..)
    }

    /// Record an event from outside (deadline misses, faults, ...), in tick order.
    pub fn push_event(&mut self, e: Event) {
        self.events.push(e);
    }

    /// The summary of the run so far. The caller fills in what needs a clock or processes.
    pub fn summary(&self, scenario: &shared::scenario::Scenario, mode: &str) -> Summary {
        let mut s = Summary::new(scenario, mode);
        s.ticks_completed = self.ticks_observed;
        if let Some((tick, m)) = self.last {
            s.final_tick = tick;
            s.final_laplacian_rank = m.laplacian_rank;
            s.final_lambda2 = m.lambda2;
            s.final_velocity_error = m.max_velocity_error;
            s.final_formation_error = m.max_formation_error;
            s.energy_final = m.energy;
        }
        if let Some((d, _, t, i, j)) = self.min {
            s.min_distance = d;
            s.min_distance_time = t;
            s.min_distance_pair = [i, j];
        }
        s.collisions = self.collisions;
        s.final_distances = self.last_pairs_all.clone();
        s.energy_initial = self.energy_initial.unwrap_or(f64::NAN);
        if let Some(w) = &self.safety {
            s.safety = Some("cbf".into());
            s.max_correction = Some(w.max_correction);
            s.infeasible_ticks = Some(w.infeasible_ticks);
        }
        s
    }
}
