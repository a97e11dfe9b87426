//! `wbc-probe record --format mcap`: every wbc channel to an MCAP file, the log format of
//! ROS 2 and Foxglove.
//!
//! One MCAP channel per wbc channel, named like the iceoryx2 service
//! (`/icub/joints/state:o`, `/wbc/telemetry:o`, …), each with its protobuf schema
//! ([`crate::schemas`]) stored in the file, so the recording decodes without wbc. A channel
//! appears with its first message: a robot without simulator has no ground-truth channel.
//! Messages are written in zstd-compressed chunks. The URDF is attached (`model.urdf`), and
//! the metadata record `wbc` holds the prefixes, the joint names and the counts.
//!
//! Time: an MCAP message has a `log_time` (the time line Foxglove plays back) and a
//! `publish_time`. With a simulator both are the simulated time of the message
//! (`header.sim_time_ns`; lock step runs faster than real time, so wall time would not be
//! the robot's), messages without one take the newest simulated time seen. On a robot
//! (`sim_time_ns` 0) they are the publisher's CLOCK_MONOTONIC stamp. The stamps themselves
//! are fields of every message.
//!
//! The subscription loop of `record` only copies samples into a queue; a thread of its own
//! encodes, compresses and writes ([`McapThread`]), so a slow disk or a chunk being
//! compressed never makes the probe miss samples of the 4-deep state queues.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

use foxglove::Encode;
use serde::{Deserialize, Serialize};
use wbc_ipc::{
    type_names, Channel, ChannelNames, FtMeasure, FtSensor, GroundTruth, JointInfo, JointState, Telemetry,
    TorqueCommand,
};

use crate::schemas::{FtMsg, GroundTruthMsg, JointInfoMsg, JointStateMsg, TelemetryMsg, TorqueCommandMsg};
use crate::ProbeError;

/// One sample taken from a channel, as the subscription loop hands it over.
#[derive(Debug, Clone)]
pub enum Sample {
    /// `{robot}/joints/info:o`.
    Info(Box<JointInfo>),
    /// `{robot}/joints/state:o`.
    State(Box<JointState>),
    /// `{robot}/{sensor}/measures:o`.
    Ft(FtSensor, FtMeasure),
    /// `{controller}/torques:o`.
    Torques(Box<TorqueCommand>),
    /// `{controller}/telemetry:o`.
    Telemetry(Box<Telemetry>),
    /// `{robot}/ground_truth:o`.
    Truth(Box<GroundTruth>),
}

/// The recorded channels, in the order of [`McapCounts::channels`].
const SLOTS: usize = 9;

fn slot(s: &Sample) -> usize {
    match s {
        Sample::Info(_) => 0,
        Sample::State(_) => 1,
        Sample::Ft(sensor, _) => 2 + sensor.index(),
        Sample::Torques(_) => 6,
        Sample::Telemetry(_) => 7,
        Sample::Truth(_) => 8,
    }
}

fn slot_channel(k: usize) -> (Channel, &'static str) {
    match k {
        0 => (Channel::JointInfo, type_names::JOINT_INFO),
        1 => (Channel::JointState, type_names::JOINT_STATE),
        2..=5 => (Channel::Ft(FtSensor::ALL[k - 2]), type_names::FT_MEASURE),
        6 => (Channel::Torques, type_names::TORQUE_COMMAND),
        7 => (Channel::Telemetry, type_names::TELEMETRY),
        _ => (Channel::GroundTruth, type_names::GROUND_TRUTH),
    }
}

/// Messages per MCAP topic of a finished recording.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct McapCounts {
    /// Topic → messages written.
    pub messages: BTreeMap<String, u64>,
}

/// The `wbc` metadata record of a recording.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct McapMeta {
    /// The plant's joint names, state order (empty when no joint description was seen).
    pub joint_names: Vec<String>,
    /// Topic → samples the probe missed (sequence gaps).
    pub lost: BTreeMap<String, u64>,
}

/// The format tag of the `wbc` metadata record.
pub const MCAP_FORMAT: &str = "wbc-probe mcap v1";
/// The MCAP profile: none of the well-known ones (ros1, ros2) fits.
const PROFILE: &str = "";
/// Target size of an uncompressed chunk: a few seconds of every channel, large enough for
/// zstd to find the repetition between successive messages.
const CHUNK_SIZE: u64 = 4 << 20;

/// Which simulated/monotonic time line the recording uses, fixed by its first message.
#[derive(Debug, Clone, Copy, Default)]
struct Timeline {
    simulated: Option<bool>,
    last_sim_ns: u64,
}

