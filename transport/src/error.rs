//! The typed errors of the transport boundary: one enum per operation (make a node,
//! open a service, create one, make a port, send, receive, wait, list nodes), each
//! naming its service or node and keeping iceoryx2's own error as its source.
//!
//! [`Transient`] says which failures can go away by themselves, so that
//! [`crate::services::retry`] retries those and returns the others at once.

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::LoanError;
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError,
};
use iceoryx2::service::service_name::ServiceNameError;

/// Whether a failure can go away by itself, so that trying again later can succeed.
pub trait Transient {
    fn is_transient(&self) -> bool;
}

/// A run id that is not 1-40 characters of `[a-z0-9-]`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("run id `{id}` must be 1-40 characters of a-z, 0-9 and -")]
pub struct InvalidRunId {
    pub id: String,
}

/// Creating the iceoryx2 node of a process.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The run id is not valid (it names every file of the run).
    #[error(transparent)]
    InvalidRunId(#[from] InvalidRunId),
    /// The node name is not a valid iceoryx2 node name.
    #[error("`{node}` is not a valid node name")]
    InvalidName {
        node: String,
        #[source]
        cause: SemanticStringError,
    },
    /// The process may not create the node's files (another user's run?).
    #[error("no permission to create node `{node}` of run {run_id}")]
    InsufficientPermissions {
        node: String,
        run_id: String,
        #[source]
        cause: NodeCreationFailure,
    },
    /// iceoryx2 failed otherwise (system corrupted, internal failure, no unique id).
    #[error("creating node `{node}` of run {run_id} failed")]
    Failed {
        node: String,
        run_id: String,
        #[source]
        cause: NodeCreationFailure,
    },
}

impl NodeError {
    pub(crate) fn new(node: &str, run_id: &str, cause: NodeCreationFailure) -> Self {
        let (node, run_id) = (node.to_string(), run_id.to_string());
        match cause {
            NodeCreationFailure::InsufficientPermissions => Self::InsufficientPermissions {
                node,
                run_id,
                cause,
            },
            _ => Self::Failed {
                node,
                run_id,
                cause,
            },
        }
    }
}

/// No iceoryx2 node creation failure goes away by waiting.
impl Transient for NodeError {
    fn is_transient(&self) -> bool {
        false
    }
}

