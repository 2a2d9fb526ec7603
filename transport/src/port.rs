//! Ports that know their service: each wraps an iceoryx2 publisher, subscriber,
//! notifier or listener together with the name of its service, so that every failure
//! on the hot path is a typed error naming the service (at no cost until it fails).
//! Anything else of the iceoryx2 port is reached through `Deref`.

use crate::error::{PortCause, PortError, ReceiveError, SendError};
use crate::Ipc;
use iceoryx2::prelude::{IceoryxSend, PortFactory, ZeroCopySend};
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use iceoryx2::service::Service;
use std::fmt::Debug;
use std::mem::MaybeUninit;
use std::ops::Deref;

/// A publisher of `P` (with user header `H`) on a named service.
pub struct Publisher<P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend = ()> {
    inner: iceoryx2::port::publisher::Publisher<Ipc, P, H>,
    service: String,
}

/// A subscriber to `P` (with user header `H`) on a named service.
pub struct Subscriber<P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend = ()> {
    inner: iceoryx2::port::subscriber::Subscriber<Ipc, P, H>,
    service: String,
}

/// A notifier on a named event service (of the runtime's service type unless `S` says
/// otherwise).
pub struct Notifier<S: Service = Ipc> {
    inner: iceoryx2::port::notifier::Notifier<S>,
    service: String,
}

/// A listener on a named event service (what a [`crate::wait::Waiter`] sleeps on).
pub struct Listener<S: Service = Ipc> {
    pub(crate) inner: iceoryx2::port::listener::Listener<S>,
    service: String,
}

/// The port `made` on `service`, with the service's name, or the typed error naming it.
fn named<T>(
    service: &impl PortFactory,
    made: Result<T, impl Into<PortCause>>,
) -> Result<(T, String), PortError> {
    let name = service.name().as_str().to_string();
    match made {
        Ok(port) => Ok((port, name)),
        Err(cause) => Err(PortError::new(&name, cause)),
    }
}

/// A publisher on `service`.
pub fn publisher<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend>(
    service: &publish_subscribe::PortFactory<Ipc, P, H>,
) -> Result<Publisher<P, H>, PortError> {
    let (inner, service) = named(service, service.publisher_builder().create())?;
    Ok(Publisher { inner, service })
}

/// A publisher of slices of up to `max_len` elements on `service`.
pub fn slice_publisher<P: Debug + ZeroCopySend, H: Debug + ZeroCopySend>(
    service: &publish_subscribe::PortFactory<Ipc, [P], H>,
    max_len: usize,
) -> Result<Publisher<[P], H>, PortError> {
    let made = service
        .publisher_builder()
        .initial_max_slice_len(max_len)
        .create();
    let (inner, service) = named(service, made)?;
    Ok(Publisher { inner, service })
}

/// A subscriber on `service` (receiving first as much history as the service keeps).
pub fn subscriber<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend>(
    service: &publish_subscribe::PortFactory<Ipc, P, H>,
) -> Result<Subscriber<P, H>, PortError> {
    let (inner, service) = named(service, service.subscriber_builder().create())?;
    Ok(Subscriber { inner, service })
}

/// A subscriber on `service` that first receives up to `history` samples sent before it
/// connected.
pub fn subscriber_with_history<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend>(
    service: &publish_subscribe::PortFactory<Ipc, P, H>,
    history: usize,
) -> Result<Subscriber<P, H>, PortError> {
    let made = service
        .subscriber_builder()
        .history_request(history)
        .create();
    let (inner, service) = named(service, made)?;
    Ok(Subscriber { inner, service })
}

/// A notifier on the event `service`.
pub fn notifier<S: Service>(service: &event::PortFactory<S>) -> Result<Notifier<S>, PortError> {
    let (inner, service) = named(service, service.notifier_builder().create())?;
    Ok(Notifier { inner, service })
}

/// A listener on the event `service`.
pub fn listener<S: Service>(service: &event::PortFactory<S>) -> Result<Listener<S>, PortError> {
    let (inner, service) = named(service, service.listener_builder().create())?;
    Ok(Listener { inner, service })
}

impl<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend> Publisher<P, H> {
    /// The service this publisher sends on.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Send a loaned and written `sample`; returns the number of subscribers reached.
    pub fn send(&self, sample: SampleMut<Ipc, P, H>) -> Result<usize, SendError> {
        sample.send().map_err(|cause| SendError::Deliver {
            service: self.service.clone(),
            cause,
        })
    }
}

impl<P: Debug + IceoryxSend + ZeroCopySend, H: Debug + Default + ZeroCopySend> Publisher<P, H> {
    /// Send a copy of `value`; returns the number of subscribers reached.
    pub fn send_copy(&self, value: P) -> Result<usize, SendError> {
        self.inner
            .send_copy(value)
            .map_err(|cause| SendError::Deliver {
                service: self.service.clone(),
                cause,
            })
    }
}

impl<P: Debug + ZeroCopySend, H: Debug + Default + ZeroCopySend> Publisher<[P], H> {
    /// Loan an uninitialised slice of `len` elements in shared memory.
    pub fn loan_slice_uninit(
        &self,
        len: usize,
    ) -> Result<SampleMutUninit<Ipc, [MaybeUninit<P>], H>, SendError> {
        self.inner
            .loan_slice_uninit(len)
            .map_err(|cause| SendError::Loan {
                service: self.service.clone(),
                cause,
            })
    }
}

impl<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend> Deref for Publisher<P, H> {
    type Target = iceoryx2::port::publisher::Publisher<Ipc, P, H>;
    fn deref(&self) -> &Self::Target {
        &self.inner
    }
}

impl<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend> Subscriber<P, H> {
    /// The service this subscriber receives from.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn error(&self, cause: iceoryx2::port::ReceiveError) -> ReceiveError {
        ReceiveError::new(&self.service, cause)
    }
}

impl<P: Debug + IceoryxSend, H: Debug + ZeroCopySend> Subscriber<P, H> {
    /// The next sample, if one is there.
    pub fn receive(&self) -> Result<Option<Sample<Ipc, P, H>>, ReceiveError> {
        self.inner.receive().map_err(|e| self.error(e))
    }
}

impl<P: Debug + ZeroCopySend, H: Debug + ZeroCopySend> Subscriber<[P], H> {
    /// The next slice sample, if one is there.
    pub fn receive(&self) -> Result<Option<Sample<Ipc, [P], H>>, ReceiveError> {
        self.inner.receive().map_err(|e| self.error(e))
    }
}

impl<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend> Deref for Subscriber<P, H> {
    type Target = iceoryx2::port::subscriber::Subscriber<Ipc, P, H>;
    fn deref(&self) -> &Self::Target {
        &self.inner
    }
}

impl<S: Service> Notifier<S> {
    /// The event service this notifier signals.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Wake every listener; returns how many were notified.
    pub fn notify(&self) -> Result<usize, SendError> {
        self.inner.notify().map_err(|cause| SendError::Notify {
            service: self.service.clone(),
            cause,
        })
    }
}

impl<S: Service> Deref for Notifier<S> {
    type Target = iceoryx2::port::notifier::Notifier<S>;
    fn deref(&self) -> &Self::Target {
        &self.inner
    }
}

impl<S: Service> Listener<S> {
    /// The event service this listener is woken by.
    pub fn service(&self) -> &str {
        &self.service
    }
}

impl<S: Service> Deref for Listener<S> {
    type Target = iceoryx2::port::listener::Listener<S>;
    fn deref(&self) -> &Self::Target {
        &self.inner
    }
}
