"""Round trip against a real daemon: Python pose commands in, Rust joint setpoints out, and a
Python robot driver on the same daemon (joint state out, setpoints in).

Each test starts its own ``dujd run`` with a unique service prefix and a unique iceoryx2
``global.prefix`` (so concurrent runs and other tests cannot see it), a bounded ``--duration``
and its own deadline log, and stops it in teardown (SIGTERM, then SIGKILL), removing the files
iceoryx2 leaves under the prefix. No test asserts a run time: the daemon runs on whatever the
machine gives it, and only setpoints the daemon marks as tracking and unclamped are judged.
"""

from __future__ import annotations

import glob
import math
import json
import os
import subprocess
import time
import uuid
from pathlib import Path

import pytest

from conftest import REPO, stop_process
from dujd_client import CommandTopicBusy, DujdClient, DujdDrive, Fk, StateTopicBusy, _copy, _open_topic
from dujd_messages import STATE_QOS, JointSetpoint, JointState, SetpointStatus
from track_circle import motion_limited_share, track_circle

CONFIG = REPO / "config" / "articulated-fts.toml"
MANIPULATOR = "articulated-fts"
DAEMON_DURATION_S = 8.0
FK_TOLERANCE_M = 1e-4
# A 0.16 m/s circle commanded every 10 ms, followed 15 ms behind (the daemon interpolates between
# the commands): chords of the circle, micrometres off it, smoothed by the jerk-limited generator.
# Measured 0.04-0.8 mm on a loaded 2-vCPU machine, where the Python loop itself runs 20-40 ms late
# at times and the daemon extrapolates meanwhile (9.5 mm when the daemon followed the newest
# command). The bound leaves a margin for that.
PATH_TOLERANCE_M = 2e-3
CIRCLE_DELAY_MS = 15


class Daemon:
    """One ``dujd run`` child process with its own prefixes and deadline log."""

    def __init__(self, binary: Path, tmp: Path) -> None:
        tag = f"pyrt{os.getpid()}_{uuid.uuid4().hex[:8]}"
        self.service_prefix = f"test/{tag}"
        self.iceoryx_prefix = f"{tag}_"
        self.deadline_log = tmp / "deadline.log"
        self.stderr_path = tmp / "dujd.stderr"
        self.binary = binary
        self.config = CONFIG
        self.proc: subprocess.Popen | None = None
        self._stderr = open(self.stderr_path, "wb")

    def start(self, duration_s: float = DAEMON_DURATION_S) -> "Daemon":
        self.proc = subprocess.Popen(
            [
                str(self.binary),
                "run",
                "--config", str(self.config),
                "--service-prefix", self.service_prefix,
                "--iceoryx-prefix", self.iceoryx_prefix,
                "--duration", str(duration_s),
                "--deadline-log", str(self.deadline_log),
            ],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=self._stderr,
        )
        return self

    def client(self) -> DujdClient:
        return DujdClient(self.service_prefix, MANIPULATOR, iceoryx_prefix=self.iceoryx_prefix, node_name="pytest_client")

    def drive(self, node_name: str = "pytest_drive") -> DujdDrive:
        return DujdDrive(self.service_prefix, MANIPULATOR, iceoryx_prefix=self.iceoryx_prefix, node_name=node_name)

    def stderr(self) -> str:
        self._stderr.flush()
        return self.stderr_path.read_text(errors="replace")

    def stop(self) -> int:
        """SIGTERM (the daemon writes its final record), SIGKILL after 5 s; returns the exit code."""
        if self.proc is None:
            self._stderr.close()
            return 0
        code = stop_process(self.proc, timeout=5)
        self._stderr.close()
        return code

    def remove_files(self) -> None:
        """What iceoryx2 leaves under the prefix (one 16-byte /dev/shm file per prefix; more
        after a crash)."""
        patterns = [f"/dev/shm/{self.iceoryx_prefix}*", f"/tmp/iceoryx2/*/{self.iceoryx_prefix}*"]
        for path in (p for pattern in patterns for p in glob.glob(pattern)):
            try:
                os.remove(path)
            except OSError:
                pass

    def records(self) -> list[dict]:
        with open(self.deadline_log, encoding="utf-8") as f:
            return [json.loads(line) for line in f if line.strip()]


@pytest.fixture
def unstarted_daemon(dujd_bin, tmp_path):
    d = Daemon(dujd_bin, tmp_path)
    try:
        yield d
    finally:
        d.stop()
        d.remove_files()
        assert not glob.glob(f"/dev/shm/{d.iceoryx_prefix}*")


