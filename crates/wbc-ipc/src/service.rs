//! Node creation, one builder function per service, and thin port wrappers.
//!
//! iceoryx2 treats the settings given to `open_or_create` as *minimum requirements* when
//! the service already exists, and a service is created by whichever process comes first.
//! If each binary configured its own services, the outcome would depend on start order.
//! Therefore every service is built here, once, from the tables [`pubsub_settings`] and
//! [`event_settings`], and every process calls the same function.

use core::mem::size_of;
use core::time::Duration;

use iceoryx2::config::Config;
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

use iceoryx2::service::builder::event::EventOpenError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;

use crate::attributes::{self, Pattern};
use crate::error::{event_error, pubsub_error};
use crate::msg::{
    BridgeTiming, FtMeasure, GroundTruth, ImuMeasure, JointInfo, JointState, Message, PushRequest, Telemetry,
    TorqueCommand, WalkRequest,
};
use crate::names::{Channel, ChannelNames, FtSensor};
use crate::IpcError;

/// The iceoryx2 service flavour used by wbc: inter-process, single-threaded ports
/// (ports are `!Send`: create them on the thread that uses them).
pub type IpcService = ipc::Service;
/// An iceoryx2 node of [`IpcService`].
pub type IpcNode = Node<IpcService>;
/// The iceoryx2 publish–subscribe port factory of payload `T`.
pub type PubSubFactory<T> = publish_subscribe::PortFactory<IpcService, T, ()>;
/// The iceoryx2 event port factory.
pub type EventFactory = event_factory::PortFactory<IpcService>;
/// The iceoryx2 publish–subscribe service builder of payload `T` (see [`PubSubSettings::configure`]).
pub type PubSubBuilder<T> = iceoryx2::service::builder::publish_subscribe::Builder<T, (), IpcService>;

/// Creates the process's iceoryx2 node with signal handling disabled (the binaries own
/// SIGINT/SIGTERM) and iceoryx2's built-in default configuration.
///
/// The built-in configuration is used on purpose instead of the global one: iceoryx2
/// otherwise looks for `./config/iceoryx2.toml` relative to the *current directory*
/// (then `~/.config/iceoryx2/`, `/etc/iceoryx2/`), so two processes started from different
/// directories could end up with different root paths and never see each other. Use
/// [`create_node_with_config`] to deploy a tuned configuration explicitly.
///
/// Creating a node also removes the resources of dead nodes (processes killed without
/// cleanup), because `cleanup_dead_nodes_on_creation` is on in the default configuration:
/// a plant restarted after a SIGKILL can re-create its single publisher.
pub fn create_node(name: &str) -> Result<IpcNode, IpcError> {
    create_node_with_config(name, &Config::default())
}

/// Like [`create_node`] with an explicit iceoryx2 configuration. Every process of one
/// system must use the same configuration.
pub fn create_node_with_config(name: &str, config: &Config) -> Result<IpcNode, IpcError> {
    let node_name = NodeName::new(name).map_err(|_| IpcError::InvalidNodeName {
        name: name.to_owned(),
    })?;
    if config.global.node.cleanup_dead_nodes_on_creation {
        remove_unfinished_shared_memory(&config.global.prefix.to_string(), UNFINISHED_AGE);
    }
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .config(config)
        .create::<IpcService>()
        .map_err(|source| IpcError::Node {
            name: name.to_owned(),
            source,
        })
}

/// A zero-sized iceoryx2 shared-memory file older than this is a creation that never
/// finished (creating one takes microseconds).
const UNFINISHED_AGE: Duration = Duration::from_secs(10);

/// Where `shm_open` puts its objects on Linux.
const SHM_DIR: &str = "/dev/shm";

