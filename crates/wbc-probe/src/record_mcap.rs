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
//! A walk adds the topic `/walk` (`foxglove.SceneUpdate`, at most every 20 ms of the time
//! line, from the telemetry): the next footsteps as the iCub's sole boxes, the DCM, its
//! reference and the CMP, in frame `wbc_world` (the controller's world; choose it as the
//! 3D panel's display frame). See [`crate::serve::scene::walk_markers`].
//!
//! Time: an MCAP message has a `log_time` (the time line Foxglove plays back) and a
//! `publish_time`. With a simulator both are the simulated time of the message
//! (`header.sim_time_ns`; lock step runs faster than real time, so wall time would not be
//! the robot's); a telemetry sample of a tick without a state takes the newest simulated
//! time seen. On a robot (joint states with `sim_time_ns` 0 from the second tick on) they
//! are the publisher's CLOCK_MONOTONIC stamp. The first messages wait in memory until the
//! joint states tell which. The stamps themselves are fields of every message.
//!
//! The subscription loop of `record` only copies samples into a queue; a thread of its own
//! encodes, compresses and writes ([`McapThread`]), so a slow disk or a chunk being
//! compressed never makes the probe miss samples of the channels' queues.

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

use crate::analysis::walk::SoleBox;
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

/// The recorded channels, in the order of [`McapCounts::channels`]: the nine wbc channels,
/// then the walk's markers.
const SLOTS: usize = 10;
const WALK_SLOT: usize = 9;
/// The walk's markers at most this often, ns of the time line.
const WALK_PERIOD_NS: u64 = 20_000_000;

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

/// The MCAP topic and the `wbc_type` metadata of slot `k`.
fn slot_topic(names: &ChannelNames, k: usize) -> (String, &'static str) {
    if k == WALK_SLOT {
        return (crate::serve::WALK_TOPIC.to_string(), "foxglove.SceneUpdate");
    }
    let (channel, type_name) = slot_channel(k);
    (names.service_name(channel), type_name)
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

/// The format tag of the `wbc` metadata record. v2: the message schemas are generated from
/// the wire layout (`wbc.Telemetry`, …), with the wire's field names.
pub const MCAP_FORMAT: &str = "wbc-probe mcap v2";
/// The MCAP profile: none of the well-known ones (ros1, ros2) fits.
const PROFILE: &str = "";
/// Target size of an uncompressed chunk: a few seconds of every channel, large enough for
/// zstd to find the repetition between successive messages.
const CHUNK_SIZE: u64 = 4 << 20;

/// Which time line the recording uses: simulated or CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, Default)]
struct Timeline {
    simulated: Option<bool>,
    last_sim_ns: u64,
}

impl Timeline {
    /// Decides from a joint state: a simulator's states carry a simulated time, which is 0
    /// only at its first tick; a robot's are 0 throughout.
    fn see_state(&mut self, seq: u64, sim_time_ns: u64) {
        if self.simulated.is_none() {
            if sim_time_ns != 0 {
                self.simulated = Some(true);
            } else if seq >= 2 {
                self.simulated = Some(false);
            }
        }
    }

    /// The log time of a message with these stamps (the time line must be decided).
    fn log_time(&mut self, sim_time_ns: u64, stamp_ns: u64) -> u64 {
        if self.simulated == Some(false) {
            return stamp_ns;
        }
        self.last_sim_ns = self.last_sim_ns.max(sim_time_ns);
        if sim_time_ns != 0 {
            sim_time_ns
        } else {
            // A tick without a state of its own (telemetry of a tick that had none).
            self.last_sim_ns
        }
    }
}

/// Samples held back while the time line is not decided (the first states); past this,
/// without a joint state, the recording uses the monotonic stamps.
const EARLY_MAX: usize = 4096;

/// Writes samples to an MCAP file.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    names: ChannelNames,
    channels: [Option<u16>; SLOTS],
    sequence: [u32; SLOTS],
    timeline: Timeline,
    /// Samples that came before the time line was decided, written once it is.
    early: Vec<Sample>,
    buf: Vec<u8>,
    /// Time line of the next walk markers, and whether the last ones showed a walk.
    next_walk_ns: u64,
    walking: bool,
}

