"""A Python controller and a Python robot driver for dujd.

:class:`DujdClient` is the Python twin of ``messages::ports::ControllerPorts``: publish pose
commands, read joint setpoints and loop status. It opens (or creates) its three services with
the protocol's QoS (read from ``dujd_protocol.json``, see ``dujd_messages.TopicQos``), so either
side may start first, and holds the one command publisher slot (a second controller on the same
names gets :class:`CommandTopicBusy`).

    with DujdClient("dujd", "articulated-fts") as client:
        client.publish_pose([0.64, 0.31, 0.60], [-0.224, -0.549, 0.541, 0.596])
        for sp in client.receive_setpoints():
            print(sp.seq, SetpointStatus.decode(sp.status), list(sp.positions))

:class:`DujdTeleop` is a teleop (``kind="twist"``) or jog (``kind="jog"``) controller: publish a
twist or a joint jog every loop period (the daemon stops the arm when none arrives within its
stale timeout), read setpoints and status as :class:`DujdClient` does.

    with DujdTeleop("dujd", "articulated-fts", kind="twist") as teleop:
        teleop.publish_twist([0.0, 0.0, 0.05], frame=TwistCommand.FRAME_TOOL)

:class:`DujdDrive` is the twin of ``messages::ports::DrivePorts``, the robot driver's side (a
simulated drive, or a bridge to a real one): publish the measured joint state, read the
setpoints to execute. It holds the one joint-state publisher slot (a second drive gets
:class:`StateTopicBusy`).

    with DujdDrive("dujd", "articulated-fts") as drive:
        drive.publish_state([0.0] * 6, [0.0] * 6)
        for sp in drive.receive_setpoints():
            command_the_servo(sp.positions, sp.velocities, sp.accelerations)

:class:`Fk` runs ``dujd fk --config FILE`` as a child process for forward kinematics of
received setpoints (JSON lines in and out).

Notes on the iceoryx2 Python bindings (0.10.0):

- ``iox2.config.global_config()`` returns a *copy*; setting ``cfg.global_cfg.prefix`` on it
  changes only that copy, which is then passed to ``NodeBuilder.config``. This is how a test
  isolates itself (the daemon's ``--iceoryx-prefix``).
- Ports are thread-safe (a mutex per port) unlike Rust's, so a receive costs a lock.
- ``Sample.payload()`` is a ``ctypes.POINTER`` into shared memory that keeps the sample
  borrowed; samples are copied out and released at once (holding more than two fails with
  ``ExceedsMaxBorrows``).
- The node is created with signal handling disabled so Ctrl-C stays a ``KeyboardInterrupt``
  (iceoryx2 otherwise installs its own SIGINT/SIGTERM handlers, as in the Rust client).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import subprocess
import time
from typing import Iterable, Iterator, Sequence

import iceoryx2 as iox2

from dujd_messages import (
    COMMAND_QOS,
    JOG_QOS,
    TWIST_QOS,
    REMOTE_QOS,
    REMOTE_WAKE_QOS,
    SETPOINT_QOS,
    STATE_QOS,
    STATUS_QOS,
    JointSetpoint,
    JointState,
    LoopStatus,
    PoseCommand,
    TwistCommand,
    JointJogCommand,
    ServiceNames,
    SetpointStatus,
    TopicQos,
)

__all__ = [
    "DujdClient",
    "DujdDrive",
    "DujdTeleop",
    "DujdClientError",
    "CommandTopicBusy",
    "StateTopicBusy",
    "IncompatibleQos",
    "Fk",
    "JointSetpoint",
    "JointState",
    "LoopStatus",
    "PoseCommand",
    "ServiceNames",
    "SetpointStatus",
    "iceoryx_config",
]


class DujdClientError(RuntimeError):
    """Opening the ports failed; the message names the service and what to do."""


class CommandTopicBusy(DujdClientError):
    """Another controller already holds the command publisher slot."""

    MESSAGE = "another controller is already publishing on {name!r}; only one controller may command a daemon"


class StateTopicBusy(DujdClientError):
    """Another robot driver already holds the joint-state publisher slot."""

    MESSAGE = (
        "another robot driver is already publishing joint state on {name!r};"
        " only one drive may report a daemon's joints"
    )


class IncompatibleQos(DujdClientError):
    """The service exists with a QoS dujd cannot work with (another program created it)."""


def iceoryx_config(iceoryx_prefix: str | None = None):
    """The iceoryx2 config: the global one (config file lookup) with ``global.prefix`` replaced.

    Peers only see each other with the same prefix; ``dujd run --iceoryx-prefix P`` matches
    ``iceoryx_config(P)``.
    """
    config = iox2.config.global_config()  # a copy: changing it leaves the global one alone
    if iceoryx_prefix is not None:
        config.global_cfg.prefix = iox2.FileName.new(iceoryx_prefix)
    return config


def _open_topic(node, name: str, payload: type[ctypes.Structure], qos: TopicQos):
    try:
        builder = node.service_builder(iox2.ServiceName.new(name)).publish_subscribe(payload)
        service = qos.apply(builder).open_or_create()
    except iox2.PublishSubscribeOpenOrCreateError as e:
        hint = ""
        if "IncompatibleTypes" in str(e):
            hint = (
                f" (the service carries another payload type: type name, size or alignment differ"
                f" from {payload.type_name()}/{ctypes.sizeof(payload)}/{ctypes.alignment(payload)};"
                f" is a peer built from another protocol version running?)"
            )
        elif "DoesNotSupport" in str(e):
            hint = (
                " (another program created the service with smaller QoS than dujd requests;"
                " dujd's QoS: messages::qos, the README's \"Messages\" section, dujd_protocol.json)"
            )
        raise DujdClientError(f"opening or creating service {name!r} failed: {e}{hint}") from e
    found = service.static_config.max_publishers
    if found != qos.max_publishers:
        raise IncompatibleQos(
            f"service {name!r} was created with max_publishers = {found}, dujd needs"
            f" {qos.max_publishers}; another program created it with other settings"
        )
    return service


def _create_node(node_name: str, iceoryx_prefix: str | None):
    """A node with signal handling disabled (Ctrl-C stays a ``KeyboardInterrupt``)."""
    return (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(node_name))
        .config(iceoryx_config(iceoryx_prefix))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )


def _create_publisher(service, name: str, busy: type[CommandTopicBusy] | type[StateTopicBusy]):
    """The one publisher of ``service`` (named ``name``); a taken slot raises ``busy``."""
    try:
        return service.publisher_builder().create()
    except iox2.PublisherCreateError as e:
        if "ExceedsMaxSupportedPublishers" in str(e):
            raise busy(busy.MESSAGE.format(name=name)) from e
        raise DujdClientError(f"creating a publisher on {name!r} failed: {e}") from e


def _create_subscriber(service, qos: TopicQos):
    return service.subscriber_builder().buffer_size(qos.subscriber_max_buffer_size).create()


def _copy(sample, payload: type[ctypes.Structure]):
    """Copies a received sample's payload out of shared memory and releases the sample."""
    value = payload()
    ctypes.memmove(ctypes.byref(value), sample.payload_ptr, ctypes.sizeof(payload))
    sample.delete()
    return value