/// Removes the shared-memory objects whose creator died between `shm_open` and
/// `ftruncate` (a process SIGKILLed while it created a service or a port), and returns
/// how many it removed.
///
/// Why: iceoryx2 0.10 creates a dynamic storage write-only with size 0, sizes it, then
/// makes it readable. A reader that finds size 0 waits for it to grow *without the
/// timeout it applies to the other unfinished states*
/// (`posix_shared_memory::Builder::open_impl`, `MappingSizeIsZero`), and node creation
/// opens the dynamic configuration of every service a dead node used while it cleans up
/// after that node. One such leftover therefore makes every later `create_node` on the
/// machine hang forever. A zero-sized object that is older than `min_age` cannot be a
/// creation in progress, and it holds no data, so removing it is safe; iceoryx2's own
/// cleanup then sees the service's dynamic storage missing and removes the rest.
pub fn remove_unfinished_shared_memory(prefix: &str, min_age: Duration) -> usize {
    remove_unfinished_in(std::path::Path::new(SHM_DIR), prefix, min_age)
}

fn remove_unfinished_in(dir: &std::path::Path, prefix: &str, min_age: Duration) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let now = std::time::SystemTime::now();
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        if !name.to_string_lossy().starts_with(prefix) {
            continue;
        }
        let Ok(meta) = entry.metadata() else { continue };
        let old_enough = meta
            .modified()
            .ok()
            .and_then(|m| now.duration_since(m).ok())
            .is_some_and(|age| age >= min_age);
        if meta.is_file() && meta.len() == 0 && old_enough && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Settings of a publish–subscribe channel (see [`pubsub_settings`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PubSubSettings {
    /// Maximum simultaneous publishers; a further one is refused.
    pub max_publishers: usize,
    /// Maximum simultaneous subscribers.
    pub max_subscribers: usize,
    /// Maximum nodes that may open the service.
    pub max_nodes: usize,
    /// Samples kept for late subscribers.
    pub history_size: usize,
    /// Samples queued per subscriber.
    pub subscriber_buffer: usize,
    /// Samples a subscriber may hold at once (wbc copies out at once: 2 suffices).
    pub subscriber_max_borrowed: usize,
    /// When the queue is full the oldest sample is overwritten (readers see the newest)
    /// instead of blocking the publisher.
    pub safe_overflow: bool,
}

impl PubSubSettings {
    /// `builder` with these settings: the one place where the table meets iceoryx2's
    /// setters. Every wbc service is built through it, and a test builds through it the
    /// service a contract-following foreign tool would create (struct update syntax for a
    /// tool that deviates), so the two cannot drift apart.
    pub fn configure<T: core::fmt::Debug + ZeroCopySend>(
        &self,
        builder: PubSubBuilder<T>,
    ) -> PubSubBuilder<T> {
        builder
            .max_publishers(self.max_publishers)
            .max_subscribers(self.max_subscribers)
            .max_nodes(self.max_nodes)
            .history_size(self.history_size)
            .subscriber_max_buffer_size(self.subscriber_buffer)
            .subscriber_max_borrowed_samples(self.subscriber_max_borrowed)
            .enable_safe_overflow(self.safe_overflow)
    }
}

/// The settings table of every publish–subscribe channel. Single publishers everywhere
/// except the push channel, so that a second plant or controller on the same prefixes
/// fails loudly. Every channel overwrites the oldest sample when full: a real-time
/// publisher must never wait for a slow reader.
pub const fn pubsub_settings(channel: Channel) -> PubSubSettings {
    const BASE: PubSubSettings = PubSubSettings {
        max_publishers: 1,
        max_subscribers: 8,
        max_nodes: 16,
        history_size: 0,
        subscriber_buffer: 4,
        subscriber_max_borrowed: 2,
        safe_overflow: true,
    };
    match channel {
        // Late subscribers must get the joint description without waiting for the next
        // periodic republication.
        Channel::JointInfo => PubSubSettings {
            history_size: 1,
            subscriber_buffer: 2,
            ..BASE
        },
        // The probe and loggers read telemetry in batches; 256 samples = 256 ms at 1 kHz.
        // The ground truth is joined with the telemetry row by row by the same readers (in
        // lockstep the plant runs several times faster than real time): the same depth, or
        // a reader that wakes once per millisecond loses most of it. The probe records the
        // joint state, F/T and torques too (MCAP), and lost 35–45 % of them in lockstep at
        // 4 deep. The loops are not affected by the depth: the controller takes the newest
        // state (`Rx::latest_into`), the plant every command in order, and in steady state
        // neither has more than one waiting. The bridge's timing is one per state too, and
        // `wbc-probe latency` drains it in batches beside the states and torques it joins
        // it with: the same depth, or it would lose the figures it reports.
        Channel::Telemetry
        | Channel::GroundTruth
        | Channel::BridgeTiming
        | Channel::JointState
        | Channel::Ft(_)
        | Channel::Torques => PubSubSettings {
            subscriber_buffer: 256,
            ..BASE
        },
        // Anyone may push (tests, GUI, scripts); pushes are rare, keep a few queued.
        Channel::Push => PubSubSettings {
            max_publishers: 4,
            subscriber_buffer: 16,
            ..BASE
        },
        // A joypad node, the probe and a script may all command the walk; the controller
        // takes the newest (a command replaces the one before).
        Channel::Walk => PubSubSettings {
            max_publishers: 4,
            subscriber_buffer: 4,
            ..BASE
        },
        Channel::Imu | Channel::ControlMode => BASE,
    }
}

/// Settings of an event channel (see [`event_settings`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventSettings {
    /// Maximum simultaneous notifiers.
    pub max_notifiers: usize,
    /// Maximum simultaneous listeners.
    pub max_listeners: usize,
    /// Maximum nodes that may open the service.
    pub max_nodes: usize,
    /// Largest event id.
    pub event_id_max_value: usize,
}

/// Settings of the two event channels (state and torque): one notifier (the channel's
/// publisher), up to 8 listeners.
pub const fn event_settings(_channel: Channel) -> EventSettings {
    EventSettings {
        max_notifiers: 1,
        max_listeners: 8,
        max_nodes: 16,
        event_id_max_value: 15,
    }
}

/// A publish–subscribe channel opened (or created) with its contract settings.
/// Create ports from it; the ports stay valid if it is dropped.
#[derive(Debug)]
pub struct Topic<T: Message> {
    factory: PubSubFactory<T>,
    channel: Channel,
    service: String,
}

impl<T: Message> Topic<T> {
    /// The channel.
    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// The full service name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// The contract settings.
    pub fn settings(&self) -> PubSubSettings {
        pubsub_settings(self.channel)
    }

    /// The underlying iceoryx2 factory, for what the wrappers do not cover.
    pub fn port_factory(&self) -> &PubSubFactory<T> {
        &self.factory
    }

    /// Creates a publisher. Fails with [`IpcError::TooManyPorts`] when the channel
    /// already has its maximum number of publishers (e.g. a second torque publisher).
    pub fn publisher(&self) -> Result<Tx<T>, IpcError> {
        let port = self
            .factory
            .publisher_builder()
            // One sample in flight per publish plus one spare, so a publish never fails
            // with ExceedsMaxLoans.
            .max_loaned_samples(2)
            .create()
            .map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => IpcError::TooManyPorts {
                    service: self.service.clone(),
                    role: "publisher",
                    max: self.settings().max_publishers,
                },
                source => IpcError::PublisherCreate {
                    service: self.service.clone(),
                    source,
                },
            })?;
        Ok(Tx {
            port,
            channel: self.channel,
        })
    }

    /// Creates a subscriber with the contract's buffer size, requesting the full history
    /// (only `joint_info` has one).
    pub fn subscriber(&self) -> Result<Rx<T>, IpcError> {
        let s = self.settings();
        let port = self
            .factory
            .subscriber_builder()
            .buffer_size(s.subscriber_buffer)
            .history_request(s.history_size)
            .create()
            .map_err(|e| match e {
                SubscriberCreateError::ExceedsMaxSupportedSubscribers => IpcError::TooManyPorts {
                    service: self.service.clone(),
                    role: "subscriber",
                    max: s.max_subscribers,
                },
                source => IpcError::SubscriberCreate {
                    service: self.service.clone(),
                    source,
                },
            })?;
        Ok(Rx {
            port,
            channel: self.channel,
        })
    }
}