/// The MCAP error with its causes: an I/O error's own text ("No space left on device")
/// sits in the source chain, which `Display` alone leaves out.
fn mcap_err(e: mcap::McapError) -> String {
    use std::error::Error;
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let c_text = c.to_string();
        if !text.contains(&c_text) {
            text.push_str(": ");
            text.push_str(&c_text);
        }
        cause = c.source();
    }
    text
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
            early: Vec::new(),
            buf: Vec::with_capacity(4096),
            next_walk_ns: 0,
            walking: false,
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
        let (topic, type_name) = slot_topic(&self.names, k);
        let metadata = BTreeMap::from([("wbc_type".to_string(), type_name.to_string())]);
        let id = self
            .writer
            .add_channel(schema_id, &topic, &T::get_message_encoding(), &metadata)
            .map_err(mcap_err)?;
        self.channels[k] = Some(id);
        Ok(id)
    }

    fn put<T: Encode>(&mut self, k: usize, msg: &T, sim_time_ns: u64, stamp_ns: u64) -> Result<(), String> {
        let time = self.timeline.log_time(sim_time_ns, stamp_ns);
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

    /// Writes one sample (or holds it back until the time line is decided).
    pub fn write(&mut self, s: &Sample) -> Result<(), String> {
        if let Sample::State(m) = s {
            self.timeline.see_state(m.header.seq, m.header.sim_time_ns);
        }
        if self.timeline.simulated.is_none() {
            if self.early.len() < EARLY_MAX {
                self.early.push(s.clone());
                return Ok(());
            }
            self.timeline.simulated = Some(false);
        }
        for e in std::mem::take(&mut self.early) {
            self.write_now(&e)?;
        }
        self.write_now(s)
    }

    fn write_now(&mut self, s: &Sample) -> Result<(), String> {
        let k = slot(s);
        match s {
            Sample::Info(i) => self.put(
                k,
                &JointInfoMsg::from(&**i),
                i.header.sim_time_ns,
                i.header.stamp_ns,
            ),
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
            Sample::Telemetry(m) => {
                self.put(
                    k,
                    &TelemetryMsg::from(&**m),
                    m.state_sim_time_ns,
                    m.header.stamp_ns,
                )?;
                self.walk(m)
            }
            Sample::Truth(m) => self.put(
                k,
                &GroundTruthMsg::from(&**m),
                m.header.sim_time_ns,
                m.header.stamp_ns,
            ),
        }
    }

    /// The walk's markers for a telemetry sample: while footsteps are left to land, every
    /// `WALK_PERIOD_NS`, and once more when the walk has ended (empty: the last footsteps
    /// go).
    fn walk(&mut self, t: &Telemetry) -> Result<(), String> {
        let walking = t.footstep_count > 0;
        if !walking && !self.walking {
            return Ok(());
        }
        let time = self.timeline.log_time(t.state_sim_time_ns, t.header.stamp_ns);
        if walking && self.walking && time < self.next_walk_ns {
            return Ok(());
        }
        self.walking = walking;
        self.next_walk_ns = time.saturating_add(WALK_PERIOD_NS);
        let stamp =
            foxglove::messages::Timestamp::new((time / 1_000_000_000) as u32, (time % 1_000_000_000) as u32);
        let markers = crate::serve::scene::walk_markers(t, &SoleBox::default(), stamp);
        self.put(WALK_SLOT, &markers, t.state_sim_time_ns, t.header.stamp_ns)
    }

    /// Writes the `wbc` metadata and the summary; returns the counts and the output.
    pub fn finish(mut self, meta: &McapMeta) -> Result<(McapCounts, W), String> {
        if self.timeline.simulated.is_none() {
            self.timeline.simulated = Some(false);
        }
        for e in std::mem::take(&mut self.early) {
            self.write_now(&e)?;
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
                let topic = slot_topic(&self.names, k).0;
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
        Ok((counts, self.writer.into_inner()))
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
                // Below the subscription loop, which must drain the channels' queues before
                // they overflow: on a busy machine the writer falls behind (its queue grows) rather
                // than the loop missing samples. Failing to lower it changes nothing else.
                // SAFETY: plain system calls on this thread's own id.
                unsafe {
                    libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, 10);
                }
                let err = |e: String| ProbeError::file(&thread_path, e);
                // Ends when the sender is dropped, after the last queued sample.
                for s in rx {
                    rec.write(&s).map_err(err)?;
                }
                let meta = meta_rx.recv().unwrap_or_default();
                let (counts, mut out) = rec.finish(&meta).map_err(err)?;
                out.flush().map_err(|e| err(e.to_string()))?;
                Ok(counts)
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

#[cfg(test)]
mod tests {
    use super::*;
    use wbc_ipc::Header;

    /// (seq, log_time) of the joint states and telemetry written from `samples`.
    fn log_times(samples: &[Sample]) -> Vec<(u64, u64)> {
        let names = ChannelNames::default();
        let mut rec = McapRecorder::new(std::io::Cursor::new(Vec::new()), &names, None).unwrap();
        for s in samples {
            rec.write(s).unwrap();
        }
        let (_, out) = rec.finish(&McapMeta::default()).unwrap();
        let bytes = out.into_inner();
        let mut v = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            v.push((u64::from(m.sequence), m.log_time));
        }
        v
    }

    fn state(seq: u64, stamp: u64, sim: u64) -> Sample {
        Sample::State(Box::new(JointState {
            header: Header::new(seq, stamp, sim),
            ..JointState::zeroed()
        }))
    }

    #[test]
    fn a_simulation_starting_at_zero_is_on_the_simulated_time_line() {
        let t = log_times(&[state(1, 5_000, 0), state(2, 6_000, 1_000), state(3, 7_000, 2_000)]);
        assert_eq!(t, [(1, 0), (2, 1_000), (3, 2_000)]);
    }

    #[test]
    fn a_robot_without_simulated_time_is_on_the_monotonic_time_line() {
        let t = log_times(&[state(1, 5_000, 0), state(2, 6_000, 0), state(3, 7_000, 0)]);
        assert_eq!(t, [(1, 5_000), (2, 6_000), (3, 7_000)]);
    }

    /// A walk of 1 s at 1 kHz, then 0.2 s standing: `/walk` gets one message every 20 ms
    /// of the time line while footsteps are left (50), then one empty message, and none
    /// while standing; each carries the footsteps the telemetry had.
    #[test]
    fn a_walk_is_drawn_on_its_own_topic_every_20_ms() {
        use prost::Message;
        let names = ChannelNames::default();
        let mut rec = McapRecorder::new(std::io::Cursor::new(Vec::new()), &names, None).unwrap();
        for k in 0..1200u64 {
            let sim = 1_000_000_000 + k * 1_000_000;
            rec.write(&state(k + 1, 5_000 + k, sim)).unwrap();
            let mut t = Telemetry {
                header: Header::new(k + 1, 6_000 + k, sim),
                state_sim_time_ns: sim,
                ..Telemetry::zeroed()
            };
            if k < 1000 {
                t.footstep_count = 2;
                t.footstep_feet = 0b01;
                t.footsteps[..6].copy_from_slice(&[0.1, -0.07, 0.0, 0.2, 0.07, 0.0]);
            }
            rec.write(&Sample::Telemetry(Box::new(t))).unwrap();
        }
        let (counts, out) = rec.finish(&McapMeta::default()).unwrap();
        let bytes = out.into_inner();
        let mut walk = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            if m.channel.topic == crate::serve::WALK_TOPIC {
                assert_eq!(m.channel.schema.as_ref().unwrap().name, "foxglove.SceneUpdate");
                let u = foxglove::messages::SceneUpdate::decode(m.data.as_ref()).unwrap();
                walk.push((m.log_time, u.entities[0].cubes.len()));
            }
        }
        assert_eq!(walk.len(), 51, "{walk:?}");
        assert!(walk[..50].iter().all(|w| w.1 == 2));
        assert!(walk
            .windows(2)
            .take(49)
            .all(|w| w[1].0 - w[0].0 == WALK_PERIOD_NS));
        assert_eq!(
            walk[50],
            (1_000_000_000 + 1000 * 1_000_000, 0),
            "the walk's end clears it"
        );
        assert_eq!(counts.messages[crate::serve::WALK_TOPIC], 51);
    }

    /// A disk that fills up: the error says so (the OS's reason), not only "I/O error".
    #[test]
    fn a_write_error_keeps_the_os_reason() {
        struct Full;
        impl std::io::Write for Full {
            fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
                Err(std::io::Error::from_raw_os_error(28))
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        impl std::io::Seek for Full {
            fn seek(&mut self, _: std::io::SeekFrom) -> std::io::Result<u64> {
                Ok(0)
            }
        }
        let names = ChannelNames::default();
        let e = match McapRecorder::new(Full, &names, None) {
            Err(e) => e,
            Ok(mut rec) => {
                let _ = rec.write(&state(1, 5_000, 0));
                match rec.finish(&McapMeta::default()) {
                    Err(e) => e,
                    Ok(_) => panic!("a full disk was written to"),
                }
            }
        };
        assert!(e.contains("No space left on device"), "{e}");
    }
}
