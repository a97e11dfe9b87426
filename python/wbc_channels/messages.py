"""ctypes mirrors of every wbc message (docs/channels.md, "Messages").

Field names, order, types and explicit ``_pad`` fields are those of
``crates/wbc-ipc/src/msg.rs``; ``type_name()`` returns the versioned iceoryx2 type name,
which the iceoryx2 bindings compare (with size and alignment) when a service is opened.
The package's tests check every size and offset against the description generated from
the Rust types.
"""

import ctypes
import enum

MAX_JOINTS = 40
# Footsteps Telemetry carries ahead (wbc_ipc::TELEMETRY_FOOTSTEPS).
TELEMETRY_FOOTSTEPS = 4
JOINT_NAME_LEN = 32
LINK_NAME_LEN = 64

FAULT_WATCHDOG = 1
FAULT_BAD_COMMAND = 2
FAULT_POSITION_LIMIT = 4
FAULT_TORQUE_SATURATED = 8
FAULT_FELL = 16
FAULT_SENSOR = 32

TORQUE_VALID = 1

LAW_TORQUE_SATURATED = 1
LAW_COP_SATURATED = 2
LAW_LOAD_ON_LEFT = 4
LAW_LOAD_ON_RIGHT = 8
LAW_FRICTION_ACTIVE = 16
LAW_MOMENTUM_INFEASIBLE = 32

# Telemetry.contact_flags
CONTACT_LEFT = 1
CONTACT_RIGHT = 2
SWING_LEFT = 4
SWING_RIGHT = 8

# Telemetry.estimator_flags
ESTIMATOR_IMU_USED = 1
ESTIMATOR_TILT_FROM_IMU = 2
ESTIMATOR_ANCHOR_RIGHT = 4
ESTIMATOR_CONTACT_LEFT = 8
ESTIMATOR_CONTACT_RIGHT = 16
ESTIMATOR_NOT_FLAT_LEFT = 32
ESTIMATOR_NOT_FLAT_RIGHT = 64
ESTIMATOR_IMU_DROPPED = 128

# Telemetry.plan_events
PLAN_EVENT_TOUCHDOWN = 1
PLAN_EVENT_TOUCHDOWN_EARLY = 2
PLAN_EVENT_TOUCHDOWN_LATE = 4
PLAN_EVENT_UNLOAD_TIMEOUT = 8
PLAN_EVENT_RELEASED = 16
PLAN_EVENT_CAPTURE_RELEASED = 32
PLAN_EVENT_RECOVERY_STEP = 64
PLAN_EVENT_STEP_ADJUSTED = 128

# WalkRequest.kind
WALK_GOAL = 1
WALK_VELOCITY = 2
WALK_STOP = 3

_u8, _u32, _u64, _f64 = ctypes.c_uint8, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double
_JOINTS = _f64 * MAX_JOINTS


class ControlMode(enum.IntEnum):
    IDLE = 0
    POSITION = 1
    TORQUE = 2


class ControllerState(enum.IntEnum):
    WAITING = 0
    CHECKING = 1
    BLENDING = 2
    BALANCING = 3
    SAFE = 4


class Phase(enum.IntEnum):
    """Telemetry.phase codes (docs/channels.md, "Contact plan phases")."""

    DOUBLE_SUPPORT = 0
    SHIFT_COM = 1
    UNLOAD = 2
    LIFT = 3
    SINGLE_SUPPORT = 4
    LOWER = 5
    RELOAD = 6
    SHIFT_BACK = 7


#: Telemetry.phase: the contact plan's phases, names indexed by code (the enum's, in snake
#: case, so that the codes and the names cannot disagree).
PHASE_NAMES = tuple(p.name.lower() for p in Phase)


class ModeRejectReason(enum.IntEnum):
    NONE = 0
    UNKNOWN_MODE = 1
    FAULT_ACTIVE = 2
    NOT_READY = 3
    NOT_ALLOWED = 4


def _decode(raw) -> str:
    data = bytes(raw)
    return data.split(b"\0", 1)[0].decode("utf-8", errors="replace")


class _Message(ctypes.Structure):
    TYPE_NAME = ""

    @classmethod
    def type_name(cls) -> str:
        return cls.TYPE_NAME

    def copy(self):
        return type(self).from_buffer_copy(self)


class Header(_Message):
    TYPE_NAME = "wbc.Header.v1"
    _fields_ = [("seq", _u64), ("stamp_ns", _u64), ("sim_time_ns", _u64)]


class JointState(_Message):
    TYPE_NAME = "wbc.JointState.v1"
    _fields_ = [
        ("header", Header),
        ("n", _u32),
        ("mode", _u32),
        ("fault", _u32),
        ("_pad", _u32),
        ("names_checksum", _u64),
        ("position", _JOINTS),
        ("velocity", _JOINTS),
        ("torque", _JOINTS),
    ]


class JointInfo(_Message):
    TYPE_NAME = "wbc.JointInfo.v1"
    _fields_ = [
        ("header", Header),
        ("n", _u32),
        ("_pad", _u32),
        ("names_checksum", _u64),
        ("names", (_u8 * JOINT_NAME_LEN) * MAX_JOINTS),
        ("position_lower", _JOINTS),
        ("position_upper", _JOINTS),
        ("effort_limit", _JOINTS),
    ]

    def joint_names(self) -> list:
        return [_decode(self.names[i]) for i in range(min(self.n, MAX_JOINTS))]


class FtMeasure(_Message):
    TYPE_NAME = "wbc.FtMeasure.v1"
    _fields_ = [("header", Header), ("wrench", _f64 * 6)]


