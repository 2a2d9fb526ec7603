//! An iceoryx2 event whose listener sleeps on a futex in the event's shared memory
//! instead of a unix datagram socket, and the service type [`Swarm`] that uses it.
//!
//! The socket costs on both ends: on these VMs a wake-up through a datagram costs the
//! receiver several times the CPU of a futex wake-up, and the notifier a `sendto` even
//! when nobody sleeps. Here a notification is one atomic add, plus a `FUTEX_WAKE` only
//! while the listener sleeps; the listener sleeps with `FUTEX_WAIT` and a relative
//! monotonic timeout, exact to the microsecond. The event ids, dead-node signals and
//! every other part of the service are iceoryx2's own ([`EventImpl`]).

use core::fmt::Debug;
use core::marker::PhantomData;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::time::Duration;
use iceoryx2::prelude::ipc::Service as Ipc;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path;
use iceoryx2_cal::dynamic_storage::{self, DynamicStorage};
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{
    ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError,
};
use iceoryx2_cal::named_concept::{
    NamedConceptConfiguration, NamedConceptMgmt, NamedConceptPathHintRemoveError,
    NamedConceptRemoveError,
};
use std::sync::atomic::{AtomicU32, Ordering::SeqCst};

/// The futex word and its sleepers, in the event's shared memory.
#[derive(Debug)]
#[repr(C)]
pub struct FutexMgmt {
    /// Notifications since the listener last drained (wraps; only "nonzero" matters).
    word: AtomicU32,
    /// Listeners inside `FUTEX_WAIT` (or about to enter it).
    sleepers: AtomicU32,
}

// SAFETY: two plain atomics, no pointers: valid in any process that maps them.
unsafe impl ZeroCopySend for FutexMgmt {}

/// The notifier's end: the management block in the mapped storage.
#[derive(Debug)]
pub struct FutexHandle<E, S> {
    mgmt: *const FutexMgmt,
    _data: PhantomData<(E, S)>,
}

/// The listener's end.
#[derive(Debug)]
pub struct FutexWaiter<E, S> {
    mgmt: *const FutexMgmt,
    _data: PhantomData<(E, S)>,
}

// SAFETY: the pointers refer to the event's shared storage, which the `EventImpl`
// keeps mapped while the handle or waiter lives; only atomics are accessed through them.
unsafe impl<E, S> Send for FutexHandle<E, S> {}
unsafe impl<E, S> Sync for FutexHandle<E, S> {}
unsafe impl<E, S> Send for FutexWaiter<E, S> {}
unsafe impl<E, S> Sync for FutexWaiter<E, S> {}

impl<E, S> Abandonable for FutexHandle<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E, S> Abandonable for FutexWaiter<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

fn mgmt<'a>(p: *const FutexMgmt) -> &'a FutexMgmt {
    // SAFETY: see the Send/Sync impls above.
    unsafe { &*p }
}

/// `FUTEX_WAIT` on `word` while it is 0, for at most `timeout` (None: no limit).
/// Returns false on EINTR.
fn futex_wait(word: &AtomicU32, timeout: Option<Duration>) -> bool {
    let ts = timeout.map(|t| libc::timespec {
        tv_sec: t.as_secs() as libc::time_t,
        tv_nsec: t.subsec_nanos() as libc::c_long,
    });
    let tsp = ts
        .as_ref()
        .map_or(std::ptr::null(), |t| t as *const libc::timespec);
    // SAFETY: a valid futex word (shared, so not FUTEX_PRIVATE) and timespec.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            0u32,
            tsp,
            std::ptr::null::<u32>(),
            0u32,
        )
    };
    !(r < 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR))
}

