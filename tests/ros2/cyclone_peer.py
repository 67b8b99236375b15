#!/usr/bin/env python3
"""A ROS 2 node that nobody here wrote the DDS of: Cyclone DDS from PyPI (``cyclonedds==11.0.1``)
speaking ROS 2's wire conventions (``rt/`` topics, ``<pkg>::msg::dds_::<Type>_`` types, CDR),
as the peer of ``dujd-ros2`` in the end-to-end tests (``tests/tests/ros2.rs``).

It plays both ROS sides of the bridge: a controller publishing ``geometry_msgs/PoseStamped``
targets, and the drive's driver publishing ``sensor_msgs/JointState`` on ``/joint_states`` (the
latest setpoint it received, as a drive that follows exactly would report). It subscribes to the
bridge's outputs (setpoint ``JointState``, ``Float64MultiArray``, the answered-pose ``Header``,
``/diagnostics``) and to ``ros_discovery_info`` (the ROS graph, in the distribution's layout).

Modes:

- ``track``: a horizontal circle around the home pose's position (FK of ``--home`` by
  ``dujd fk``), at the home orientation, radius ramped up over ``--ramp`` s. Reports the
  latency PoseStamped -> the setpoint JointState that first answers it, the setpoints' FK against
  the commanded path at their stamp less ``--delay-ms`` (the daemon's rule), the forward commands
  against the setpoints, the diagnostics and the graph entry.
- ``bad``: holds the home pose and injects ``--bad-count`` of every kind of bad input between
  good ones, then a flood, then holds again; reports what it sent and the bridge's counters from
  the last ``/diagnostics``.
- ``teleop``: MoveIt Servo's inputs. A ``geometry_msgs/TwistStamped`` spin about the base
  frame's z axis, a pause, a translation along x, a pause, then a ``control_msgs/JointJog`` of
  one joint; ``--bad-count`` of each kind of bad twist and jog between the good ones. Reports
  the setpoints' FK in each phase (how far the tool point moved while spinning, how far the
  orientation turned while translating, which joints moved while jogging) and the counters.

Prints one JSON report on stdout. Progress and errors go to stderr. No timing is asserted here.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import threading
import time
from collections import Counter

from cyclonedds.core import Policy, Qos, ReadCondition, SampleState, InstanceState, ViewState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros2_types as ros

NS = 1_000_000_000

# ROS 2's default profile, set explicitly (raw DDS defaults differ).
ROS_DEFAULT = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
# The peer's readers of the bridge's outputs: as reliable, with a deep history, so that this
# Python process, stalled for tens of ms on a loaded machine, loses nothing it would have taken.
DEEP = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(5000))
GRAPH = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal, Policy.History.KeepLast(1))


def dds(topic: str) -> str:
    """The DDS topic of a ROS topic: ``/a/b`` -> ``rt/a/b``."""
    return "rt" + topic


def stamp(ns: int) -> ros.Time:
    return ros.Time(ns // NS, ns % NS)


def stamp_ns(t: ros.Time) -> int:
    return t.sec * NS + t.nanosec


def nearest_on_polyline(p: list[float], knots: list[tuple[int, list[float]]]) -> tuple[float, float]:
    """The distance from ``p`` to the polyline through ``knots`` ((stamp ns, position), in stamp
    order) and the stamp of the nearest point (linear along each segment)."""
    best = (math.inf, float(knots[0][0]))
    for (s0, a), (s1, b) in zip(knots, knots[1:]):
        ab = [y - x for x, y in zip(a, b)]
        len2 = sum(x * x for x in ab)
        u = 0.0 if len2 == 0.0 else max(0.0, min(1.0, sum((q - x) * y for q, x, y in zip(p, a, ab)) / len2))
        d = math.dist(p, [x + u * y for x, y in zip(a, ab)])
        if d < best[0]:
            best = (d, s0 + u * (s1 - s0))
    return best


def covered(windows: list[tuple[int, int]], lo: int, hi: int) -> int:
    """How much of ``[lo, hi]`` the union of ``windows`` ((begin, end) ns) covers, ns."""
    total, reach = 0, lo
    for b, e in sorted(windows):
        b, e = max(b, reach), min(e, hi)
        if e > b:
            total += e - b
            reach = e
    return total


def percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def home_of(config: str) -> list[float]:
    """``loop.home`` of an articulated arm's config (degrees) in radians (every joint revolute)."""
    import tomllib

    with open(config, "rb") as f:
        cfg = tomllib.load(f)
    if cfg["arm"]["type"] != "articulated":
        raise SystemExit(f"{config}: not an articulated arm; give --home (rad or m per joint)")
    return [math.radians(v) for v in cfg["loop"]["home"]]