class _Peer:
    """What both peers share: the node, the setpoint subscriber, the sequence counter of what
    they publish and their lifetime. The ports and services a peer opens (with
    :meth:`_publisher` and :meth:`_subscriber`) are released by :meth:`close`."""

    _NODE_NAME = "dujd_py_peer"

    def __init__(
        self,
        service_prefix: str = "dujd",
        manipulator: str = "articulated-fts",
        *,
        iceoryx_prefix: str | None = None,
        node_name: str | None = None,
        remote: bool = False,
    ) -> None:
        """Opens the peer's ports on the services of ``service_prefix`` and ``manipulator``;
        ``node_name`` defaults to the class's (``dujd_py_client``, ``dujd_py_drive``).

        ``remote=True`` works on the remote copies (``PREFIX/NAME/remote/*``, their QoS from
        the protocol JSON's ``remote_services``): a controller on another host whose iceoryx2
        domain a Zenoh tunnel connects to the daemon's (the daemon needs ``[remote]``, and
        ``accept-commands`` to follow; docs/deployment.md, section 9)."""
        self.names = ServiceNames.new(service_prefix, manipulator)
        if remote:
            self.names = self.names.remote()
        self._remote = remote
        self.node = _create_node(node_name or self._NODE_NAME, iceoryx_prefix)
        self._ports: list = []
        self._services: list = []
        self._seq = 0
        self._open_ports()

    def _open_ports(self) -> None:
        """Opens the peer's own publisher, then its subscribers (see :meth:`_open_setpoints`)."""
        raise NotImplementedError

    def _publisher(self, name: str, payload: type[ctypes.Structure], qos: TopicQos, busy):
        """Opens (or creates) service ``name`` and its one publisher; a taken slot raises ``busy``."""
        service = _open_topic(self.node, name, payload, self._qos(qos))
        self._services.append(service)
        self._ports.append(_create_publisher(service, name, busy))
        return self._ports[-1]

    def _subscriber(self, name: str, payload: type[ctypes.Structure], qos: TopicQos):
        """Opens (or creates) service ``name`` and a subscriber; returns both."""
        qos = self._qos(qos)
        service = _open_topic(self.node, name, payload, qos)
        self._services.append(service)
        self._ports.append(_create_subscriber(service, qos))
        return service, self._ports[-1]

    def _qos(self, local: TopicQos) -> TopicQos:
        """The QoS to open a service with: the local one's, or every remote copy's one."""
        return REMOTE_QOS if self._remote else local

    def _open_setpoints(self) -> None:
        """Opens the setpoint subscriber (after the peer's publisher, so a taken publisher slot
        fails before any subscriber is created)."""
        self._setpoint_service, self._setpoint_sub = self._subscriber(
            self.names.setpoint, JointSetpoint, SETPOINT_QOS
        )

    def _stamped(self, payload, seq: int | None, stamp_ns: int | None):
        """A new ``payload`` message with its ``seq`` and ``stamp_ns`` set: ``seq``, or this
        peer's counter +1 (first 1) when ``None`` (the counter follows); ``stamp_ns``, or
        ``time.monotonic_ns()`` when ``None``."""
        self._seq = self._seq + 1 if seq is None else seq
        msg = payload()
        msg.seq = self._seq
        msg.stamp_ns = time.monotonic_ns() if stamp_ns is None else stamp_ns
        return msg

    def receive_setpoints(self) -> Iterator[JointSetpoint]:
        """Yields every pending setpoint, oldest first, as copies (at most the buffer of 256:
        poll at least every 256 ms at 1 kHz or the oldest are dropped)."""
        while (sample := self._setpoint_sub.receive()) is not None:
            yield _copy(sample, JointSetpoint)

    def latest_setpoint(self) -> JointSetpoint | None:
        """Drains pending setpoints and returns the newest (``None`` if none arrived)."""
        latest = None
        for latest in self.receive_setpoints():
            pass
        return latest

    def wait_for_setpoint(self, timeout_s: float, poll_s: float = 0.001) -> JointSetpoint | None:
        """Polls until a setpoint arrives or ``timeout_s`` passes; returns the newest."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            sp = self.latest_setpoint()
            if sp is not None:
                return sp
            time.sleep(poll_s)
        return None

    def setpoint_publishers(self) -> int:
        """Daemons publishing setpoints on these names (0 or 1)."""
        return self._setpoint_service.dynamic_config.number_of_publishers

    def close(self) -> None:
        """Releases the ports (newest first), the services and the node (also done at garbage
        collection)."""
        while self._ports:
            self._ports.pop().delete()
        self._services.clear()
        self._setpoint_service = None
        self.node = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class DujdClient(_Peer):
    """One controller's ports on one daemon instance: command publisher, setpoint and status
    subscribers. Works whether or not the daemon runs yet."""

    _NODE_NAME = "dujd_py_client"

    def _open_ports(self) -> None:
        self._command_pub = self._publisher(self.names.command, PoseCommand, COMMAND_QOS, CommandTopicBusy)
        self._command_wake = self._wake_notifier(self.names.command) if self._remote else None
        self._open_setpoints()
        _, self._status_sub = self._subscriber(self.names.status, LoopStatus, STATUS_QOS)

    def _wake_notifier(self, name: str):
        """A notifier on the wake event of the remote copy ``name`` (``REMOTE_WAKE_QOS``): the
        bridge on this host waits on it, and forwards a command as soon as it is notified
        instead of at its fallback poll (``dujd-bridge --poll-ms``)."""
        q = REMOTE_WAKE_QOS
        try:
            service = (
                self.node.service_builder(iox2.ServiceName.new(name))
                .event()
                .max_notifiers(q.max_notifiers)
                .max_listeners(q.max_listeners)
                .max_nodes(q.max_nodes)
                .open_or_create()
            )
            notifier = service.notifier_builder().create()
        except (iox2.EventOpenOrCreateError, iox2.NotifierCreateError) as e:
            raise DujdClientError(f"opening the wake event of {name!r} failed: {e}") from e
        self._services.append(service)
        self._ports.append(notifier)
        return notifier

    # -- commands ---------------------------------------------------------------------------

    def publish_pose(
        self,
        position_m: Sequence[float],
        orientation_xyzw: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        *,
        seq: int | None = None,
        stamp_ns: int | None = None,
        flags: int = 0,
    ) -> PoseCommand:
        """Publishes one pose command ({H} in {B}: position in m, unit quaternion x, y, z, w).

        ``seq`` defaults to this client's counter (+1 per call, first 1), ``stamp_ns`` to
        ``time.monotonic_ns()``; ``flags`` takes ``PoseCommand.FLAG_ALLOW_BRANCH_CHANGE`` (other
        bits must be 0). Returns the command sent (its ``seq`` comes back in
        ``JointSetpoint.command_seq``).
        """
        cmd = self._stamped(PoseCommand, seq, stamp_ns)
        cmd.position_m[:] = [float(v) for v in position_m]
        cmd.orientation_xyzw[:] = [float(v) for v in orientation_xyzw]
        cmd.flags = flags
        self._command_pub.send_copy(cmd)
        if self._command_wake is not None:
            try:
                self._command_wake.notify()
            except iox2.NotifierNotifyError as e:
                raise DujdClientError(f"command {cmd.seq} was sent, but notifying its wake event failed: {e}") from e
        return cmd

    # -- setpoints and status (receive_setpoints, latest_setpoint, wait_for_setpoint and
    # setpoint_publishers come from _Peer) ---------------------------------------------------

    def latest_status(self) -> LoopStatus | None:
        """Drains pending loop status messages and returns the newest."""
        latest = None
        while (sample := self._status_sub.receive()) is not None:
            latest = _copy(sample, LoopStatus)
        return latest

    def wait_for_answer(self, command: PoseCommand, timeout_s: float, poll_s: float = 0.001) -> JointSetpoint | None:
        """Polls until a setpoint answers ``command`` (``command_seq >= command.seq``) and
        returns it, or ``None`` after ``timeout_s``. Older setpoints are discarded."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for sp in self.receive_setpoints():
                if sp.command_seq >= command.seq:
                    return sp
            time.sleep(poll_s)
        return None


