"""The README's ``ros2 topic pub`` lines, checked without ROS: each line of the "ROS 2" section
is parsed as ``ros2 topic pub`` parses it (its options, the topic, the type, and the values as
YAML, with PyYAML's ``safe_load`` as ros2cli uses it), the message is built from the YAML on
the Cyclone DDS types of ``tests/ros2/ros2_types.py`` (unset fields take ROS's defaults, as
rosidl's do), and published, on ROS 2's DDS conventions, to a real ``dujd-ros2`` bridge in
front of a real daemon, both with the shipped configs (``config/ros2/articulated-fts.toml``
on a DDS domain of its own). The test then asserts from the bridge's ``/diagnostics`` that the
bridge forwarded the messages of every line to the daemon (its ``forwarded.<input>`` counter),
and that it refused none.

What is not checked: ``ros2`` itself (no ROS on this machine), so not its option parsing beyond
``--once``, ``-r`` and ``-t``, nor its QoS defaults (the test sets ROS 2's default profile).
"""

from __future__ import annotations

import dataclasses
import math
import os
import shlex
import subprocess
import sys
import time
import typing
import uuid
from pathlib import Path

import pytest
import yaml

from conftest import REPO, stop_process

sys.path.insert(0, str(REPO / "tests" / "ros2"))

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

import ros2_types as ros  # noqa: E402

README = REPO / "README.md"
BRIDGE_CONFIG = REPO / "config" / "ros2" / "articulated-fts.toml"
ROS_DEFAULT = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile, Policy.History.KeepLast(10))
# The ROS type of each line -> the Cyclone type and the bridge's input counter.
TYPES = {
    "geometry_msgs/msg/PoseStamped": (ros.PoseStamped, "pose_target"),
    "geometry_msgs/msg/TwistStamped": (ros.TwistStamped, "twist"),
    "control_msgs/msg/JointJog": (ros.JointJog, "joint_jog"),
    "sensor_msgs/msg/JointState": (ros.JointState, "joint_states"),
}


def readme_pub_lines(text: str) -> list[str]:
    """Every ``ros2 topic pub`` command of the README's "ROS 2" section, continuation lines
    joined."""
    section = text.split("\n## ROS 2", 1)[1].split("\n## ", 1)[0]
    joined = section.replace("\\\n", " ")
    return [line.strip() for line in joined.splitlines() if line.strip().startswith("ros2 topic pub ")]


@dataclasses.dataclass
class Pub:
    """One ``ros2 topic pub`` line: ``ros2 topic pub [--once | -r HZ | -t N] TOPIC TYPE VALUES``."""

    line: str
    topic: str
    type_name: str
    values: dict
    once: bool
    rate_hz: float
    times: int | None


def parse_pub(line: str) -> Pub:
    words = shlex.split(line)
    assert words[:3] == ["ros2", "topic", "pub"], line
    args, once, rate, times = words[3:], False, 1.0, None
    positional = []
    i = 0
    while i < len(args):
        w = args[i]
        if w == "--once":
            once = True
        elif w in ("-r", "--rate"):
            rate, i = float(args[i + 1]), i + 1
        elif w in ("-t", "--times"):
            times, i = int(args[i + 1]), i + 1
        elif w.startswith("-"):
            raise AssertionError(f"an option this test does not know: {w} in {line}")
        else:
            positional.append(w)
        i += 1
    assert len(positional) == 3, f"expected TOPIC TYPE VALUES: {line}"
    topic, type_name, values = positional
    parsed = yaml.safe_load(values)
    assert isinstance(parsed, dict), f"the values are not a YAML mapping: {values}"
    return Pub(line, topic, type_name, parsed, once, rate, times)


def ros_default(t):
    """rosidl's default of a field of type ``t``: zeros, empty strings and sequences, nested
    messages of defaults (a ``Quaternion``'s too: rosidl's is ``w = 1``)."""
    if t is ros.Quaternion:
        return ros.Quaternion(0.0, 0.0, 0.0, 1.0)
    if dataclasses.is_dataclass(t):
        return build(t, {})
    if t is str:
        return ""
    origin = getattr(t, "__origin__", None) or typing.get_origin(t)
    if origin is not None or "sequence" in repr(t):
        return []
    return 0