@pytest.fixture
def daemon(unstarted_daemon):
    return unstarted_daemon.start()


@pytest.fixture
def fk(dujd_bin):
    with Fk(CONFIG, dujd_bin) as f:
        yield f


def test_a_python_controller_drives_the_daemon_around_a_circle_on_the_path_of_its_commands(unstarted_daemon, fk, tmp_path):
    """A circle commanded at 100 Hz into the 1 kHz loop, with ``loop.command-delay-ms`` set for a
    100 Hz controller (15 ms, the README's advice): the daemon follows the commands' path by their
    stamps, so its setpoints stay on the circle, not a staircase behind it. Checked against the
    path at each setpoint's ``path_time_ns`` (``path_position``): every tracking setpoint
    after the start (and after each catch-up, should the Python loop stall past the stale timeout
    on a loaded machine) within ``PATH_TOLERANCE_M``; the daemon's own cpe_m agrees with the
    independent FK wherever it interpolated."""
    config = tmp_path / "circle.toml"
    text = CONFIG.read_text()
    assert "command-delay-ms = 2 " in text
    config.write_text(text.replace("command-delay-ms = 2 ", f"command-delay-ms = {CIRCLE_DELAY_MS} "))
    unstarted_daemon.config = config
    daemon = unstarted_daemon.start()
    with daemon.client() as client:
        run = track_circle(
            client, fk, radius_m=0.05, period_s=2.0, duration_s=4.0, rate_hz=100.0, ramp_s=0.5,
            delay_ns=CIRCLE_DELAY_MS * 1_000_000,
        )
        status = client.latest_status()

    assert run.commands > 100, run.commands
    assert run.setpoints > 1000, f"only {run.setpoints} setpoints in 4 s; dujd stderr:\n{daemon.stderr()}"
    statuses = {c.status for c in run.checks}
    assert SetpointStatus.TRACKING in statuses, statuses
    # After the start, and 0.5 s after any stop or silence of this client (run.settled).
    settled = run.settled(1.0, stall_s=(CIRCLE_DELAY_MS + 30) * 1e-3)
    assert len(settled) > 500, f"{len(settled)} tracking setpoints judged of {len(run.checks)}"
    worst = max(settled, key=lambda c: c.fk_error_m)
    print(f"circle: {len(settled)} judged setpoints, worst {worst.fk_error_m:.2e} m; client gaps {run.command_gaps}")
    assert worst.fk_error_m < PATH_TOLERANCE_M, worst
    # The daemon's own error (its FK inside the tick, against the path point it aimed at) agrees
    # with the independent check wherever the daemon had the commands around that point (the
    # others it extrapolated, and says so).
    interpolated = [c for c in settled if not c.flags & JointSetpoint.FLAG_EXTRAPOLATED]
    assert len(interpolated) > 100, f"{len(interpolated)} interpolated of {len(settled)}"
    assert all(abs(c.cpe_m - c.fk_error_m) < 1e-9 for c in interpolated), "daemon cpe_m disagrees with dujd fk"

    assert status is not None, "no LoopStatus received"
    assert status.rate_hz == 1000 and status.ticks > 1000

    assert daemon.stop() == 0, daemon.stderr()
    events = [r.get("event") for r in daemon.records()]
    assert events[0] == "start" and events[-1] == "final", events


# dujd's `command_clock::WINDOW`: the commands the grid's phase (the stamps' lower envelope) is
# taken over; and the commands within which its placed times follow a change of that envelope
# (the placement's time constant is 128 commands).
GRID_WINDOW = 256
GRID_LAG = 512


def assert_placed_on_the_loops_grid(daemon, run, settled, status, *, least_settled: int, most_motion_limited: float) -> None:
    """More than ``least_settled`` settled setpoints, the commands on the loop's grid
    (``LoopStatus.command_clock`` = 1), and at most ``most_motion_limited`` of the settled ones
    motion-limited."""
    assert len(settled) > least_settled, f"{len(settled)} settled of {len(run.checks)}; dujd stderr:\n{daemon.stderr()}"
    assert status is not None and status.command_clock == 1, "the daemon placed the commands on the loop's grid"
    share = motion_limited_share(settled)
    assert share <= most_motion_limited, f"{100 * share:.2f} % motion-limited"


