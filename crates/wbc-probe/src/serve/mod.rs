//! `wbc-probe serve`: a Foxglove WebSocket server showing the running system live.
//!
//! One more subscriber on the wbc channels, like the other subcommands (every channel
//! overwrites its oldest sample for a slow reader, so the loops never wait for it). It
//! keeps the newest sample of each channel and sends at most `rate_hz` messages per second
//! per topic, and only encodes a topic when a client subscribed to it. The WebSocket side
//! ([`ws`]: authentication by token, bounded clients and queues) runs on threads of its
//! own; a slow client loses messages there. [`protocol`] is the part of the Foxglove
//! protocol it speaks.
//!
//! Topics (protobuf, schemas advertised):
//! * `{controller}/telemetry:o`, `{robot}/joints/state:o`, `{robot}/ground_truth:o`, the
//!   four `{robot}/…_ft/measures:o`: the wbc messages ([`crate::schemas`]);
//! * `/tf` (`foxglove.FrameTransforms`): every URDF link from the measured joint state,
//!   `world` → root link from the ground truth's base pose (identity without simulator);
//! * `/robot` (`foxglove.SceneUpdate`): the stick figure of the links, once a second;
//! * `/contact_forces` (`foxglove.SceneUpdate`): the true contact forces as arrows;
//! * `/walk` (`foxglove.SceneUpdate`): a walk's next footsteps, the DCM, its reference and
//!   the CMP in frame `wbc_world` (the controller's world), which `/tf` places in `world`
//!   from the telemetry's base estimate ([`scene::controller_world`]; with a URDF the last
//!   transform of the links' message, without one a message of its own).
//!
//! The URDF is the parameter `/robot_description` (Foxglove's URDF layer reads it). With
//! `accept_push`, a client may publish JSON on `{robot}/push:i`
//! (`{"link": "chest", "force": [0, 40, 0], "torque": [0, 0, 0], "duration_s": 0.2,
//! "delay_s": 0}`), forwarded to the plant as a [`wbc_ipc::PushRequest`].

pub mod protocol;
pub mod scene;
pub mod ws;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use base64::Engine;
use foxglove::messages::FrameTransforms;
use foxglove::Encode;
use serde::Deserialize;
use wbc_ipc::{
    create_node, ft_measure, ground_truth, joint_info, joint_state, monotonic_ns, push_request, state_event,
    telemetry, Channel, ChannelNames, FtMeasure, FtSensor, GroundTruth, Header, IpcError, JointInfo,
    JointState, PushRequest, Telemetry,
};

use crate::analysis::walk::SoleBox;
use crate::schemas::{FtMsg, GroundTruthMsg, JointStateMsg, TelemetryMsg};
use crate::{ProbeError, Stop};
use protocol::{ChannelAd, Level};
use scene::{now, Scene};
use ws::{WsConfig, WsServer, WsStats};

/// The default address: this machine only.
pub const DEFAULT_BIND: &str = "127.0.0.1:8765";
/// The topic of the link transforms.
pub const TF_TOPIC: &str = "/tf";
/// The topic of the stick figure.
pub const FIGURE_TOPIC: &str = "/robot";
/// The topic of the contact-force arrows.
pub const CONTACT_TOPIC: &str = "/contact_forces";
/// The topic of the walk's footsteps and DCM.
pub const WALK_TOPIC: &str = "/walk";
/// The parameter holding the URDF text.
pub const URDF_PARAMETER: &str = "/robot_description";

/// What `serve` does.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Channel prefixes.
    pub names: ChannelNames,
    /// Address and port to listen on (port 0: any free one).
    pub bind: SocketAddr,
    /// The robot's URDF: transforms, stick figure and `/robot_description`.
    pub urdf: Option<PathBuf>,
    /// Messages per second per topic, at most.
    pub rate_hz: f64,
    /// Forward client publications on `{robot}/push:i` to the plant.
    pub accept_push: bool,
    /// Stop after this long; `None`: until SIGINT/SIGTERM.
    pub duration: Option<Duration>,
    /// What a client must present (`?token=`).
    pub token: String,
    /// Clients at once (handshakes included).
    pub max_clients: usize,
    /// Listen on an address that is not loopback (the robot's data, and with
    /// `accept_push` its pushes, to that network, token-protected but unencrypted).
    pub allow_remote: bool,
    /// The left sole's box for the walk's footprints.
    pub sole: SoleBox,
}

