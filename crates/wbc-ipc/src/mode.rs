//! Control-mode changes: a request with an answer, over the request–response service
//! `{robot}/joints/control_mode:rpc`. A mode change is rare and must not be lost or
//! applied silently, hence not a plain topic.

use core::mem::size_of;
use core::time::Duration;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::client::ClientCreateError;
use iceoryx2::service::port_factory::request_response;
use iceoryx2::service::port_factory::server::ServerCreateError;

use iceoryx2::service::builder::request_response::RequestResponseOpenError;

use crate::attributes::{self, Pattern};
use crate::error::rpc_error;
use crate::msg::{ControlMode, Header, ModeRequest, ModeResponse};
use crate::names::{Channel, ChannelNames};
use crate::service::{IpcNode, IpcService};
use crate::{monotonic_ns, IpcError};

/// The iceoryx2 request–response factory of the mode service.
pub type ModeFactory = request_response::PortFactory<IpcService, ModeRequest, (), ModeResponse, ()>;

/// Settings of the mode service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RpcSettings {
    /// One server: the plant.
    pub max_servers: usize,
    /// Clients: controller, tests, tools.
    pub max_clients: usize,
    /// Maximum nodes that may open the service.
    pub max_nodes: usize,
    /// Requests a client may have in flight.
    pub max_active_requests_per_client: usize,
    /// Responses queued per request.
    pub max_response_buffer_size: usize,
}

/// The mode service's settings.
pub const MODE_RPC_SETTINGS: RpcSettings = RpcSettings {
    max_servers: 1,
    max_clients: 8,
    max_nodes: 16,
    max_active_requests_per_client: 2,
    max_response_buffer_size: 2,
};

/// Request and response type names, as reported in a version mismatch.
const MODE_TYPE_NAMES: &str = "wbc.ModeRequest.v1 / wbc.ModeResponse.v1";

/// Poll interval of [`ModeClient::request`]; not a hot path, a short sleep is fine.
const POLL_INTERVAL: Duration = Duration::from_micros(200);

/// Opens or creates `{robot}/joints/control_mode:rpc` with the contract settings.
pub fn control_mode(node: &IpcNode, names: &ChannelNames) -> Result<ModeFactory, IpcError> {
    let service = names.service_name(Channel::ControlMode);
    let name = ServiceName::new(&service).map_err(|source| IpcError::InvalidServiceName {
        service: service.clone(),
        source,
    })?;
    let s = MODE_RPC_SETTINGS;
    let attributes = attributes::specifier(&service, Channel::ControlMode, Pattern::Data)?;
    let builder = || {
        node.service_builder(&name)
            .request_response::<ModeRequest, ModeResponse>()
            .max_servers(s.max_servers)
            .max_clients(s.max_clients)
            .max_nodes(s.max_nodes)
            .max_active_requests_per_client(s.max_active_requests_per_client)
            .max_response_buffer_size(s.max_response_buffer_size)
            .max_loaned_requests(2)
            .max_borrowed_responses_per_pending_response(2)
            .enable_safe_overflow_for_requests(true)
            .enable_safe_overflow_for_responses(true)
            .enable_fire_and_forget_requests(true)
    };
    let factory = attributes::open_or_create_described(
        || builder().open(),
        |e| matches!(e, RequestResponseOpenError::DoesNotExist),
        || builder().create_with_attributes(&attributes),
        || builder().open_or_create(),
    )
    .map_err(|e| rpc_error(&service, MODE_TYPE_NAMES, size_of::<ModeRequest>(), e))?;
    crate::contract::check_rpc(&service, &s, factory.static_config())?;
    Ok(factory)
}

/// What [`ModeRequester::poll`] found.
#[derive(Debug, Clone, Copy)]
pub enum ModePoll {
    /// Nothing was requested.
    Idle,
    /// Still waiting for the answer.
    Waiting,
    /// The robot answered the request for this mode.
    Answered(ControlMode, ModeResponse),
    /// No answer within the timeout; the request is abandoned.
    TimedOut(ControlMode),
    /// The robot's mode server disappeared before answering.
    ServerGone(ControlMode),
}

type ModeClientPort = Client<IpcService, ModeRequest, (), ModeResponse, ()>;
type PendingMode = PendingResponse<IpcService, ModeRequest, (), ModeResponse, ()>;

/// A request in flight; `mode` as sent (raw, see [`ModeClient::request_raw`]).
struct Pending {
    mode: u32,
    seq: u64,
    sent_ns: u64,
    response: PendingMode,
}

/// Where a request in flight stands.
enum Progress {
    Waiting,
    Answered(ModeResponse),
    TimedOut,
    ServerGone,
}

/// Control-mode requests that do not block: one request in flight at most, sent in one
/// call and looked for in later ones. A control loop cannot wait for the answer: in
/// lock-step the plant answers mode requests only while it waits for the loop's torque
/// answer, and in a periodic loop a blocked tick is a missed deadline. [`ModeClient`]
/// is the blocking client on top of it.
pub struct ModeRequester {
    client: ModeClientPort,
    pending: Option<Pending>,
    seq: u64,
    // Keeps the service open for the client's lifetime.
    _factory: ModeFactory,
}

