"""Opening the wbc services with exactly the contract's settings (docs/channels.md,
"Service settings") through the PyPI ``iceoryx2`` 0.10 bindings.

iceoryx2 lets the first process create a service with *its* settings; a later one opens it
only if its own requirements do not exceed them. The settings here are those of
``crates/wbc-ipc/src/service.rs`` and ``mode.rs``, so a Python tool may start before or
after the wbc processes.
"""

import ctypes
import math
import numbers
import dataclasses
import threading
import time
from dataclasses import dataclass
from typing import Optional

import iceoryx2 as iox2

from .messages import (
    BridgeTiming,
    ControlMode,
    FtMeasure,
    GroundTruth,
    ImuMeasure,
    Header,
    JointInfo,
    JointState,
    ModeRequest,
    ModeResponse,
    PushRequest,
    Telemetry,
    TorqueCommand,
    WALK_GOAL,
    WALK_STOP,
    WALK_VELOCITY,
    WalkRequest,
)

FT_SENSORS = ("l_foot_ft", "r_foot_ft", "l_leg_ft", "r_leg_ft")


@dataclass(frozen=True)
class PubSubSettings:
    max_publishers: int = 1
    max_subscribers: int = 8
    max_nodes: int = 16
    history_size: int = 0
    subscriber_buffer: int = 4
    subscriber_max_borrowed: int = 2
    safe_overflow: bool = True


@dataclass(frozen=True)
class EventSettings:
    max_notifiers: int = 1
    max_listeners: int = 8
    max_nodes: int = 16
    event_id_max_value: int = 15


@dataclass(frozen=True)
class RpcSettings:
    max_servers: int = 1
    max_clients: int = 8
    max_nodes: int = 16
    max_active_requests_per_client: int = 2
    max_response_buffer_size: int = 2
    max_loaned_requests: int = 2
    max_borrowed_responses_per_pending_response: int = 2
    safe_overflow_for_requests: bool = True
    safe_overflow_for_responses: bool = True
    fire_and_forget_requests: bool = True


BASE = PubSubSettings()
#: The channels recorders read in batches (telemetry, ground truth, state, F/T, torques, and
#: the bridge timing ``wbc-probe latency`` joins with them).
DEEP = PubSubSettings(subscriber_buffer=256)
#: Per channel (the suffix after the prefix): payload type and settings.
PUBSUB = {
    "/joints/state:o": (JointState, DEEP),
    "/joints/info:o": (JointInfo, PubSubSettings(history_size=1, subscriber_buffer=2)),
    **{f"/{s}/measures:o": (FtMeasure, DEEP) for s in FT_SENSORS},
    "/head/inertials/measures:o": (ImuMeasure, BASE),
    "/torques:o": (TorqueCommand, DEEP),
    "/telemetry:o": (Telemetry, DEEP),
    "/ground_truth:o": (GroundTruth, DEEP),
    "/bridge/timing:o": (BridgeTiming, DEEP),
    "/push:i": (PushRequest, PubSubSettings(max_publishers=4, subscriber_buffer=16)),
    # A joypad node, wbc-probe walk and scripts may all command the walk; the controller
    # takes the newest. The buffer is the base's, given here to show the whole row.
    "/walk:i": (WalkRequest, PubSubSettings(max_publishers=4, subscriber_buffer=4)),
}
EVENT = EventSettings()
MODE_RPC = RpcSettings()
CONTROLLER_CHANNELS = ("/torques:o", "/telemetry:o", "/walk:i")


class WbcChannelsError(Exception):
    """Base of the errors this package raises for what it is given."""


class InvalidPrefix(WbcChannelsError, ValueError):
    """A channel prefix that wbc's processes would refuse (the rule of
    ``wbc_ipc::ChannelNames::new``)."""


class WrongPayload(WbcChannelsError, TypeError):
    """A message class that is not the channel's payload (its type name or size differ)."""


class InvalidArgument(WbcChannelsError, ValueError):
    """An enum value that is not one, a timeout that is not a finite number > 0, or a walk
    command that is not exactly one of a goal, a velocity and a stop with three finite
    numbers."""


MAX_PREFIX_LEN = 128
_PREFIX_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789/_-.")


