"""dujd's shared-memory payloads as ``ctypes`` structures, byte for byte like the ``messages`` crate.

The Rust structs in ``messages/src/lib.rs`` are the single source of truth. These mirrors must
agree with them in type name, size, alignment and every field's name, offset and kind; iceoryx2
only checks the first three (a field swapped for another of the same size would pass it), so
``tests/python/test_layout.py`` compares everything against ``messages::layout::describe()``.

Field order is part of the protocol: changing a field means a new ``.vN`` type name on both
sides. Units and frames are documented on the Rust fields; {B} is the base frame, {H} the hand
frame, times are ``CLOCK_MONOTONIC`` nanoseconds (``time.monotonic_ns()`` on Linux).
"""

from __future__ import annotations

import ctypes
import json
from dataclasses import dataclass, fields
from enum import IntEnum
from pathlib import Path


class PoseCommand(ctypes.Structure):
    """An end-effector pose command, controller -> daemon: ``"dujd.PoseCommand.v1"``, 80 bytes."""

    #: ``flags`` bit 0: the daemon may switch IK branch (shoulder, elbow, wrist row) to reach this
    #: pose; without it the branch never changes while the arm moves.
    FLAG_ALLOW_BRANCH_CHANGE = 1 << 0
    #: Every ``flags`` bit this version defines; the others must be 0 (the daemon rejects a
    #: command with an unknown bit).
    KNOWN_FLAGS = FLAG_ALLOW_BRANCH_CHANGE

    _fields_ = [
        ("seq", ctypes.c_uint64),  # the controller's counter, echoed in JointSetpoint.command_seq
        ("stamp_ns", ctypes.c_uint64),  # the time the pose is for (the daemon's path), CLOCK_MONOTONIC, ns
        ("position_m", ctypes.c_double * 3),  # {H} origin in {B}, m, [x, y, z]
        ("orientation_xyzw", ctypes.c_double * 4),  # {H} in {B}, unit quaternion, scalar last
        ("flags", ctypes.c_uint32),  # FLAG_ALLOW_BRANCH_CHANGE; other bits 0
        ("_reserved", ctypes.c_uint32),  # explicit padding, write 0
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name: the Rust ``#[type_name]``."""
        return "dujd.PoseCommand.v1"


class JointSetpoint(ctypes.Structure):
    """The joint setpoint, daemon -> drive and controllers, every tick: ``"dujd.JointSetpoint.v4"``,
    280 bytes. Positions, velocities and accelerations are one point of a jerk-limited trajectory:
    motion the drive accepts; ``tool_position_m`` and ``tool_orientation_xyzw`` are where they put
    the tool (forward kinematics at the tool point, in the world frame {W})."""

    #: ``flags`` bit 0: the published point is not the IK solution: the velocity, acceleration or
    #: jerk limits did not let it arrive this tick.
    FLAG_MOTION_LIMITED = 1 << 0
    #: ``flags`` bit 1: at least one joint was clamped by its position limit.
    FLAG_POSITION_LIMITED = 1 << 1
    #: ``flags`` bit 2: a controlled stop is under way: the arm is decelerating to rest.
    FLAG_STOPPING = 1 << 2
    #: ``flags`` bit 3: no command for this point of the path had arrived (the controller is later
    #: than ``loop.command-delay-ms``): the tick followed the path extrapolated past the newest
    #: command.
    FLAG_EXTRAPOLATED = 1 << 3
    #: ``flags`` bit 4: the command answered came from ``remote/pose_command`` (a controller on
    #: another host, through the tunnel), not from the local controller.
    FLAG_REMOTE_COMMAND = 1 << 4
    #: ``flags`` bit 5: the twist or jog answered asked for more than the configured speed and was
    #: scaled down to it (its direction kept).
    FLAG_SPEED_LIMITED = 1 << 5
    KNOWN_FLAGS = (
        FLAG_MOTION_LIMITED | FLAG_POSITION_LIMITED | FLAG_STOPPING | FLAG_EXTRAPOLATED | FLAG_REMOTE_COMMAND | FLAG_SPEED_LIMITED
    )

    _fields_ = [
        ("seq", ctypes.c_uint64),  # the daemon's counter, +1 per tick (first: 1)
        ("stamp_ns", ctypes.c_uint64),  # the stream's clock: the previous stamp + one period, CLOCK_MONOTONIC, ns
        ("published_ns", ctypes.c_uint64),  # when it was sent, CLOCK_MONOTONIC, ns
        ("command_seq", ctypes.c_uint64),  # PoseCommand.seq answered; 0 = none yet
        ("command_stamp_ns", ctypes.c_uint64),  # PoseCommand.stamp_ns answered, ns
        ("positions", ctypes.c_double * 6),  # q1..q6, rad (revolute) or m (prismatic)
        ("velocities", ctypes.c_double * 6),  # rad/s or m/s
        ("accelerations", ctypes.c_double * 6),  # rad/s^2 or m/s^2 (feed-forward)
        ("cpe_m", ctypes.c_double),  # position error of the setpoint's FK, m (NaN when holding)
        ("det_j", ctypes.c_double),  # det of the Jacobian at the setpoint
        ("status", ctypes.c_uint32),  # SetpointStatus code
        ("branch", ctypes.c_uint32),  # 1-based IK branch; 0 = none
        ("iterations", ctypes.c_uint32),  # POI (+ Newton) iterations
        ("flags", ctypes.c_uint32),  # FLAG_MOTION_LIMITED | ... | FLAG_REMOTE_COMMAND | FLAG_SPEED_LIMITED
        ("path_time_ns", ctypes.c_uint64),  # the commanded path's time this setpoint answers, ns; 0 = none
        ("tool_position_m", ctypes.c_double * 3),  # FK of positions: the tool point in {W}, m
        ("tool_orientation_xyzw", ctypes.c_double * 4),  # FK of positions: {T} in {W}, unit quaternion
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name: the Rust ``#[type_name]``."""
        return "dujd.JointSetpoint.v4"


class LoopStatus(ctypes.Structure):
    """The daemon's loop health, about 10 Hz: ``"dujd.LoopStatus.v5"``, 360 bytes."""

    P50, P99, P999, MAX = 0, 1, 2, 3

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),  # CLOCK_MONOTONIC, ns
        ("ticks", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("skipped_periods", ctypes.c_uint64),
        ("rejected_commands", ctypes.c_uint64),
        ("unreachable_commands", ctypes.c_uint64),
        ("stale_ticks", ctypes.c_uint64),
        ("log_records_lost", ctypes.c_uint64),
        ("window_ticks", ctypes.c_uint64),
        ("wake_lateness_ns", ctypes.c_uint64 * 4),  # [p50, p99, p99.9, max] over the window
        ("tick_duration_ns", ctypes.c_uint64 * 4),  # [p50, p99, p99.9, max] over the window
        ("rate_hz", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),  # SetpointStatus code of the latest tick
        ("command_receive_errors", ctypes.c_uint64),  # failed receives on pose_command
        ("setpoint_send_errors", ctypes.c_uint64),  # setpoints not published (loan/send failed)
        ("status_send_errors", ctypes.c_uint64),  # status messages not published
        ("stall_faults", ctypes.c_uint64),  # stalls beyond loop.stall-timeout-ms
        ("longest_stall_ns", ctypes.c_uint64),  # the longest time lost between two ticks, ns
        ("stamp_lag_ns", ctypes.c_uint64),  # setpoint stamps behind the nominal grid, ns
        ("path_lag_ns", ctypes.c_uint64),  # path time behind nominal - delay, ns (a stall taken back)
        ("command_delay_ns", ctypes.c_uint64),  # the delay the commanded path is followed at, ns
        ("command_period_ns", ctypes.c_uint64),  # the controller's period from its stamps, ns (0: none)
        ("command_jitter_ns", ctypes.c_uint64),  # its stamps' spread around that grid, ns
        ("remote_clock_offset_ns", ctypes.c_int64),  # a remote controller's clock offset, ns
        ("command_clock", ctypes.c_uint32),  # 0: commands at their stamps, 1: on the estimated grid
        ("command_kind", ctypes.c_uint32),  # CommandKind: 0 none yet, 1 pose, 2 twist, 3 jog
        ("tool_position_m", ctypes.c_double * 3),  # the latest setpoint's tool point in {W}, m
        ("tool_orientation_xyzw", ctypes.c_double * 4),  # the latest setpoint's {T} in {W}
        # v5: twists and jogs (all 0 in a run of poses only); the deadline log's totals.teleop
        ("kind_refused_commands", ctypes.c_uint64),  # commands of another kind refused (switch rule)
        ("kind_switches", ctypes.c_uint64),  # take-overs of one command kind by another
        ("guard_decelerate_ticks", ctypes.c_uint64),  # ticks slowed by a guard (decelerate-*)
        ("guard_halt_ticks", ctypes.c_uint64),  # ticks a guard held the motion (halt-*)
        ("guard_stops", ctypes.c_uint64),  # brakes of the guard on what is published
        ("speed_limited_ticks", ctypes.c_uint64),  # setpoints with FLAG_SPEED_LIMITED
        ("velocity_receive_errors", ctypes.c_uint64),  # failed receives on twist/jog commands
    ]

    #: The v5 counters of twists and jogs, in wire order: the last seven fields (the Rust
    #: struct's nested `TeleopCounters`, read in place).
    TELEOP_COUNTERS = tuple(name for name, _ in _fields_[-7:])

    def teleop_counters(self) -> dict[str, int]:
        """The twist and jog counters by name (totals since the daemon started)."""
        return {name: getattr(self, name) for name in self.TELEOP_COUNTERS}

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name: the Rust ``#[type_name]``."""
        return "dujd.LoopStatus.v5"


class JointState(ctypes.Structure):
    """The measured joint state, robot driver -> daemon, at the drive's rate:
    ``"dujd.JointState.v1"``, 120 bytes."""

    #: ``valid`` bits 0-5: ``positions[i]`` is valid.
    VALID_POSITIONS = 0x3F
    #: ``valid`` bits 8-13: ``velocities[i]`` is valid.
    VALID_VELOCITIES = 0x3F00

    _fields_ = [
        ("seq", ctypes.c_uint64),  # the driver's counter, +1 per message (first: 1)
        ("stamp_ns", ctypes.c_uint64),  # when measured (not sent), CLOCK_MONOTONIC, ns
        ("positions", ctypes.c_double * 6),  # q1..q6, rad (revolute) or m (prismatic)
        ("velocities", ctypes.c_double * 6),  # rad/s or m/s
        ("valid", ctypes.c_uint32),  # VALID_POSITIONS | VALID_VELOCITIES bits
        ("_reserved", ctypes.c_uint32),  # explicit padding, write 0
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name: the Rust ``#[type_name]``."""
        return "dujd.JointState.v1"

    def position_valid(self, i: int) -> bool:
        """Whether ``positions[i]`` is valid (``False`` outside 0..5)."""
        return 0 <= i < 6 and bool(self.valid & (1 << i))

    def velocity_valid(self, i: int) -> bool:
        """Whether ``velocities[i]`` is valid (``False`` outside 0..5)."""
        return 0 <= i < 6 and bool(self.valid & (1 << (8 + i)))


class TwistCommand(ctypes.Structure):
    """A velocity of the tool, teleop controller -> daemon: ``"dujd.TwistCommand.v1"``, 72 bytes.

    ``linear_m_s`` moves the tool point, ``angular_rad_s`` turns the tool about it, both in the
    axes of ``frame``. The daemon integrates it from the pose it commanded last and stops the arm
    when no twist arrives within its stale timeout; a stamp 0, in the future or older than that
    timeout is rejected."""

    #: ``frame``: the world frame's axes ({B} unless the daemon's ``[base]`` mounts the arm).
    FRAME_WORLD = 0
    #: ``frame``: the tool frame's axes, as commanded last (they turn with the tool).
    FRAME_TOOL = 1
    #: ``flags`` bit 0: the values are fractions in [-1, 1] of the daemon's twist speed limits.
    FLAG_UNITLESS = 1 << 0
    KNOWN_FLAGS = FLAG_UNITLESS

    _fields_ = [
        ("seq", ctypes.c_uint64),  # the controller's counter, echoed in JointSetpoint.command_seq
        ("stamp_ns", ctypes.c_uint64),  # when produced, CLOCK_MONOTONIC, ns
        ("linear_m_s", ctypes.c_double * 3),  # tool point velocity, m/s, in frame's axes
        ("angular_rad_s", ctypes.c_double * 3),  # angular velocity about the tool point, rad/s
        ("frame", ctypes.c_uint32),  # FRAME_WORLD or FRAME_TOOL
        ("flags", ctypes.c_uint32),  # FLAG_UNITLESS; other bits 0
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name: the Rust ``#[type_name]``."""
        return "dujd.TwistCommand.v1"


class JointJogCommand(ctypes.Structure):
    """Joint velocities, jog controller -> daemon: ``"dujd.JointJogCommand.v1"``, 72 bytes. The
    joints whose ``mask`` bit is set move, the others hold."""

    #: ``mask`` with every joint.
    MASK_ALL = 0x3F
    #: ``flags`` bit 0: fractions in [-1, 1] of each joint's velocity limit.
    FLAG_UNITLESS = 1 << 0
    KNOWN_FLAGS = FLAG_UNITLESS

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),  # when produced, CLOCK_MONOTONIC, ns
        ("velocities", ctypes.c_double * 6),  # q1..q6, rad/s (revolute) or m/s (prismatic)
        ("mask", ctypes.c_uint32),  # bit i: joint i jogged; bits 6-31 zero
        ("flags", ctypes.c_uint32),  # FLAG_UNITLESS; other bits 0
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name: the Rust ``#[type_name]``."""
        return "dujd.JointJogCommand.v1"


#: Every payload mirror, in the order ``messages::layout::describe()`` lists them (the order of the
#: services: command, setpoint, status, state, twist, jog).
PAYLOADS: tuple[type[ctypes.Structure], ...] = (
    PoseCommand,
    JointSetpoint,
    LoopStatus,
    JointState,
    TwistCommand,
    JointJogCommand,
)


class CommandKind(IntEnum):
    """``LoopStatus.command_kind``: what the daemon follows (one kind at a time)."""

    NONE = 0
    POSE = 1
    TWIST = 2
    JOG = 3


class SetpointStatus(IntEnum):
    """``JointSetpoint.status`` / ``LoopStatus.mode``; the numbers are part of the protocol."""

    WAITING = 0
    TRACKING = 1
    DAMPED = 2
    HOLDING_STALE = 3
    REJECTED = 4
    UNREACHABLE = 5
    NOT_CONVERGED = 6
    SOLVING = 7
    WAITING_FOR_STATE = 8
    SHUTTING_DOWN = 9
    FOLLOWING_ERROR = 10
    STATE_STALE = 11
    BRANCH_CHANGE_NEEDED = 12
    STALLED = 13
    DECELERATE_SINGULARITY = 14
    HALT_SINGULARITY = 15
    DECELERATE_COLLISION = 16
    HALT_COLLISION = 17
    DECELERATE_FENCE = 18
    HALT_FENCE = 19
    DECELERATE_JOINT_LIMIT = 20
    HALT_JOINT_LIMIT = 21

    @property
    def is_tracking(self) -> bool:
        """Whether the setpoint follows the latest command (tracking, damped, or a twist or jog
        slowed by a guard: decelerate-*)."""
        return self in (SetpointStatus.TRACKING, SetpointStatus.DAMPED) or self.name.startswith("DECELERATE_")

    @property
    def guard(self) -> "tuple[str, bool] | None":
        """``(guard, halts)`` of a decelerate-* or halt-* status (``("fence", True)``), else ``None``."""
        for prefix, halts in (("DECELERATE_", False), ("HALT_", True)):
            if self.name.startswith(prefix):
                return self.name[len(prefix):].lower().replace("_", "-"), halts
        return None

    @property
    def is_fault(self) -> bool:
        """Whether the status is a fault (following-error, state-stale, stalled)."""
        return self in (SetpointStatus.FOLLOWING_ERROR, SetpointStatus.STATE_STALE, SetpointStatus.STALLED)

    @property
    def label(self) -> str:
        """The kebab-case name used by dujd's logs and tools (``"holding-stale"``)."""
        return self.name.lower().replace("_", "-")

    @classmethod
    def decode(cls, code: int) -> "SetpointStatus | None":
        """The status for a wire code; ``None`` for a code this version does not know."""
        try:
            return cls(code)
        except ValueError:
            return None


@dataclass(frozen=True)
class ServiceNames:
    """``{prefix}/{manipulator}/{topic}``, like ``messages::ServiceNames``."""

    command: str
    setpoint: str
    status: str
    state: str
    twist: str
    jog: str

    @classmethod
    def new(cls, prefix: str, manipulator: str) -> "ServiceNames":
        for part, value in (("prefix", prefix), ("manipulator", manipulator)):
            if not value:
                raise ValueError(f"{part} is empty")
            bad = next((c for c in value if not (c.isascii() and (c.isalnum() or c in "_.-/"))), None)
            if bad is not None:
                raise ValueError(f"{part} {value!r} contains {bad!r}; allowed are A-Z a-z 0-9 _ . - /")
            if value.startswith("/") or value.endswith("/") or "//" in value:
                raise ValueError(f"{part} {value!r} must not start or end with '/' nor contain '//'")
        return cls(
            command=f"{prefix}/{manipulator}/pose_command",
            setpoint=f"{prefix}/{manipulator}/joint_setpoint",
            status=f"{prefix}/{manipulator}/loop_status",
            state=f"{prefix}/{manipulator}/joint_state",
            twist=f"{prefix}/{manipulator}/twist_command",
            jog=f"{prefix}/{manipulator}/joint_jog_command",
        )

    def remote(self) -> "ServiceNames":
        """The remote copies a tunnel bridges to another host, ``{prefix}/{manipulator}/remote/{topic}``
        (like ``messages::ServiceNames::remote``)."""
        insert = lambda name: "{}/remote/{}".format(*name.rsplit("/", 1))
        return ServiceNames(
            command=insert(self.command),
            setpoint=insert(self.setpoint),
            status=insert(self.status),
            state=insert(self.state),
            twist=insert(self.twist),
            jog=insert(self.jog),
        )


#: The protocol as data beside this module: ``messages::layout::protocol_json()``, written by
#: ``cargo run -q -p messages --example layout > client-example/python/dujd_protocol.json`` and
#: checked to be current by ``messages/tests/layout_json.rs`` and ``tests/python/test_layout.py``.
PROTOCOL_JSON = Path(__file__).with_name("dujd_protocol.json")


@dataclass(frozen=True)
class TopicQos:
    """A service's publish-subscribe QoS, as ``messages::qos::Qos``; the field names are the
    iceoryx2 service-builder methods that set them.

    Whoever creates a service fixes its QoS, so a Python peer that may start before the daemon
    must request exactly the protocol's values, or the daemon's ``open`` fails. They are read from
    :data:`PROTOCOL_JSON`, never written here: a field the JSON has and this class lacks (a new
    QoS value on the Rust side) fails loudly at import.
    """

    max_publishers: int
    max_subscribers: int
    max_nodes: int
    history_size: int
    subscriber_max_buffer_size: int
    subscriber_max_borrowed_samples: int
    enable_safe_overflow: bool

    def apply(self, builder):
        """``builder`` (an iceoryx2 publish-subscribe service builder) with every value set."""
        for f in fields(self):
            builder = getattr(builder, f.name)(getattr(self, f.name))
        return builder


def load_protocol(path: Path = PROTOCOL_JSON) -> dict:
    """The protocol JSON: ``{"payloads": [...], "services": [...], "remote_services": [...],
    "remote_wake": {...}}``."""
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def services_qos(protocol: dict) -> dict[str, TopicQos]:
    """Each service's QoS by topic (``"pose_command"``, ``"joint_setpoint"``, ``"loop_status"``,
    ``"joint_state"``, ``"twist_command"``, ``"joint_jog_command"``)."""
    return {s["topic"]: TopicQos(**s["qos"]) for s in protocol["services"]}


def remote_services_qos(protocol: dict) -> dict[str, TopicQos]:
    """Each remote copy's QoS by topic (``"remote/pose_command"``, ...)."""
    return {s["topic"]: TopicQos(**s["qos"]) for s in protocol["remote_services"]}


@dataclass(frozen=True)
class WakeQos:
    """The QoS of a remote copy's wake event (``messages::qos::WakeQos``)."""

    max_notifiers: int
    max_listeners: int
    max_nodes: int


_PROTOCOL = load_protocol()
#: The QoS of every remote copy's wake event (the protocol JSON's ``remote_wake``).
REMOTE_WAKE_QOS = WakeQos(**_PROTOCOL["remote_wake"])
_QOS = services_qos(_PROTOCOL)
#: The remote copies' QoS (all equal: two publishers, one dujd peer and the tunnel).
REMOTE_QOS = remote_services_qos(_PROTOCOL)["remote/pose_command"]
COMMAND_QOS = _QOS["pose_command"]
SETPOINT_QOS = _QOS["joint_setpoint"]
STATUS_QOS = _QOS["loop_status"]
STATE_QOS = _QOS["joint_state"]
TWIST_QOS = _QOS["twist_command"]
JOG_QOS = _QOS["joint_jog_command"]


def ctypes_layout(t: type[ctypes.Structure]) -> dict:
    """``t``'s layout in the shape of ``messages::layout::TypeLayout::to_json`` (without ``rust_name``)."""
    fields = []
    for name, ctype in t._fields_:
        descr = getattr(t, name)
        fields.append({"name": name, "offset": descr.offset, "size": descr.size, "kind": _kind(ctype)})
    return {
        "type_name": t.type_name(),
        "size": ctypes.sizeof(t),
        "align": ctypes.alignment(t),
        "fields": fields,
    }


_SCALAR_KINDS = {
    ctypes.c_uint8: "u8",
    ctypes.c_uint16: "u16",
    ctypes.c_uint32: "u32",
    ctypes.c_uint64: "u64",
    ctypes.c_int8: "i8",
    ctypes.c_int16: "i16",
    ctypes.c_int32: "i32",
    ctypes.c_int64: "i64",
    ctypes.c_float: "f32",
    ctypes.c_double: "f64",
}


def _kind(ctype) -> str:
    """The protocol kind of a ctypes field type: ``"u64"``, ``"f64[3]"`` (as the Rust ``Kind``)."""
    if isinstance(ctype, type) and issubclass(ctype, ctypes.Array):
        return f"{_kind(ctype._type_)}[{ctype._length_}]"
    try:
        return _SCALAR_KINDS[ctype]
    except KeyError:
        raise TypeError(f"{ctype!r} is not a protocol primitive") from None
