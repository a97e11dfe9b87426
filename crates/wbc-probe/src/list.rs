//! `wbc-probe list`: the wbc services on this machine, their ports and nodes, and the
//! stale nodes a crash left behind (what `yarp name list` is to YARP).
//!
//! iceoryx2 keeps every service and node as files (`/tmp/iceoryx2/`, `/dev/shm/iox2_*`).
//! Nodes and services are listed from those files without creating a node first: creating
//! one would clean dead nodes up as a side effect and hide exactly what this command
//! should show. To count ports the probe then opens each wbc service, from a node whose
//! configuration has the automatic clean-up switched off.

use std::collections::BTreeMap;

use serde::Serialize;
use wbc_ipc::iceoryx2::config::Config;
use wbc_ipc::iceoryx2::node::{NodeState, NodeView};
use wbc_ipc::iceoryx2::prelude::*;
use wbc_ipc::iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;
use wbc_ipc::{
    create_node_with_config, type_names, BridgeTiming, FtMeasure, GroundTruth, ImuMeasure, IpcNode,
    IpcService, JointInfo, JointState, Message, ModeRequest, ModeResponse, PushRequest, Telemetry,
    TorqueCommand,
};

use crate::ProbeError;

/// A node as iceoryx2 sees it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct NodeInfo {
    /// iceoryx2's unique node id (hex).
    pub id: String,
    /// `alive`, `dead` (its process is gone, its resources are stale), `inaccessible`
    /// (another user's, state unknown) or `undefined` (damaged).
    pub state: String,
    /// Node name (`wbc-plant`, `wbc-controller`, …), when readable.
    pub name: String,
    /// Process id, when readable.
    pub pid: Option<i32>,
    /// Executable file name, when readable.
    pub executable: String,
}

/// A service and its ports.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ServiceInfo {
    /// Service name.
    pub name: String,
    /// `publish-subscribe`, `event`, `request-response` or `blackboard`.
    pub pattern: String,
    /// Payload type name (publish–subscribe, request–response requests).
    pub type_name: String,
    /// Publishers, notifiers or servers: the node names owning them.
    pub writers: Vec<String>,
    /// Subscribers, listeners or clients: the node names owning them.
    pub readers: Vec<String>,
    /// Nodes registered at the service (ids).
    pub nodes: Vec<String>,
    /// Why the ports could not be counted, if so.
    pub note: String,
}

/// What `list` found (its `--json`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct ListReport {
    /// Every iceoryx2 node of the default configuration.
    pub nodes: Vec<NodeInfo>,
    /// The wbc services (or all, with `--all`).
    pub services: Vec<ServiceInfo>,
    /// Dead nodes whose resources were removed (`--cleanup`).
    pub cleaned: Vec<String>,
    /// Dead nodes whose clean-up failed, with the reason.
    pub cleanup_failed: Vec<String>,
}

/// The configuration wbc uses (iceoryx2's built-in default, see `wbc_ipc::create_node`),
/// with every automatic clean-up off so that listing changes nothing.
fn passive_config() -> Config {
    let mut c = Config::default();
    c.global.node.cleanup_dead_nodes_on_creation = false;
    c.global.node.cleanup_dead_nodes_on_destruction = false;
    c.global.service.cleanup_dead_nodes_on_open = false;
    c
}

fn ice(what: &str, e: impl core::fmt::Debug) -> ProbeError {
    ProbeError::Iceoryx(format!("{what}: {e:?}"))
}

/// Suffixes of the wbc service names (see `wbc_ipc::Channel::suffix`).
const WBC_SUFFIXES: [&str; 12] = [
    "/joints/state:o",
    "/joints/info:o",
    "/l_foot_ft/measures:o",
    "/r_foot_ft/measures:o",
    "/l_leg_ft/measures:o",
    "/r_leg_ft/measures:o",
    "/head/inertials/measures:o",
    "/torques:o",
    "/telemetry:o",
    "/ground_truth:o",
    "/bridge/timing:o",
    "/push:i",
];

fn is_wbc(name: &str, type_name: &str) -> bool {
    type_name.starts_with("wbc.")
        || WBC_SUFFIXES.iter().any(|s| name.ends_with(s))
        || name.ends_with("/joints/control_mode:rpc")
}

fn node_state_info(state: &NodeState<IpcService>) -> NodeInfo {
    let (label, details) = match state {
        NodeState::Alive(v) => ("alive", v.details().clone()),
        NodeState::Dead(v) => ("dead", v.details().clone()),
        NodeState::Inaccessible(_) => ("inaccessible", None),
        NodeState::Undefined(_) => ("undefined", None),
    };
    NodeInfo {
        id: state.node_id().to_string(),
        state: label.to_string(),
        name: details.as_ref().map(|d| d.name().to_string()).unwrap_or_default(),
        pid: details.as_ref().map(|d| d.process_id().value()),
        executable: details
            .as_ref()
            .map(|d| d.executable().to_string())
            .unwrap_or_default(),
    }
}