def check_prefix(p: str) -> None:
    """Raises ``InvalidPrefix`` unless ``p`` is a prefix wbc accepts: it starts with ``/``,
    names something after it, does not end with ``/`` or contain ``//``, is at most 128
    bytes of ASCII letters, digits and ``/_-.``."""
    if not isinstance(p, str):
        raise InvalidPrefix(f"prefix {p!r}: must be a string")
    reason = None
    if not p.startswith("/"):
        reason = "must start with '/'"
    elif len(p) < 2:
        reason = "must name something after '/'"
    elif p.endswith("/"):
        reason = "must not end with '/'"
    elif len(p.encode()) > MAX_PREFIX_LEN:
        reason = f"is longer than {MAX_PREFIX_LEN} bytes"
    elif "//" in p:
        reason = "must not contain '//'"
    elif not set(p) <= _PREFIX_CHARS:
        reason = "may contain only ASCII letters, digits and '/', '_', '-', '.'"
    if reason is not None:
        raise InvalidPrefix(f"prefix {p!r} {reason}")


def check_timeout(timeout) -> float:
    """``timeout`` as a float, or ``InvalidArgument`` unless it is a finite number > 0."""
    try:
        t = float(timeout)
    except (TypeError, ValueError):
        raise InvalidArgument(f"timeout {timeout!r}: must be a number of seconds") from None
    if not (math.isfinite(t) and t > 0.0):
        raise InvalidArgument(f"timeout {timeout!r}: must be a finite number of seconds > 0")
    return t


@dataclass(frozen=True)
class ChannelNames:
    """The two prefixes every service name is built from (defaults ``/icub`` and ``/wbc``),
    checked by wbc's rule (``InvalidPrefix``)."""

    robot: str = "/icub"
    controller: str = "/wbc"

    def __post_init__(self):
        check_prefix(self.robot)
        check_prefix(self.controller)

    def service(self, suffix: str) -> str:
        prefix = self.controller if suffix in CONTROLLER_CHANNELS else self.robot
        return prefix + suffix


def create_node(name: str) -> "iox2.Node":
    """A node with iceoryx2's built-in default configuration, as every wbc process uses
    (the global one is looked up relative to the current directory)."""
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(name))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .config(iox2.config.default())
        .create(iox2.ServiceType.Ipc)
    )


#: The builder setter of each settings field whose name is not the setter's own (the
#: fields are named as in wbc-ipc, which ``tests/test_settings.py`` checks).
_SETTER = {
    "subscriber_buffer": "subscriber_max_buffer_size",
    "subscriber_max_borrowed": "subscriber_max_borrowed_samples",
    "safe_overflow": "enable_safe_overflow",
    "safe_overflow_for_requests": "enable_safe_overflow_for_requests",
    "safe_overflow_for_responses": "enable_safe_overflow_for_responses",
    "fire_and_forget_requests": "enable_fire_and_forget_requests",
}


def _configure(builder, settings):
    """``builder`` with every field of ``settings`` applied, in field order: the settings
    tables above are the only list of what a service is opened with."""
    for field in dataclasses.fields(settings):
        builder = getattr(builder, _SETTER.get(field.name, field.name))(getattr(settings, field.name))
    return builder


def open_pubsub(node, names: ChannelNames, suffix: str):
    """Opens (or creates) the publish-subscribe service ``suffix`` with the contract settings."""
    payload, s = PUBSUB[suffix]
    builder = node.service_builder(iox2.ServiceName.new(names.service(suffix))).publish_subscribe(payload)
    return _configure(builder, s).open_or_create()


def joint_state(node, names=ChannelNames()):
    return open_pubsub(node, names, "/joints/state:o")


def joint_info(node, names=ChannelNames()):
    return open_pubsub(node, names, "/joints/info:o")


def imu_measure(node, names=ChannelNames()):
    """The head IMU; absent on a robot without one."""
    return open_pubsub(node, names, "/head/inertials/measures:o")


def ft_measure(node, sensor: str, names=ChannelNames()):
    """``sensor``: one of ``FT_SENSORS``."""
    return open_pubsub(node, names, f"/{sensor}/measures:o")


def torque_command(node, names=ChannelNames()):
    return open_pubsub(node, names, "/torques:o")


def telemetry(node, names=ChannelNames()):
    return open_pubsub(node, names, "/telemetry:o")


def ground_truth(node, names=ChannelNames()):
    return open_pubsub(node, names, "/ground_truth:o")


