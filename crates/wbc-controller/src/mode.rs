//! Control-mode requests that do not block the loop.
//!
//! `wbc_ipc::ModeClient::request` sleeps until the answer comes. The daemon cannot: in
//! lock-step the plant answers mode requests only while it waits for our torque answer,
//! and in the periodic loop a blocked tick is a missed deadline. So the request is sent
//! during one tick and its answer is looked for in the following ones.

use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::service::port_factory::client::ClientCreateError;
use wbc_ipc::iceoryx2;
use wbc_ipc::{
    control_mode, Channel, ChannelNames, ControlMode, Header, IpcError, IpcNode, IpcService, ModeFactory,
    ModeRequest, ModeResponse, MODE_RPC_SETTINGS,
};

type ModeClientPort = Client<IpcService, ModeRequest, (), ModeResponse, ()>;
type PendingMode = PendingResponse<IpcService, ModeRequest, (), ModeResponse, ()>;

struct Pending {
    mode: ControlMode,
    seq: u64,
    sent_ns: u64,
    response: PendingMode,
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

/// One mode request in flight at most.
pub struct ModeRequester {
    client: ModeClientPort,
    pending: Option<Pending>,
    seq: u64,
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

const CHANNEL: Channel = Channel::ControlMode;

impl ModeRequester {
    /// Opens the robot's mode service and creates a client.
    pub fn new(node: &IpcNode, names: &ChannelNames) -> Result<Self, IpcError> {
        let factory = control_mode(node, names)?;
        let service = names.service_name(CHANNEL);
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
        self.pending.as_ref().map(|p| p.mode)
    }

    /// Sends a request for `mode`, replacing (abandoning) one in flight. Fails with
    /// [`IpcError::NoServer`] when no robot serves the mode service.
    pub fn send(&mut self, mode: ControlMode, now_ns: u64) -> Result<(), IpcError> {
        self.pending = None;
        self.seq += 1;
        let request = ModeRequest {
            header: Header::new(self.seq, now_ns, 0),
            mode: mode as u32,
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
        let Some(p) = &self.pending else {
            return Ok(ModePoll::Idle);
        };
        loop {
            match p.response.receive() {
                Ok(Some(r)) => {
                    let r = *r.payload();
                    // The server echoes the request's seq; anything else is stale.
                    if r.header.seq == p.seq {
                        let mode = p.mode;
                        self.pending = None;
                        return Ok(ModePoll::Answered(mode, r));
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
        let mode = p.mode;
        if !p.response.is_connected() {
            self.pending = None;
            return Ok(ModePoll::ServerGone(mode));
        }
        if now_ns.saturating_sub(p.sent_ns) >= timeout_ns {
            self.pending = None;
            return Ok(ModePoll::TimedOut(mode));
        }
        Ok(ModePoll::Waiting)
    }
}
