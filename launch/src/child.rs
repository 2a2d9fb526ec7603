//! The command line every child process of a run takes (world, navigator, agents),
//! and their start-up (signals, logging, CPU placement, real-time scheduling, the
//! scenario).

use anyhow::{anyhow, Result};
use clap::Args;
use shared::scenario::Scenario;
use std::path::PathBuf;
use std::time::Duration;

use transport::wait::Wait;

#[derive(Args, Debug, Clone)]
pub struct CommonArgs {
    /// The scenario file (a resolved one, as `swarm check --resolved` prints, repeats exactly).
    #[arg(long)]
    pub scenario: PathBuf,
    /// The run id shared by every process of this run ([a-z0-9-]).
    #[arg(long)]
    pub run_id: String,
    /// How to wait for samples: block, spin, hybrid, hybrid:<us>, paced or paced:<us>. Use the
    /// same in every process.
    #[arg(long, default_value = "block")]
    pub wait: String,
    /// Pin this process to these CPUs (e.g. 0, 1 or 0-1): set on its first thread at
    /// start, before any other thread exists, so that every thread inherits it.
    #[arg(long)]
    pub cpus: Option<String>,
    /// Seconds to wait for the other processes of the run to appear.
    #[arg(long, default_value_t = 60.0)]
    pub start_timeout: f64,
    /// Log level (overrides RUST_LOG), e.g. info, debug.
    #[arg(long)]
    pub log_level: Option<String>,
    /// Log file (default: stderr).
    #[arg(long)]
    pub log_file: Option<PathBuf>,
    /// Run under SCHED_FIFO at this priority (1-99; `swarm ... --rt` gives each role
    /// its own). An error if the kernel refuses.
    #[arg(long, value_name = "1-99", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
    /// Lock the process's memory (mlockall, current and future pages). An error if the
    /// kernel refuses.
    #[arg(long)]
    pub mlock: bool,
    /// The iceoryx2 domain of this process's host (`swarm run --hosts`): 0 is the world's;
    /// host h's processes use domain h, joined to the world's by its link.
    #[arg(long, default_value_t = 0)]
    pub domain: u32,
}

/// What a process needs from its common options.
pub struct Common {
    pub scenario: Scenario,
    pub run_id: String,
    pub wait: Wait,
    pub start_timeout: Duration,
    /// The scheduling in force (`--rt-priority`, `--mlock`).
    pub rt: transport::rt::InForce,
}

impl CommonArgs {
    /// Install signal handlers, logging and placement; load the scenario.
    pub fn start(&self, default_log: Option<PathBuf>) -> Result<Common> {
        transport::signals::install();
        transport::node::quiet_iceoryx();
        transport::node::check_run_id(&self.run_id)?;
        transport::node::set_domain(self.domain);
        let text = crate::scenario_file::read(&self.scenario).map_err(|e| anyhow!(e))?;
        let scenario = Scenario::parse(&text, &[])
            .map_err(|e| anyhow!("scenario {}: {e}", self.scenario.display()))?;
        let wait: Wait = self.wait.parse()?;
        anyhow::ensure!(
            self.start_timeout.is_finite() && self.start_timeout > 0.0,
            "--start-timeout must be > 0"
        );
        let log = self.log_file.clone().or(default_log);
        transport::logging::init(log.as_deref(), self.log_level.as_deref())?;
        if let Some(c) = &self.cpus {
            transport::time::pin(&transport::time::parse_cpus(c)?)?;
        }
        // On the first thread, before any other starts: every thread inherits it.
        let rt = transport::rt::apply(self.rt_priority, self.mlock)?;
        if rt != transport::rt::InForce::default() {
            tracing::info!(fifo_priority = ?rt.fifo_priority, memory_locked = rt.memory_locked, "real-time scheduling");
        }
        Ok(Common {
            scenario,
            run_id: self.run_id.clone(),
            wait,
            start_timeout: Duration::from_secs_f64(self.start_timeout),
            rt,
        })
    }
}