def test_a_1_khz_python_loop_stamping_its_send_time_with_jitter_tracks_as_well_as_one_stamping_the_pose_time(unstarted_daemon, fk):
    """A Python loop on a 1 kHz grid that computes each point for its tick and stamps the command
    when it sends it, 0-2 ms later (its own lateness plus a random wait): the daemon places the
    commands on the loop's grid (``LoopStatus.command_clock`` = 1), so a 10 cm circle in 3 s is
    tracked as if the stamps were exact: at most 5 % of the settled tracking setpoints
    motion-limited, and the FK error, judged against the points at the times they were for, at
    most the circle's speed times the loop's lateness floor, plus 25 µm.

    The floor: the lowest lateness of a stamp over the grid's window. No receiver can tell a loop
    that is never less than that late from a grid that much later, so the daemon follows such a
    loop that much late (a constant latency, not a distortion of the path). Here the floor is
    0.15-0.35 ms on an idle host (Python's sleep overshoots), more on a loaded one: the error,
    21-30 µm, is the speed times the floor to within 3 µm. (Before the daemon estimated the grid:
    45-84 % motion-limited and 0.15-0.27 mm.)"""
    radius_m, period_s = 0.05, 3.0
    daemon = unstarted_daemon.start()
    with daemon.client() as client:
        run = track_circle(
            client, fk, radius_m=radius_m, period_s=period_s, duration_s=6.0, rate_hz=1000.0, ramp_s=1.0,
            stamp="send", send_jitter_s=1e-3,
        )
        status = client.latest_status()
    settled = run.settled(2.0, stall_s=0.032)
    share = motion_limited_share(settled)
    speed_m_s = 2.0 * math.pi * radius_m / period_s  # the ramp is over by the first judged setpoint
    floors_ns = run.lateness_floor_ns(GRID_WINDOW, GRID_LAG)
    excess = {c.seq: c.fk_error_m - speed_m_s * floors_ns[c.command_seq] * 1e-9 for c in settled}
    worst = max(settled, key=lambda c: excess[c.seq], default=None)
    print(
        f"send-time stamps: {len(settled)} settled tracking setpoints, {100 * share:.2f} % motion-limited,"
        f" FK max {max((c.fk_error_m for c in settled), default=math.nan) * 1e6:.1f} um;"
        f" the FK error less the speed times the lateness floor at most {excess[worst.seq] * 1e6 if worst else math.nan:.1f} um"
        f" (at {worst}, floor {floors_ns[worst.command_seq] * 1e-3 if worst else math.nan:.0f} us);"
        f" clock {status.command_clock if status else None}, period {status.command_period_ns if status else None} ns,"
        f" jitter {status.command_jitter_ns if status else None} ns, delay {status.command_delay_ns if status else None} ns"
    )
    assert_placed_on_the_loops_grid(daemon, run, settled, status, least_settled=1500, most_motion_limited=0.05)
    assert excess[worst.seq] <= 25e-6, (
        f"FK error {worst.fk_error_m * 1e6:.1f} um at {worst}: {excess[worst.seq] * 1e6:.1f} um over the speed times"
        f" the loop's lateness floor, {floors_ns[worst.command_seq] * 1e-3:.0f} us"
    )


def test_a_200_hz_python_loop_stamping_its_send_time_and_held_up_now_and_then_stays_on_its_grid(unstarted_daemon, fk):
    """A Python loop at 200 Hz that stamps its send time, about 0.1 ms after each point's time,
    and whose loop is held up for 10-30 ms at one tick in 200 (a loaded host), then sends the
    points due meanwhile as fast as it goes: a 10 cm circle in 4 s is tracked with at most 10 %
    of the settled tracking setpoints motion-limited and within 0.25 mm (seen over 14 runs:
    1.1-6.4 %, 25-82 um; each backlog arrives up to 30 ms late, beyond the delay, and the path
    is extrapolated meanwhile, which costs the same to a loop stamping the times its points are
    for).

    Before, 3 runs of 8 failed, 25-37 % motion-limited and 2.9-8.0 mm off: the choice between the
    stamps and the grid weighed accelerations, which this loop's small jitter hardly changes, so
    it fell back to the stamps for seconds; and the grid took over in a backlog's tail, its
    placed times milliseconds ahead of the clock, every command for a second unplaceable."""
    daemon = unstarted_daemon.start(duration_s=13.0)
    with daemon.client() as client:
        run = track_circle(
            client, fk, radius_m=0.05, period_s=4.0, duration_s=9.0, rate_hz=200.0, ramp_s=1.0,
            stamp="send", hold_up_every=200,
        )
        status = client.latest_status()
    # The grid is used from about 1.6 s (256 commands fitted, 64 weighed).
    settled = run.settled(2.5, stall_s=0.032)
    share = motion_limited_share(settled)
    worst = max(settled, key=lambda c: c.fk_error_m, default=None)
    print(
        f"200 Hz, held up: {len(settled)} settled tracking setpoints, {100 * share:.2f} % motion-limited,"
        f" FK max {worst.fk_error_m * 1e6 if worst else math.nan:.1f} um;"
        f" clock {status.command_clock if status else None}, period {status.command_period_ns if status else None} ns"
    )
    assert_placed_on_the_loops_grid(daemon, run, settled, status, least_settled=5000, most_motion_limited=0.10)
    assert worst.fk_error_m <= 0.25e-3, worst
    stderr = daemon.stderr()
    assert "cannot be placed" not in stderr, stderr
    assert daemon.stop() == 0, stderr