/// What iceoryx2 said when a service could not be opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum OpenCause {
    #[error(transparent)]
    PublishSubscribe(#[from] PublishSubscribeOpenError),
    #[error(transparent)]
    Event(#[from] EventOpenError),
}

/// Opening a service that another process (its owner, normally the world) creates.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The name is not a valid iceoryx2 service name.
    #[error("`{service}` is not a valid service name")]
    InvalidName {
        service: String,
        #[source]
        cause: ServiceNameError,
    },
    /// The service does not exist yet: its owner has not created it (transient).
    #[error("service {service} does not exist yet (is the process that creates it running, with the same --run-id?)")]
    NotYetCreated {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// The service is being created or removed right now (transient).
    #[error("service {service} is being created or removed")]
    NotReady {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// A signal cut the call short (transient: a stop is seen by the caller's stop check).
    #[error("opening service {service} was interrupted by a signal")]
    Interrupted {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// The service carries another payload or header type: binaries of another version, or another type behind the name.
    #[error("service {service} exists with another payload type: its creator is another build of the binaries, or another type is behind the name")]
    IncompatibleTypes {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// The service was created by another iceoryx2 version.
    #[error(
        "service {service} was created by another iceoryx2 version (binaries of another build)"
    )]
    VersionMismatch {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// The service exists with other settings: messaging pattern, attributes, or smaller limits than asked for.
    #[error("service {service} exists with incompatible settings (messaging pattern, attributes or limits)")]
    IncompatibleSettings {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// The process may not open the service (another user's run?).
    #[error("no permission to open service {service} (is the run another user's?)")]
    InsufficientPermissions {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// As many processes as the service allows have it open already.
    #[error("service {service} is open in as many processes as it allows")]
    TooManyNodes {
        service: String,
        #[source]
        cause: OpenCause,
    },
    /// iceoryx2 failed otherwise (corrupted service, internal failure).
    #[error("opening service {service} failed")]
    Failed {
        service: String,
        #[source]
        cause: OpenCause,
    },
}

impl OpenError {
    /// Classify iceoryx2's open error `cause` of `service`.
    pub fn new(service: &str, cause: impl Into<OpenCause>) -> Self {
        use EventOpenError as E;
        use PublishSubscribeOpenError as P;
        let cause = cause.into();
        let service = service.to_string();
        match cause {
            OpenCause::PublishSubscribe(P::DoesNotExist) | OpenCause::Event(E::DoesNotExist) => {
                Self::NotYetCreated { service, cause }
            }
            OpenCause::PublishSubscribe(P::HangsInCreation | P::IsMarkedForDestruction)
            | OpenCause::Event(E::HangsInCreation | E::IsMarkedForDestruction) => {
                Self::NotReady { service, cause }
            }
            OpenCause::PublishSubscribe(P::Interrupt) | OpenCause::Event(E::Interrupt) => {
                Self::Interrupted { service, cause }
            }
            OpenCause::PublishSubscribe(P::IncompatibleTypes) => {
                Self::IncompatibleTypes { service, cause }
            }
            OpenCause::PublishSubscribe(P::VersionMismatch)
            | OpenCause::Event(E::VersionMismatch) => Self::VersionMismatch { service, cause },
            OpenCause::PublishSubscribe(
                P::IncompatibleMessagingPattern
                | P::IncompatibleAttributes
                | P::DoesNotSupportRequestedMinBufferSize
                | P::DoesNotSupportRequestedMinHistorySize
                | P::DoesNotSupportRequestedMinSubscriberBorrowedSamples
                | P::DoesNotSupportRequestedAmountOfPublishers
                | P::DoesNotSupportRequestedAmountOfSubscribers
                | P::DoesNotSupportRequestedAmountOfNodes
                | P::IncompatibleOverflowBehavior,
            )
            | OpenCause::Event(
                E::IncompatibleMessagingPattern
                | E::IncompatibleAttributes
                | E::IncompatibleDeadline
                | E::IncompatibleNotifierCreatedEvent
                | E::IncompatibleNotifierDroppedEvent
                | E::IncompatibleNotifierDeadEvent
                | E::DoesNotSupportRequestedAmountOfNotifiers
                | E::DoesNotSupportRequestedAmountOfListeners
                | E::DoesNotSupportRequestedMaxEventId
                | E::DoesNotSupportRequestedAmountOfNodes,
            ) => Self::IncompatibleSettings { service, cause },
            OpenCause::PublishSubscribe(P::InsufficientPermissions)
            | OpenCause::Event(E::InsufficientPermissions) => {
                Self::InsufficientPermissions { service, cause }
            }
            OpenCause::PublishSubscribe(P::ExceedsMaxNumberOfNodes)
            | OpenCause::Event(E::ExceedsMaxNumberOfNodes) => Self::TooManyNodes { service, cause },
            OpenCause::PublishSubscribe(
                P::InternalFailure
                | P::ServiceInCorruptedState
                | P::UnableToCreateServiceTag
                | P::UnableToAcquireTypeDefinition
                | P::InvalidTypeDefinition,
            )
            | OpenCause::Event(
                E::InternalFailure | E::ServiceInCorruptedState | E::UnableToCreateServiceTag,
            ) => Self::Failed { service, cause },
        }
    }

    /// The service this error is about.
    pub fn service(&self) -> &str {
        match self {
            Self::InvalidName { service, .. }
            | Self::NotYetCreated { service, .. }
            | Self::NotReady { service, .. }
            | Self::Interrupted { service, .. }
            | Self::IncompatibleTypes { service, .. }
            | Self::VersionMismatch { service, .. }
            | Self::IncompatibleSettings { service, .. }
            | Self::InsufficientPermissions { service, .. }
            | Self::TooManyNodes { service, .. }
            | Self::Failed { service, .. } => service,
        }
    }
}

/// Only a service that is not there yet, or half made, can be there later.
impl Transient for OpenError {
    fn is_transient(&self) -> bool {
        matches!(
            self,
            Self::NotYetCreated { .. } | Self::NotReady { .. } | Self::Interrupted { .. }
        )
    }
}

/// What iceoryx2 said when a service could not be created.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CreateCause {
    #[error(transparent)]
    PublishSubscribe(#[from] PublishSubscribeCreateError),
    #[error(transparent)]
    Event(#[from] EventCreateError),
}

/// Creating a service of the run (the world, its owner, does this once per service).
#[derive(Debug, thiserror::Error)]
pub enum CreateError {
    /// The name is not a valid iceoryx2 service name.
    #[error("`{service}` is not a valid service name")]
    InvalidName {
        service: String,
        #[source]
        cause: ServiceNameError,
    },
    /// The service exists and other live processes of the run hold it: the run id is in use.
    #[error("service {service} already exists and {live_nodes} other live process(es) of the run hold it: the run id is in use (another world with the same --run-id?)")]
    RunIdInUse {
        service: String,
        live_nodes: usize,
        #[source]
        cause: CreateCause,
    },
    /// The service exists but no other live process of the run holds it: an earlier run's leftovers.
    #[error("service {service} is left over from an earlier run with this id (`swarm clean <run id>` removes it)")]
    LeftOver {
        service: String,
        #[source]
        cause: CreateCause,
    },
    /// The process may not create the service's files.
    #[error("no permission to create service {service}")]
    InsufficientPermissions {
        service: String,
        #[source]
        cause: CreateCause,
    },
    /// The limits contradict each other (a history longer than the subscriber buffer, ...).
    #[error("service {service}: the limits it is created with contradict each other")]
    InvalidSettings {
        service: String,
        #[source]
        cause: CreateCause,
    },
    /// A signal cut the call short.
    #[error("creating service {service} was interrupted by a signal")]
    Interrupted {
        service: String,
        #[source]
        cause: CreateCause,
    },
    /// iceoryx2 failed otherwise (corrupted state, internal failure, no unique id).
    #[error("creating service {service} failed")]
    Failed {
        service: String,
        #[source]
        cause: CreateCause,
    },
}

impl CreateError {
    /// Classify iceoryx2's create error `cause` of `service`. `live_nodes` counts the other
    /// live nodes of the run, asked only when the service is found to exist already.
    pub fn new(
        service: &str,
        cause: impl Into<CreateCause>,
        live_nodes: impl FnOnce() -> usize,
    ) -> Self {
        use EventCreateError as E;
        use PublishSubscribeCreateError as P;
        let cause = cause.into();
        let service = service.to_string();
        match cause {
            CreateCause::PublishSubscribe(
                P::AlreadyExists | P::IsBeingCreatedByAnotherInstance | P::HangsInCreation,
            )
            | CreateCause::Event(E::AlreadyExists | E::IsBeingCreatedByAnotherInstance) => {
                match live_nodes() {
                    0 => Self::LeftOver { service, cause },
                    live_nodes => Self::RunIdInUse {
                        service,
                        live_nodes,
                        cause,
                    },
                }
            }
            CreateCause::PublishSubscribe(P::InsufficientPermissions)
            | CreateCause::Event(E::InsufficientPermissions) => {
                Self::InsufficientPermissions { service, cause }
            }
            CreateCause::PublishSubscribe(P::SubscriberBufferMustBeLargerThanHistorySize)
            | CreateCause::Event(E::EventIdExceedsMaxSupportedValue) => {
                Self::InvalidSettings { service, cause }
            }
            CreateCause::PublishSubscribe(P::Interrupt) | CreateCause::Event(E::Interrupt) => {
                Self::Interrupted { service, cause }
            }
            CreateCause::PublishSubscribe(
                P::ServiceInCorruptedState
                | P::InternalFailure
                | P::UnableToCreateServiceTag
                | P::ServiceConfigCouldNotBeCreated
                | P::UnableToAcquireTypeDefinition
                | P::InvalidTypeDefinition
                | P::UnableToGenerateUniqueServiceId,
            )
            | CreateCause::Event(
                E::ServiceInCorruptedState
                | E::InternalFailure
                | E::UnableToCreateServiceTag
                | E::ServiceConfigCouldNotBeCreated
                | E::UnableToGenerateUniqueServiceId,
            ) => Self::Failed { service, cause },
        }
    }

    /// The service this error is about.
    pub fn service(&self) -> &str {
        match self {
            Self::InvalidName { service, .. }
            | Self::RunIdInUse { service, .. }
            | Self::LeftOver { service, .. }
            | Self::InsufficientPermissions { service, .. }
            | Self::InvalidSettings { service, .. }
            | Self::Interrupted { service, .. }
            | Self::Failed { service, .. } => service,
        }
    }
}

/// The owner never waits: a run id in use must fail the run at once.
impl Transient for CreateError {
    fn is_transient(&self) -> bool {
        false
    }
}

/// What iceoryx2 said when a port could not be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PortCause {
    #[error(transparent)]
    Publisher(#[from] PublisherCreateError),
    #[error(transparent)]
    Subscriber(#[from] SubscriberCreateError),
    #[error(transparent)]
    Notifier(#[from] NotifierCreateError),
    #[error(transparent)]
    Listener(#[from] ListenerCreateError),
}

impl PortCause {
    /// The kind of port: publisher, subscriber, notifier or listener.
    pub fn port(&self) -> &'static str {
        match self {
            Self::Publisher(_) => "publisher",
            Self::Subscriber(_) => "subscriber",
            Self::Notifier(_) => "notifier",
            Self::Listener(_) => "listener",
        }
    }
}

/// Making a publisher, subscriber, notifier or listener on an open service.
#[derive(Debug, thiserror::Error)]
pub enum PortError {
    /// The service has as many ports of this kind as it was created for.
    #[error("a {port} on service {service}: the service has as many as it allows (is a process of the run started twice?)", port = .cause.port())]
    TooMany {
        service: String,
        #[source]
        cause: PortCause,
    },
    /// A subscriber asks for more buffer or history than the service was created with.
    #[error("a {port} on service {service} asks for more buffer or history than the service offers (binaries of another build?)", port = .cause.port())]
    ExceedsService {
        service: String,
        #[source]
        cause: PortCause,
    },
    /// iceoryx2 could not make the port's resources.
    #[error("making a {port} on service {service} failed", port = .cause.port())]
    Failed {
        service: String,
        #[source]
        cause: PortCause,
    },
}

impl PortError {
    /// Classify iceoryx2's port error `cause` on `service`.
    pub fn new(service: &str, cause: impl Into<PortCause>) -> Self {
        let cause = cause.into();
        let service = service.to_string();
        match cause {
            PortCause::Publisher(PublisherCreateError::ExceedsMaxSupportedPublishers)
            | PortCause::Subscriber(SubscriberCreateError::ExceedsMaxSupportedSubscribers)
            | PortCause::Notifier(NotifierCreateError::ExceedsMaxSupportedNotifiers)
            | PortCause::Listener(ListenerCreateError::ExceedsMaxSupportedListeners) => {
                Self::TooMany { service, cause }
            }
            PortCause::Subscriber(
                SubscriberCreateError::BufferSizeExceedsMaxSupportedBufferSizeOfService
                | SubscriberCreateError::HistoryRequestExceedsHistorySizeOfService
                | SubscriberCreateError::HistoryRequestExceedsBufferSizeOfSubscriber,
            ) => Self::ExceedsService { service, cause },
            _ => Self::Failed { service, cause },
        }
    }
}

/// Publishing a sample or notifying an event.
#[derive(Debug, thiserror::Error)]
pub enum SendError {
    /// No sample could be loaned: the shared memory is used up, or the slice is longer than the publisher was sized for.
    #[error("loaning a sample on service {service} failed")]
    Loan {
        service: String,
        #[source]
        cause: LoanError,
    },
    /// The sample could not be delivered to every subscriber.
    #[error("sending on service {service} failed")]
    Deliver {
        service: String,
        #[source]
        cause: iceoryx2::port::SendError,
    },
    /// The listeners could not be notified.
    #[error("notifying service {service} failed")]
    Notify {
        service: String,
        #[source]
        cause: NotifierNotifyError,
    },
}

/// Taking the next sample from a subscriber.
#[derive(Debug, thiserror::Error)]
pub enum ReceiveError {
    /// The subscriber holds as many samples as it may borrow (samples not released).
    #[error("receiving on service {service}: every sample it may borrow is held")]
    TooManyBorrowed {
        service: String,
        #[source]
        cause: iceoryx2::port::ReceiveError,
    },
    /// The connection to a publisher could not be set up.
    #[error("receiving on service {service}: connecting to a publisher failed")]
    Connection {
        service: String,
        #[source]
        cause: iceoryx2::port::ReceiveError,
    },
}

impl ReceiveError {
    /// Classify iceoryx2's receive error `cause` on `service`.
    pub fn new(service: &str, cause: iceoryx2::port::ReceiveError) -> Self {
        let service = service.to_string();
        match cause {
            iceoryx2::port::ReceiveError::ExceedsMaxBorrows => {
                Self::TooManyBorrowed { service, cause }
            }
            iceoryx2::port::ReceiveError::ConnectionFailure(_) => {
                Self::Connection { service, cause }
            }
        }
    }
}

/// Sleeping on an event listener.
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    /// Draining the listener's notifications failed.
    #[error("draining event service {service} failed")]
    Drain {
        service: String,
        #[source]
        cause: ListenerWaitError,
    },
}

/// Listing the nodes of a run (to clean up after it).
#[derive(Debug, thiserror::Error)]
pub enum ListError {
    /// The run id is not valid.
    #[error(transparent)]
    InvalidRunId(#[from] InvalidRunId),
    /// iceoryx2 could not list the nodes (permissions, interrupt, internal failure).
    #[error("listing the nodes of run {run_id} failed")]
    Failed {
        run_id: String,
        #[source]
        cause: NodeListFailure,
    },
}