def bridge_timing(node, names=ChannelNames()):
    """A robot bridge's own overhead per state; a plant does not publish it."""
    return open_pubsub(node, names, "/bridge/timing:o")


def push_request(node, names=ChannelNames()):
    return open_pubsub(node, names, "/push:i")


def walk_request(node, names=ChannelNames()):
    """``{controller}/walk:i``: walking commands for the controller (``send_walk`` sends one)."""
    return open_pubsub(node, names, "/walk:i")


class Subscriber:
    """An iceoryx2 subscriber that knows its channel's payload: ``receive`` and ``latest``
    refuse a message class of another type name or size (``WrongPayload``) instead of
    copying its size out of whatever the channel carries."""

    def __init__(self, raw, type_name: str, size: int, suffix: str):
        self.raw = raw
        self.type_name = type_name
        self.size = size
        self.suffix = suffix

    def receive(self):
        return self.raw.receive()

    def check(self, cls) -> None:
        name = cls.type_name() if hasattr(cls, "type_name") else None
        if name != self.type_name or ctypes.sizeof(cls) != self.size:
            raise WrongPayload(
                f"{getattr(cls, '__name__', cls)} ({name}, {ctypes.sizeof(cls)} bytes) is not the payload of "
                f"{self.suffix} ({self.type_name}, {self.size} bytes)"
            )


def subscriber(factory, suffix: str) -> Subscriber:
    """A subscriber with the contract's buffer size and the full history (joint info: 1)."""
    if suffix not in PUBSUB:
        raise InvalidArgument(f"{suffix!r} is not a wbc publish-subscribe channel (one of {', '.join(PUBSUB)})")
    payload, s = PUBSUB[suffix]
    raw = factory.subscriber_builder().buffer_size(s.subscriber_buffer).history_request(s.history_size).create()
    return Subscriber(raw, payload.type_name(), ctypes.sizeof(payload), suffix)


def open_event(node, names: ChannelNames, suffix: str):
    """The event service of the same name as the state (``/joints/state:o``) or torque
    (``/torques:o``) channel."""
    builder = node.service_builder(iox2.ServiceName.new(names.service(suffix))).event()
    return (
        _configure(builder, EVENT)
        .disable_deadline()
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .open_or_create()
    )


def state_event(node, names=ChannelNames()):
    return open_event(node, names, "/joints/state:o")


def torque_event(node, names=ChannelNames()):
    return open_event(node, names, "/torques:o")


def control_mode(node, names=ChannelNames()):
    """The request-response service ``{robot}/joints/control_mode:rpc``."""
    name = iox2.ServiceName.new(names.robot + "/joints/control_mode:rpc")
    builder = node.service_builder(name).request_response(ModeRequest, ModeResponse)
    return _configure(builder, MODE_RPC).open_or_create()


def _copy_out(sample, cls):
    out = cls()
    ctypes.memmove(ctypes.byref(out), sample.payload_ptr, ctypes.sizeof(cls))
    sample.delete()
    return out


def _checked(sub, cls):
    if isinstance(sub, Subscriber):
        sub.check(cls)
    else:
        raise WrongPayload(
            "receive and latest take a subscriber from wbc_channels.subscriber(), which knows its "
            "channel's payload; a raw iceoryx2 subscriber cannot be checked"
        )


def receive(sub, cls):
    """The oldest pending sample copied out (the shared memory is released at once), or None.
    ``WrongPayload`` when ``cls`` is not the channel's payload."""
    _checked(sub, cls)
    sample = sub.receive()
    return None if sample is None else _copy_out(sample, cls)


def latest(sub, cls):
    """Drains the queue and returns a copy of the newest sample, or None when nothing is new.
    ``WrongPayload`` when ``cls`` is not the channel's payload."""
    _checked(sub, cls)
    newest = None
    while True:
        sample = sub.receive()
        if sample is None:
            return newest
        newest = _copy_out(sample, cls)


def attributes(factory) -> dict:
    """The service's iceoryx2 attributes as ``{key: value}`` (wbc defines ``wbc.contract``,
    ``wbc.summary``, ``wbc.sender``, ``wbc.rate``, ``wbc.units``, ``wbc.frames``,
    ``wbc.doc`` when it creates a service; a service created here has none)."""
    return {a.key.to_string(): a.value.to_string() for a in factory.attributes.values}