impl std::fmt::Debug for ModeRequester {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ModeRequester")
            .field("pending", &self.pending.as_ref().map(|p| (p.mode, p.seq)))
            .field("seq", &self.seq)
            .finish()
    }
}

impl ModeRequester {
    /// Opens the robot's mode service and creates a client.
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        let factory = control_mode(node, names)?;
        let service = names.service_name(Channel::ControlMode);
        let client = factory.client_builder().create().map_err(|e| match e {
            ClientCreateError::ExceedsMaxSupportedClients => IpcError::TooManyPorts {
                service: service.clone(),
                role: "client",
                max: MODE_RPC_SETTINGS.max_clients,
            },
            source => IpcError::ClientCreate { service, source },
        })?;
        Ok(Self {
            client,
            pending: None,
            seq: 0,
            _factory: factory,
        })
    }

    /// The mode asked for and not yet answered.
    pub fn pending(&self) -> Option<ControlMode> {
        self.pending
            .as_ref()
            .and_then(|p| ControlMode::try_from(p.mode).ok())
    }

    /// Sends a request for `mode` at `now_ns`, replacing (abandoning) one in flight. Fails
    /// with [`IpcError::NoServer`] when no robot serves the mode service.
    pub fn send(&mut self, mode: ControlMode, now_ns: u64) -> Result<(), IpcError> {
        self.send_raw(mode as u32, now_ns)
    }

    fn send_raw(&mut self, mode: u32, now_ns: u64) -> Result<(), IpcError> {
        const CHANNEL: Channel = Channel::ControlMode;
        self.pending = None;
        self.seq += 1;
        let request = ModeRequest {
            header: Header::new(self.seq, now_ns, 0),
            mode,
            ..ModeRequest::zeroed()
        };
        let response = self
            .client
            .send_copy(request)
            .map_err(|source| IpcError::RequestSend {
                channel: CHANNEL,
                source,
            })?;
        if response.number_of_server_connections() == 0 {
            return Err(IpcError::NoServer { channel: CHANNEL });
        }
        self.pending = Some(Pending {
            mode,
            seq: self.seq,
            sent_ns: now_ns,
            response,
        });
        Ok(())
    }

    /// Looks for the answer without blocking; gives up after `timeout_ns` since the send.
    pub fn poll(&mut self, now_ns: u64, timeout_ns: u64) -> Result<ModePoll, IpcError> {
        let Some((raw, progress)) = self.progress(now_ns, timeout_ns)? else {
            return Ok(ModePoll::Idle);
        };
        // Only `ModeClient::request_raw` sends values that are no mode, and it does not
        // come through here.
        let mode = ControlMode::try_from(raw).unwrap_or(ControlMode::Idle);
        Ok(match progress {
            Progress::Waiting => ModePoll::Waiting,
            Progress::Answered(r) => ModePoll::Answered(mode, r),
            Progress::TimedOut => ModePoll::TimedOut(mode),
            Progress::ServerGone => ModePoll::ServerGone(mode),
        })
    }

    /// The raw mode of the request in flight and where it stands; `None` when there is
    /// none. A request that is answered, timed out or whose server is gone is no longer
    /// in flight afterwards.
    fn progress(&mut self, now_ns: u64, timeout_ns: u64) -> Result<Option<(u32, Progress)>, IpcError> {
        const CHANNEL: Channel = Channel::ControlMode;
        let Some(p) = &self.pending else {
            return Ok(None);
        };
        let mode = p.mode;
        // Asked before the queue is drained: a server answers and then drops the request,
        // so a server seen gone after an empty drain may have answered in between, and the
        // answer would be lost as `ServerGone` (seen under load).
        let connected = p.response.is_connected();
        loop {
            match p.response.receive() {
                Ok(Some(r)) => {
                    let r = *r.payload();
                    // The server echoes the request's seq; anything else is stale.
                    if r.header.seq == p.seq {
                        self.pending = None;
                        return Ok(Some((mode, Progress::Answered(r))));
                    }
                }
                Ok(None) => break,
                Err(source) => {
                    return Err(IpcError::Receive {
                        channel: CHANNEL,
                        source,
                    })
                }
            }
        }
        if !connected {
            self.pending = None;
            return Ok(Some((mode, Progress::ServerGone)));
        }
        if now_ns.saturating_sub(p.sent_ns) >= timeout_ns {
            self.pending = None;
            return Ok(Some((mode, Progress::TimedOut)));
        }
        Ok(Some((mode, Progress::Waiting)))
    }
}

/// Requests mode changes and waits for the plant's answer (tools, tests, set-up paths):
/// [`ModeRequester`] polled with short sleeps.
#[derive(Debug)]
pub struct ModeClient {
    requester: ModeRequester,
}

