//! What the processes and the files of a run agree on: the wire types that cross
//! shared memory, the service names, the run folder's files and columns, the events,
//! the summary. Another language implements an agent from these definitions alone.

pub mod bench;
pub mod events;
pub mod names;
pub mod progress;
pub mod run_folder;
pub mod soak;
pub mod summary;
pub mod wire;
