//! `serve`'s WebSocket server: who may connect, how many, and how much each may cost.
//!
//! * **Authentication**: a client proves it knows the server's token before it is told
//!   anything — `ws://HOST:PORT/?token=T` (the form a browser's WebSocket can send, and
//!   the Foxglove app's connection URL carries) or an `Authorization: Bearer T` header. A
//!   token, not a Unix socket: Foxglove (the desktop app and the browser) connects over
//!   TCP only, and loopback TCP has no owner, so any local user — or any web page the
//!   operator opens, through the browser — could otherwise read the robot's channels and
//!   push it. The token is 128 random bits from the kernel, compared in constant time.
//! * **Bounds**: at most `max_clients` connections at once, counting those still in the
//!   handshake, which has `HANDSHAKE_TIMEOUT` to finish; one more is answered 503 and
//!   closed, so idle connections cannot exhaust the process's file descriptors. Each
//!   client has a queue of `queue_len` outgoing messages (a slow client loses the newest
//!   rather than growing it), a write timeout after which it is dropped, incoming frames
//!   of at most `MAX_INCOMING` bytes, and at most `MAX_CLIENT_CHANNELS` channels of its
//!   own; a parameter request is answered in the client's own thread, one at a time.
//! * **Accept errors** (`EMFILE`, `ENFILE`, `ENOMEM`, …) are logged, counted and retried
//!   after a pause: the server recovers when descriptors are free again.
//!
//! One thread accepts, one thread per client reads and writes (a short read timeout
//! between the two); the caller's loop publishes through [`WsServer::send`], which never
//! blocks.

use std::collections::HashMap;
use std::io::Read;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

use super::protocol::{self, ChannelAd, ClientChannel, ClientMessage, Level, ServerMessage, SUBPROTOCOLS};

/// Time a connection has to complete its WebSocket handshake.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Largest frame or message a client may send, bytes (a push is a few hundred).
pub const MAX_INCOMING: usize = 64 * 1024;
/// Most channels one client may advertise.
pub const MAX_CLIENT_CHANNELS: usize = 16;
/// A client that cannot take a write for this long is dropped.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(2);
/// How long a client thread waits for a client message before serving its queue.
const POLL: Duration = Duration::from_millis(5);
/// Bytes of tungstenite's write buffer beyond which a write fails (the client is dropped).
const MAX_WRITE_BUFFER: usize = 8 * 1024 * 1024;

/// How the server runs.
#[derive(Debug, Clone)]
pub struct WsConfig {
    pub bind: SocketAddr,
    /// What a client must present.
    pub token: String,
    /// Connections at once, handshakes included.
    pub max_clients: usize,
    /// Outgoing messages queued per client.
    pub queue_len: usize,
    /// The channels offered (ids unique).
    pub channels: Vec<ChannelAd>,
    /// The topic clients may publish JSON on; `None`: publications are refused.
    pub publish_topic: Option<String>,
    /// The parameter served, name and text.
    pub parameter: Option<(String, Arc<str>)>,
    /// Pushes (client publications) waiting for the caller, at most.
    pub publications_len: usize,
}

/// A client's publication on [`WsConfig::publish_topic`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Publication {
    pub client: u32,
    pub payload: Vec<u8>,
}

/// What happened to connections so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WsStats {
    pub accepted: u64,
    /// Refused for want of a slot (503).
    pub over_limit: u64,
    /// Handshakes without the token, or that failed or timed out.
    pub refused: u64,
    pub accept_errors: u64,
    /// Messages a full client queue did not take.
    pub dropped: u64,
}

enum Out {
    Text(String),
    Data(Arc<[u8]>),
}

struct Slot {
    id: u32,
    tx: SyncSender<Out>,
    /// channel id → subscription id.
    subscriptions: Arc<Mutex<HashMap<u32, u32>>>,
}

#[derive(Default)]
struct Counters {
    accepted: AtomicU64,
    over_limit: AtomicU64,
    refused: AtomicU64,
    accept_errors: AtomicU64,
    dropped: AtomicU64,
}

