//! Fault injection by signal (soak tests): SIGUSR1 corrupts the next command,
//! SIGUSR2 toggles a compute delay.

use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

static CORRUPT: AtomicU32 = AtomicU32::new(0);
static KIND: AtomicU32 = AtomicU32::new(0);
static SLOW: AtomicBool = AtomicBool::new(false);

extern "C" fn on_usr1(_: i32) {
    CORRUPT.fetch_add(1, Ordering::SeqCst);
}

extern "C" fn on_usr2(_: i32) {
    SLOW.fetch_xor(true, Ordering::SeqCst);
}

pub fn install() {
    use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler, SigSet, Signal};
    for (s, h) in [
        (Signal::SIGUSR1, on_usr1 as extern "C" fn(i32)),
        (Signal::SIGUSR2, on_usr2),
    ] {
        let action = SigAction::new(SigHandler::Handler(h), SaFlags::SA_RESTART, SigSet::empty());
        // SAFETY: the handlers only touch atomics, which is async-signal-safe.
        unsafe {
            let _ = sigaction(s, &action);
        }
    }
}

/// A corrupt value for the next command, if one was requested: NaN, +inf, 1e300 in turn.
pub fn take_corruption() -> Option<f64> {
    let pending = CORRUPT.load(Ordering::SeqCst);
    if pending == 0 {
        return None;
    }
    CORRUPT.fetch_sub(1, Ordering::SeqCst);
    let k = KIND.fetch_add(1, Ordering::SeqCst);
    Some([f64::NAN, f64::INFINITY, 1e300][(k % 3) as usize])
}

pub fn slow() -> bool {
    SLOW.load(Ordering::SeqCst)
}
