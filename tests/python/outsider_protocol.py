"""An outsider's client of dujd, written from the README's "Messages" tables alone.

Deliberately not the project's Python client (``client-example/python``): the payloads as
ctypes structures typed in from the README, the services opened with the README's QoS table,
and a stream check that judges the setpoints one per cycle (as a drive in cyclic position mode
sees them) against the limits of ``config/articulated-fts.toml``. What a developer who only read
the README would write; ``test_outsider.py`` drives the daemon with it.
"""

import ctypes
import math
import time

import iceoryx2 as iox2

F6 = ctypes.c_double * 6
F3 = ctypes.c_double * 3
F4 = ctypes.c_double * 4
U64x4 = ctypes.c_uint64 * 4


class Payload(ctypes.Structure):
    """One of the README's payloads: iceoryx2 asks its class for the README's type name."""

    TYPE_NAME = None

    @classmethod
    def type_name(cls):
        return cls.TYPE_NAME


class PoseCommand(Payload):
    TYPE_NAME = "dujd.PoseCommand.v1"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("position_m", F3),
        ("orientation_xyzw", F4),
        ("flags", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
    ]


class JointSetpoint(Payload):
    TYPE_NAME = "dujd.JointSetpoint.v4"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("published_ns", ctypes.c_uint64),
        ("command_seq", ctypes.c_uint64),
        ("command_stamp_ns", ctypes.c_uint64),
        ("positions", F6),
        ("velocities", F6),
        ("accelerations", F6),
        ("cpe_m", ctypes.c_double),
        ("det_j", ctypes.c_double),
        ("status", ctypes.c_uint32),
        ("branch", ctypes.c_uint32),
        ("iterations", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("path_time_ns", ctypes.c_uint64),
        ("tool_position_m", F3),
        ("tool_orientation_xyzw", F4),
    ]


class LoopStatus(Payload):
    TYPE_NAME = "dujd.LoopStatus.v5"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("ticks", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("skipped_periods", ctypes.c_uint64),
        ("rejected_commands", ctypes.c_uint64),
        ("unreachable_commands", ctypes.c_uint64),
        ("stale_ticks", ctypes.c_uint64),
        ("log_records_lost", ctypes.c_uint64),
        ("window_ticks", ctypes.c_uint64),
        ("wake_lateness_ns", U64x4),
        ("tick_duration_ns", U64x4),
        ("rate_hz", ctypes.c_uint32),
        ("mode", ctypes.c_uint32),
        ("command_receive_errors", ctypes.c_uint64),
        ("setpoint_send_errors", ctypes.c_uint64),
        ("status_send_errors", ctypes.c_uint64),
        ("stall_faults", ctypes.c_uint64),
        ("longest_stall_ns", ctypes.c_uint64),
        ("stamp_lag_ns", ctypes.c_uint64),
        ("path_lag_ns", ctypes.c_uint64),
        ("command_delay_ns", ctypes.c_uint64),
        ("command_period_ns", ctypes.c_uint64),
        ("command_jitter_ns", ctypes.c_uint64),
        ("remote_clock_offset_ns", ctypes.c_int64),
        ("command_clock", ctypes.c_uint32),
        ("command_kind", ctypes.c_uint32),
        ("tool_position_m", F3),
        ("tool_orientation_xyzw", F4),
        ("kind_refused_commands", ctypes.c_uint64),
        ("kind_switches", ctypes.c_uint64),
        ("guard_decelerate_ticks", ctypes.c_uint64),
        ("guard_halt_ticks", ctypes.c_uint64),
        ("guard_stops", ctypes.c_uint64),
        ("speed_limited_ticks", ctypes.c_uint64),
        ("velocity_receive_errors", ctypes.c_uint64),
    ]


class JointState(Payload):
    TYPE_NAME = "dujd.JointState.v1"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("positions", F6),
        ("velocities", F6),
        ("valid", ctypes.c_uint32),
        ("_reserved", ctypes.c_uint32),
    ]


class TwistCommand(Payload):
    TYPE_NAME = "dujd.TwistCommand.v1"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("linear_m_s", F3),
        ("angular_rad_s", F3),
        ("frame", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]


class JointJogCommand(Payload):
    TYPE_NAME = "dujd.JointJogCommand.v1"
    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("velocities", F6),
        ("mask", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
    ]


SIZES = {
    PoseCommand: 80,
    JointSetpoint: 280,
    LoopStatus: 360,
    JointState: 120,
    TwistCommand: 72,
    JointJogCommand: 72,
}
for _t, _s in SIZES.items():
    assert ctypes.sizeof(_t) == _s, (_t, ctypes.sizeof(_t))
    assert ctypes.alignment(_t) == 8

# The README's QoS table: (max_publishers, max_subscribers, max_nodes, history, buffer, borrowed)
QOS = {
    "pose_command": (PoseCommand, 1, 4, 20, 1, 32, 2),
    "joint_setpoint": (JointSetpoint, 1, 8, 20, 1, 256, 2),
    "loop_status": (LoopStatus, 1, 8, 20, 1, 4, 2),
    "joint_state": (JointState, 1, 4, 20, 1, 4, 2),
    "twist_command": (TwistCommand, 1, 4, 20, 0, 4, 2),
    "joint_jog_command": (JointJogCommand, 1, 4, 20, 0, 4, 2),
}