class Fk:
    """``dujd fk --config FILE`` as a child process: JSON lines in, JSON lines out."""

    def __init__(self, dujd: str, config: str) -> None:
        self.proc = subprocess.Popen([dujd, "fk", "--config", config], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)

    def many(self, joint_sets: list[list[float]]) -> list[dict]:
        out = []
        for i in range(0, len(joint_sets), 500):
            chunk = joint_sets[i : i + 500]
            self.proc.stdin.write("".join(json.dumps({"joints": q}) + "\n" for q in chunk))
            self.proc.stdin.flush()
            for _ in chunk:
                line = self.proc.stdout.readline()
                if not line:
                    raise RuntimeError(f"dujd fk exited ({self.proc.poll()})")
                out.append(json.loads(line))
        return out

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=10)


class Receiver(threading.Thread):
    """Takes every sample of the bridge's outputs as it arrives (a WaitSet, not a poll), with the
    receive time on the system clock (ROS time), into lists the main thread reads afterwards."""

    def __init__(self, dp: DomainParticipant, readers: dict[str, DataReader]) -> None:
        super().__init__(daemon=True)
        self.readers = readers
        self.got: dict[str, list] = {k: [] for k in readers}
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.ws = WaitSet(dp)
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        for r in readers.values():
            self.ws.attach(ReadCondition(r, mask))

    def run(self) -> None:
        while not self.stop.is_set():
            self.ws.wait(duration(milliseconds=50))
            # The setpoints first: an answered header is written right after its setpoint.
            for key, reader in self.readers.items():
                samples = reader.take(N=256)
                if samples:
                    t = time.time_ns()
                    with self.lock:
                        self.got[key].extend((t, s) for s in samples)

    def snapshot(self, key: str) -> list:
        with self.lock:
            return list(self.got[key])

    def latest(self, key: str):
        with self.lock:
            return self.got[key][-1] if self.got[key] else None


