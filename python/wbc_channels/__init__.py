"""Python side of the wbc channel contract (docs/channels.md): ctypes mirrors of every
message and functions that open every service with the contract's settings, over the PyPI
``iceoryx2`` 0.10 bindings."""

from .channels import *  # noqa: F401,F403
from .channels import __all__ as _channels_all
from .messages import *  # noqa: F401,F403

__version__ = "0.1.0"
__all__ = list(_channels_all) + [
    "MESSAGES",
    "MAX_JOINTS",
    "JOINT_NAME_LEN",
    "LINK_NAME_LEN",
    "ControlMode",
    "ControllerState",
    "ModeRejectReason",
    "Header",
    "JointState",
    "JointInfo",
    "FtMeasure",
    "ImuMeasure",
    "TorqueCommand",
    "Telemetry",
    "GroundTruth",
    "PushRequest",
    "ModeRequest",
    "ModeResponse",
    "names_checksum",
    "TORQUE_VALID",
    "FAULT_WATCHDOG",
    "FAULT_BAD_COMMAND",
    "FAULT_POSITION_LIMIT",
    "FAULT_TORQUE_SATURATED",
    "FAULT_FELL",
    "FAULT_SENSOR",
    "LAW_TORQUE_SATURATED",
    "LAW_COP_SATURATED",
    "LAW_LOAD_ON_LEFT",
    "LAW_LOAD_ON_RIGHT",
    "LAW_FRICTION_ACTIVE",
    "LAW_MOMENTUM_INFEASIBLE",
]