def test_the_daemon_answers_a_malformed_command_with_rejected_and_holds(daemon):
    with daemon.client() as client:
        first = client.wait_for_setpoint(10.0)
        assert first is not None, daemon.stderr()
        assert SetpointStatus.decode(first.status) == SetpointStatus.WAITING
        bad = client.publish_pose([0.6, 0.3, 0.6], [0.0, 0.0, 0.0, 2.0])  # norm 2
        answer = client.wait_for_answer(bad, timeout_s=5.0)
        assert answer is not None and answer.command_seq == bad.seq
        assert SetpointStatus.decode(answer.status) == SetpointStatus.REJECTED
        assert list(answer.positions) == list(first.positions), "a rejected command must not move the arm"


def test_a_second_python_controller_is_refused(daemon):
    with daemon.client() as client:
        assert client.wait_for_setpoint(10.0) is not None, daemon.stderr()
        with pytest.raises(CommandTopicBusy, match="already publishing"):
            DujdClient(daemon.service_prefix, MANIPULATOR, iceoryx_prefix=daemon.iceoryx_prefix, node_name="second")
    # The slot is free again once the first controller closed.
    with daemon.client() as again:
        again.publish_pose([0.64, 0.31, 0.60], [-0.2244, -0.5488, 0.5410, 0.5964])


def test_the_daemon_opens_services_a_python_client_and_drive_created_first(unstarted_daemon):
    # The client creates three services and the drive the fourth (joint_state), so they carry
    # the QoS and payload types the Python side requested; the daemon refuses anything but its
    # own (IncompatibleQos / OpenService), so this passes only if the QoS dujd_messages reads
    # from dujd_protocol.json equal messages::qos and the mirrors' type names and sizes match.
    d = unstarted_daemon
    with d.client() as client, d.drive():
        assert client.setpoint_publishers() == 0
        d.start()
        first = client.wait_for_setpoint(10.0)
        assert first is not None, f"the daemon did not start on Python-created services:\n{d.stderr()}"
        assert client.setpoint_publishers() == 1
        assert d.proc.poll() is None, d.stderr()



def test_a_python_drive_receives_v3_setpoints_one_period_apart_and_publishes_state(daemon):
    period_ns = 1_000_000  # config/articulated-fts.toml: 1 kHz
    with daemon.client() as client:
        # The daemon runs (and has created joint_state) before the drive opens it.
        assert client.wait_for_setpoint(10.0) is not None, daemon.stderr()
        with daemon.drive() as drive:
            assert drive.setpoint_publishers() == 1
            received = []
            end = time.monotonic() + 5.0
            while len(received) < 200 and time.monotonic() < end:
                received.extend(drive.receive_setpoints())
                time.sleep(0.005)
            assert len(received) >= 50, f"{len(received)} setpoints at the drive; dujd stderr:\n{daemon.stderr()}"
            for sp in received:
                assert 0 < sp.stamp_ns <= sp.published_ns, (sp.seq, sp.stamp_ns, sp.published_ns)
                assert all(map(math.isfinite, [*sp.positions, *sp.velocities, *sp.accelerations])), sp.seq
                assert SetpointStatus.decode(sp.status) is not None, sp.status
            # stamp_ns is the stream's clock: consecutive setpoints lie exactly one period apart while
            # the arm moves, and whole periods apart at rest (the clock catches up to the grid).
            for a, b in zip(received, received[1:]):
                if b.seq == a.seq + 1:
                    assert b.stamp_ns > a.stamp_ns and (b.stamp_ns - a.stamp_ns) % period_ns == 0, (a.seq, a.stamp_ns, b.stamp_ns)
                    moving = any(v != 0.0 for v in (*b.velocities, *a.velocities))
                    assert not moving or b.stamp_ns - a.stamp_ns == period_ns, (a.seq, a.stamp_ns, b.stamp_ns)

            # What the drive publishes arrives as the Rust layout says, on the daemon's service.
            service = _open_topic(drive.node, drive.names.state, JointState, STATE_QOS)
            monitor = service.subscriber_builder().buffer_size(STATE_QOS.subscriber_max_buffer_size).create()
            sent = drive.publish_state([0.1, 0.2, 0.3, 0.4, 0.5, 0.6], [0.0, -0.1, 0.0, 0.0, 0.0, 0.25])
            got = None
            end = time.monotonic() + 5.0
            while got is None and time.monotonic() < end:
                sample = monitor.receive()
                if sample is not None:
                    got = _copy(sample, JointState)
                else:
                    time.sleep(0.001)
            monitor.delete()
            assert got is not None, "the monitor got no joint state"
            assert bytes(got) == bytes(sent)
            assert got.valid == JointState.VALID_POSITIONS | JointState.VALID_VELOCITIES and got.seq == 1

            with pytest.raises(StateTopicBusy, match="another robot driver"):
                daemon.drive(node_name="second_drive")
    assert daemon.proc.poll() is None, daemon.stderr()


