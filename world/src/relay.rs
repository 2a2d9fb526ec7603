//! The wake-up of external agents: they notify the run's `world/wake-external`, an
//! iceoryx2 standard `ipc` event (the kind iceoryx2's language bindings speak), and a
//! thread of the world passes each notification on to the world's own wake-up, whose
//! listener sleeps on a futex. Only runs with external agents have it.

use anyhow::{Context, Result};
use contract::names::ServiceNames;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;
use transport::services::{self, Create, Open, Sizing};
use transport::{port, Standard};

/// How long the relay sleeps before it looks at its stop flag again.
const SLICE: Duration = Duration::from_millis(50);

/// The relay thread; stopped and joined when dropped.
pub struct Relay {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<()>>>,
}

impl Relay {
    /// Create `world/wake-external` and start relaying it to `world/wake` (which the
    /// world has created). Returns once the relay listens, or with the reason it cannot.
    pub fn start(run_id: &str, sz: Sizing) -> Result<Relay> {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready, started) = mpsc::channel();
        let (id, flag) = (run_id.to_string(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("wake-relay".into())
            .spawn(move || relay(&id, sz, &flag, ready))
            .context("world: starting the external agents' wake-up relay")?;
        match started.recv() {
            Ok(()) => Ok(Relay {
                stop,
                thread: Some(thread),
            }),
            // The thread ended before it was ready: its error says why.
            Err(_) => Err(thread
                .join()
                .map_err(|_| anyhow::anyhow!("world: the wake-up relay panicked"))?
                .err()
                .unwrap_or_else(|| anyhow::anyhow!("world: the wake-up relay ended at once"))),
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            match t.join() {
                Ok(Err(e)) => tracing::warn!("the external agents' wake-up relay failed: {e:#}"),
                Err(_) => tracing::warn!("the external agents' wake-up relay panicked"),
                Ok(Ok(())) => {}
            }
        }
    }
}

fn relay(run_id: &str, sz: Sizing, stop: &AtomicBool, ready: mpsc::Sender<()>) -> Result<()> {
    let names = ServiceNames::new(run_id);
    let domain = transport::node::domain();
    let outside = transport::node::create_node_of::<Standard>(run_id, "world-relay", domain)
        .context("world: the wake-up relay's node")?;
    let own = transport::node::create_node_of::<transport::Ipc>(run_id, "world-relay", domain)
        .context("world: the wake-up relay's node")?;
    let creating = "world: creating the run's services";
    let external = services::event(&outside, &names.world_wake_external(), sz, true, Create)
        .context(creating)?;
    let listener = port::listener(&external)?;
    let world = services::event(&own, &names.world_wake(), sz, true, Open)
        .context("world: the wake-up relay opening world/wake")?;
    let notifier = port::notifier(&world)?;
    let _ = ready.send(());
    while !stop.load(Ordering::Relaxed) {
        match listener.timed_wait(|_| {}, SLICE) {
            Ok(0) => {}
            Ok(_) => {
                notifier.notify()?;
            }
            Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(cause) => {
                return Err(transport::WaitError::Drain {
                    service: listener.service().to_string(),
                    cause,
                }
                .into())
            }
        }
    }
    Ok(())
}