fn service_name(service: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(service).map_err(|source| IpcError::InvalidServiceName {
        service: service.to_owned(),
        source,
    })
}

fn open_pubsub<T: Message>(
    node: &IpcNode,
    names: &ChannelNames,
    channel: Channel,
) -> Result<Topic<T>, IpcError> {
    let service = names.service_name(channel);
    let s = pubsub_settings(channel);
    let name = service_name(&service)?;
    let attributes = attributes::specifier(&service, channel, Pattern::Data)?;
    let builder = || s.configure(node.service_builder(&name).publish_subscribe::<T>());
    let factory = attributes::open_or_create_described(
        || builder().open(),
        |e| matches!(e, PublishSubscribeOpenError::DoesNotExist),
        || builder().create_with_attributes(&attributes),
        || builder().open_or_create(),
    )
    .map_err(|e| pubsub_error(&service, T::TYPE_NAME, size_of::<T>(), &s, e))?;
    crate::contract::check_pubsub(&service, &s, factory.static_config())?;
    Ok(Topic {
        factory,
        channel,
        service,
    })
}

/// `{robot}/joints/state:o`: [`JointState`], plant → controller, probe; 1 kHz.
pub fn joint_state(node: &IpcNode, names: &ChannelNames) -> Result<Topic<JointState>, IpcError> {
    open_pubsub(node, names, Channel::JointState)
}