/// Lists nodes and services; with `cleanup`, removes the resources of dead nodes first
/// (and lists what remains).
pub fn run(all: bool, cleanup: bool) -> Result<ListReport, ProbeError> {
    let config = passive_config();
    let mut report = ListReport::default();

    if cleanup {
        let mut dead = Vec::new();
        Node::<IpcService>::list(&config, |s| {
            if let NodeState::Dead(v) = s {
                dead.push(v);
            }
            CallbackProgression::Continue
        })
        .map_err(|e| ice("cannot list the nodes", e))?;
        for v in dead {
            let label = match v.details() {
                Some(d) => format!("{} (pid {}, {})", d.name(), d.process_id(), v.id()),
                None => v.id().to_string(),
            };
            match v.try_remove_stale_resources() {
                Ok(()) => report.cleaned.push(label),
                Err(e) => report.cleanup_failed.push(format!("{label}: {e:?}")),
            }
        }
    }

    Node::<IpcService>::list(&config, |s| {
        report.nodes.push(node_state_info(&s));
        CallbackProgression::Continue
    })
    .map_err(|e| ice("cannot list the nodes", e))?;

    let mut found: Vec<(String, StaticPattern, Vec<String>)> = Vec::new();
    <IpcService as Service>::list(&config, |d| {
        let nodes = d
            .dynamic_details
            .as_ref()
            .map(|dd| dd.nodes.iter().map(|n| n.node_id().to_string()).collect())
            .unwrap_or_default();
        found.push((
            d.static_details.name().to_string(),
            *d.static_details.messaging_pattern(),
            nodes,
        ));
        CallbackProgression::Continue
    })
    .map_err(|e| ice("cannot list the services", e))?;

    let names: BTreeMap<String, String> = report
        .nodes
        .iter()
        .map(|n| {
            let label = match (n.name.is_empty(), n.pid) {
                (false, Some(pid)) => format!("{}[{pid}]", n.name),
                (false, None) => n.name.clone(),
                (true, _) => n.id.clone(),
            };
            let label = if n.state == "dead" {
                format!("{label} (dead)")
            } else {
                label
            };
            (n.id.clone(), label)
        })
        .collect();

    // Opening needs a node; it is ours only for the duration of the listing, and it is
    // left out of the port owners below.
    let node = create_node_with_config("wbc-probe-list", &config)?;
    let own = node.id().to_string();
    for (name, pattern, nodes) in found {
        let (pattern_name, type_name) = match &pattern {
            StaticPattern::PublishSubscribe(c) => (
                "publish-subscribe",
                c.message_type_details().payload.type_name().to_string(),
            ),
            StaticPattern::Event(_) => ("event", String::new()),
            StaticPattern::RequestResponse(c) => (
                "request-response",
                c.request_message_type_details().payload.type_name().to_string(),
            ),
            _ => ("blackboard", String::new()),
        };
        if !(all || is_wbc(&name, &type_name)) {
            continue;
        }
        let mut info = ServiceInfo {
            name: name.clone(),
            pattern: pattern_name.to_string(),
            type_name: type_name.clone(),
            writers: Vec::new(),
            readers: Vec::new(),
            nodes: nodes.into_iter().filter(|n| *n != own).collect(),
            note: String::new(),
        };
        let label = |id: String| names.get(&id).cloned().unwrap_or(id);
        match ports(&node, &name, pattern_name, &type_name) {
            Ok((w, r)) => {
                info.writers = w.into_iter().filter(|n| *n != own).map(label).collect();
                info.readers = r.into_iter().filter(|n| *n != own).map(label).collect();
            }
            Err(note) => info.note = note,
        }
        report.services.push(info);
    }
    report
        .services
        .sort_by(|a, b| a.name.cmp(&b.name).then(a.pattern.cmp(&b.pattern)));
    report.nodes.retain(|n| n.id != own);
    Ok(report)
}

type Owners = (Vec<String>, Vec<String>);

fn service_name(s: &str) -> Result<ServiceName, String> {
    ServiceName::new(s).map_err(|e| format!("invalid name: {e:?}"))
}

