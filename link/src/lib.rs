//! `swarm-link`: the bridge that spreads one run over several hosts. Every host has its
//! own iceoryx2 domain and one link; host 0's (the world's) and each other host's join
//! over Zenoh publish-subscribe, with explicit TCP endpoints and no scouting. The
//! agents, the world and the navigator keep talking iceoryx2 on their own host: host 0's
//! link stands in for the far agents in the world's domain (their perception and clock
//! subscribers, their command publishers), host h's link stands in for the world in
//! domain h (it creates the run's services there with the world's own limits).
//!
//! Without the `zenoh` feature only the Zenoh-free parts build: the message codec
//! ([`frame`]) and the key names ([`keys`]).

pub mod frame;
pub mod keys;

#[cfg(feature = "zenoh")]
pub mod far;
#[cfg(feature = "zenoh")]
pub mod floor;
#[cfg(feature = "zenoh")]
pub mod home;
#[cfg(feature = "zenoh")]
pub mod latency;
#[cfg(feature = "zenoh")]
pub mod session;
