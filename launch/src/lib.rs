//! Starting, supervising and stopping the processes of one multi-process run: the
//! world, the navigator, one process per agent, a link per host when the run spans hosts
//! and, if asked for, the live viewer. `swarm run`, `bench` and `soak` all
//! launch through [`supervise::supervise`]; the children's own command line is [`child`].

pub mod aside;
pub mod auto;
pub mod child;
pub mod config;
pub mod external;
pub mod hosts;
pub mod kthreads;
pub mod placement;
pub mod procfs;
pub mod progress;
pub mod reap;
pub mod role;
pub mod rt;
pub mod run_id;
pub mod scenario_file;
pub mod spawn;
pub mod stop;
pub mod summary;
pub mod supervise;
pub mod swarm;

pub use auto::PerProcess;
pub use config::{AgentOptions, LaunchConfig, Mode, ViewerOptions, WaitChoice, WorldOptions};
pub use hosts::Hosts;
pub use placement::{Placement, PlacementKind};
pub use role::{describe, Role};
pub use rt::RtPlan;
pub use run_id::RunId;
pub use summary::read_summary;
pub use supervise::{supervise, Ending, Outcome, Supervisor, Unsupervised};
pub use swarm::{Ended, Swarm};
