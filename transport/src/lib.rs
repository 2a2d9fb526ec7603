//! The iceoryx2 plumbing every process of a run shares: its service type (`futex`),
//! the per-run config and node, the services sized from the swarm's n, named ports,
//! wait strategies, clocks and CPU placement, real-time scheduling (`rt`), the host's
//! steal time (`steal`), signal handling, logging, the cleanup of crashed runs, and the
//! typed errors of all of these.

pub mod clean;
pub mod error;
pub mod exit;
pub mod floor;
pub mod futex;
pub mod logging;
pub mod node;
pub mod port;
pub mod process;
pub mod rt;
pub mod services;
pub mod signals;
pub mod steal;
pub mod time;
pub mod wait;

pub use error::{
    CreateError, InvalidRunId, ListError, NodeError, OpenError, PortError, ReceiveError, SendError,
    Transient, WaitError,
};
/// The runtime's own iceoryx2 service type: `ipc` with futex events ([`futex`]).
pub use futex::Swarm as Ipc;
/// iceoryx2's standard `ipc` service (unix-datagram events): what processes outside
/// the runtime speak through iceoryx2's language bindings (external agents).
pub use iceoryx2::prelude::ipc::Service as Standard;
pub use services::RetryError;