/// Default of [`ServeOptions::max_clients`].
pub const DEFAULT_MAX_CLIENTS: usize = 8;
/// Outgoing messages queued per client: a few sends of every topic.
const CLIENT_QUEUE: usize = 64;

/// What a run of `serve` sent.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ServeReport {
    /// The port listened on.
    pub port: u16,
    /// Messages sent to clients, all topics.
    pub messages: u64,
    /// Push requests forwarded to the plant.
    pub pushes: u64,
    /// The WebSocket side's connections: accepted, refused, errors, messages dropped.
    pub connections: WsStats,
}

/// A push as a client publishes it (JSON).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct PushJson {
    link: String,
    force: [f64; 3],
    #[serde(default)]
    torque: [f64; 3],
    duration_s: f64,
    #[serde(default)]
    delay_s: f64,
}

fn push_request_from(p: &PushJson, seq: u64) -> Result<PushRequest, String> {
    let finite = |v: f64| v.is_finite();
    if !p.force.iter().chain(&p.torque).all(|v| finite(*v)) {
        return Err("force and torque must be finite".into());
    }
    let ns = |what: &str, s: f64| {
        if s.is_finite() && s >= 0.0 {
            Ok((s * 1e9).round() as u64)
        } else {
            Err(format!("{what} must be a number of seconds ≥ 0, got {s}"))
        }
    };
    let mut req = PushRequest::new(
        &p.link,
        p.force,
        p.torque,
        ns("duration_s", p.duration_s)?,
        ns("delay_s", p.delay_s)?,
    )
    .map_err(|e| format!("link `{}`: {e}", p.link))?;
    req.header = Header::now(seq, 0);
    Ok(req)
}

/// One topic: its channel id in the server, and the message type it carries.
struct Topic<T> {
    id: u32,
    _msg: std::marker::PhantomData<T>,
}

impl<T: Encode> Topic<T> {
    /// Registers the topic's advertisement; ids are given in order from 1.
    fn new(ads: &mut Vec<ChannelAd>, topic: String) -> Self {
        let id = ads.len() as u32 + 1;
        let (schema_name, schema_encoding, schema) = match T::get_schema() {
            Some(s) => (
                s.name,
                s.encoding,
                base64::engine::general_purpose::STANDARD.encode(&s.data),
            ),
            None => Default::default(),
        };
        ads.push(ChannelAd {
            id,
            topic,
            encoding: T::get_message_encoding(),
            schema_name,
            schema_encoding,
            schema,
        });
        Self {
            id,
            _msg: std::marker::PhantomData,
        }
    }
}

/// The topics and the newest sample of each, sent at most every `period_ns`.
struct Topics {
    telemetry: Topic<TelemetryMsg>,
    state: Topic<JointStateMsg>,
    truth: Topic<GroundTruthMsg>,
    ft: Vec<Topic<FtMsg>>,
    tf: Topic<foxglove::messages::FrameTransforms>,
    figure: Topic<foxglove::messages::SceneUpdate>,
    contacts: Topic<foxglove::messages::SceneUpdate>,
    walk: Topic<foxglove::messages::SceneUpdate>,
    messages: u64,
    /// The encoding buffer, reused.
    buf: Vec<u8>,
}

impl Topics {
    fn new(names: &ChannelNames, ads: &mut Vec<ChannelAd>) -> Self {
        let topic = |c: Channel| names.service_name(c);
        Self {
            telemetry: Topic::new(ads, topic(Channel::Telemetry)),
            state: Topic::new(ads, topic(Channel::JointState)),
            truth: Topic::new(ads, topic(Channel::GroundTruth)),
            ft: FtSensor::ALL
                .iter()
                .map(|s| Topic::new(ads, topic(Channel::Ft(*s))))
                .collect(),
            tf: Topic::new(ads, TF_TOPIC.into()),
            figure: Topic::new(ads, FIGURE_TOPIC.into()),
            contacts: Topic::new(ads, CONTACT_TOPIC.into()),
            walk: Topic::new(ads, WALK_TOPIC.into()),
            messages: 0,
            buf: Vec::new(),
        }
    }
}