fn futex_wake(word: &AtomicU32) {
    // SAFETY: a valid futex word; waking has no other effect.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAKE,
            i32::MAX,
            std::ptr::null::<libc::timespec>(),
            std::ptr::null::<u32>(),
            0u32,
        );
    }
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> HandlerInterface<E, FutexMgmt, S>
    for FutexHandle<E, S>
{
    fn open(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &FutexMgmt,
    ) -> Result<Self, NotifierOpenError> {
        Ok(Self {
            mgmt,
            _data: PhantomData,
        })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        let m = mgmt(self.mgmt);
        // SeqCst on both sides: a listener that has not yet counted itself a sleeper
        // sees the new word before it sleeps; one that has is woken here.
        m.word.fetch_add(1, SeqCst);
        if m.sleepers.load(SeqCst) > 0 {
            futex_wake(&m.word);
        }
        Ok(())
    }
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> FutexWaiter<E, S> {
    fn sleep(&self, timeout: Option<Duration>) -> Result<(), ListenerWaitError> {
        let m = mgmt(self.mgmt);
        if m.word.load(SeqCst) == 0 {
            m.sleepers.fetch_add(1, SeqCst);
            let woken = m.word.load(SeqCst) != 0 || futex_wait(&m.word, timeout);
            m.sleepers.fetch_sub(1, SeqCst);
            if !woken {
                return Err(ListenerWaitError::InterruptSignal);
            }
        }
        self.empty_buffer()
    }
}

impl<E: EventState, S: DynamicStorage<State<E, FutexMgmt>>> WaiterInterface<E, FutexMgmt, S>
    for FutexWaiter<E, S>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(
        name: &FileName,
        config: &Configuration,
    ) -> Result<bool, NamedConceptRemoveError> {
        // Nothing of ours outside the storage, which `EventImpl` removes. But the dead
        // node being cleaned up may be a standard `ipc` one (an external agent through
        // iceoryx2's bindings) whose listener left its socket at the same path.
        // Remove that listener's socket and management storage as the standard event does.
        let standard = <StandardEvent as NamedConceptMgmt>::Configuration::default()
            .prefix(&config.prefix)
            .suffix(&config.suffix)
            .path_hint(&config.path_hint);
        // SAFETY: the caller's: nobody uses the listener any more.
        unsafe { StandardEvent::remove_cfg(name, &standard) }?;
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<FutexMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        let m = mgmt.write(FutexMgmt {
            word: AtomicU32::new(0),
            sleepers: AtomicU32::new(0),
        });
        Ok(Self {
            mgmt: m,
            _data: PhantomData,
        })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        self.empty_buffer()
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        self.sleep(Some(timeout))
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.sleep(None)
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        mgmt(self.mgmt).word.store(0, SeqCst);
        Ok(())
    }
}

/// The standard `ipc` event, whose leftovers [`FutexWaiter::remove`] also removes.
type StandardEvent = iceoryx2_cal::event::recommended::Ipc;

/// The futex event over iceoryx2's counting bit set of event ids.
pub type FutexEvent = EventImpl<
    RelocatableCountingBitSet,
    FutexMgmt,
    dynamic_storage::posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexMgmt>>,
    FutexHandle<
        RelocatableCountingBitSet,
        dynamic_storage::posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexMgmt>>,
    >,
    FutexWaiter<
        RelocatableCountingBitSet,
        dynamic_storage::posix_shared_memory::Storage<State<RelocatableCountingBitSet, FutexMgmt>>,
    >,
>;

/// iceoryx2's `ipc` service with the futex event: every other part (storage, shared
/// memory, connections, monitoring) is the same, so publish-subscribe ports of this
/// type and of `ipc::Service` in another process (the Python clients) meet.
#[derive(Debug, Clone)]
pub struct Swarm {}

impl iceoryx2::service::Service for Swarm {
    type StaticStorage = <Ipc as iceoryx2::service::Service>::StaticStorage;
    type ConfigSerializer = <Ipc as iceoryx2::service::Service>::ConfigSerializer;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        <Ipc as iceoryx2::service::Service>::PersistentDynamicStorage<T>;
    type Bag = <Ipc as iceoryx2::service::Service>::Bag;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        <Ipc as iceoryx2::service::Service>::DynamicStorage<T>;
    type ServiceNameHasher = <Ipc as iceoryx2::service::Service>::ServiceNameHasher;
    type SharedMemory = <Ipc as iceoryx2::service::Service>::SharedMemory;
    type ResizableSharedMemory = <Ipc as iceoryx2::service::Service>::ResizableSharedMemory;
    type Connection = <Ipc as iceoryx2::service::Service>::Connection;
    type Event = FutexEvent;
    type Monitoring = <Ipc as iceoryx2::service::Service>::Monitoring;
    type Reactor = <Ipc as iceoryx2::service::Service>::Reactor;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        <Ipc as iceoryx2::service::Service>::ArcThreadSafetyPolicy<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        <Ipc as iceoryx2::service::Service>::BlackboardMgmt<KeyType>;
    type BlackboardPayload = <Ipc as iceoryx2::service::Service>::BlackboardPayload;
    type UniqueId = <Ipc as iceoryx2::service::Service>::UniqueId;
}