def monotonic_ns() -> int:
    """``CLOCK_MONOTONIC`` in ns, the time base of every ``stamp_ns``."""
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class NoServer(WbcChannelsError, RuntimeError):
    """No plant serves the mode service of this prefix."""


class ModeClient:
    """Requests control modes from the plant (``ModeClient::request`` of wbc-ipc)."""

    def __init__(self, node, names=ChannelNames()):
        self._factory = control_mode(node, names)
        self._client = self._factory.client_builder().create()
        self._seq = 0

    def request(self, mode: int, timeout: float = 1.0) -> ModeResponse:
        """Sends the request and waits up to ``timeout`` s for the answer. Raises
        ``InvalidArgument`` for a mode that is not a ``ControlMode`` or a timeout that is not
        finite and > 0, ``NoServer`` when no plant listens, ``TimeoutError`` when none
        answers."""
        try:
            mode = ControlMode(mode)
        except ValueError:
            raise InvalidArgument(
                f"mode {mode!r} is not a control mode (one of {', '.join(f'{m.name} = {m.value}' for m in ControlMode)})"
            ) from None
        timeout = check_timeout(timeout)
        self._seq += 1
        req = ModeRequest(header=Header(seq=self._seq, stamp_ns=monotonic_ns()), mode=int(mode))
        pending = self._client.send_copy(req)
        if pending.number_of_server_connections == 0:
            raise NoServer("no server on the control-mode service (is the plant running on this prefix?)")
        deadline = time.monotonic() + timeout
        while True:
            response = pending.receive()
            if response is not None:
                r = _copy_out(response, ModeResponse)
                if r.header.seq == self._seq:
                    return r
            if time.monotonic() >= deadline:
                raise TimeoutError(f"no answer to the mode request {mode.name} within {timeout} s")
            time.sleep(0.0002)


class NoController(WbcChannelsError, RuntimeError):
    """No controller subscribes to the walk channel of this prefix."""


def _walk_values(what: str, given) -> list:
    """``given`` as three floats, or ``InvalidArgument``: a sequence of exactly three real,
    finite numbers (a string or a bool is not one)."""
    if isinstance(given, (str, bytes)):
        raise InvalidArgument(f"{what} {given!r}: must be three numbers, not a string")
    try:
        values = list(given)
    except TypeError:
        raise InvalidArgument(f"{what} {given!r}: must be a sequence of three numbers") from None
    if len(values) != 3:
        raise InvalidArgument(f"{what} {given!r}: must be three numbers, got {len(values)}")
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise InvalidArgument(f"{what} {given!r}: element {i} ({v!r}) is not a number")
        if not math.isfinite(v):
            raise InvalidArgument(f"{what} {given!r}: element {i} ({v!r}) is not finite")
    return [float(v) for v in values]


def walk_command(goal=None, velocity=None, stop=False) -> WalkRequest:
    """The ``WalkRequest`` of exactly one of ``goal`` (x, y in m, yaw in rad: the pose to
    stand at, robot's frame, x forward, y left), ``velocity`` (vx, vy in m/s, wz in rad/s,
    held until changed) and ``stop=True``, with ``header`` left zero. ``InvalidArgument``
    otherwise, or when a value is not a finite number (the controller would refuse it)."""
    if not isinstance(stop, bool):
        raise InvalidArgument(f"stop {stop!r}: must be True or False")
    given = [n for n, v in (("goal", goal), ("velocity", velocity)) if v is not None] + (["stop"] if stop else [])
    if len(given) != 1:
        raise InvalidArgument(
            "give exactly one of goal=(x, y, yaw), velocity=(vx, vy, wz) and stop=True"
            + (f", not {' and '.join(given)}" if given else "")
        )
    if stop:
        return WalkRequest(kind=WALK_STOP)
    if goal is not None:
        return WalkRequest(kind=WALK_GOAL, values=(ctypes.c_double * 3)(*_walk_values("goal", goal)))
    return WalkRequest(kind=WALK_VELOCITY, values=(ctypes.c_double * 3)(*_walk_values("velocity", velocity)))


_walk_seq_lock = threading.Lock()
_walk_last_seq = 0