impl ModeClient {
    /// Opens the mode service and creates a client.
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        Ok(Self {
            requester: ModeRequester::new(node, names)?,
        })
    }

    /// Asks for `mode` and waits up to `timeout` for the answer, polling with short
    /// sleeps (set-up path, allocates). `Ok` means the plant answered; check
    /// [`ModeResponse::is_accepted`]. Errors: [`IpcError::NoServer`] when no plant is
    /// listening, [`IpcError::ServerGone`], [`IpcError::Timeout`].
    pub fn request(&mut self, mode: ControlMode, timeout: Duration) -> Result<ModeResponse, IpcError> {
        self.request_raw(mode as u32, timeout)
    }

    /// Like [`ModeClient::request`] with a raw mode value (to test the plant's handling
    /// of unknown values).
    pub fn request_raw(&mut self, mode: u32, timeout: Duration) -> Result<ModeResponse, IpcError> {
        const CHANNEL: Channel = Channel::ControlMode;
        let timeout_ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX);
        self.requester.send_raw(mode, monotonic_ns())?;
        loop {
            match self.requester.progress(monotonic_ns(), timeout_ns)? {
                Some((_, Progress::Answered(r))) => return Ok(r),
                Some((_, Progress::Waiting)) => std::thread::sleep(POLL_INTERVAL),
                Some((_, Progress::ServerGone)) => return Err(IpcError::ServerGone { channel: CHANNEL }),
                // Nothing in flight cannot happen after a successful send; a timeout
                // is the honest answer either way.
                Some((_, Progress::TimedOut)) | None => {
                    return Err(IpcError::Timeout {
                        channel: CHANNEL,
                        timeout,
                    })
                }
            }
        }
    }
}

/// Answers mode requests; the plant polls it once per tick.
#[derive(Debug)]
pub struct ModeServer {
    server: Server<IpcService, ModeRequest, (), ModeResponse, ()>,
    _factory: ModeFactory,
}

impl ModeServer {
    /// Opens the mode service and creates the (single) server. A second server is
    /// refused with [`IpcError::TooManyPorts`].
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        let factory = control_mode(node, names)?;
        let service = names.service_name(Channel::ControlMode);
        let server = factory.server_builder().create().map_err(|e| match e {
            ServerCreateError::ExceedsMaxSupportedServers => IpcError::TooManyPorts {
                service: service.clone(),
                role: "server",
                max: MODE_RPC_SETTINGS.max_servers,
            },
            source => IpcError::ServerCreate {
                service: service.clone(),
                source,
            },
        })?;
        Ok(Self {
            server,
            _factory: factory,
        })
    }

    /// Answers every pending request with `decide(request)`; returns how many were
    /// answered. The response's `header.seq` is set to the request's (so the client can
    /// match it) and `header.stamp_ns` to now if `decide` left it 0.
    ///
    /// Allocation: none when no request is pending (the common tick); iceoryx2 0.10 makes
    /// two small ones per request answered (an `Arc` loan counter in `Server::receive`, an
    /// `Rc` for the response sample), which is acceptable for a rare event.
    pub fn poll<F: FnMut(&ModeRequest) -> ModeResponse>(&self, mut decide: F) -> Result<usize, IpcError> {
        let mut answered = 0;
        loop {
            let active = match self.server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => return Ok(answered),
                Err(source) => {
                    return Err(IpcError::Receive {
                        channel: Channel::ControlMode,
                        source,
                    })
                }
            };
            let request = *active.payload();
            let response = decide(&request);
            PendingModeRequest { active, request }.answer(response)?;
            answered += 1;
        }
    }

    /// The next pending request, to be answered later with [`PendingModeRequest::answer`]: a
    /// robot whose mode changes take a while (boards confirming over a network) keeps
    /// its loop running meanwhile. Requests after it wait in the service's buffer.
    pub fn receive(&self) -> Result<Option<PendingModeRequest>, IpcError> {
        match self.server.receive() {
            Ok(Some(active)) => {
                let request = *active.payload();
                Ok(Some(PendingModeRequest { active, request }))
            }
            Ok(None) => Ok(None),
            Err(source) => Err(IpcError::Receive {
                channel: Channel::ControlMode,
                source,
            }),
        }
    }
}

/// A mode request received and not answered yet ([`ModeServer::receive`]). Dropped
/// without an answer, the client sees no response (and times out).
pub struct PendingModeRequest {
    active: ActiveRequest<IpcService, ModeRequest, (), ModeResponse, ()>,
    request: ModeRequest,
}

impl std::fmt::Debug for PendingModeRequest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PendingModeRequest")
            .field("request", &self.request)
            .finish()
    }
}

impl PendingModeRequest {
    /// What was asked.
    pub fn request(&self) -> &ModeRequest {
        &self.request
    }

    /// Sends `response`, its `header.seq` set to the request's (so the client can match
    /// it) and `header.stamp_ns` to now if left 0.
    pub fn answer(self, mut response: ModeResponse) -> Result<(), IpcError> {
        response.header.seq = self.request.header.seq;
        if response.header.stamp_ns == 0 {
            response.header.stamp_ns = monotonic_ns();
        }
        self.active.send_copy(response).map_err(|source| IpcError::Send {
            channel: Channel::ControlMode,
            source,
        })?;
        Ok(())
    }
}