impl Timeline {
    /// The log time of a message without a simulated time of its own (the joint
    /// description): the newest simulated time on a simulated time line, else its stamp.
    fn log_time_unsimulated(&self, stamp_ns: u64) -> u64 {
        match self.simulated {
            Some(true) => self.last_sim_ns,
            _ => stamp_ns,
        }
    }

    /// The log time of a message with these stamps.
    fn log_time(&mut self, sim_time_ns: u64, stamp_ns: u64) -> u64 {
        let simulated = *self.simulated.get_or_insert(sim_time_ns != 0);
        if !simulated {
            return stamp_ns;
        }
        if sim_time_ns != 0 {
            self.last_sim_ns = self.last_sim_ns.max(sim_time_ns);
            sim_time_ns
        } else {
            self.last_sim_ns
        }
    }
}

/// Writes samples to an MCAP file.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    names: ChannelNames,
    channels: [Option<u16>; SLOTS],
    sequence: [u32; SLOTS],
    timeline: Timeline,
    /// Joint descriptions that came before the time line was known (they carry no
    /// simulated time); written with the first message that fixes it.
    early_info: Vec<JointInfo>,
    buf: Vec<u8>,
}

fn mcap_err(e: mcap::McapError) -> String {
    e.to_string()
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Starts a recording on `out`; `urdf` (file name, text) is attached when given.
    pub fn new(out: W, names: &ChannelNames, urdf: Option<(&str, &[u8])>) -> Result<Self, String> {
        let options = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(concat!("wbc-probe ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE));
        let mut writer = options.create(out).map_err(mcap_err)?;
        if let Some((name, data)) = urdf {
            writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: name.to_string(),
                    media_type: "application/xml".into(),
                    data: std::borrow::Cow::Borrowed(data),
                })
                .map_err(mcap_err)?;
        }
        Ok(Self {
            writer,
            names: names.clone(),
            channels: [None; SLOTS],
            sequence: [0; SLOTS],
            timeline: Timeline::default(),
            early_info: Vec::new(),
            buf: Vec::with_capacity(4096),
        })
    }

    /// The MCAP channel of slot `k`, added with its schema on first use.
    fn channel<T: Encode>(&mut self, k: usize) -> Result<u16, String> {
        if let Some(id) = self.channels[k] {
            return Ok(id);
        }
        let schema = T::get_schema().ok_or("a message type without schema")?;
        let schema_id = self
            .writer
            .add_schema(&schema.name, &schema.encoding, &schema.data)
            .map_err(mcap_err)?;
        let (channel, type_name) = slot_channel(k);
        let metadata = BTreeMap::from([("wbc_type".to_string(), type_name.to_string())]);
        let id = self
            .writer
            .add_channel(
                schema_id,
                &self.names.service_name(channel),
                &T::get_message_encoding(),
                &metadata,
            )
            .map_err(mcap_err)?;
        self.channels[k] = Some(id);
        Ok(id)
    }

    fn put<T: Encode>(&mut self, k: usize, msg: &T, sim_time_ns: u64, stamp_ns: u64) -> Result<(), String> {
        let time = self.timeline.log_time(sim_time_ns, stamp_ns);
        if !self.early_info.is_empty() {
            for i in std::mem::take(&mut self.early_info) {
                self.put_at(0, &JointInfoMsg::from(&i), time)?;
            }
        }
        self.put_at(k, msg, time)
    }

    fn put_at<T: Encode>(&mut self, k: usize, msg: &T, time: u64) -> Result<(), String> {
        let channel_id = self.channel::<T>(k)?;
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| e.to_string())?;
        self.sequence[k] = self.sequence[k].wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence[k],
            log_time: time,
            publish_time: time,
        };
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(mcap_err)
    }

    /// Writes one sample.
    pub fn write(&mut self, s: &Sample) -> Result<(), String> {
        let k = slot(s);
        match s {
            Sample::Info(i) if self.timeline.simulated.is_none() => {
                self.early_info.push(**i);
                Ok(())
            }
            Sample::Info(i) => {
                let time = self.timeline.log_time_unsimulated(i.header.stamp_ns);
                self.put_at(k, &JointInfoMsg::from(&**i), time)
            }
            Sample::State(m) => self.put(
                k,
                &JointStateMsg::from(&**m),
                m.header.sim_time_ns,
                m.header.stamp_ns,
            ),
            Sample::Ft(_, m) => self.put(k, &FtMsg::from(m), m.header.sim_time_ns, m.header.stamp_ns),
            Sample::Torques(m) => self.put(
                k,
                &TorqueCommandMsg::from(&**m),
                m.header.sim_time_ns,
                m.header.stamp_ns,
            ),
            Sample::Telemetry(m) => self.put(
                k,
                &TelemetryMsg::from(&**m),
                m.state_sim_time_ns,
                m.header.stamp_ns,
            ),
            Sample::Truth(m) => self.put(
                k,
                &GroundTruthMsg::from(&**m),
                m.header.sim_time_ns,
                m.header.stamp_ns,
            ),
        }
    }

    /// Writes the `wbc` metadata and the summary; returns the counts.
    pub fn finish(mut self, meta: &McapMeta) -> Result<McapCounts, String> {
        for i in std::mem::take(&mut self.early_info) {
            self.put_at(0, &JointInfoMsg::from(&i), i.header.stamp_ns)?;
        }
        let mut counts = McapCounts::default();
        let mut record = BTreeMap::from([
            ("format".to_string(), MCAP_FORMAT.to_string()),
            ("robot_prefix".to_string(), self.names.robot().to_string()),
            (
                "controller_prefix".to_string(),
                self.names.controller().to_string(),
            ),
            (
                "joint_names".to_string(),
                serde_json::to_string(&meta.joint_names).unwrap_or_default(),
            ),
            (
                "lost".to_string(),
                serde_json::to_string(&meta.lost).unwrap_or_default(),
            ),
        ]);
        for k in 0..SLOTS {
            if self.channels[k].is_some() {
                let topic = self.names.service_name(slot_channel(k).0);
                counts.messages.insert(topic, u64::from(self.sequence[k]));
            }
        }
        record.insert(
            "messages".to_string(),
            serde_json::to_string(&counts.messages).unwrap_or_default(),
        );
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: "wbc".into(),
                metadata: record,
            })
            .map_err(mcap_err)?;
        self.writer.finish().map_err(mcap_err)?;
        Ok(counts)
    }
}

