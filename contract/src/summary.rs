//! `summary.json`: the figures of a finished run, and who took part.

use serde::{Deserialize, Serialize};
use shared::scenario::Scenario;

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
    /// Realtime: ticks whose exchange the world skipped because it began them more than a
    /// tick late (`tick_skipped` events; every agent misses such a tick).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks_skipped: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejected_commands: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupted: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interrupt_reason: Option<String>,
    /// With `control.safety = "cbf"` only: `"cbf"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub safety: Option<String>,
    /// The largest `|u - u_nominal|` of any agent at any tick, m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_correction: Option<f64>,
    /// Ticks at which at least one agent's filter was infeasible.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub infeasible_ticks: Option<u64>,
    /// Realtime: the host's steal time over the run, percent of all CPU time
    /// (`/proc/stat`: the hypervisor ran something else on our virtual CPUs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steal_percent: Option<f64>,
    /// Multi-process runs: the processes' CPU placement (`default`, `split`,
    /// `one-core`), as `--placement auto` resolved it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement: Option<String>,
    /// Realtime runs pinned to some of the CPUs: the kernel threads the launcher kept
    /// off the swarm's CPUs for the run (`None`: none were steered).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel_threads_moved: Option<Vec<String>>,
    /// Multi-process runs: the world's scheduling, `"fifo"` (`--rt`) or `"none"`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime_scheduling: Option<String>,
    /// With `realtime_scheduling = "fifo"`: the SCHED_FIFO priority of each role.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rt_priorities: Option<RtPriorities>,
    /// With `realtime_scheduling = "fifo"`: whether the processes locked their memory
    /// (`mlockall`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory_locked: Option<bool>,
    /// Multi-process runs: how the processes waited (`block`, `spin`, `hybrid`,
    /// `paced`, with `:<us>` when not the default window), as `--wait auto` resolved it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wait: Option<String>,
    /// Multi-process runs: the most agents one process hosted (1: a process per agent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub agents_per_process: Option<usize>,
}

/// The SCHED_FIFO priority (1..=99, higher runs first) of each role of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtPriorities {
    pub world: u8,
    pub agents: u8,
    pub navigator: u8,
}

impl Summary {
    /// The summary of a run of `scenario` in `mode` before any tick was observed:
    /// the scenario's facts, no figures yet (NaN), nothing measured by a clock.
    pub fn new(scenario: &Scenario, mode: &str) -> Self {
        Summary {
            scenario: scenario.name.clone(),
            mode: mode.to_string(),
            agents: scenario.n(),
            dimensions: scenario.dimensions,
            dt: scenario.dt,
            ticks: scenario.ticks,
            ticks_completed: 0,
            final_tick: 0,
            duration: scenario.duration,
            contact_distance: scenario.params.c(),
            min_distance: f64::INFINITY,
            min_distance_time: 0.0,
            min_distance_pair: [0, 0],
            collisions: 0,
            final_distances: Vec::new(),
            final_laplacian_rank: 0,
            final_lambda2: f64::NAN,
            final_velocity_error: f64::NAN,
            final_formation_error: f64::NAN,
            energy_initial: f64::NAN,
            energy_final: f64::NAN,
            wall_seconds: 0.0,
            processes: None,
            deadline_misses: None,
            deadline_misses_per_agent: None,
            ticks_skipped: None,
            rejected_commands: None,
            interrupted: None,
            interrupt_reason: None,
            safety: None,
            max_correction: None,
            infeasible_ticks: None,
            steal_percent: None,
            placement: None,
            kernel_threads_moved: None,
            realtime_scheduling: None,
            rt_priorities: None,
            memory_locked: None,
            wait: None,
            agents_per_process: None,
        }
    }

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
        if self.ticks_completed == 0 {
            s += "  no tick completed: no distance, rank, error or energy to report\n";
        } else {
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
        }
        if let (Some(c), Some(k)) = (self.max_correction, self.infeasible_ticks) {
            s += &format!("  safety filter  max correction {c:.3} m/s^2, {k} ticks with an infeasible solve\n");
        }
        if let Some(m) = self.deadline_misses {
            s += &format!("  deadline misses {m}\n");
        }
        if let Some(k) = self.ticks_skipped.filter(|&k| k > 0) {
            s += &format!("  ticks skipped  {k} (the world began them more than a tick late)\n");
        }
        if let Some(p) = self.steal_percent {
            s += &format!("  host steal     {p:.2} % of CPU time\n");
        }
        if let (Some("fifo"), Some(p)) = (self.realtime_scheduling.as_deref(), self.rt_priorities) {
            s += &format!(
                "  scheduling     SCHED_FIFO world {} > agents {} > navigator {}{}\n",
                p.world,
                p.agents,
                p.navigator,
                if self.memory_locked == Some(true) {
                    ", memory locked"
                } else {
                    ""
                }
            );
        }
        if let Some(w) = &self.wait {
            s += &format!(
                "  wait           {w}{}\n",
                match self.agents_per_process {
                    Some(k) if k > 1 => format!(", up to {k} agents a process"),
                    _ => String::new(),
                }
            );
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