def build(cls, values: dict):
    """A ``cls`` message from YAML ``values`` (a mapping of some of its fields), the others at
    their defaults; an unknown field fails, as ``ros2 topic pub`` does."""
    hints = typing.get_type_hints(cls, include_extras=False)
    unknown = set(values) - set(hints)
    assert not unknown, f"{cls.__name__} has no field {sorted(unknown)}"
    fields = {}
    for name, t in hints.items():
        if name not in values:
            fields[name] = ros_default(t)
        elif dataclasses.is_dataclass(t):
            fields[name] = build(t, values[name])
        elif isinstance(values[name], list):
            fields[name] = list(values[name])
        elif t is str:
            fields[name] = str(values[name])
        else:
            fields[name] = values[name]
    return cls(**fields)


def test_the_readme_lines_parse_into_the_types_the_bridge_takes():
    pubs = [parse_pub(line) for line in readme_pub_lines(README.read_text())]
    assert sorted({p.type_name for p in pubs}) == sorted(TYPES), [p.line for p in pubs]
    for p in pubs:
        cls, _ = TYPES[p.type_name]
        msg = build(cls, p.values)
        assert isinstance(msg, cls)
        # Every number given is finite (a NaN in the README would be refused).
        assert all(math.isfinite(v) for v in numbers(p.values)), p.line


def numbers(v) -> list[float]:
    if isinstance(v, dict):
        return [x for item in v.values() for x in numbers(item)]
    if isinstance(v, list):
        return [x for item in v for x in numbers(item)]
    return [float(v)] if isinstance(v, (int, float)) and not isinstance(v, bool) else []


class Proc:
    def __init__(self, name: str, argv: list[str], tmp: Path) -> None:
        self.name = name
        self.log = tmp / f"{name}.stderr"
        self._f = open(self.log, "wb")
        self.proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.DEVNULL, stderr=self._f)

    def stderr(self) -> str:
        if not self._f.closed:
            self._f.flush()
        return self.log.read_text(errors="replace")

    def wait_for(self, needle: str, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while needle not in self.stderr():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"{self.name} did not print {needle!r}:\n{self.stderr()}")
            time.sleep(0.05)

    def stop(self) -> None:
        stop_process(self.proc, timeout=10)
        self._f.close()


@pytest.fixture
def bridge_bin() -> Path:
    path = Path(os.environ.get("DUJD_ROS2_BIN", REPO / "target" / "debug" / "dujd-ros2"))
    if not path.is_file():
        subprocess.run(["cargo", "build", "-q", "-p", "dujd-ros2"], cwd=REPO, check=True)
    return path


def test_each_readme_ros2_topic_pub_line_is_taken_by_a_running_bridge(dujd_bin, bridge_bin, tmp_path):
    pubs = [parse_pub(line) for line in readme_pub_lines(README.read_text())]
    tag = f"pyros{os.getpid()}_{uuid.uuid4().hex[:6]}"
    domain = 201 + os.getpid() % 30
    daemon = Proc(
        "dujd",
        [str(dujd_bin), "run", "--config", "config/articulated-fts.toml", "--start-from", "state",
         "--service-prefix", tag, "--iceoryx-prefix", f"{tag}_", "--duration", "40"],
        tmp_path,
    )
    bridge = None
    try:
        daemon.wait_for("dujd articulated-fts on", 30)
        bridge = start_bridge(bridge_bin, tag, domain, tmp_path)
        forwarded = publish_each_and_read_the_counters(pubs, domain)
    finally:
        if bridge is not None:
            bridge.stop()
        daemon.stop()
    logs = f"\n--- bridge:\n{bridge.stderr() if bridge else ''}\n--- dujd:\n{daemon.stderr()}"
    for p in pubs:
        got = forwarded[p.line]
        assert got["forwarded"] == got["sent"] >= 1, f"{p.line}: {got}{logs}"
        assert got["rejected"] == 0, f"{p.line}: {got}{logs}"