def _walk_seq() -> int:
    """A sequence newer than any earlier walk request of any sender: the controller refuses
    one whose ``header.seq`` is not newer than the last it took from the channel, whoever
    sent it. ``CLOCK_MONOTONIC`` in ns, as ``wbc-probe walk`` uses, increases across
    processes and never steps back (the wall clock may), and every sender shares it
    (iceoryx2 is shared memory: one machine); within this process it is also kept strictly
    above the last one sent."""
    global _walk_last_seq
    with _walk_seq_lock:
        _walk_last_seq = max(monotonic_ns(), _walk_last_seq + 1)
        return _walk_last_seq


def send_walk(node, names=ChannelNames(), goal=None, velocity=None, stop=False, timeout: float = 5.0) -> WalkRequest:
    """Sends one walking command (see ``walk_command`` for the arguments) to the controller
    and returns the ``WalkRequest`` sent. The controller takes the newest request at its next
    tick (while walking, at the next touch-down) and answers nothing on the channel: what it
    took, clipped or refused is in its log.

    iceoryx2 discards a sample still queued for a subscriber when its publisher goes away,
    so this waits, up to ``timeout`` s, until a subscriber received the request and the
    controller's telemetry shows a tick that began after it (as ``wbc-probe walk`` does).
    Raises ``InvalidArgument`` (nothing is sent) for a bad command or timeout,
    ``NoController`` when no one subscribes to the walk channel, ``TimeoutError`` when the
    controller does not tick after the request (a lock-stepped controller without a
    plant)."""
    req = walk_command(goal=goal, velocity=velocity, stop=stop)
    timeout = check_timeout(timeout)
    # Subscribed before publishing, so that the ticks after the request are all seen.
    tele_rx = subscriber(telemetry(node, names), "/telemetry:o")
    publisher = walk_request(node, names).publisher_builder().create()
    try:
        req.header = Header(seq=_walk_seq(), stamp_ns=monotonic_ns())
        deadline = time.monotonic() + timeout
        # 0 receivers: the request went nowhere, so sending it again (same seq) cannot be
        # taken twice.
        while publisher.send_copy(req) == 0:
            if time.monotonic() >= deadline:
                raise NoController(
                    f"no controller subscribes to {names.service('/walk:i')} within {timeout} s "
                    f"(is the controller running with controller prefix {names.controller}?)"
                )
            time.sleep(0.001)
            req.header.stamp_ns = monotonic_ns()
        # The controller reads its inputs at the start of a tick and publishes its telemetry
        # (seq = tick) at the end: with L the newest tick after the publish, tick L + 2 began
        # after it; with none yet, the first seen F may have begun before, F + 1 did not.
        t = latest(tele_rx, Telemetry)
        target = None if t is None else t.header.seq + 2
        while True:
            t = latest(tele_rx, Telemetry)
            if t is not None:
                if target is None:
                    target = t.header.seq + 1
                if t.header.seq >= target:
                    return req
            if time.monotonic() >= deadline:
                raise TimeoutError(
                    f"the walk request on {names.service('/walk:i')} was delivered, but no controller ticked on "
                    f"{names.service('/telemetry:o')} within {timeout} s (lock-stepped without a plant?): it may be lost"
                )
            time.sleep(0.0005)
    finally:
        publisher.delete()
        tele_rx.raw.delete()


__all__ = [
    "BASE",
    "CONTROLLER_CHANNELS",
    "EVENT",
    "FT_SENSORS",
    "MODE_RPC",
    "PUBSUB",
    "ChannelNames",
    "EventSettings",
    "InvalidArgument",
    "InvalidPrefix",
    "MAX_PREFIX_LEN",
    "Subscriber",
    "WbcChannelsError",
    "WrongPayload",
    "check_prefix",
    "check_timeout",
    "ModeClient",
    "NoController",
    "NoServer",
    "PubSubSettings",
    "RpcSettings",
    "attributes",
    "bridge_timing",
    "control_mode",
    "create_node",
    "ft_measure",
    "ground_truth",
    "imu_measure",
    "joint_info",
    "joint_state",
    "latest",
    "monotonic_ns",
    "open_event",
    "open_pubsub",
    "push_request",
    "receive",
    "state_event",
    "subscriber",
    "telemetry",
    "torque_command",
    "torque_event",
    "send_walk",
    "walk_command",
    "walk_request",
]