/// `{robot}/joints/info:o`: [`JointInfo`], plant → all; history 1.
pub fn joint_info(node: &IpcNode, names: &ChannelNames) -> Result<Topic<JointInfo>, IpcError> {
    open_pubsub(node, names, Channel::JointInfo)
}

/// `{robot}/{sensor}/measures:o`: [`FtMeasure`], plant → controller; 1 kHz, before the state.
pub fn ft_measure(
    node: &IpcNode,
    names: &ChannelNames,
    sensor: FtSensor,
) -> Result<Topic<FtMeasure>, IpcError> {
    open_pubsub(node, names, Channel::Ft(sensor))
}

/// `{robot}/head/inertials/measures:o`: [`ImuMeasure`], plant → controller; 1 kHz, before
/// the state. Optional: a robot without an IMU does not create it.
pub fn imu_measure(node: &IpcNode, names: &ChannelNames) -> Result<Topic<ImuMeasure>, IpcError> {
    open_pubsub(node, names, Channel::Imu)
}

/// `{controller}/torques:o`: [`TorqueCommand`], controller → plant; one publisher at most.
pub fn torque_command(node: &IpcNode, names: &ChannelNames) -> Result<Topic<TorqueCommand>, IpcError> {
    open_pubsub(node, names, Channel::Torques)
}

/// `{controller}/telemetry:o`: [`Telemetry`], controller → probe, tests; every tick.
pub fn telemetry(node: &IpcNode, names: &ChannelNames) -> Result<Topic<Telemetry>, IpcError> {
    open_pubsub(node, names, Channel::Telemetry)
}

/// `{robot}/ground_truth:o`: [`GroundTruth`], simulator → probe, tests.
pub fn ground_truth(node: &IpcNode, names: &ChannelNames) -> Result<Topic<GroundTruth>, IpcError> {
    open_pubsub(node, names, Channel::GroundTruth)
}

/// `{robot}/bridge/timing:o`: [`BridgeTiming`], robot bridge → probe, tests.
pub fn bridge_timing(node: &IpcNode, names: &ChannelNames) -> Result<Topic<BridgeTiming>, IpcError> {
    open_pubsub(node, names, Channel::BridgeTiming)
}

/// `{robot}/push:i`: [`PushRequest`], anyone → plant.
pub fn push_request(node: &IpcNode, names: &ChannelNames) -> Result<Topic<PushRequest>, IpcError> {
    open_pubsub(node, names, Channel::Push)
}