class Peer:
    def __init__(self, a: argparse.Namespace) -> None:
        self.a = a
        self.joint_names = a.joint_names.split(",")
        self.home = [float(v) for v in a.home.split(",")] if a.home else home_of(a.config)
        self.dp = DomainParticipant(a.domain)
        pose_topic = Topic(self.dp, dds(a.pose_topic), ros.PoseStamped, qos=ROS_DEFAULT)
        self.pose_writer = DataWriter(self.dp, pose_topic, qos=ROS_DEFAULT)
        state_topic = Topic(self.dp, dds(a.joint_states_topic), ros.JointState, qos=ROS_DEFAULT)
        self.state_writer = DataWriter(self.dp, state_topic, qos=ROS_DEFAULT)
        if a.mode == "teleop":
            twist_topic = Topic(self.dp, dds(a.twist_topic), ros.TwistStamped, qos=ROS_DEFAULT)
            self.twist_writer = DataWriter(self.dp, twist_topic, qos=ROS_DEFAULT)
            jog_topic = Topic(self.dp, dds(a.jog_topic), ros.JointJog, qos=ROS_DEFAULT)
            self.jog_writer = DataWriter(self.dp, jog_topic, qos=ROS_DEFAULT)
        readers = {
            "setpoints": DataReader(self.dp, Topic(self.dp, dds(a.setpoint_topic), ros.JointState, qos=ROS_DEFAULT), qos=DEEP),
            "answered": DataReader(self.dp, Topic(self.dp, dds(a.answered_topic), ros.Header, qos=ROS_DEFAULT), qos=DEEP),
            "forward": DataReader(self.dp, Topic(self.dp, dds(a.forward_topic), ros.Float64MultiArray, qos=ROS_DEFAULT), qos=DEEP),
            "diagnostics": DataReader(self.dp, Topic(self.dp, dds(a.diagnostics_topic), ros.DiagnosticArray, qos=ROS_DEFAULT), qos=DEEP),
        }
        pei, self.gid_bytes = ros.participant_entities_info(a.distro)
        readers["graph"] = DataReader(self.dp, Topic(self.dp, "ros_discovery_info", pei, qos=GRAPH), qos=GRAPH)
        self.rx = Receiver(self.dp, readers)
        self.fk = Fk(a.dujd, a.config)
        home = self.fk.many([self.home])[0]
        self.center = home["position"]
        self.orientation = home["quaternion"]  # [x, y, z, w]
        self.sent: list[tuple[int, list[float]]] = []  # (stamp ns, position) of every good pose, in order
        self.sent_stamps: set[int] = set()
        self.gaps: list[tuple[int, int]] = []  # (stamp ns, gap ns) where this peer sent nothing for long
        self.states_published = 0

    # --- what the peer sends -----------------------------------------------------------------

    def pose(self, position, now_ns: int, *, frame=None, orientation=None, t=None) -> ros.PoseStamped:
        q = orientation or self.orientation
        return ros.PoseStamped(
            ros.Header(t if t is not None else stamp(now_ns), frame if frame is not None else self.a.frame),
            ros.Pose(ros.Point(*position), ros.Quaternion(*q)),
        )

    def send_good(self, position, now_ns: int) -> None:
        if self.sent and now_ns - self.sent[-1][0] > (self.a.delay_ms + 30) * 1_000_000:
            self.gaps.append((now_ns, now_ns - self.sent[-1][0]))
        self.pose_writer.write(self.pose(position, now_ns))
        self.sent.append((now_ns, list(position)))
        self.sent_stamps.add(now_ns)

    def drive_state(self, now_ns: int, *, names=None, positions=None) -> ros.JointState:
        latest = self.rx.latest("setpoints")
        if latest is None:
            q, v = self.home, []
        else:
            by_name = dict(zip(latest[1].name, zip(latest[1].position, latest[1].velocity)))
            q = [by_name[n][0] for n in self.joint_names]
            v = [by_name[n][1] for n in self.joint_names]
        return ros.JointState(
            ros.Header(stamp(now_ns), ""),
            names if names is not None else self.joint_names,
            positions if positions is not None else q,
            v if positions is None and names is None else [],
            [],
        )

    def publish_state(self, now_ns: int) -> None:
        self.state_writer.write(self.drive_state(now_ns))
        self.states_published += 1

    def start(self) -> int:
        """Drives (publishes the joint state) until the first setpoint arrives; returns the
        ROS time of that moment, ns."""
        self.rx.start()
        deadline = time.monotonic() + self.a.wait
        while self.rx.latest("setpoints") is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no setpoint on {self.a.setpoint_topic} within {self.a.wait} s")
            self.publish_state(time.time_ns())
            time.sleep(0.004)
        return time.time_ns()

    def circle(self, t: float) -> list[float]:
        a = self.a
        r = a.radius * min(1.0, t / a.ramp) if a.ramp > 0 else a.radius
        phase = 2.0 * math.pi * t / a.period
        c = self.center
        return [c[0] + r * math.cos(phase), c[1] + r * math.sin(phase), c[2]]

    def paced(self, seconds: float, each, done=None) -> None:
        """Calls ``each(now_ns, i)`` every 2 ms for ``seconds`` (or until ``done()``), on
        absolute deadlines (a late wake-up skips, never bursts)."""
        period = 0.002
        start = time.monotonic()
        next_t = start
        i = 0
        while True:
            now = time.monotonic()
            if now - start >= seconds or (done is not None and done()):
                return
            each(time.time_ns(), i)
            i += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()

    # --- the modes ---------------------------------------------------------------------------

    def track(self) -> dict:
        a = self.a
        t0 = self.start()
        pose_every = max(1, round(500 / a.rate_hz))
        state_every = max(1, round(500 / a.drive_rate_hz))

        def each(now_ns: int, i: int) -> None:
            if i % pose_every == 0:
                self.send_good(self.circle((now_ns - t0) / NS), now_ns)
            if i % state_every == 0:
                self.publish_state(now_ns)

        self.paced(a.duration, each)
        time.sleep(0.3)
        self.rx.stop.set()
        self.rx.join()
        report = {"mode": "track", "commands": len(self.sent), "peer_gaps_ms": [g / 1e6 for _, g in self.gaps]}
        report.update(self.outputs(t0))
        return report

    def bad(self) -> dict:
        a = self.a
        # Another participant of this process declares PoseStamped differently (its header
        # only): its samples reach the bridge's reader and do not decode.
        dp_other = DomainParticipant(a.domain)
        truncated_topic = Topic(dp_other, dds(a.pose_topic), ros.TruncatedPoseStamped, qos=ROS_DEFAULT)
        truncated_writer = DataWriter(dp_other, truncated_topic, qos=ROS_DEFAULT)
        self.start()
        hold = list(self.center)
        k = a.bad_count
        pose_kinds = [
            "wrong-frame",
            "non-finite",
            "non-unit-quaternion",
            "stamp-too-old",
            "stamp-in-future",
            "malformed-stamp",
            "stamp-out-of-order",
            "undecodable",
        ]
        state_kinds = ["joint-names", "joint-count", "joint-non-finite"]
        schedule = [kind for _ in range(k) for kind in pose_kinds + state_kinds]
        sent_bad = Counter()

        def inject(kind: str, now_ns: int) -> None:
            if kind == "wrong-frame":
                self.pose_writer.write(self.pose(hold, now_ns, frame="map"))
            elif kind == "non-finite":
                self.pose_writer.write(self.pose([math.nan, hold[1], hold[2]], now_ns))
            elif kind == "non-unit-quaternion":
                self.pose_writer.write(self.pose(hold, now_ns, orientation=[0.0, 0.0, 0.0, 0.9]))
            elif kind == "stamp-too-old":
                self.pose_writer.write(self.pose(hold, now_ns, t=stamp(now_ns - NS)))
            elif kind == "stamp-in-future":
                self.pose_writer.write(self.pose(hold, now_ns, t=stamp(now_ns + NS)))
            elif kind == "malformed-stamp":
                self.pose_writer.write(self.pose(hold, now_ns, t=ros.Time(now_ns // NS, 1_500_000_000)))
            elif kind == "stamp-out-of-order":
                # Right after a good pose: 1 ms before it.
                self.pose_writer.write(self.pose(hold, now_ns, t=stamp(self.sent[-1][0] - 1_000_000)))
            elif kind == "undecodable":
                truncated_writer.write(ros.TruncatedPoseStamped(ros.Header(stamp(now_ns), self.a.frame)))
            elif kind == "joint-names":
                renamed = self.joint_names[:5] + ["not_a_joint"]
                self.state_writer.write(self.drive_state(now_ns, names=renamed, positions=self.home))
            elif kind == "joint-count":
                self.state_writer.write(self.drive_state(now_ns, names=self.joint_names[:5], positions=self.home[:5]))
            elif kind == "joint-non-finite":
                self.state_writer.write(self.drive_state(now_ns, names=self.joint_names, positions=[math.nan] + self.home[1:]))
            sent_bad[kind] += 1

        def each(now_ns: int, i: int, injecting: bool) -> None:
            if i % 5 == 0:
                self.send_good(hold, now_ns)
            elif i % 5 == 2 and injecting and schedule:
                inject(schedule.pop(0), now_ns)
            if i % 2 == 1:
                self.publish_state(now_ns)

        def holding(now_ns: int, i: int) -> None:
            each(now_ns, i, False)

        self.paced(1.0, holding)
        self.paced(len(schedule) * 0.1 + 5.0, lambda n, i: each(n, i, True), done=lambda: not schedule)
        # The flood: valid poses as fast as this process can write them.
        flood_start = time.monotonic()
        flood = 0
        while time.monotonic() - flood_start < a.flood_s:
            self.send_good(hold, time.time_ns())
            flood += 1
        flood_end = time.time_ns()
        answered_before = len(self.rx.snapshot("answered"))
        # Holding again, commanding and driving: the last /diagnostics of this hold carries the
        # bridge's counters after everything bad arrived, and the loop as it follows again.
        self.paced(2.0, holding)
        hold_end = time.time_ns()
        time.sleep(0.2)
        self.rx.stop.set()
        self.rx.join()
        report = {
            "mode": "bad",
            "sent_bad": dict(sent_bad),
            "flood_sent": flood,
            "flood_s": a.flood_s,
            "answered_after_flood": len(self.rx.snapshot("answered")) - answered_before,
        }
        report.update(self.outputs(None, diagnostics_until=hold_end, modes_after=flood_end))
        return report

    def teleop(self) -> dict:
        a = self.a
        self.start()
        k = a.bad_count
        spin = [0.0, 0.0, a.spin_rad_s]  # the bad twists go between the translation's
        translation = [a.translate_m_s, 0.0, 0.0]
        jogged = self.joint_names[a.jog_joint]
        sent_bad = Counter()
        phases: dict[str, tuple[int, int]] = {}

        def twist(now_ns: int, linear, angular, frame=None) -> ros.TwistStamped:
            return ros.TwistStamped(
                ros.Header(stamp(now_ns), frame if frame is not None else a.frame),
                ros.Twist(ros.Vector3(*linear), ros.Vector3(*angular)),
            )

        def jog(now_ns: int, names, velocities, displacements=()) -> ros.JointJog:
            return ros.JointJog(ros.Header(stamp(now_ns), ""), list(names), list(displacements), list(velocities), 0.0)

        bad_twists = {
            "twist-wrong-frame": lambda n: twist(n, translation, [0.0] * 3, frame="map"),
            "twist-non-finite": lambda n: twist(n, [math.nan, 0.0, 0.0], [0.0] * 3),
        }
        bad_jogs = {
            "jog-unknown-joint": lambda n: jog(n, ["not_a_joint"], [a.jog_rad_s]),
            "jog-joint-twice": lambda n: jog(n, [jogged, jogged], [a.jog_rad_s, a.jog_rad_s]),
            "jog-non-finite": lambda n: jog(n, [jogged], [math.inf]),
            "jog-displacements": lambda n: jog(n, [jogged], [a.jog_rad_s], displacements=[0.1]),
            "jog-count": lambda n: jog(n, [jogged], []),
        }

        def phase(name: str, seconds: float, good, bad: dict | None = None) -> None:
            """``good(now_ns)`` at 100 Hz (None: nothing) and the drive at 250 Hz for ``seconds``;
            ``bad``'s kinds, ``k`` of each, in turn between the good ones."""
            schedule = [kind for _ in range(k) for kind in (bad or {})]

            def each(now_ns: int, i: int) -> None:
                if good is not None and i % 5 == 0:
                    good(now_ns)
                elif i % 5 == 2 and schedule:
                    kind = schedule.pop(0)
                    msg = bad[kind](now_ns)
                    (self.twist_writer if isinstance(msg, ros.TwistStamped) else self.jog_writer).write(msg)
                    sent_bad[kind] += 1
                if i % 2 == 1:
                    self.publish_state(now_ns)

            t0 = time.time_ns()
            self.paced(seconds, each)
            phases[name] = (t0, time.time_ns())

        phase("settle", 0.3, None)
        phase("spin", a.phase_s, lambda n: self.twist_writer.write(twist(n, [0.0] * 3, spin)))
        phase("pause", a.pause_s, None)
        phase("translate", a.phase_s, lambda n: self.twist_writer.write(twist(n, translation, [0.0] * 3)), bad_twists)
        phase("pause2", a.pause_s, None)
        phase("jog", a.phase_s, lambda n: self.jog_writer.write(jog(n, [jogged], [a.jog_rad_s])), bad_jogs)
        phase("rest", a.pause_s, None)
        time.sleep(0.3)
        self.rx.stop.set()
        self.rx.join()

        setpoints = self.rx.snapshot("setpoints")

        def window(start: str, end: str) -> list[list[float]]:
            """The setpoints' positions (q1..q6) stamped from phase ``start``'s beginning to
            phase ``end``'s (the motion and its stop)."""
            b, e = phases[start][0], phases[end][1]
            by_name = lambda js: dict(zip(js.name, js.position))
            return [[by_name(js)[n] for n in self.joint_names] for _, js in setpoints if b <= stamp_ns(js.header.stamp) <= e]

        def angle(q0, q1) -> float:
            return 2.0 * math.acos(min(1.0, abs(sum(x * y for x, y in zip(q0, q1)))))

        report: dict = {"mode": "teleop", "sent_bad": dict(sent_bad), "phases_s": {n: round((e - b) / NS, 3) for n, (b, e) in phases.items()}}
        spin_q = window("spin", "pause")
        spin_fk = self.fk.many(spin_q)
        p0, q0 = spin_fk[0]["position"], spin_fk[0]["quaternion"]
        report["spin"] = {
            "setpoints": len(spin_fk),
            "tool_point_moved_m": max(math.dist(p0, r["position"]) for r in spin_fk),
            "turned_rad": max(angle(q0, r["quaternion"]) for r in spin_fk),
        }
        tr_fk = self.fk.many(window("translate", "pause2"))
        p0, q0 = tr_fk[0]["position"], tr_fk[0]["quaternion"]
        report["translate"] = {
            "setpoints": len(tr_fk),
            "along_x_m": max(r["position"][0] - p0[0] for r in tr_fk),
            "off_axis_m": max(math.hypot(r["position"][1] - p0[1], r["position"][2] - p0[2]) for r in tr_fk),
            "turned_rad": max(angle(q0, r["quaternion"]) for r in tr_fk),
        }
        jog_q = window("jog", "rest")
        report["jog"] = {
            "setpoints": len(jog_q),
            "joint": jogged,
            "jogged_moved_rad": max(abs(q[a.jog_joint] - jog_q[0][a.jog_joint]) for q in jog_q),
            "others_moved_rad": max(abs(q[i] - jog_q[0][i]) for q in jog_q for i in range(6) if i != a.jog_joint),
        }
        report.update(self.outputs(None))
        return report

    # --- what came back ----------------------------------------------------------------------

    def outputs(self, t0: int | None, diagnostics_until: int | None = None, modes_after: int | None = None) -> dict:
        a = self.a
        setpoints = self.rx.snapshot("setpoints")
        answered = self.rx.snapshot("answered")
        forward = self.rx.snapshot("forward")
        diags = [(t, d) for t, d in self.rx.snapshot("diagnostics") if diagnostics_until is None or t <= diagnostics_until]
        out: dict = {"setpoints": len(setpoints), "answered": len(answered), "forward": len(forward), "drive_states": self.states_published}

        # Names and order as configured.
        out["setpoint_names_ok"] = all(list(s.name) == self.joint_names for _, s in setpoints)
        # Every forward command is one of the setpoints' positions, in q1..q6 order.
        positions = {tuple(s.position) for _, s in setpoints}
        out["forward_matching_a_setpoint"] = sum(1 for _, f in forward if len(f.data) == 6 and tuple(f.data) in positions)

        # Latency: PoseStamped stamp -> the setpoint JointState that first answered it (the last
        # one received before the answered header, which the bridge writes right after it).
        lat_js, lat_echo = [], []
        # Poses answered later than the daemon's delay (plus a 30 ms allowance): the pose reached
        # the daemon after its time on the path (a stall of the peer's send, the bridge or the
        # daemon), so the daemon went on from the poses it had; judged as the peer's own gaps.
        late = []
        seen = set()
        si = 0
        last_js_t = None
        for t_echo, h in answered:
            while si < len(setpoints) and setpoints[si][0] <= t_echo:
                last_js_t = setpoints[si][0]
                si += 1
            s = stamp_ns(h.stamp)
            if s in self.sent_stamps and s not in seen and h.frame_id == a.frame:
                seen.add(s)
                lat_echo.append((t_echo - s) / 1e3)
                if t_echo - s > (a.delay_ms + 30) * 1_000_000:
                    late.append((t_echo, t_echo - s))
                if last_js_t is not None:
                    lat_js.append((last_js_t - s) / 1e3)
        out["latency"] = {
            "samples": len(lat_js),
            "p50_us": percentile(lat_js, 0.5),
            "p99_us": percentile(lat_js, 0.99),
            "max_us": max(lat_js) if lat_js else None,
            "answered_header_p50_us": percentile(lat_echo, 0.5),
            "answered_header_p99_us": percentile(lat_echo, 0.99),
        }
        out["late_answers"] = len(late)
        out["answered_unknown"] = sum(1 for _, h in answered if stamp_ns(h.stamp) not in self.sent_stamps)

        # Gaps in the setpoint stream as received (the bridge or the daemon away).
        out["setpoint_gaps_ms"] = [
            round((b[0] - a_[0]) / 1e6, 1) for a_, b in zip(setpoints, setpoints[1:]) if b[0] - a_[0] > 100_000_000
        ]
        if t0 is not None:
            out["fk"] = self.fk_check(setpoints, t0, late)

        loops, bridges = [], []
        for t, d in diags:
            for st in d.status:
                entry = {
                    "t_s": round((t - (t0 or diags[0][0])) / NS, 3),
                    "t_ns": t,
                    "level": st.level,
                    "message": st.message,
                    "values": {kv.key: kv.value for kv in st.values},
                }
                if st.name.endswith(" loop"):
                    loops.append(entry)
                elif st.name.endswith(" bridge"):
                    bridges.append(entry)
        out["diagnostics"] = {
            "received": len(diags),
            "loop_levels": dict(Counter(e["level"] for e in loops)),
            "loop_modes": dict(Counter(e["values"].get("mode", e["message"]) for e in loops)),
            "loop_modes_after": dict(
                Counter(e["values"].get("mode", e["message"]) for e in loops if modes_after is not None and e["t_ns"] >= modes_after)
            ),
            "first_loop": loops[0] if loops else None,
            "last_loop": loops[-1] if loops else None,
            "max_stale_ticks": max((int(e["values"].get("stale_ticks", 0)) for e in loops), default=0),
            "last_bridge": bridges[-1] if bridges else None,
            "bridge_levels": dict(Counter(e["level"] for e in bridges)),
            "names": sorted({st.name for _, d in diags for st in d.status}),
        }
        out["graph"] = self.graph()
        self.fk.close()
        return out

    def fk_check(self, setpoints: list, t0: int, late: list) -> dict:
        """Each setpoint's FK against the commanded path: its distance to the polyline of every
        pose sent, judged after the ramp plus a second, and not within 2 s after a silence of this
        peer or of the setpoint stream, or after a pose answered later than the delay (``late``:
        answer time, latency; the pose reached the daemon after its time on the path). The path's time is not on the wire (a JointState carries
        the setpoint's stamp only), and the daemon's path time and stamps lag real time after the
        host loses the CPU, by as much as the stalls add up to on a loaded machine (README "Host
        stalls"), and its delay grows with a late controller: so the check is where on the path,
        and ``lag_*`` says how far behind the stamp less the delay the nearest point was (of the
        laps of the circle, the one nearest in time). How soon a pose is answered is the
        latency's check.

        What the windows take out is reported, for the test to bound (a run where every pose was
        answered late would otherwise pass on nothing judged): ``excluded`` of the ``eligible``
        setpoints (those after the settling time with a pose sent before their path time),
        ``excluded_share`` their ratio, ``excluded_time_share`` the share of the time from the
        settling time to the last setpoint that the windows cover, and the windows by cause."""
        a = self.a
        delay = a.delay_ms * 1_000_000
        settle_from = t0 + int((a.ramp + 1.0) * NS)
        causes = Counter(peer_gap=len(self.gaps), late_answer=len(late))
        excluded = [(t - g, t + 2 * NS) for t, g in self.gaps + late]
        prev = None
        for t, s in setpoints:
            if prev is not None and t - prev > 100_000_000:
                excluded.append((prev, t + 2 * NS))
                causes["setpoint_gap"] += 1
            prev = t
        sent = self.sent
        stamps = [s for s, _ in sent]
        judged = []
        eligible = 0
        import bisect

        for i, (t_recv, sp) in enumerate(setpoints):
            if i % 2:
                continue  # every other one: enough, and dujd fk's time stays small
            at = stamp_ns(sp.header.stamp) - delay
            if at < settle_from or bisect.bisect_right(stamps, at) == 0:
                continue
            eligible += 1
            if any(b <= stamp_ns(sp.header.stamp) <= e for b, e in excluded):
                continue
            judged.append((at, list(sp.position)))
        end = stamp_ns(setpoints[-1][1].header.stamp) if setpoints else settle_from
        excluded_time_share = covered(excluded, settle_from, end) / (end - settle_from) if end > settle_from else None
        excluded_share = (eligible - len(judged)) / eligible if eligible else None
        print(
            f"fk: {len(judged)} of {eligible} setpoints after the settling time judged; excluded "
            f"{eligible - len(judged)} ({'-' if excluded_share is None else f'{100 * excluded_share:.1f}'} %), "
            f"the windows cover {'-' if excluded_time_share is None else f'{100 * excluded_time_share:.1f}'} % "
            f"of the time ({dict(causes)})",
            file=sys.stderr,
        )
        results = self.fk.many([q for _, q in judged])
        knots = [p for _, p in sent]
        step = max((math.dist(a, b) for a, b in zip(knots, knots[1:])), default=0.0)
        pos_err, lags = [], []
        for (at, _), r in zip(judged, results):
            p = r["position"]
            to_knot = [math.dist(p, k) for k in knots]
            near = min(to_knot) + step
            found = [nearest_on_polyline(p, sent[max(0, i - 1) : i + 2]) for i, d in enumerate(to_knot) if d <= near]
            d_min = min(d for d, _ in found)
            # Of the laps that pass as near (within 1 µm), the one nearest in time.
            t_near = min((t for d, t in found if d <= d_min + 1e-6), key=lambda t: abs(at - t))
            pos_err.append(d_min)
            lags.append((at - t_near) / 1e6)
        ori_err = [2.0 * math.acos(min(1.0, abs(sum(x * y for x, y in zip(r["quaternion"], self.orientation))))) for r in results]
        return {
            "judged": len(pos_err),
            "median_m": percentile(pos_err, 0.5),
            "p99_m": percentile(pos_err, 0.99),
            "worst_m": max(pos_err) if pos_err else None,
            "orientation_worst_rad": max(ori_err) if ori_err else None,
            "lag_p50_ms": percentile(lags, 0.5),
            "lag_p95_ms": percentile(lags, 0.95),
            "eligible": eligible,
            "excluded": eligible - len(judged),
            "excluded_share": excluded_share,
            "excluded_time_share": excluded_time_share,
            "excluded_windows": len(excluded),
            "excluded_windows_by_cause": dict(causes),
        }

    def graph(self) -> dict:
        """The bridge's node as the ROS graph showed it during the run (``ros2 node list`` reads
        the same topic), decoded with this distribution's GID layout."""
        ns, name = self.a.bridge_node.rsplit("/", 1)
        ns = ns or "/"
        infos = self.rx.snapshot("graph")
        for _, info in reversed(infos):
            for node in info.node_entities_info_seq:
                if node.node_namespace == ns and node.node_name == name:
                    return {
                        "found": True,
                        "gid_bytes": self.gid_bytes,
                        "readers": len(node.reader_gid_seq),
                        "writers": len(node.writer_gid_seq),
                        "participant_gid": bytes(info.gid.data).hex(),
                        "samples": len(infos),
                    }
        return {"found": False, "gid_bytes": self.gid_bytes, "samples": len(infos)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("mode", choices=["track", "bad", "teleop"])
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--pose-topic", required=True)
    p.add_argument("--setpoint-topic", required=True)
    p.add_argument("--forward-topic", required=True)
    p.add_argument("--answered-topic", required=True)
    p.add_argument("--diagnostics-topic", default="/diagnostics")
    p.add_argument("--joint-states-topic", default="/joint_states")
    p.add_argument("--twist-topic", default="/delta_twist_cmds")
    p.add_argument("--jog-topic", default="/delta_joint_cmds")
    p.add_argument("--bridge-node", required=True, help="the bridge's node, /namespace/name")
    p.add_argument("--distro", choices=["humble", "jazzy"], default="jazzy")
    p.add_argument("--frame", default="base_link")
    p.add_argument("--joint-names", required=True, help="q1..q6, comma-separated")
    p.add_argument("--home", help="the start posture, rad (m), comma-separated (default: loop.home of an articulated --config)")
    p.add_argument("--dujd", required=True, help="the dujd binary (for dujd fk)")
    p.add_argument("--config", required=True, help="the daemon's config (for dujd fk)")
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--rate-hz", type=float, default=100.0)
    p.add_argument("--drive-rate-hz", type=float, default=250.0)
    p.add_argument("--radius", type=float, default=0.05)
    p.add_argument("--period", type=float, default=4.0)
    p.add_argument("--ramp", type=float, default=1.0)
    p.add_argument("--delay-ms", type=float, default=15.0, help="the daemon's loop.command-delay-ms")
    p.add_argument("--wait", type=float, default=30.0)
    p.add_argument("--bad-count", type=int, default=10)
    p.add_argument("--flood-s", type=float, default=0.5)
    p.add_argument("--phase-s", type=float, default=1.5, help="teleop: how long each motion is commanded")
    p.add_argument("--pause-s", type=float, default=0.6, help="teleop: the pause after each (the daemon stops and rests)")
    p.add_argument("--spin-rad-s", type=float, default=0.3)
    p.add_argument("--translate-m-s", type=float, default=0.04)
    p.add_argument("--jog-joint", type=int, default=2, help="teleop: the joint jogged, 0-5")
    p.add_argument("--jog-rad-s", type=float, default=0.2)
    a = p.parse_args(argv)
    sys.setswitchinterval(0.0005)  # the receiver thread gets the interpreter within 0.5 ms
    peer = Peer(a)
    report = {"track": peer.track, "bad": peer.bad, "teleop": peer.teleop}[a.mode]()
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