struct Shared {
    config: WsConfig,
    stop: AtomicBool,
    slots: Mutex<Vec<Slot>>,
    /// Connections holding a thread: handshakes and clients.
    live: AtomicUsize,
    next_id: AtomicU32,
    counters: Counters,
    publications: SyncSender<Publication>,
    session: String,
}

/// A running server; dropped or [`WsServer::stop`]ped, every thread ends.
pub struct WsServer {
    shared: Arc<Shared>,
    port: u16,
    accept: Option<JoinHandle<()>>,
    publications: Receiver<Publication>,
}

/// Why the server cannot start.
#[derive(Debug, thiserror::Error)]
pub enum WsError {
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        addr: SocketAddr,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot start a server thread: {0}")]
    Thread(#[source] std::io::Error),
}

impl WsServer {
    /// Binds and starts accepting.
    pub fn start(config: WsConfig) -> Result<Self, WsError> {
        let listener = TcpListener::bind(config.bind).map_err(|source| WsError::Bind {
            addr: config.bind,
            source,
        })?;
        let port = listener
            .local_addr()
            .map(|a| a.port())
            .unwrap_or(config.bind.port());
        listener.set_nonblocking(true).map_err(|source| WsError::Bind {
            addr: config.bind,
            source,
        })?;
        let (tx, publications) = mpsc::sync_channel(config.publications_len.max(1));
        let shared = Arc::new(Shared {
            session: format!("{}", wbc_ipc::monotonic_ns()),
            config,
            stop: AtomicBool::new(false),
            slots: Mutex::new(Vec::new()),
            live: AtomicUsize::new(0),
            next_id: AtomicU32::new(1),
            counters: Counters::default(),
            publications: tx,
        });
        let s = shared.clone();
        let accept = std::thread::Builder::new()
            .name("serve-accept".into())
            .spawn(move || accept_loop(&s, &listener))
            .map_err(WsError::Thread)?;
        Ok(Self {
            shared,
            port,
            accept: Some(accept),
            publications,
        })
    }

    /// The port listened on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Whether any client subscribes to `channel`: encode only then.
    pub fn subscribed(&self, channel: u32) -> bool {
        self.lock_slots()
            .iter()
            .any(|s| lock(&s.subscriptions).contains_key(&channel))
    }

