//! The crate's error type.
//!
//! Set-up errors (node, service, port creation) carry the full service name as a
//! `String`: they happen once at start-up. Hot-path errors (loan, send, receive, notify,
//! wait) carry only the `Copy` [`Channel`] so that producing them does not allocate.

use core::time::Duration;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::client::RequestSendError;
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::service_name::ServiceNameError;

use crate::names::Channel;

/// Listener wait failure as re-exported by iceoryx2.
pub use iceoryx2::port::listener::ListenerWaitError;

/// Everything that can go wrong in wbc-ipc.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// A robot or controller prefix is malformed.
    #[error("invalid channel prefix {prefix:?}: {reason}")]
    InvalidPrefix {
        /// The prefix given.
        prefix: String,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// The node name is not accepted by iceoryx2.
    #[error("invalid iceoryx2 node name {name:?}")]
    InvalidNodeName {
        /// The name given.
        name: String,
    },
    /// iceoryx2 could not create the node.
    #[error(
        "cannot create iceoryx2 node {name:?}: {source}; check that the iceoryx2 files \
         (/dev/shm/iox2_*, /tmp/iceoryx2/) belong to this user and were not written by \
         another: iceoryx2 0.10 creates its global management file world-writable (see \
         docs/security.md)"
    )]
    Node {
        /// Node name.
        name: String,
        /// iceoryx2's reason.
        source: NodeCreationFailure,
    },
    /// A service name was refused by iceoryx2 (too long after prefixing).
    #[error("invalid service name {service:?}: {source}")]
    InvalidServiceName {
        /// The full name.
        service: String,
        /// iceoryx2's reason.
        source: ServiceNameError,
    },
    /// A service attribute of `crate::attributes` does not fit iceoryx2's limits (a
    /// programming error, caught by the crate's tests).
    #[error("service {service:?}: attribute {key:?} has an invalid {what}")]
    InvalidAttribute {
        /// The full service name.
        service: String,
        /// The attribute key.
        key: &'static str,
        /// What iceoryx2 refused.
        what: &'static str,
    },
    /// The service exists with another payload type name, size or alignment: another
    /// build of wbc (or a tool) uses another version of the message.
    #[error(
        "channel {service} has another message version: this build expects {expected} \
         ({size} bytes); rebuild every wbc process from the same sources"
    )]
    IncompatibleVersion {
        /// The full service name.
        service: String,
        /// The versioned type name this build uses.
        expected: &'static str,
        /// Size of this build's payload, bytes.
        size: usize,
    },
    /// The service exists with settings that do not satisfy ours (limits, history,
    /// overflow behaviour): some process built it without wbc-ipc's function.
    #[error(
        "channel {service} exists with incompatible settings ({detail}); every process \
         must create it through wbc-ipc"
    )]
    IncompatibleSettings {
        /// The full service name.
        service: String,
        /// Which setting differs, and the contract's value where it has one.
        detail: String,
    },
    /// Any other failure to open or create a publish–subscribe service.
    #[error("cannot open or create publish-subscribe channel {service}: {source}")]
    PubSubService {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Any other failure to open or create an event service.
    #[error("cannot open or create event channel {service}: {source}")]
    EventService {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: EventOpenOrCreateError,
    },
    /// Any other failure to open or create a request–response service.
    #[error("cannot open or create request-response channel {service}: {source}")]
    RpcService {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: RequestResponseOpenOrCreateError,
    },
    /// The channel already has as many ports of this kind as it allows, e.g. a second
    /// torque publisher while a controller is running.
    #[error(
        "channel {service} allows at most {max} {role}(s) and already has them: \
         another instance is probably running"
    )]
    TooManyPorts {
        /// The full service name.
        service: String,
        /// "publisher", "subscriber", "notifier", "listener", "client" or "server".
        role: &'static str,
        /// The limit.
        max: usize,
    },
    /// The service exists, but whoever created it chose other settings than the
    /// contract's (iceoryx2 only checks that they are at least as large): e.g. a torque
    /// channel with 4 publishers would let a second controller drive the robot.
    #[error(
        "channel {service} was created with {setting} = {found}, the wbc contract says \
         {contract}: some process other than wbc created it; stop that process, and start \
         the wbc processes again once the channel is gone (`wbc-probe list` shows it)"
    )]
    ContractViolated {
        /// The full service name.
        service: String,
        /// The iceoryx2 setting that differs.
        setting: &'static str,
        /// The contract's value.
        contract: String,
        /// The value the service was created with.
        found: String,
    },
    /// Publisher creation failed for another reason.
    #[error("cannot create publisher on {service}: {source}")]
    PublisherCreate {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: PublisherCreateError,
    },
    /// Subscriber creation failed for another reason.
    #[error("cannot create subscriber on {service}: {source}")]
    SubscriberCreate {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: SubscriberCreateError,
    },
    /// Notifier creation failed for another reason.
    #[error("cannot create notifier on {service}: {source}")]
    NotifierCreate {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: NotifierCreateError,
    },
    /// Listener creation failed for another reason.
    #[error("cannot create listener on {service}: {source}")]
    ListenerCreate {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: ListenerCreateError,
    },
    /// Client creation failed for another reason.
    #[error("cannot create client on {service}: {source}")]
    ClientCreate {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: ClientCreateError,
    },
    /// Server creation failed for another reason.
    #[error("cannot create server on {service}: {source}")]
    ServerCreate {
        /// The full service name.
        service: String,
        /// iceoryx2's reason.
        source: ServerCreateError,
    },
    /// No shared-memory sample could be loaned (all in flight, or out of memory).
    #[error("cannot loan a sample on {channel}: {source}")]
    Loan {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: LoanError,
    },
    /// Connecting to new subscribers failed.
    #[error("cannot update connections on {channel}: {source}")]
    Connect {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: ConnectionFailure,
    },
    /// A sample could not be delivered.
    #[error("cannot send on {channel}: {source}")]
    Send {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: SendError,
    },
    /// Receiving failed (not "no data": that is `Ok(None)`/`Ok(0)`).
    #[error("cannot receive on {channel}: {source}")]
    Receive {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: ReceiveError,
    },
    /// A notification could not be sent.
    #[error("cannot notify on {channel}: {source}")]
    Notify {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: NotifierNotifyError,
    },
    /// Waiting on a listener failed.
    #[error("cannot wait on {channel}: {source}")]
    Wait {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: ListenerWaitError,
    },
    /// A wait was interrupted by a signal; check the shutdown flag and wait again.
    #[error("waiting on {channel} was interrupted by a signal")]
    Interrupted {
        /// The channel.
        channel: Channel,
    },
    /// A request could not be sent.
    #[error("cannot send request on {channel}: {source}")]
    RequestSend {
        /// The channel.
        channel: Channel,
        /// iceoryx2's reason.
        source: RequestSendError,
    },
    /// A request reached no server.
    #[error("no server on {channel}: is the plant running with the same prefixes?")]
    NoServer {
        /// The channel.
        channel: Channel,
    },
    /// The server went away before answering.
    #[error("the server on {channel} disconnected before answering")]
    ServerGone {
        /// The channel.
        channel: Channel,
    },
    /// No answer arrived in time.
    #[error("no answer on {channel} within {timeout:?}")]
    Timeout {
        /// The channel.
        channel: Channel,
        /// How long we waited.
        timeout: Duration,
    },
}