/// Node ids owning the writing and the reading ports of a service.
fn ports(node: &IpcNode, name: &str, pattern: &str, type_name: &str) -> Result<Owners, String> {
    match pattern {
        "publish-subscribe" => match type_name {
            type_names::JOINT_STATE => pubsub::<JointState>(node, name),
            type_names::JOINT_INFO => pubsub::<JointInfo>(node, name),
            type_names::FT_MEASURE => pubsub::<FtMeasure>(node, name),
            type_names::IMU_MEASURE => pubsub::<ImuMeasure>(node, name),
            type_names::TORQUE_COMMAND => pubsub::<TorqueCommand>(node, name),
            type_names::TELEMETRY => pubsub::<Telemetry>(node, name),
            type_names::GROUND_TRUTH => pubsub::<GroundTruth>(node, name),
            type_names::BRIDGE_TIMING => pubsub::<BridgeTiming>(node, name),
            type_names::PUSH_REQUEST => pubsub::<PushRequest>(node, name),
            other if other.starts_with("wbc.") => Err(format!(
                "payload {other} is another message version than this build's: rebuild every wbc process from the same sources"
            )),
            other => Err(format!("payload {other} is not a wbc message")),
        },
        "event" => {
            let f = node
                .service_builder(&service_name(name)?)
                .event()
                .open()
                .map_err(|e| format!("cannot open: {e:?}"))?;
            let mut w = Vec::new();
            let mut r = Vec::new();
            f.dynamic_config().list_notifiers(|d| {
                w.push(d.node_id.to_string());
                CallbackProgression::Continue
            });
            f.dynamic_config().list_listeners(|d| {
                r.push(d.node_id.to_string());
                CallbackProgression::Continue
            });
            Ok((w, r))
        }
        "request-response" if type_name == type_names::MODE_REQUEST => {
            let f = node
                .service_builder(&service_name(name)?)
                .request_response::<ModeRequest, ModeResponse>()
                .open()
                .map_err(|e| format!("cannot open: {e:?}"))?;
            let mut w = Vec::new();
            let mut r = Vec::new();
            f.dynamic_config().list_servers(|d| {
                w.push(d.node_id.to_string());
                CallbackProgression::Continue
            });
            f.dynamic_config().list_clients(|d| {
                r.push(d.node_id.to_string());
                CallbackProgression::Continue
            });
            Ok((w, r))
        }
        _ => Err("ports not counted for this kind of service".into()),
    }
}

fn pubsub<T: Message>(node: &IpcNode, name: &str) -> Result<Owners, String> {
    let f = node
        .service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .open()
        .map_err(|e| format!("cannot open: {e:?}"))?;
    let mut w = Vec::new();
    let mut r = Vec::new();
    f.dynamic_config().list_publishers(|d| {
        w.push(d.node_id.to_string());
        CallbackProgression::Continue
    });
    f.dynamic_config().list_subscribers(|d| {
        r.push(d.node_id.to_string());
        CallbackProgression::Continue
    });
    Ok((w, r))
}

/// The report as tables.
pub fn table(r: &ListReport) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    if !r.cleaned.is_empty() {
        let _ = writeln!(
            s,
            "removed the stale resources of {} dead node(s): {}",
            r.cleaned.len(),
            r.cleaned.join(", ")
        );
    }
    for f in &r.cleanup_failed {
        let _ = writeln!(s, "could not clean up {f}");
    }
    if r.services.is_empty() {
        let _ = writeln!(s, "no wbc services on this machine");
    } else {
        let _ = writeln!(
            s,
            "{:<44} {:<18} {:<22} {:>3} {:>3}  writers -> readers",
            "service", "pattern", "type", "W", "R"
        );
        for x in &r.services {
            let kind = match x.pattern.as_str() {
                "publish-subscribe" => "pub-sub",
                "request-response" => "req-resp",
                other => other,
            };
            let owners = if x.note.is_empty() {
                format!("{} -> {}", list_or_dash(&x.writers), list_or_dash(&x.readers))
            } else {
                x.note.clone()
            };
            let _ = writeln!(
                s,
                "{:<44} {:<18} {:<22} {:>3} {:>3}  {}",
                x.name,
                kind,
                if x.type_name.is_empty() { "-" } else { &x.type_name },
                x.writers.len(),
                x.readers.len(),
                owners
            );
        }
    }
    let _ = writeln!(s);
    if r.nodes.is_empty() {
        let _ = writeln!(s, "no iceoryx2 nodes");
    } else {
        let _ = writeln!(
            s,
            "{:<34} {:<13} {:<24} {:>8}  executable",
            "node id", "state", "name", "pid"
        );
        for n in &r.nodes {
            let _ = writeln!(
                s,
                "{:<34} {:<13} {:<24} {:>8}  {}",
                n.id,
                if n.state == "dead" {
                    "DEAD (stale)"
                } else {
                    &n.state
                },
                n.name,
                n.pid.map_or("-".into(), |p| p.to_string()),
                n.executable
            );
        }
        let dead = r.nodes.iter().filter(|n| n.state == "dead").count();
        if dead > 0 {
            let _ = writeln!(
                s,
                "{dead} dead node(s): their process is gone but their resources remain; `wbc-probe list --cleanup` removes them \
                 (any wbc process does too when it starts)"
            );
        }
    }
    s
}

fn list_or_dash(v: &[String]) -> String {
    if v.is_empty() {
        "-".into()
    } else {
        v.join(", ")
    }
}