class DujdTeleop(DujdClient):
    """A teleop or jog controller's ports: the twist publisher (``kind="twist"``) or the joint
    jog publisher (``kind="jog"``), setpoint and status subscribers. It opens beside a pose
    controller (each kind has its own service and publisher slot); the daemon follows one kind at
    a time: a new kind takes over once the kind followed is stale and the arm at rest
    (``LoopStatus.command_kind`` says which). Twists and jogs are local services (no remote copy).
    """

    _NODE_NAME = "dujd_py_teleop"

    def __init__(self, service_prefix: str = "dujd", manipulator: str = "articulated-fts", *, kind: str = "twist", **kw) -> None:
        if kind not in ("twist", "jog"):
            raise ValueError(f"kind {kind!r}: 'twist' or 'jog'")
        if kw.get("remote"):
            raise ValueError("twists and jogs are local services: no remote copy")
        self.kind = kind
        super().__init__(service_prefix, manipulator, **kw)

    def _open_ports(self) -> None:
        if self.kind == "twist":
            self._velocity_pub = self._publisher(self.names.twist, TwistCommand, TWIST_QOS, CommandTopicBusy)
        else:
            self._velocity_pub = self._publisher(self.names.jog, JointJogCommand, JOG_QOS, CommandTopicBusy)
        self._open_setpoints()
        _, self._status_sub = self._subscriber(self.names.status, LoopStatus, STATUS_QOS)

    def publish_pose(self, *args, **kw) -> PoseCommand:
        raise DujdClientError("a DujdTeleop publishes twists or jogs; use DujdClient for poses")

    def publish_twist(
        self,
        linear_m_s: Sequence[float] = (0.0, 0.0, 0.0),
        angular_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
        *,
        frame: int = TwistCommand.FRAME_WORLD,
        unitless: bool = False,
        seq: int | None = None,
        stamp_ns: int | None = None,
    ) -> TwistCommand:
        """Publishes one twist: the tool point's velocity (m/s) and the tool's angular velocity
        (rad/s) in the axes of ``frame`` (``TwistCommand.FRAME_WORLD`` or ``FRAME_TOOL``);
        ``unitless``: fractions in [-1, 1] of the daemon's ``[twist]`` speed limits. Publish at
        the loop rate: the daemon holds a twist until the next and stops the arm when none
        arrives within its stale timeout. Returns the command sent."""
        if self.kind != "twist":
            raise DujdClientError("opened with kind='jog': publish_jog")
        cmd = self._stamped(TwistCommand, seq, stamp_ns)
        cmd.linear_m_s[:] = [float(v) for v in linear_m_s]
        cmd.angular_rad_s[:] = [float(v) for v in angular_rad_s]
        cmd.frame = frame
        cmd.flags = TwistCommand.FLAG_UNITLESS if unitless else 0
        self._velocity_pub.send_copy(cmd)
        return cmd

    def publish_jog(
        self,
        velocities: Sequence[float],
        mask: int | None = None,
        *,
        unitless: bool = False,
        seq: int | None = None,
        stamp_ns: int | None = None,
    ) -> JointJogCommand:
        """Publishes one joint jog: ``velocities`` (six, rad/s or m/s; ``unitless``: fractions
        of each joint's velocity limit) for the joints in ``mask`` (default: those with a
        non-zero velocity); the others hold. Returns the command sent."""
        if self.kind != "jog":
            raise DujdClientError("opened with kind='twist': publish_twist")
        v = [float(x) for x in velocities]
        if len(v) != 6:
            raise ValueError(f"{len(v)} velocities: six needed")
        cmd = self._stamped(JointJogCommand, seq, stamp_ns)
        cmd.velocities[:] = v
        cmd.mask = sum(1 << i for i, x in enumerate(v) if x != 0.0) if mask is None else mask
        cmd.flags = JointJogCommand.FLAG_UNITLESS if unitless else 0
        self._velocity_pub.send_copy(cmd)
        return cmd