/// `{controller}/walk:i`: [`WalkRequest`], anyone → controller.
pub fn walk_request(node: &IpcNode, names: &ChannelNames) -> Result<Topic<WalkRequest>, IpcError> {
    open_pubsub(node, names, Channel::Walk)
}

/// Publishing end of a channel.
#[derive(Debug)]
pub struct Tx<T: Message> {
    port: Publisher<IpcService, T, ()>,
    channel: Channel,
}

impl<T: Message> Tx<T> {
    /// Copies `msg` into a shared-memory sample and delivers it; returns the number of
    /// subscribers reached. This is the least-allocating path iceoryx2 0.10 offers: it
    /// makes exactly one small heap allocation (and one free) per call inside iceoryx2
    /// (see `docs/channels.md`).
    pub fn publish(&self, msg: &T) -> Result<usize, IpcError> {
        let channel = self.channel;
        let mut sample = self
            .port
            .loan_uninit()
            .map_err(|source| IpcError::Loan { channel, source })?;
        sample.payload_mut().write(*msg);
        // SAFETY: the payload was fully written on the line above.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|source| IpcError::Send { channel, source })
    }

    /// Connects subscribers that appeared since the last publish and hands them the
    /// history (only `joint_info` keeps one). iceoryx2 delivers history from the
    /// *publisher's* side, during a publish or this call: a late subscriber of
    /// `joint_info` gets the last sample only when the plant calls this (every tick is
    /// fine: it does not allocate when nothing changed) or republishes.
    pub fn update_connections(&self) -> Result<(), IpcError> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.port
            .update_connections()
            .map_err(|source| IpcError::Connect {
                channel: self.channel,
                source,
            })
    }

    /// The channel.
    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// The underlying iceoryx2 publisher.
    pub fn port(&self) -> &Publisher<IpcService, T, ()> {
        &self.port
    }
}

/// Receiving end of a channel. Samples are copied out at once, so the caller never holds
/// shared memory across ticks.
#[derive(Debug)]
pub struct Rx<T: Message> {
    port: Subscriber<IpcService, T, ()>,
    channel: Channel,
}

impl<T: Message> Rx<T> {
    /// The oldest pending sample, copied out, or `None`.
    pub fn receive(&self) -> Result<Option<T>, IpcError> {
        match self.port.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(source) => Err(IpcError::Receive {
                channel: self.channel,
                source,
            }),
        }
    }

    /// Drains every pending sample and copies the newest into `out`; returns how many were
    /// drained (0: nothing new, `out` untouched). Does not allocate.
    pub fn latest_into(&self, out: &mut T) -> Result<usize, IpcError> {
        let mut count = 0;
        let mut newest = None;
        loop {
            match self.port.receive() {
                // Assigning drops the previous sample only after the next was received,
                // hence subscriber_max_borrowed = 2.
                Ok(Some(sample)) => {
                    newest = Some(sample);
                    count += 1;
                }
                Ok(None) => break,
                Err(source) => {
                    return Err(IpcError::Receive {
                        channel: self.channel,
                        source,
                    })
                }
            }
        }
        if let Some(sample) = newest {
            *out = *sample.payload();
        }
        Ok(count)
    }

    /// Calls `f` on every pending sample, oldest first; returns how many.
    pub fn for_each<F: FnMut(&T)>(&self, mut f: F) -> Result<usize, IpcError> {
        let mut count = 0;
        loop {
            match self.port.receive() {
                Ok(Some(sample)) => {
                    f(sample.payload());
                    count += 1;
                }
                Ok(None) => return Ok(count),
                Err(source) => {
                    return Err(IpcError::Receive {
                        channel: self.channel,
                        source,
                    })
                }
            }
        }
    }

    /// The channel.
    pub fn channel(&self) -> Channel {
        self.channel
    }

    /// The underlying iceoryx2 subscriber.
    pub fn port(&self) -> &Subscriber<IpcService, T, ()> {
        &self.port
    }
}