/// An [`McapRecorder`] on a thread of its own, fed through a queue.
pub struct McapThread {
    tx: mpsc::Sender<Sample>,
    meta: mpsc::Sender<McapMeta>,
    handle: JoinHandle<Result<McapCounts, ProbeError>>,
    path: PathBuf,
}

impl McapThread {
    /// Creates `path` (attaching the URDF `urdf` when given) and starts the writer thread.
    pub fn start(path: &Path, names: &ChannelNames, urdf: Option<&Path>) -> Result<Self, ProbeError> {
        let model = match urdf {
            Some(p) => Some(
                std::fs::read(p).map_err(|e| ProbeError::file(p, format!("cannot read the URDF: {e}")))?,
            ),
            None => None,
        };
        let file =
            std::fs::File::create(path).map_err(|e| ProbeError::file(path, format!("cannot create: {e}")))?;
        let out = std::io::BufWriter::with_capacity(1 << 20, file);
        let attachment = model.as_deref().map(|m| ("model.urdf", m));
        let mut rec = McapRecorder::new(out, names, attachment).map_err(|e| ProbeError::file(path, e))?;
        let (tx, rx) = mpsc::channel::<Sample>();
        let (meta_tx, meta_rx) = mpsc::channel::<McapMeta>();
        let thread_path = path.to_path_buf();
        let handle = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                let err = |e: String| ProbeError::file(&thread_path, e);
                // Ends when the sender is dropped, after the last queued sample.
                for s in rx {
                    rec.write(&s).map_err(err)?;
                }
                let meta = meta_rx.recv().unwrap_or_default();
                rec.finish(&meta).map_err(err)
            })
            .map_err(|e| ProbeError::Other(format!("cannot start the MCAP writer thread: {e}")))?;
        Ok(Self {
            tx,
            meta: meta_tx,
            handle,
            path: path.to_path_buf(),
        })
    }

    /// Queues a sample. False once the writer thread has failed (its error comes with
    /// [`McapThread::finish`]).
    pub fn send(&self, s: Sample) -> bool {
        self.tx.send(s).is_ok()
    }

    /// Writes the queued samples and the metadata, closes the file.
    pub fn finish(self, meta: McapMeta) -> Result<McapCounts, ProbeError> {
        let _ = self.meta.send(meta);
        drop(self.tx);
        self.handle
            .join()
            .map_err(|_| ProbeError::file(&self.path, "the MCAP writer thread panicked"))?
    }
}