/// `what` and the contract's value of the setting (docs/channels.md, service settings): a
/// peer that created the service by hand learns which value to use.
fn contract(what: &str, value: impl std::fmt::Display) -> String {
    format!("{what} (the contract: {value})")
}

/// Maps a publish–subscribe open/create failure to the precise error.
pub(crate) fn pubsub_error(
    service: &str,
    expected: &'static str,
    size: usize,
    settings: &crate::service::PubSubSettings,
    e: PublishSubscribeOpenOrCreateError,
) -> IpcError {
    use PublishSubscribeOpenError as O;
    let service = service.to_owned();
    let s = settings;
    let detail = match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(o) => match o {
            O::IncompatibleTypes => {
                return IpcError::IncompatibleVersion {
                    service,
                    expected,
                    size,
                }
            }
            O::IncompatibleMessagingPattern => {
                "the name is used by another messaging pattern with the same name".to_string()
            }
            O::IncompatibleOverflowBehavior => contract("enable_safe_overflow differs", s.safe_overflow),
            O::DoesNotSupportRequestedMinBufferSize => {
                contract("subscriber buffer size too small", s.subscriber_buffer)
            }
            O::DoesNotSupportRequestedMinHistorySize => contract("history size too small", s.history_size),
            O::DoesNotSupportRequestedMinSubscriberBorrowedSamples => {
                contract("subscriber borrowed samples too few", s.subscriber_max_borrowed)
            }
            O::DoesNotSupportRequestedAmountOfPublishers => {
                contract("max publishers too small", s.max_publishers)
            }
            O::DoesNotSupportRequestedAmountOfSubscribers => {
                contract("max subscribers too small", s.max_subscribers)
            }
            O::DoesNotSupportRequestedAmountOfNodes => contract("max nodes too small", s.max_nodes),
            O::IncompatibleAttributes => "attributes differ".to_string(),
            _ => return IpcError::PubSubService { service, source: e },
        },
        _ => return IpcError::PubSubService { service, source: e },
    };
    IpcError::IncompatibleSettings { service, detail }
}