    /// Sends `payload` on `channel` to every client subscribed to it; a client whose queue
    /// is full misses it (counted). Never blocks.
    pub fn send(&self, channel: u32, log_time_ns: u64, payload: &[u8]) -> usize {
        let slots = self.lock_slots();
        let mut sent = 0;
        for s in slots.iter() {
            let Some(sub) = lock(&s.subscriptions).get(&channel).copied() else {
                continue;
            };
            let frame: Arc<[u8]> = protocol::message_data(sub, log_time_ns, payload).into();
            match s.tx.try_send(Out::Data(frame)) {
                Ok(()) => sent += 1,
                Err(_) => {
                    self.shared.counters.dropped.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
        sent
    }

    /// A status message to one client (if it is still connected and its queue has room).
    pub fn status(&self, client: u32, level: Level, message: &str) {
        if let Some(s) = self.lock_slots().iter().find(|s| s.id == client) {
            if s.tx
                .try_send(Out::Text(protocol::status(level, message)))
                .is_err()
            {
                self.shared.counters.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// The next client publication, if any.
    pub fn try_publication(&self) -> Option<Publication> {
        self.publications.try_recv().ok()
    }

    /// Connected clients (past the handshake).
    pub fn clients(&self) -> usize {
        self.lock_slots().len()
    }

    pub fn stats(&self) -> WsStats {
        let c = &self.shared.counters;
        WsStats {
            accepted: c.accepted.load(Ordering::Relaxed),
            over_limit: c.over_limit.load(Ordering::Relaxed),
            refused: c.refused.load(Ordering::Relaxed),
            accept_errors: c.accept_errors.load(Ordering::Relaxed),
            dropped: c.dropped.load(Ordering::Relaxed),
        }
    }

    /// Stops accepting and ends every client thread.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.accept.take() {
            let _ = h.join();
        }
    }

    fn lock_slots(&self) -> std::sync::MutexGuard<'_, Vec<Slot>> {
        lock(&self.shared.slots)
    }
}

impl Drop for WsServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// A poisoned lock (a client thread panicked) still holds valid data here.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh token: 128 bits from the kernel, as hex.
pub fn random_token() -> std::io::Result<String> {
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

/// Equal strings, in a time that does not depend on where they differ.
fn same_secret(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The token a request presents: `?token=` in its URI, or a bearer `Authorization`.
fn presented_token(req: &Request) -> Option<String> {
    if let Some(q) = req.uri().query() {
        for pair in q.split('&') {
            if let Some(v) = pair.strip_prefix("token=") {
                return Some(v.to_string());
            }
        }
    }
    let auth = req.headers().get("authorization")?.to_str().ok()?;
    auth.strip_prefix("Bearer ").map(|t| t.trim().to_string())
}

fn accept_loop(shared: &Arc<Shared>, listener: &TcpListener) {
    let mut threads: Vec<JoinHandle<()>> = Vec::new();
    let mut last_report = Instant::now() - Duration::from_secs(10);
    while !shared.stop.load(Ordering::Relaxed) {
        threads.retain(|t| !t.is_finished());
        match listener.accept() {
            Ok((stream, peer)) => {
                if shared.live.load(Ordering::Relaxed) >= shared.config.max_clients {
                    shared.counters.over_limit.fetch_add(1, Ordering::Relaxed);
                    refuse_busy(stream);
                    continue;
                }
                shared.live.fetch_add(1, Ordering::Relaxed);
                shared.counters.accepted.fetch_add(1, Ordering::Relaxed);
                let s = shared.clone();
                match std::thread::Builder::new()
                    .name("serve-client".into())
                    .spawn(move || {
                        serve_client(&s, stream);
                        s.live.fetch_sub(1, Ordering::Relaxed);
                    }) {
                    Ok(h) => threads.push(h),
                    Err(e) => {
                        shared.live.fetch_sub(1, Ordering::Relaxed);
                        eprintln!("wbc-probe serve: cannot start a thread for {peer}: {e}");
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(10));
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                // Out of descriptors or memory, or a connection aborted before it was
                // taken: nothing to do but wait for the resources to come back.
                let n = shared.counters.accept_errors.fetch_add(1, Ordering::Relaxed) + 1;
                if last_report.elapsed() >= Duration::from_secs(1) {
                    eprintln!("wbc-probe serve: accepting a connection failed: {e} ({n} so far); retrying");
                    last_report = Instant::now();
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
    for t in threads {
        let _ = t.join();
    }
}

/// `503` and close, without reading: the connection costs a descriptor for a moment only.
fn refuse_busy(mut stream: TcpStream) {
    use std::io::Write;
    let _ = stream.set_write_timeout(Some(Duration::from_millis(100)));
    let _ = stream.write_all(
        b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 22\r\nConnection: close\r\n\r\ntoo many clients, sorry",
    );
}

fn reject(status: u16, why: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(why.to_string()));
    *r.status_mut() =
        tungstenite::http::StatusCode::from_u16(status).unwrap_or(tungstenite::http::StatusCode::BAD_REQUEST);
    r
}

fn serve_client(shared: &Arc<Shared>, stream: TcpStream) {
    let cfg = &shared.config;
    if stream.set_nonblocking(false).is_err()
        || stream.set_read_timeout(Some(HANDSHAKE_TIMEOUT)).is_err()
        || stream.set_write_timeout(Some(WRITE_TIMEOUT)).is_err()
    {
        return;
    }
    let ws_config = WebSocketConfig::default()
        .max_message_size(Some(MAX_INCOMING))
        .max_frame_size(Some(MAX_INCOMING))
        .max_write_buffer_size(MAX_WRITE_BUFFER);
    let check = |req: &Request, mut resp: Response| {
        let ok = presented_token(req).is_some_and(|t| same_secret(&t, &cfg.token));
        if !ok {
            return Err(reject(
                401,
                "a valid token is required: ws://HOST:PORT/?token=TOKEN",
            ));
        }
        let offered: Vec<String> = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|h| h.to_str().ok())
            .flat_map(|h| h.split(',').map(|p| p.trim().to_string()))
            .collect();
        let Some(chosen) = SUBPROTOCOLS.iter().find(|p| offered.iter().any(|o| o == *p)) else {
            return Err(reject(400, "offer the foxglove.sdk.v1 subprotocol"));
        };
        if let Ok(v) = chosen.parse() {
            resp.headers_mut().insert("sec-websocket-protocol", v);
        }
        Ok(resp)
    };
    let mut ws = match tungstenite::accept_hdr_with_config(stream, check, Some(ws_config)) {
        Ok(ws) => ws,
        Err(_) => {
            shared.counters.refused.fetch_add(1, Ordering::Relaxed);
            return;
        }
    };
    if ws.get_mut().set_read_timeout(Some(POLL)).is_err() {
        return;
    }
    let id = shared.next_id.fetch_add(1, Ordering::Relaxed);
    let (tx, rx) = mpsc::sync_channel(cfg.queue_len.max(1));
    let subscriptions = Arc::new(Mutex::new(HashMap::new()));
    let mut client = ClientState {
        id,
        channels: HashMap::new(),
        subscriptions: subscriptions.clone(),
    };
    if greet(shared, &mut ws).is_err() {
        return;
    }
    lock(&shared.slots).push(Slot {
        id,
        tx,
        subscriptions,
    });
    let _ = client_loop(shared, &mut ws, &rx, &mut client);
    lock(&shared.slots).retain(|s| s.id != id);
    let _ = ws.close(None);
    let _ = ws.flush();
}

struct ClientState {
    id: u32,
    /// The client's own channels (publications), by id.
    channels: HashMap<u32, ClientChannel>,
    subscriptions: Arc<Mutex<HashMap<u32, u32>>>,
}

type Ws = WebSocket<TcpStream>;

fn greet(shared: &Shared, ws: &mut Ws) -> tungstenite::Result<()> {
    let cfg = &shared.config;
    let mut capabilities = Vec::new();
    if cfg.parameter.is_some() {
        capabilities.push("parameters");
    }
    if cfg.publish_topic.is_some() {
        capabilities.push("clientPublish");
    }
    let info = ServerMessage::ServerInfo {
        name: "wbc-probe",
        supported_encodings: if cfg.publish_topic.is_some() {
            vec!["json"]
        } else {
            Vec::new()
        },
        capabilities,
        metadata: Default::default(),
        session_id: shared.session.clone(),
    };
    ws.send(Message::text(info.to_json()))?;
    ws.send(Message::text(
        ServerMessage::Advertise {
            channels: &cfg.channels,
        }
        .to_json(),
    ))
}

fn client_loop(
    shared: &Shared,
    ws: &mut Ws,
    rx: &Receiver<Out>,
    c: &mut ClientState,
) -> tungstenite::Result<()> {
    loop {
        if shared.stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let mut wrote = false;
        while let Ok(out) = rx.try_recv() {
            match out {
                Out::Text(t) => ws.write(Message::text(t))?,
                Out::Data(d) => ws.write(Message::binary(d.to_vec()))?,
            }
            wrote = true;
        }
        if wrote {
            ws.flush()?;
        }
        match ws.read() {
            Ok(Message::Text(t)) => on_text(shared, ws, c, t.as_str())?,
            Ok(Message::Binary(b)) => on_binary(shared, ws, c, &b)?,
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(e) => return Err(e),
        }
    }
}

fn reply(ws: &mut Ws, level: Level, message: &str) -> tungstenite::Result<()> {
    ws.send(Message::text(protocol::status(level, message)))
}

fn on_text(shared: &Shared, ws: &mut Ws, c: &mut ClientState, text: &str) -> tungstenite::Result<()> {
    let cfg = &shared.config;
    let msg: ClientMessage = match serde_json::from_str(text) {
        Ok(m) => m,
        Err(e) => return reply(ws, Level::Error, &format!("not a message of the protocol: {e}")),
    };
    match msg {
        ClientMessage::Subscribe { subscriptions } => {
            let mut subs = lock(&c.subscriptions);
            for s in subscriptions {
                // Only channels the server offers; one subscription per channel.
                if cfg.channels.iter().any(|ch| ch.id == s.channel_id) {
                    subs.insert(s.channel_id, s.id);
                }
            }
        }
        ClientMessage::Unsubscribe { subscription_ids } => {
            lock(&c.subscriptions).retain(|_, sub| !subscription_ids.contains(sub));
        }
        ClientMessage::Advertise { channels } => {
            if cfg.publish_topic.is_none() {
                return reply(
                    ws,
                    Level::Error,
                    "this server takes no publications (serve --accept-push)",
                );
            }
            for ch in channels {
                if c.channels.len() >= MAX_CLIENT_CHANNELS && !c.channels.contains_key(&ch.id) {
                    return reply(
                        ws,
                        Level::Error,
                        &format!("at most {MAX_CLIENT_CHANNELS} channels per client"),
                    );
                }
                c.channels.insert(ch.id, ch);
            }
        }
        ClientMessage::Unadvertise { channel_ids } => {
            for id in channel_ids {
                c.channels.remove(&id);
            }
        }
        ClientMessage::GetParameters { parameter_names, id } => {
            let values: Vec<protocol::ParameterValue<'_>> = match &cfg.parameter {
                Some((name, text))
                    if parameter_names.is_empty() || parameter_names.iter().any(|n| n == name) =>
                {
                    vec![protocol::ParameterValue { name, value: text }]
                }
                _ => Vec::new(),
            };
            // Written here, before the next request is read: a client asking in a loop
            // waits for each answer instead of queueing copies of the URDF.
            let m = ServerMessage::ParameterValues {
                parameters: values,
                id: id.as_deref(),
            };
            ws.send(Message::text(m.to_json()))?;
        }
        ClientMessage::Other => {}
    }
    Ok(())
}

fn on_binary(shared: &Shared, ws: &mut Ws, c: &mut ClientState, frame: &[u8]) -> tungstenite::Result<()> {
    let cfg = &shared.config;
    let Some((channel, payload)) = protocol::client_message_data(frame) else {
        return reply(ws, Level::Error, "unknown binary message");
    };
    let Some(ch) = c.channels.get(&channel) else {
        return reply(ws, Level::Error, &format!("channel {channel} was not advertised"));
    };
    if cfg.publish_topic.as_deref() != Some(ch.topic.as_str()) {
        return reply(
            ws,
            Level::Error,
            &format!("{}: this server takes no messages on it", ch.topic),
        );
    }
    if ch.encoding != "json" {
        return reply(
            ws,
            Level::Error,
            &format!(
                "{}: expected JSON messages, got encoding `{}`",
                ch.topic, ch.encoding
            ),
        );
    }
    match shared.publications.try_send(Publication {
        client: c.id,
        payload: payload.to_vec(),
    }) {
        Ok(()) => Ok(()),
        Err(TrySendError::Full(_)) => reply(ws, Level::Error, "push refused: too many pushes waiting"),
        Err(TrySendError::Disconnected(_)) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_are_random_and_compared_whole() {
        let a = random_token().unwrap();
        let b = random_token().unwrap();
        assert_eq!(a.len(), 32);
        assert_ne!(a, b);
        assert!(same_secret(&a, &a.clone()));
        assert!(!same_secret(&a, &b));
        assert!(!same_secret(&a, &a[..31]));
        assert!(!same_secret("", &a));
    }

    #[test]
    fn the_token_is_found_in_the_query_or_a_bearer_header() {
        let req = |uri: &str| Request::builder().uri(uri).body(()).unwrap();
        assert_eq!(presented_token(&req("/?token=abc")), Some("abc".into()));
        assert_eq!(presented_token(&req("/?x=1&token=abc")), Some("abc".into()));
        assert_eq!(presented_token(&req("/")), None);
        let r = Request::builder()
            .uri("/")
            .header("Authorization", "Bearer xyz")
            .body(())
            .unwrap();
        assert_eq!(presented_token(&r), Some("xyz".into()));
    }
}