class DujdDrive(_Peer):
    """The robot driver's ports on one daemon instance: joint-state publisher and setpoint
    subscriber (the twin of ``messages::ports::DrivePorts``). Works whether or not the daemon
    runs yet."""

    _NODE_NAME = "dujd_py_drive"

    def _open_ports(self) -> None:
        self._state_pub = self._publisher(self.names.state, JointState, STATE_QOS, StateTopicBusy)
        self._open_setpoints()

    def publish_state(
        self,
        positions: Sequence[float],
        velocities: Sequence[float] | None = None,
        *,
        valid: int | None = None,
        seq: int | None = None,
        stamp_ns: int | None = None,
    ) -> JointState:
        """Publishes one measured joint state: positions in rad (revolute) or m (prismatic),
        velocities in rad/s or m/s.

        ``valid`` defaults to every position valid, and every velocity too when ``velocities``
        is given (``JointState.VALID_POSITIONS | JointState.VALID_VELOCITIES``); ``seq`` to this
        drive's counter (+1 per call, first 1); ``stamp_ns`` (when measured) to
        ``time.monotonic_ns()``. Returns the state sent.
        """
        state = self._stamped(JointState, seq, stamp_ns)
        state.positions[:] = [float(v) for v in positions]
        if velocities is not None:
            state.velocities[:] = [float(v) for v in velocities]
        if valid is None:
            valid = JointState.VALID_POSITIONS | (JointState.VALID_VELOCITIES if velocities is not None else 0)
        state.valid = valid
        self._state_pub.send_copy(state)
        return state