/// Sends `make()` on `topic` when a client listens.
fn send<T: Encode>(
    server: &WsServer,
    topic: &Topic<T>,
    buf: &mut Vec<u8>,
    count: &mut u64,
    make: impl FnOnce() -> T,
) {
    if !server.subscribed(topic.id) {
        return;
    }
    buf.clear();
    if make().encode(buf).is_ok() {
        let log_time = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        *count += server.send(topic.id, log_time, buf) as u64;
    }
}

/// The newest sample of every channel the server shows.
#[derive(Default)]
struct Latest {
    telemetry: Option<Telemetry>,
    state: Option<JointState>,
    truth: Option<GroundTruth>,
    ft: [Option<FtMeasure>; 4],
    /// The newest ground truth, kept: the base pose `world` → root link (none without a
    /// simulator).
    base: Option<GroundTruth>,
    /// The newest telemetry, kept: the controller's base estimate for `wbc_world`.
    estimate: Option<Telemetry>,
}

/// Serves until the duration elapses or `stop` is set. `ready` is called with the port
/// once clients can connect.
pub fn run(opts: &ServeOptions, stop: &Stop, ready: impl FnOnce(u16)) -> Result<ServeReport, ProbeError> {
    if !opts.bind.ip().is_loopback() && !opts.allow_remote {
        return Err(ProbeError::Usage(format!(
            "--bind {}: not a loopback address; the robot's data (and with --accept-push its pushes) would reach \
             that network, token-protected but unencrypted. Tunnel the port instead (ssh -L), or pass --allow-remote",
            opts.bind
        )));
    }
    if !(1..=64).contains(&opts.max_clients) {
        return Err(ProbeError::Usage(format!(
            "--max-clients must be 1 to 64, got {}",
            opts.max_clients
        )));
    }
    if opts.token.len() < 16 {
        return Err(ProbeError::Usage(
            "the token must have at least 16 characters".into(),
        ));
    }
    if !(opts.rate_hz.is_finite() && opts.rate_hz > 0.0) {
        return Err(ProbeError::Usage(format!(
            "--rate must be a positive number of messages per second, got {}",
            opts.rate_hz
        )));
    }
    let urdf_text = match &opts.urdf {
        Some(p) => Some(
            std::fs::read_to_string(p)
                .map_err(|e| ProbeError::file(p, format!("cannot read the URDF: {e}")))?,
        ),
        None => None,
    };
    let mut scene = match &opts.urdf {
        Some(p) => Some(Scene::from_urdf(p)?),
        None => None,
    };
    let names = &opts.names;
    let node = create_node("wbc-probe-serve")?;
    let telemetry_rx = telemetry(&node, names)?.subscriber()?;
    let state_rx = joint_state(&node, names)?.subscriber()?;
    let truth_rx = ground_truth(&node, names)?.subscriber()?;
    let info_rx = joint_info(&node, names)?.subscriber()?;
    let mut ft_rx = Vec::new();
    for s in FtSensor::ALL {
        ft_rx.push(ft_measure(&node, names, s)?.subscriber()?);
    }
    let push_tx = if opts.accept_push {
        Some(push_request(&node, names)?.publisher()?)
    } else {
        None
    };
    let state_wait = state_event(&node, names)?.listener()?;

    let mut ads = Vec::new();
    let mut topics = Topics::new(names, &mut ads);
    let server = WsServer::start(WsConfig {
        bind: opts.bind,
        token: opts.token.clone(),
        max_clients: opts.max_clients,
        queue_len: CLIENT_QUEUE,
        channels: ads,
        publish_topic: opts.accept_push.then(|| names.service_name(Channel::Push)),
        parameter: urdf_text.map(|t| (URDF_PARAMETER.to_string(), Arc::<str>::from(t))),
        publications_len: MAX_PENDING_PUSHES,
    })
    .map_err(|e| ProbeError::Other(e.to_string()))?;
    let port = server.port();
    ready(port);

    let mut report = ServeReport {
        port,
        ..ServeReport::default()
    };
    let result = serve_loop(
        opts,
        stop,
        &mut LoopPorts {
            telemetry_rx: &telemetry_rx,
            state_rx: &state_rx,
            truth_rx: &truth_rx,
            info_rx: &info_rx,
            ft_rx: &ft_rx,
            state_wait: &state_wait,
            push_tx: push_tx.as_ref(),
        },
        &server,
        &mut topics,
        scene.as_mut(),
        &mut report,
    );
    report.messages = topics.messages;
    report.connections = server.stats();
    server.stop();
    result.map(|()| report)
}