DEG = math.pi / 180.0
# config/articulated-fts.toml (the README's default config)
VEL_LIMITS = [180 * DEG] * 3 + [360 * DEG] * 3
ACC_LIMITS = [229.18 * DEG] * 6
JERK_LIMITS = [5729.58 * DEG] * 6
HOME_DEG = [25.0, 100.0, -100.0, 130.0, 15.0, 50.0]  # loop.home
POS_LIMITS = [None] * 4 + [(-90 * DEG, 90 * DEG)] * 2

STATUS = {
    0: "waiting", 1: "tracking", 2: "damped", 3: "holding-stale", 4: "rejected",
    5: "unreachable", 6: "not-converged", 7: "solving", 8: "waiting-for-state",
    9: "shutting-down", 10: "following-error", 11: "state-stale", 12: "branch-change-needed",
    13: "stalled", 14: "decelerate-singularity", 15: "halt-singularity",
    16: "decelerate-collision", 17: "halt-collision", 18: "decelerate-fence", 19: "halt-fence",
    20: "decelerate-joint-limit", 21: "halt-joint-limit",
}


class Ports:
    """Opens (or creates) the services of one daemon with the README's QoS."""

    def __init__(self, prefix="dujd", name="articulated-fts", node_name="outsider", iceoryx_prefix=None):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
        builder = iox2.NodeBuilder.new().name(iox2.NodeName.new(node_name))
        if iceoryx_prefix is not None:
            # dujd run --iceoryx-prefix X: iceoryx2's global.prefix, per node
            cfg = iox2.config.default()
            cfg.global_cfg.prefix = iox2.FileName.new(iceoryx_prefix)
            builder = builder.config(cfg)
        self.node = builder.create(iox2.ServiceType.Ipc)
        self.prefix = prefix
        self.name = name
        self.services = {}

    def service(self, topic):
        if topic not in self.services:
            t, pubs, subs, nodes, hist, buf, borrowed = QOS[topic]
            sname = iox2.ServiceName.new(f"{self.prefix}/{self.name}/{topic}")
            b = (
                self.node.service_builder(sname)
                .publish_subscribe(t)
                .max_publishers(pubs)
                .max_subscribers(subs)
                .max_nodes(nodes)
                .history_size(hist)
                .subscriber_max_buffer_size(buf)
                .subscriber_max_borrowed_samples(borrowed)
                .enable_safe_overflow(True)
            )
            self.services[topic] = b.open_or_create()
        return self.services[topic]

    def publisher(self, topic):
        return self.service(topic).publisher_builder().create()

    def subscriber(self, topic):
        return self.service(topic).subscriber_builder().create()


def receive_all(sub, t):
    out = []
    while True:
        s = sub.receive()
        if s is None:
            return out
        v = t()
        ctypes.memmove(ctypes.byref(v), s.payload_ptr, ctypes.sizeof(t))
        out.append(v)
        s.delete()


class StreamJudge:
    """Judges setpoints one per cycle: backward differences at the nominal period."""

    def __init__(self, period_s=1e-3):
        self.dt = period_s
        self.prev = []  # last 3 positions
        self.last_seq = None
        self.lost = 0
        self.count = 0
        self.max_ratio = [0.0, 0.0, 0.0]  # vel, acc, jerk
        self.worst = [None, None, None]
        self.statuses = {}
        self.nonfinite = 0
        self.pos_violations = 0
        self.last = None
        self.flags_or = 0

    def feed(self, sp):
        self.count += 1
        st = STATUS.get(sp.status, str(sp.status))
        self.statuses[st] = self.statuses.get(st, 0) + 1
        self.flags_or |= sp.flags
        p = list(sp.positions)
        if not all(math.isfinite(x) for x in p):
            self.nonfinite += 1
            return
        for j, lim in enumerate(POS_LIMITS):
            if lim and not (lim[0] - 1e-12 <= p[j] <= lim[1] + 1e-12):
                self.pos_violations += 1
        if self.last_seq is not None and sp.seq != self.last_seq + 1:
            # a gap: the differences across it mean nothing to us (the drive got them)
            self.lost += max(0, sp.seq - self.last_seq - 1)
            self.prev = []
        self.last_seq = sp.seq
        self.prev.append(p)
        if len(self.prev) > 4:
            self.prev.pop(0)
        dt = self.dt
        n = len(self.prev)
        for j in range(6):
            if n >= 2:
                v = (self.prev[-1][j] - self.prev[-2][j]) / dt
                self._note(0, abs(v) / VEL_LIMITS[j], sp, j)
            if n >= 3:
                a = (self.prev[-1][j] - 2 * self.prev[-2][j] + self.prev[-3][j]) / dt**2
                self._note(1, abs(a) / ACC_LIMITS[j], sp, j)
            if n >= 4:
                jk = (
                    self.prev[-1][j] - 3 * self.prev[-2][j] + 3 * self.prev[-3][j] - self.prev[-4][j]
                ) / dt**3
                self._note(2, abs(jk) / JERK_LIMITS[j], sp, j)
        self.last = sp

    def _note(self, k, r, sp, j):
        if r > self.max_ratio[k]:
            self.max_ratio[k] = r
            self.worst[k] = (sp.seq, j, STATUS.get(sp.status, sp.status))

    def summary(self):
        return {
            "setpoints": self.count,
            "lost": self.lost,
            "max_ratio_vel_acc_jerk": [round(x, 7) for x in self.max_ratio],
            "worst": self.worst,
            "statuses": self.statuses,
            "nonfinite": self.nonfinite,
            "pos_violations": self.pos_violations,
            "flags_or": hex(self.flags_or),
        }


def now_ns():
    return time.monotonic_ns()
