//! Control-mode changes: a request with an answer, over the request–response service
//! `{robot}/joints/control_mode:rpc`. A mode change is rare and must not be lost or
//! applied silently, hence not a plain topic.

use core::mem::size_of;
use core::time::Duration;
use std::time::Instant;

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

/// Requests mode changes and waits for the plant's answer.
#[derive(Debug)]
pub struct ModeClient {
    client: Client<IpcService, ModeRequest, (), ModeResponse, ()>,
    seq: u64,
    // Keeps the service open for the client's lifetime.
    _factory: ModeFactory,
}

impl ModeClient {
    /// Opens the mode service and creates a client.
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        let factory = control_mode(node, names)?;
        let service = names.service_name(Channel::ControlMode);
        let client = factory.client_builder().create().map_err(|e| match e {
            ClientCreateError::ExceedsMaxSupportedClients => IpcError::TooManyPorts {
                service: service.clone(),
                role: "client",
                max: MODE_RPC_SETTINGS.max_clients,
            },
            source => IpcError::ClientCreate {
                service: service.clone(),
                source,
            },
        })?;
        Ok(Self {
            client,
            seq: 0,
            _factory: factory,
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
        self.seq += 1;
        let request = ModeRequest {
            header: Header::now(self.seq, 0),
            mode,
            ..ModeRequest::zeroed()
        };
        let start = Instant::now();
        let pending = self
            .client
            .send_copy(request)
            .map_err(|source| IpcError::RequestSend {
                channel: CHANNEL,
                source,
            })?;
        if pending.number_of_server_connections() == 0 {
            return Err(IpcError::NoServer { channel: CHANNEL });
        }
        loop {
            match pending.receive() {
                Ok(Some(response)) => {
                    let r = *response.payload();
                    // The server echoes our seq; anything else is a stale answer.
                    if r.header.seq == self.seq {
                        return Ok(r);
                    }
                }
                Ok(None) => {}
                Err(source) => {
                    return Err(IpcError::Receive {
                        channel: CHANNEL,
                        source,
                    })
                }
            }
            if !pending.is_connected() {
                return Err(IpcError::ServerGone { channel: CHANNEL });
            }
            if start.elapsed() >= timeout {
                return Err(IpcError::Timeout {
                    channel: CHANNEL,
                    timeout,
                });
            }
            std::thread::sleep(POLL_INTERVAL);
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
        const CHANNEL: Channel = Channel::ControlMode;
        let mut answered = 0;
        loop {
            let active = match self.server.receive() {
                Ok(Some(a)) => a,
                Ok(None) => return Ok(answered),
                Err(source) => {
                    return Err(IpcError::Receive {
                        channel: CHANNEL,
                        source,
                    })
                }
            };
            let request = *active.payload();
            let mut response = decide(&request);
            response.header.seq = request.header.seq;
            if response.header.stamp_ns == 0 {
                response.header.stamp_ns = monotonic_ns();
            }
            active.send_copy(response).map_err(|source| IpcError::Send {
                channel: CHANNEL,
                source,
            })?;
            answered += 1;
        }
    }
}