def test_a_python_teleop_spins_the_tool_about_its_point_and_a_python_jog_moves_one_joint(daemon, fk):
    """Twists from Python: a pure rotation about the tool z axis keeps the tool point (the hand
    origin: no [tool] in this config) where it was; then, once the twists are stale and the arm
    at rest, a Python jog takes over and moves joint 1 alone."""
    from dujd_client import DujdTeleop
    from dujd_messages import LoopStatus, TwistCommand

    with DujdTeleop(daemon.service_prefix, MANIPULATOR, kind="twist", iceoryx_prefix=daemon.iceoryx_prefix) as teleop:
        assert teleop.wait_for_setpoint(10.0) is not None, daemon.stderr()
        start = None
        positions = []
        kinds = set()
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            teleop.publish_twist(angular_rad_s=[0.0, 0.0, 0.3], frame=TwistCommand.FRAME_TOOL)
            for sp in teleop.receive_setpoints():
                if start is None:
                    start = list(sp.positions)
                positions.append(list(sp.positions))
            status = teleop.latest_status()
            if status is not None:
                kinds.add(status.command_kind)
            time.sleep(0.002)
        assert len(positions) > 500, daemon.stderr()
    # In chunks: dujd fk answers line by line, and a pipe holds only so many answers.
    everything = [start, *positions]
    poses = [p for k in range(0, len(everything), 100) for p in fk.forward_many(everything[k : k + 100])]
    p0 = poses[0]["position"]
    drift = max(math.dist(p0, p["position"]) for p in poses[1:])
    print(f"python spin, 1.5 s at 0.3 rad/s: hand origin moved at most {drift:.2e} m; command kinds seen {sorted(kinds)}")
    assert drift < 1e-6
    assert positions[-1][5] != start[5] or positions[-1][4] != start[4] or positions[-1][3] != start[3]
    assert 2 in kinds

    time.sleep(1.5)  # stale and at rest: the jog may take over
    with DujdTeleop(daemon.service_prefix, MANIPULATOR, kind="jog", iceoryx_prefix=daemon.iceoryx_prefix) as jog:
        first = jog.wait_for_setpoint(10.0)
        assert first is not None
        q0 = list(first.positions)
        last = first
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            jog.publish_jog([0.2, 0, 0, 0, 0, 0])
            last = jog.latest_setpoint() or last
            time.sleep(0.002)
        q = list(last.positions)
        assert q[0] - q0[0] > 0.05, (q0, q)
        assert q[1:] == q0[1:], (q0, q)
        # The take-over is counted in the status (v5's twist and jog counters), read from Python.
        status, end = None, time.monotonic() + 2.0
        while (status is None or status.command_kind != 3) and time.monotonic() < end:
            status = jog.latest_status() or status
            time.sleep(0.02)
        assert status is not None and status.command_kind == 3, status
        counters = status.teleop_counters()
        print(f"python jog: LoopStatus teleop counters {counters}")
        assert list(counters) == list(LoopStatus.TELEOP_COUNTERS)
        assert counters["kind_switches"] >= 1, counters
        assert counters["velocity_receive_errors"] == 0, counters
        try:
            jog.publish_twist([0.1, 0, 0])
        except Exception as e:
            assert "kind='jog'" in str(e)
        else:
            raise AssertionError("a jog client published a twist")