struct LoopPorts<'a> {
    telemetry_rx: &'a wbc_ipc::Rx<Telemetry>,
    state_rx: &'a wbc_ipc::Rx<JointState>,
    truth_rx: &'a wbc_ipc::Rx<GroundTruth>,
    info_rx: &'a wbc_ipc::Rx<JointInfo>,
    ft_rx: &'a [wbc_ipc::Rx<FtMeasure>],
    state_wait: &'a wbc_ipc::Wait,
    push_tx: Option<&'a wbc_ipc::Tx<PushRequest>>,
}

/// Pushes forwarded to the plant and not yet acknowledged in its ground truth: the client
/// that sent each, to answer with the plant's verdict. Bounded: beyond it the oldest is
/// answered as unconfirmed.
const MAX_PENDING_PUSHES: usize = 64;

fn serve_loop(
    opts: &ServeOptions,
    stop: &Stop,
    ports: &mut LoopPorts<'_>,
    server: &WsServer,
    topics: &mut Topics,
    mut scene: Option<&mut Scene>,
    report: &mut ServeReport,
) -> Result<(), ProbeError> {
    let period_ns = (1e9 / opts.rate_hz) as u64;
    let start = monotonic_ns();
    let mut next_send = start;
    let mut next_figure = start;
    let mut latest = Latest::default();
    let mut push_seq = 0u64;
    let mut pending: Vec<(u64, u32)> = Vec::with_capacity(MAX_PENDING_PUSHES);
    let mut info = JointInfo::zeroed();
    loop {
        let now_ns = monotonic_ns();
        if stop.requested()
            || opts
                .duration
                .is_some_and(|d| Duration::from_nanos(now_ns - start) >= d)
        {
            return Ok(());
        }
        match ports.state_wait.wait_timeout(Duration::from_millis(1)) {
            Ok(_) | Err(IpcError::Interrupted { .. }) => {}
            Err(e) => return Err(e.into()),
        }
        if ports.info_rx.latest_into(&mut info)? > 0 {
            if let Some(s) = scene.as_deref_mut() {
                s.set_joint_info(&info);
            }
        }
        ports.telemetry_rx.for_each(|t| latest.telemetry = Some(*t))?;
        ports.state_rx.for_each(|s| latest.state = Some(*s))?;
        ports.truth_rx.for_each(|g| {
            latest.truth = Some(*g);
            // Every ground-truth sample acknowledges the last push the plant took.
            if let Some(k) = pending.iter().position(|(seq, _)| *seq == g.push_ack_seq) {
                let (seq, c) = pending.remove(k);
                let text = wbc_ipc::push_status_text(g.push_status);
                if g.push_status == wbc_ipc::PUSH_ACCEPTED {
                    server.status(c, Level::Info, &format!("push {seq}: {text}"));
                } else {
                    server.status(
                        c,
                        Level::Error,
                        &format!("push {seq} refused by the plant: {text}"),
                    );
                }
            }
        })?;
        for (k, rx) in ports.ft_rx.iter().enumerate() {
            rx.for_each(|m| latest.ft[k] = Some(*m))?;
        }
        while let Some(publication) = server.try_publication() {
            let client = publication.client;
            // Unique across senders and restarts of this process: the plant acknowledges
            // one `seq` per request in its ground truth, whoever sent it.
            push_seq = push_seq.max(monotonic_ns() / 1000) + 1;
            let req = serde_json::from_slice::<PushJson>(&publication.payload)
                .map_err(|e| format!("{}: {e}", opts.names.service_name(Channel::Push)))
                .and_then(|p| push_request_from(&p, push_seq));
            match (req, ports.push_tx) {
                (Ok(r), Some(tx)) => {
                    tx.publish(&r)?;
                    report.pushes += 1;
                    if pending.len() == MAX_PENDING_PUSHES {
                        let (seq, c) = pending.remove(0);
                        server.status(
                            c,
                            Level::Warning,
                            &format!("push {seq}: no answer from the plant yet"),
                        );
                    }
                    pending.push((push_seq, client));
                }
                (Err(e), _) => {
                    eprintln!("wbc-probe serve: push refused: {e}");
                    server.status(client, Level::Error, &format!("push refused: {e}"));
                }
                (Ok(_), None) => {}
            }
        }

        let now_ns = monotonic_ns();
        if now_ns < next_send {
            continue;
        }
        next_send = now_ns + period_ns;
        send_latest(server, topics, &mut latest, scene.as_deref(), &opts.sole);
        if let Some(s) = scene.as_deref() {
            if now_ns >= next_figure {
                next_figure = now_ns + 1_000_000_000;
                send(
                    server,
                    &topics.figure,
                    &mut topics.buf,
                    &mut topics.messages,
                    || s.figure().clone(),
                );
            }
        }
    }
}