/// An event channel: wakes a blocked reader when new data was published.
#[derive(Debug)]
pub struct EventTopic {
    factory: EventFactory,
    channel: Channel,
    service: String,
}

fn open_event(node: &IpcNode, names: &ChannelNames, channel: Channel) -> Result<EventTopic, IpcError> {
    let service = names.service_name(channel);
    let s = event_settings(channel);
    let name = service_name(&service)?;
    let attributes = attributes::specifier(&service, channel, Pattern::Event)?;
    let builder = || {
        node.service_builder(&name)
            .event()
            .max_notifiers(s.max_notifiers)
            .max_listeners(s.max_listeners)
            .max_nodes(s.max_nodes)
            .event_id_max_value(s.event_id_max_value)
            .disable_deadline()
            .disable_notifier_created_event()
            .disable_notifier_dropped_event()
            .disable_notifier_dead_event()
    };
    let factory = attributes::open_or_create_described(
        || builder().open(),
        |e| matches!(e, EventOpenError::DoesNotExist),
        || builder().create_with_attributes(&attributes),
        || builder().open_or_create(),
    )
    .map_err(|e| event_error(&service, &s, e))?;
    crate::contract::check_event(&service, &s, factory.static_config())?;
    Ok(EventTopic {
        factory,
        channel,
        service,
    })
}

/// Event `{robot}/joints/state:o` (same name as the data, event pattern): the plant
/// notifies after publishing the F/T samples and the state of a tick.
pub fn state_event(node: &IpcNode, names: &ChannelNames) -> Result<EventTopic, IpcError> {
    open_event(node, names, Channel::JointState)
}

/// Event `{controller}/torques:o`: the controller notifies after publishing a torque
/// command, so a lock-stepped plant can block until it arrives.
pub fn torque_event(node: &IpcNode, names: &ChannelNames) -> Result<EventTopic, IpcError> {
    open_event(node, names, Channel::Torques)
}

impl EventTopic {
    /// The full service name.
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// The underlying iceoryx2 factory.
    pub fn port_factory(&self) -> &EventFactory {
        &self.factory
    }

    /// Creates the notifier (one per channel).
    pub fn notifier(&self) -> Result<Notify, IpcError> {
        let port = self.factory.notifier_builder().create().map_err(|e| match e {
            NotifierCreateError::ExceedsMaxSupportedNotifiers => IpcError::TooManyPorts {
                service: self.service.clone(),
                role: "notifier",
                max: event_settings(self.channel).max_notifiers,
            },
            source => IpcError::NotifierCreate {
                service: self.service.clone(),
                source,
            },
        })?;
        Ok(Notify {
            port,
            channel: self.channel,
        })
    }

    /// Creates a listener.
    pub fn listener(&self) -> Result<Wait, IpcError> {
        let port = self.factory.listener_builder().create().map_err(|e| match e {
            ListenerCreateError::ExceedsMaxSupportedListeners => IpcError::TooManyPorts {
                service: self.service.clone(),
                role: "listener",
                max: event_settings(self.channel).max_listeners,
            },
            source => IpcError::ListenerCreate {
                service: self.service.clone(),
                source,
            },
        })?;
        Ok(Wait {
            port,
            channel: self.channel,
        })
    }
}

/// Notifying end of an event channel.
#[derive(Debug)]
pub struct Notify {
    port: Notifier<IpcService>,
    channel: Channel,
}

impl Notify {
    /// Wakes every listener; returns how many were notified. Allocation-free in steady
    /// state (iceoryx2 allocates only when the set of listeners changed).
    pub fn notify(&self) -> Result<usize, IpcError> {
        self.port.notify().map_err(|source| IpcError::Notify {
            channel: self.channel,
            source,
        })
    }

    /// The underlying iceoryx2 notifier.
    pub fn port(&self) -> &Notifier<IpcService> {
        &self.port
    }
}