class Fk:
    """Forward kinematics by ``dujd fk --config FILE``, streamed over pipes (one JSON line per
    request; the tool answers each line before reading the next, so it can be used line by
    line or in batches). The pose is the tool's in the world (the config's ``[tool]`` and
    ``[base]``), as pose commands give it and setpoints carry it."""

    def __init__(self, config: str | os.PathLike, dujd: str | os.PathLike = "dujd") -> None:
        self._proc = subprocess.Popen(
            [os.fspath(dujd), "fk", "--config", os.fspath(config)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            bufsize=1,
        )

    def forward(self, joints: Sequence[float]) -> dict:
        """FK of one joint vector: ``{"position", "rotation", "quaternion", "det"}``."""
        return self.forward_many([joints])[0]

    def forward_many(self, joint_sets: Iterable[Sequence[float]]) -> list[dict]:
        """FK of several joint vectors in one round trip."""
        assert self._proc.stdin is not None and self._proc.stdout is not None
        lines = [json.dumps({"joints": [float(v) for v in q]}) for q in joint_sets]
        if not lines:
            return []
        self._proc.stdin.write("\n".join(lines) + "\n")
        self._proc.stdin.flush()
        out = []
        for _ in lines:
            line = self._proc.stdout.readline()
            if not line:
                raise RuntimeError(f"dujd fk exited (code {self._proc.poll()})")
            result = json.loads(line)
            if "error" in result:
                raise ValueError(f"dujd fk: {result['error']}")
            out.append(result)
        return out

    def close(self) -> None:
        if self._proc.poll() is None:
            assert self._proc.stdin is not None
            self._proc.stdin.close()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        if self._proc.stdout is not None:
            self._proc.stdout.close()

    def __enter__(self) -> "Fk":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def command_delay_ns(config_path: str | os.PathLike) -> int:
    """``loop.command-delay-ms`` of a daemon config (TOML; default 2 ms), in ns."""
    import tomllib  # Python 3.11+

    with open(config_path, "rb") as f:
        cfg = tomllib.load(f)
    return round(float(cfg.get("loop", {}).get("command-delay-ms", 2.0)) * 1e6)


def path_position(commands: Sequence[PoseCommand], at_ns: int, times: Sequence[int] | None = None) -> list[float] | None:
    """The commanded path's position at ``at_ns`` (``CLOCK_MONOTONIC``), by the daemon's rule
    (``messages::path``): a cubic Hermite between the two commands around it, the tangent at each
    command the slope of the parabola through it and the two before it (the chord when there is
    only one before). A setpoint answers the path at its ``path_time_ns``. ``commands`` oldest
    first, placed at ``times`` (default: their ``stamp_ns``); ``None`` outside them."""
    t = list(times) if times is not None else [c.stamp_ns for c in commands]
    for i in range(len(commands) - 1):
        if t[i] <= at_ns < t[i + 1]:
            lo = max(0, i - 2)
            knots = [(t[j] * 1e-9, list(commands[j].position_m)) for j in range(lo, i + 2)]
            return _between(knots, at_ns * 1e-9)
    return None


def _tangent(knots: list[tuple[float, list[float]]]) -> list[float]:
    """``messages::path::tangent`` for positions: at the last knot, from up to three."""
    (tb, pb), (tc, pc) = knots[-2], knots[-1]
    h2 = tc - tb
    chord = [(c - b) / h2 for b, c in zip(pb, pc)]
    if len(knots) < 3:
        return chord
    ta, pa = knots[-3]
    h1 = tb - ta
    return [m + h2 * (m - (b - a) / h1) / (h1 + h2) for m, a, b in zip(chord, pa, pb)]


def _between(knots: list[tuple[float, list[float]]], s: float) -> list[float]:
    """``messages::path::between`` for positions: the last two knots around ``s``."""
    (ta, pa), (tb, pb) = knots[-2], knots[-1]
    h = tb - ta
    u = (s - ta) / h
    mb = _tangent(knots)
    ma = _tangent(knots[:-1]) if len(knots) >= 3 else mb
    h00, h10, h01, h11 = (1 + 2 * u) * (1 - u) ** 2, u * (1 - u) ** 2, u * u * (3 - 2 * u), u * u * (u - 1)
    return [h00 * a + h10 * h * m0 + h01 * b + h11 * h * m1 for a, b, m0, m1 in zip(pa, pb, ma, mb)]


def position_error_m(fk_result: dict, command: PoseCommand) -> float:
    """|FK position - commanded position|, m."""
    return math.dist(fk_result["position"], list(command.position_m))


def orientation_error_rad(fk_result: dict, command: PoseCommand) -> float:
    """Angle between the FK orientation and the commanded one, rad (sign of q ignored)."""
    a = fk_result["quaternion"]
    b = list(command.orientation_xyzw)
    dot = abs(sum(x * y for x, y in zip(a, b)))
    return 2.0 * math.acos(min(1.0, dot))
