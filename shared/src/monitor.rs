//! The run observer shared by the simulator and the world: per-tick contacts,
//! connectivity, the running minimum distance, metrics on recorded ticks, and the
//! summary at the end.

use crate::control::RefState;
use crate::events::Event;
use crate::metrics::{self, TickMetrics};
use crate::neighbours::Perception;
use crate::potential::ControlParams;
use crate::Vec3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// Watches a run tick by tick.
#[derive(Debug)]
pub struct Monitor {
    params: ControlParams,
    offsets: Vec<Vec3>,
    record_every: u64,
    last_tick: u64,
    pairs: Vec<(usize, usize, f64)>,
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
            pairs: Vec::new(),
            in_contact: BTreeSet::new(),
            connected: None,
            events: Vec::new(),
            min: None,
            collisions: 0,
            energy_initial: None,
            last: None,
            last_pairs_all: Vec::new(),
            ticks_observed: 0,
        }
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
        self.pairs.clear();
        for (i, list) in perception.lists.iter().enumerate().take(n) {
            for nb in list {
                let j = nb.id as usize;
                if j > i {
                    self.pairs.push((i, j, nb.rel_x.norm()));
                }
            }
        }
        // Smallest distance this tick; beyond R only a full scan knows it.
        let mut tick_min: Option<(f64, usize, usize)> = None;
        for &(i, j, d) in &self.pairs {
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
        let now: BTreeSet<(usize, usize)> = self
            .pairs
            .iter()
            .filter(|p| p.2 <= c)
            .map(|p| (p.0, p.1))
            .collect();
        // `pairs` ascend by (i, j), as the set does: walk the two together.
        let mut before = self.in_contact.iter().peekable();
        for &(i, j, d) in &self.pairs {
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
        let connected = metrics::is_connected(&self.pairs, n);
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
        let (rank, lambda2) = metrics::laplacian_spectrum(&self.pairs, n, &self.params);
        let m = TickMetrics {
            min_distance: tick_min.map_or(f64::INFINITY, |m| m.0),
            laplacian_rank: rank,
            lambda2,
            max_velocity_error: metrics::velocity_error(v, r),
            max_formation_error: metrics::formation_error(x, &self.offsets, r),
            energy: metrics::energy(x, v, &self.offsets, r, &self.pairs, &self.params),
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
    pub fn summary(&self, scenario: &crate::scenario::Scenario, mode: &str) -> Summary {
        let (final_tick, m) = self.last.unwrap_or((
            0,
            TickMetrics {
                min_distance: f64::NAN,
                laplacian_rank: 0,
                lambda2: f64::NAN,
                max_velocity_error: f64::NAN,
                max_formation_error: f64::NAN,
                energy: f64::NAN,
            },
        ));
        Summary {
            scenario: scenario.name.clone(),
            mode: mode.to_string(),
            agents: scenario.n(),
            dimensions: scenario.dimensions,
            dt: scenario.dt,
            ticks: scenario.ticks,
            ticks_completed: self.ticks_observed,
            final_tick,
            duration: scenario.duration,
            contact_distance: self.params.c(),
            min_distance: self.min.map_or(f64::INFINITY, |m| m.0),
            min_distance_time: self.min.map_or(0.0, |m| m.2),
            min_distance_pair: self.min.map_or([0, 0], |m| [m.3, m.4]),
            collisions: self.collisions,
            final_distances: self.last_pairs_all.clone(),
            final_laplacian_rank: m.laplacian_rank,
            final_lambda2: m.lambda2,
            final_velocity_error: m.max_velocity_error,
            final_formation_error: m.max_formation_error,
            energy_initial: self.energy_initial.unwrap_or(f64::NAN),
            energy_final: m.energy,
            wall_seconds: 0.0,
            processes: None,
            deadline_misses: None,
            deadline_misses_per_agent: None,
            rejected_commands: None,
            interrupted: None,
            interrupt_reason: None,
        }
    }
}

/// One process that took part in a multi-process run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessInfo {
    pub role: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub id: Option<u32>,
    pub pid: u32,
}

/// `summary.json`. Non-finite numbers are written as `null`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    /// `sim`, `lockstep` or `realtime`.
    pub mode: String,
    pub agents: usize,
    pub dimensions: usize,
    pub dt: f64,
    pub ticks: u64,
    /// How many ticks (0..) were observed: `ticks + 1` for a complete run.
    pub ticks_completed: u64,
    /// The tick of the `final_*` figures.
    pub final_tick: u64,
    pub duration: f64,
    pub contact_distance: f64,
    pub min_distance: f64,
    pub min_distance_time: f64,
    pub min_distance_pair: [usize; 2],
    pub collisions: u64,
    /// All pairs i < j in order, at the final tick.
    pub final_distances: Vec<f64>,
    pub final_laplacian_rank: usize,
    pub final_lambda2: f64,
    pub final_velocity_error: f64,
    pub final_formation_error: f64,
    pub energy_initial: f64,
    pub energy_final: f64,
    pub wall_seconds: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub processes: Option<Vec<ProcessInfo>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadline_misses: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deadline_misses_per_agent: Option<Vec<u64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejected_commands: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupt_reason: Option<String>,
}

impl Summary {
    /// A few lines for a person.
    pub fn human(&self) -> String {
        let ok = |b: bool| if b { "ok" } else { "VIOLATED" };
        let mut s = String::new();
        s += &format!(
            "{} [{}]: {} agents, {}-D, {} ticks of dt = {} s ({} s)\n",
            self.scenario,
            self.mode,
            self.agents,
            self.dimensions,
            self.ticks_completed.saturating_sub(1),
            self.dt,
            self.final_tick as f64 * self.dt
        );
        s += &format!(
            "  min distance   {:.4} m at t = {:.2} s (agents {} and {}); contact at 2 r_in = {}: {}\n",
            self.min_distance, self.min_distance_time, self.min_distance_pair[0], self.min_distance_pair[1], self.contact_distance,
            ok(self.min_distance > self.contact_distance)
        );
        s += &format!("  contacts       {}\n", self.collisions);
        s += &format!(
            "  final rank     {} of {} (lambda2 = {:.4})\n",
            self.final_laplacian_rank,
            self.agents.saturating_sub(1),
            self.final_lambda2
        );
        s += &format!(
            "  velocity error {:.3e} m/s   formation error {:.3e} m\n",
            self.final_velocity_error, self.final_formation_error
        );
        s += &format!(
            "  energy         {:.4} -> {:.4e}\n",
            self.energy_initial, self.energy_final
        );
        if let Some(m) = self.deadline_misses {
            s += &format!("  deadline misses {m}\n");
        }
        if self.interrupted == Some(true) {
            s += &format!(
                "  INTERRUPTED: {}\n",
                self.interrupt_reason.as_deref().unwrap_or("stopped early")
            );
        }
        s += &format!("  wall time      {:.2} s", self.wall_seconds);
        s
    }
}