/// Maps an event open/create failure to the precise error.
pub(crate) fn event_error(
    service: &str,
    settings: &crate::service::EventSettings,
    e: EventOpenOrCreateError,
) -> IpcError {
    use EventOpenError as O;
    let service = service.to_owned();
    let s = settings;
    let text = |t: &str| t.to_string();
    let detail = match e {
        EventOpenOrCreateError::EventOpenError(o) => match o {
            O::IncompatibleMessagingPattern => text("the name is used by another messaging pattern"),
            O::IncompatibleAttributes => text("attributes differ"),
            O::IncompatibleDeadline => contract("deadline differs", "none"),
            O::IncompatibleNotifierCreatedEvent => contract("notifier-created event differs", "none"),
            O::IncompatibleNotifierDroppedEvent => contract("notifier-dropped event differs", "none"),
            O::IncompatibleNotifierDeadEvent => contract("notifier-dead event differs", "none"),
            O::DoesNotSupportRequestedAmountOfNotifiers => {
                contract("max notifiers too small", s.max_notifiers)
            }
            O::DoesNotSupportRequestedAmountOfListeners => {
                contract("max listeners too small", s.max_listeners)
            }
            O::DoesNotSupportRequestedMaxEventId => contract("max event id too small", s.event_id_max_value),
            O::DoesNotSupportRequestedAmountOfNodes => contract("max nodes too small", s.max_nodes),
            _ => return IpcError::EventService { service, source: e },
        },
        _ => return IpcError::EventService { service, source: e },
    };
    IpcError::IncompatibleSettings { service, detail }
}

/// Maps a request–response open/create failure to the precise error.
pub(crate) fn rpc_error(
    service: &str,
    expected: &'static str,
    size: usize,
    e: RequestResponseOpenOrCreateError,
) -> IpcError {
    use RequestResponseOpenError as O;
    let service = service.to_owned();
    let detail = match e {
        RequestResponseOpenOrCreateError::RequestResponseOpenError(o) => match o {
            O::IncompatibleRequestOrResponseType => {
                return IpcError::IncompatibleVersion {
                    service,
                    expected,
                    size,
                }
            }
            O::IncompatibleMessagingPattern => "the name is used by another messaging pattern".to_string(),
            O::IncompatibleAttributes => "attributes differ".to_string(),
            O::IncompatibleOverflowBehaviorForRequests => "request overflow behaviour differs".to_string(),
            O::IncompatibleOverflowBehaviorForResponses => "response overflow behaviour differs".to_string(),
            O::IncompatibleBehaviorForFireAndForgetRequests => "fire-and-forget setting differs".to_string(),
            O::DoesNotSupportRequestedAmountOfClientRequestLoans => "request loans too few".to_string(),
            O::DoesNotSupportRequestedAmountOfActiveRequestsPerClient => {
                "active requests per client too few".to_string()
            }
            O::DoesNotSupportRequestedResponseBufferSize => "response buffer too small".to_string(),
            O::DoesNotSupportRequestedAmountOfServers => "max servers too small".to_string(),
            O::DoesNotSupportRequestedAmountOfClients => "max clients too small".to_string(),
            O::DoesNotSupportRequestedAmountOfNodes => "max nodes too small".to_string(),
            O::DoesNotSupportRequestedAmountOfBorrowedResponsesPerPendingResponse => {
                "borrowed responses per request too few".to_string()
            }
            _ => return IpcError::RpcService { service, source: e },
        },
        _ => return IpcError::RpcService { service, source: e },
    };
    IpcError::IncompatibleSettings { service, detail }
}

impl IpcError {
    /// True for [`IpcError::IncompatibleVersion`].
    pub fn is_version_mismatch(&self) -> bool {
        matches!(self, IpcError::IncompatibleVersion { .. })
    }
}