class ImuMeasure(_Message):
    TYPE_NAME = "wbc.ImuMeasure.v1"
    _fields_ = [
        ("header", Header),
        ("orientation_xyzw", _f64 * 4),
        ("angular_velocity", _f64 * 3),
        ("linear_acceleration", _f64 * 3),
    ]


class TorqueCommand(_Message):
    TYPE_NAME = "wbc.TorqueCommand.v2"
    _fields_ = [
        ("header", Header),
        ("state_seq", _u64),
        ("state_stamp_ns", _u64),
        ("n", _u32),
        ("flags", _u32),
        ("names_checksum", _u64),
        ("tau", _JOINTS),
    ]


class Telemetry(_Message):
    TYPE_NAME = "wbc.Telemetry.v5"
    _fields_ = [
        ("header", Header),
        ("state_seq", _u64),
        ("state_stamp_ns", _u64),
        ("state_sim_time_ns", _u64),
        ("wake_ns", _u64),
        ("compute_start_ns", _u64),
        ("compute_end_ns", _u64),
        ("torque_publish_ns", _u64),
        ("period_ns", _u64),
        ("deadline_misses", _u64),
        ("rejected_inputs", _u64),
        ("stale_ticks", _u64),
        ("ticks", _u64),
        ("controller_state", _u32),
        ("fault", _u32),
        ("blend", _f64),
        ("com", _f64 * 3),
        ("com_ref", _f64 * 3),
        ("com_vel", _f64 * 3),
        ("momentum", _f64 * 6),
        ("momentum_rate_ref", _f64 * 6),
        ("wrench_ref", _f64 * 12),
        ("wrench_meas", _f64 * 12),
        ("cop", _f64 * 4),
        ("n", _u32),
        ("law_flags", _u32),
        ("tau", _JOINTS),
        ("contact_flags", _u32),
        ("phase", _u32),
        ("step", _u32),
        ("plan_events", _u32),
        ("estimator_flags", _u32),
        ("_pad", _u32),
        ("normal_force_ceiling", _f64 * 2),
        ("swing_position_ref", _f64 * 3),
        ("sole_position", _f64 * 6),
        ("momentum_rate_residual", _f64 * 6),
        ("base_position", _f64 * 3),
        ("base_orientation_xyzw", _f64 * 4),
        ("dcm", _f64 * 2),
        ("dcm_ref", _f64 * 2),
        ("cmp_ref", _f64 * 2),
        ("footsteps", _f64 * (3 * TELEMETRY_FOOTSTEPS)),
        ("footstep_count", _u32),
        ("footstep_feet", _u32),
        ("capture_margin", _f64 * 3),
    ]


class GroundTruth(_Message):
    TYPE_NAME = "wbc.GroundTruth.v2"
    _fields_ = [
        ("header", Header),
        ("base_position", _f64 * 3),
        ("base_orientation_xyzw", _f64 * 4),
        ("base_velocity", _f64 * 6),
        ("com", _f64 * 3),
        ("com_velocity", _f64 * 3),
        ("contact_wrench", _f64 * 12),
        ("sole_position", _f64 * 6),
        ("contact_points_active", _u32 * 2),
        ("external_wrench", _f64 * 6),
        ("fell", _u32),
        ("push_status", _u32),
        ("push_ack_seq", _u64),
    ]


class BridgeTiming(_Message):
    TYPE_NAME = "wbc.BridgeTiming.v1"
    _fields_ = [
        ("header", Header),
        ("sample_arrival_ns", _u64),
        ("state_published_ns", _u64),
        ("command_state_seq", _u64),
        ("command_stamp_ns", _u64),
        ("command_sent_ns", _u64),
    ]


class PushRequest(_Message):
    TYPE_NAME = "wbc.PushRequest.v1"
    _fields_ = [
        ("header", Header),
        ("link", _u8 * LINK_NAME_LEN),
        ("force", _f64 * 3),
        ("torque", _f64 * 3),
        ("duration_ns", _u64),
        ("start_delay_ns", _u64),
    ]


class WalkRequest(_Message):
    """A command for the controller's walk (``{controller}/walk:i``): ``kind`` one of
    ``WALK_GOAL`` (``values`` x, y in m and yaw in rad of the pose to stand at, robot's frame,
    x forward, y left), ``WALK_VELOCITY`` (vx, vy in m/s and wz in rad/s, held until changed)
    or ``WALK_STOP`` (values unused, 0). ``send_walk`` builds and sends one."""

    TYPE_NAME = "wbc.WalkRequest.v1"
    _fields_ = [("header", Header), ("kind", _u32), ("_pad", _u32), ("values", _f64 * 3)]


class ModeRequest(_Message):
    TYPE_NAME = "wbc.ModeRequest.v1"
    _fields_ = [("header", Header), ("mode", _u32), ("_pad", _u32)]


class ModeResponse(_Message):
    TYPE_NAME = "wbc.ModeResponse.v1"
    _fields_ = [
        ("header", Header),
        ("accepted", _u32),
        ("mode", _u32),
        ("fault", _u32),
        ("reason", _u32),
    ]


MESSAGES = (
    Header,
    JointState,
    JointInfo,
    FtMeasure,
    ImuMeasure,
    TorqueCommand,
    Telemetry,
    GroundTruth,
    BridgeTiming,
    PushRequest,
    WalkRequest,
    ModeRequest,
    ModeResponse,
)


def names_checksum(names) -> int:
    """FNV-1a 64 over the UTF-8 names, each followed by a NUL byte (JointInfo.names_checksum)."""
    h = 0xCBF29CE484222325
    for name in names:
        for b in name.encode("utf-8") + b"\0":
            h ^= b
            h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h