impl iceoryx2::service::internal::ServiceInternal<Swarm> for Swarm {}

#[cfg(test)]
mod tests {
    use crate::services::{event_named, Create, EventLimits, Open};
    use std::sync::mpsc::channel;
    use std::time::{Duration, Instant};

    const LIMITS: EventLimits = EventLimits {
        notifiers: 2,
        listeners: 2,
        nodes: 4,
    };

    #[test]
    fn a_notification_wakes_a_sleeping_listener_and_none_is_lost_while_nobody_sleeps() {
        let run_id = format!("u-futex-{}", std::process::id());
        let name = contract::names::ServiceNames::new(&run_id).world_wake();
        let (ready, listening) = channel();
        let (id, service) = (run_id.clone(), name.clone());
        let sleeper = std::thread::spawn(move || {
            let node = crate::node::create_node(&id, "futex-listener").unwrap();
            let svc = event_named(&node, &service, &LIMITS, Create).unwrap();
            let listener = crate::port::listener(&svc).unwrap();
            // How many notifications one wait of at most `limit` got, and how long it took.
            let wait = |limit: Duration| {
                let t = Instant::now();
                let got = listener.timed_wait(|_| {}, limit).unwrap();
                (got, t.elapsed())
            };
            ready.send(()).unwrap();
            // 1: asleep when the notification comes.
            let (woken, asleep) = wait(Duration::from_secs(20));
            ready.send(()).unwrap();
            // 2: two notifications sent while nobody slept are there at once.
            std::thread::sleep(Duration::from_millis(200));
            let (pending, pending_wait) = wait(Duration::from_secs(20));
            // 3: nothing sent: the timeout, honoured.
            let (none, timed_out) = wait(Duration::from_millis(30));
            (woken, asleep, pending, pending_wait, none, timed_out)
        });
        let got = (|| {
            listening.recv_timeout(Duration::from_secs(30)).ok()?;
            let node = crate::node::create_node(&run_id, "futex-notifier").unwrap();
            let svc = event_named(&node, &name, &LIMITS, Open).unwrap();
            let notifier = crate::port::notifier(&svc).unwrap();
            std::thread::sleep(Duration::from_millis(100));
            notifier.notify().unwrap();
            listening.recv_timeout(Duration::from_secs(30)).ok()?;
            notifier.notify().unwrap();
            notifier.notify().unwrap();
            sleeper.join().ok()
        })();
        let _ = crate::clean::clean_run(&run_id);
        let (woken, asleep, pending, pending_wait, none, timed_out) =
            got.expect("the listener thread ended");
        assert_eq!(woken, 1, "one notification (id 0) while asleep");
        assert!(
            asleep >= Duration::from_millis(90),
            "woke before the notification: {asleep:?}"
        );
        assert!(
            asleep < Duration::from_secs(10),
            "slept past the notification: {asleep:?}"
        );
        assert_eq!(
            pending, 2,
            "the two notifications sent while nobody slept (a counting set)"
        );
        assert!(
            pending_wait < Duration::from_secs(10),
            "waited for a pending notification: {pending_wait:?}"
        );
        assert_eq!(none, 0);
        assert!(
            timed_out >= Duration::from_millis(30),
            "returned before its timeout: {timed_out:?}"
        );
        assert!(
            timed_out < Duration::from_secs(10),
            "slept past its timeout: {timed_out:?}"
        );
    }
}