/// Waiting end of an event channel. Notifications coalesce: one wake-up may stand for
/// several publications, so always drain the data channel with [`Rx::latest_into`].
#[derive(Debug)]
pub struct Wait {
    port: Listener<IpcService>,
    channel: Channel,
}

impl Wait {
    fn map(&self, e: ListenerWaitError) -> IpcError {
        match e {
            ListenerWaitError::InterruptSignal => IpcError::Interrupted {
                channel: self.channel,
            },
            source => IpcError::Wait {
                channel: self.channel,
                source,
            },
        }
    }

    /// Blocks until notified or `timeout` elapsed; `Ok(true)` when notified. Consumes all
    /// pending notifications. Does not allocate. Wakes within tens of µs of either.
    pub fn wait_timeout(&self, timeout: Duration) -> Result<bool, IpcError> {
        self.wait_timeout_or(None, timeout)
    }

    /// [`Wait::wait_timeout`] that also returns when the descriptor `other` becomes
    /// readable (an eventfd, a socket; the caller reads it). `Ok(true)` when notified.
    pub fn wait_timeout_or(
        &self,
        other: Option<std::os::fd::RawFd>,
        timeout: Duration,
    ) -> Result<bool, IpcError> {
        let mut woke = false;
        self.port.try_wait(|_| woke = true).map_err(|e| self.map(e))?;
        if woke || timeout.is_zero() {
            return Ok(woke);
        }
        // Not iceoryx2's own timed wait: it sets SO_RCVTIMEO on the listener's socket,
        // which Linux counts in scheduler ticks, so that every timeout from 100 µs to
        // 2 ms slept 8 ms on this machine kind (a bridge polling at 1 ms woke every 8 ms;
        // `tests::a_short_timed_wait_is_short`). ppoll(2) sleeps on a high-resolution
        // timer; the notification itself is then taken without blocking.
        let pfd = |fd| libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let mut fds = [pfd(self.raw_fd()), pfd(other.unwrap_or(-1))];
        let ts = libc::timespec {
            tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: valid pollfds (a negative fd is ignored by ppoll), a valid timespec, no
        // signal mask change.
        let r = unsafe {
            libc::ppoll(
                fds.as_mut_ptr(),
                1 + other.is_some() as libc::nfds_t,
                &ts,
                std::ptr::null(),
            )
        };
        if r < 0 {
            let e = std::io::Error::last_os_error();
            return Err(if e.raw_os_error() == Some(libc::EINTR) {
                IpcError::Interrupted {
                    channel: self.channel,
                }
            } else {
                IpcError::Wait {
                    channel: self.channel,
                    source: ListenerWaitError::InternalFailure,
                }
            });
        }
        self.port.try_wait(|_| woke = true).map_err(|e| self.map(e))?;
        Ok(woke)
    }

    /// The listener's file descriptor, readable when a notification is pending (see
    /// [`Wait::wait_timeout_or`] to wait on it beside another descriptor).
    pub fn raw_fd(&self) -> std::os::fd::RawFd {
        // SAFETY: the descriptor stays the listener's for its lifetime; the caller only
        // polls it.
        unsafe { self.port.file_descriptor().native_handle() }
    }

    /// Blocks until notified. Does not allocate.
    pub fn wait(&self) -> Result<(), IpcError> {
        self.port.blocking_wait(|_| ()).map_err(|e| self.map(e))?;
        Ok(())
    }

    /// Consumes pending notifications without blocking; returns how many were pending.
    pub fn drain(&self) -> Result<u64, IpcError> {
        let mut n = 0;
        self.port.try_wait(|a| n += a.count).map_err(|e| self.map(e))?;
        Ok(n)
    }

    /// The underlying iceoryx2 listener (e.g. to attach to a `WaitSet`).
    pub fn port(&self) -> &Listener<IpcService> {
        &self.port
    }
}

// The controller-side caches of the latest samples, kept with the service module's paths.
pub use crate::inputs::{FtInputs, ImuInputs, FT_CACHE_DEPTH};