/// Sends what arrived since the last call, each topic once.
fn send_latest(
    server: &WsServer,
    topics: &mut Topics,
    latest: &mut Latest,
    scene: Option<&Scene>,
    sole: &SoleBox,
) {
    let (buf, count) = (&mut topics.buf, &mut topics.messages);
    let truth = latest.truth.take();
    if let Some(g) = &truth {
        send(server, &topics.truth, buf, count, || GroundTruthMsg::from(g));
        latest.base = Some(*g);
    }
    let base = latest.base.as_ref();
    let links = scene.filter(|sc| sc.has_joint_info());
    if let Some(t) = latest.telemetry.take() {
        send(server, &topics.telemetry, buf, count, || TelemetryMsg::from(&t));
        send(server, &topics.walk, buf, count, || {
            scene::walk_markers(&t, sole, now())
        });
        if links.is_none() {
            send(server, &topics.tf, buf, count, || FrameTransforms {
                transforms: vec![scene::controller_world(&t, base, now())],
            });
        }
        latest.estimate = Some(t);
    }
    for (k, m) in latest.ft.iter_mut().enumerate() {
        if let Some(m) = m.take() {
            send(server, &topics.ft[k], buf, count, || FtMsg::from(&m));
        }
    }
    if let Some(s) = latest.state.take() {
        send(server, &topics.state, buf, count, || JointStateMsg::from(&s));
        if let Some(scene) = links {
            let n = (s.n as usize).min(s.position.len());
            let estimate = latest.estimate.as_ref();
            send(server, &topics.tf, buf, count, || {
                let stamp = now();
                let mut tf = scene.transforms(&s.position[..n], base, stamp);
                if let Some(t) = estimate {
                    tf.transforms.push(scene::controller_world(t, base, stamp));
                }
                tf
            });
        }
    }
    if let (Some(scene), Some(g)) = (scene, &truth) {
        send(server, &topics.contacts, buf, count, || {
            scene.contact_arrows(g, now())
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_json_is_checked() {
        let p: PushJson =
            serde_json::from_str(r#"{"link": "chest", "force": [0, 40, 0], "duration_s": 0.2}"#).unwrap();
        let r = push_request_from(&p, 7).unwrap();
        assert_eq!(r.link_name(), Some("chest"));
        assert_eq!(r.duration_ns, 200_000_000);
        assert_eq!(r.force, [0.0, 40.0, 0.0]);
        let bad = PushJson {
            duration_s: -1.0,
            ..p.clone()
        };
        assert!(push_request_from(&bad, 8).unwrap_err().contains("duration_s"));
        assert!(
            serde_json::from_str::<PushJson>(r#"{"link": "chest", "force": [0, 0], "duration_s": 1}"#)
                .is_err()
        );
    }
}