def test_without_a_daemon_the_bridge_counts_each_line_undelivered_not_forwarded(bridge_bin, tmp_path):
    """No daemon subscribed (not started, or restarting): what passes the bridge's checks reaches
    nobody, and the diagnostics say so rather than counting it forwarded."""
    pubs = [parse_pub(line) for line in readme_pub_lines(README.read_text())]
    tag = f"pyros{os.getpid()}_{uuid.uuid4().hex[:6]}"
    domain = 171 + os.getpid() % 30
    bridge = start_bridge(bridge_bin, tag, domain, tmp_path)
    try:
        counted = publish_each_and_read_the_counters(pubs, domain)
    finally:
        bridge.stop()
    logs = f"\n--- bridge:\n{bridge.stderr()}"
    for p in pubs:
        got = counted[p.line]
        assert got["undelivered"] == got["sent"] >= 1, f"{p.line}: {got}{logs}"
        assert got["forwarded"] == got["rejected"] == 0, f"{p.line}: {got}{logs}"
    assert "no daemon is subscribed to pose_command" in bridge.stderr(), logs


def start_bridge(bridge_bin: Path, tag: str, domain: int, tmp_path: Path) -> Proc:
    """The bridge on the shipped config, its services under ``tag``, started and ready."""
    bridge = Proc(
        "dujd-ros2",
        [str(bridge_bin), "run", "--config", str(BRIDGE_CONFIG), "--service-prefix", tag,
         "--iceoryx-prefix", f"{tag}_", "--domain-id", str(domain), "--duration", "35"],
        tmp_path,
    )
    bridge.wait_for("dujd-ros2 articulated-fts on DDS domain", 30)
    return bridge


def publish_each_and_read_the_counters(pubs: list[Pub], domain: int) -> dict:
    """Publishes each line as ``ros2 topic pub`` would (once, or at its rate for a second), the
    drive's JointState line throughout (the daemon starts from it); returns, per line, how many
    were sent and what the bridge's counters of its input said afterwards."""
    dp = DomainParticipant(domain)
    writers = {}
    for p in pubs:
        cls, _ = TYPES[p.type_name]
        writers[p.line] = DataWriter(dp, Topic(dp, "rt" + p.topic, cls, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    diag = DataReader(dp, Topic(dp, "rt/diagnostics", ros.DiagnosticArray, qos=ROS_DEFAULT), qos=ROS_DEFAULT)
    drive = next(p for p in pubs if p.type_name == "sensor_msgs/msg/JointState")
    wait_for_subscribers(writers.values(), 20)
    counters: dict[str, int] = {}

    def pump(seconds: float, line: str | None = None, sent: dict | None = None, driving: bool = True) -> None:
        """The drive at its rate (while ``driving``), and ``line`` at its own, for ``seconds``;
        reads diagnostics."""
        start = time.monotonic()
        next_drive = next_line = start
        once_done = False
        while time.monotonic() - start < seconds:
            now = time.monotonic()
            if driving and now >= next_drive:
                writers[drive.line].write(build(ros.JointState, drive.values))
                sent[drive.line] = sent.get(drive.line, 0) + 1
                next_drive += 1.0 / drive.rate_hz
            if line is not None and line != drive.line and now >= next_line and not once_done:
                p = next(q for q in pubs if q.line == line)
                writers[line].write(build(TYPES[p.type_name][0], p.values))
                sent[line] = sent.get(line, 0) + 1
                once_done = p.once or (p.times is not None and sent[line] >= p.times)
                next_line += 1.0 / p.rate_hz
            for d in diag.take(N=64):
                for st in d.status:
                    if st.name.endswith(" bridge"):
                        counters.update({kv.key: int(kv.value) for kv in st.values})
            time.sleep(0.001)

    sent: dict[str, int] = {}
    pump(3.0, None, sent)
    for p in pubs:
        if p.line != drive.line:
            pump(1.0, p.line, sent)
            pump(0.5, None, sent)
    pump(1.5, None, sent, driving=False)  # /diagnostics at 2 Hz: the counters after the last line
    out = {}
    for p in pubs:
        _, name = TYPES[p.type_name]
        out[p.line] = {
            "sent": sent.get(p.line, 0),
            "forwarded": counters.get(f"forwarded.{name}", 0),
            "undelivered": counters.get(f"undelivered.{name}", 0),
            "rejected": counters.get(f"rejected.{name}", 0),
        }
    return out


def wait_for_subscribers(writers, seconds: float) -> None:
    """What ``ros2 topic pub`` waits for before it publishes: each writer matched."""
    deadline = time.monotonic() + seconds
    for w in writers:
        while not w.get_matched_subscriptions():
            if time.monotonic() > deadline:
                pytest.fail("the bridge's subscriptions did not appear")
            time.sleep(0.05)
