//! Navigator → agents and world: the virtual leader's reference for one tick (eq. 2).

use iceoryx2::prelude::ZeroCopySend;

/// `x_r, v_r, f_r` at `tick` (time `tick * dt`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("swarm.Reference.v1")]
pub struct Reference {
    pub tick: u64,
    pub x: [f64; 3],
    pub v: [f64; 3],
    pub f: [f64; 3],
}
