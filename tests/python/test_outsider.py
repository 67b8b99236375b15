"""The daemon driven by an outsider's client (``outsider_protocol.py``, written from the README
alone) with hostile velocity commands and a misbehaving drive, on the README's default config.

Each test starts ``dujd run --config config/articulated-fts.toml`` under prefixes of its own and
judges what the README promises for outside input: the daemon keeps running, rejects and counts
the bad message, names what was wrong in its log, holds the last good setpoint, tracks again at
the next good one, and every setpoint stream the drive gets stays within the joint limits (one
setpoint per cycle, backward differences).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import outsider_protocol as proto  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
CONFIG = "config/articulated-fts.toml"
NAN = float("nan")
# dujd_otg plans a little inside the limits; the recomputed differences stay within 1 + 1e-6.
LIMIT_SLACK = 1.0 + 1e-6


class Daemon:
    def __init__(self, dujd_bin: Path, tmp_path: Path, tag: str, *extra: str):
        tag = f"{tag}{os.getpid()}"
        self.service_prefix = f"outsider/{tag}"
        self.iceoryx_prefix = f"out{tag}_"
        self.log = tmp_path / "deadline.log"
        self.stderr_path = tmp_path / "dujd.stderr"
        self.proc = subprocess.Popen(
            [str(dujd_bin), "run", "--config", CONFIG, "--service-prefix", self.service_prefix,
             "--iceoryx-prefix", self.iceoryx_prefix, "--deadline-log", str(self.log),
             "--duration", "120", *extra],
            cwd=REPO, stdout=subprocess.DEVNULL, stderr=open(self.stderr_path, "w"),
        )

    def ports(self, *kinds: str):
        p = proto.Ports(prefix=self.service_prefix, node_name="outsider", iceoryx_prefix=self.iceoryx_prefix)
        pubs = {k: p.publisher(k) for k in kinds}
        return p, pubs, p.subscriber("joint_setpoint"), p.subscriber("loop_status")

    def stop(self) -> int:
        self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise

    def stderr(self) -> str:
        return self.stderr_path.read_text()


class Pump:
    """Publishes at about 1 kHz and judges every setpoint received."""

    def __init__(self, setpoints, status):
        self.setpoints, self.status_sub = setpoints, status
        self.judge = proto.StreamJudge()
        self.status = None
        self.received = []

    def drain(self):
        for sp in proto.receive_all(self.setpoints, proto.JointSetpoint):
            self.judge.feed(sp)
            self.received.append(sp)
        sts = proto.receive_all(self.status_sub, proto.LoopStatus)
        if sts:
            self.status = sts[-1]

    def run(self, seconds, make=lambda t: ()):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for pub, msg in make(time.monotonic()):
                pub.send_copy(msg)
            self.drain()
            time.sleep(0.001)
        self.drain()

    def burst(self, n, make):
        """n messages, one a millisecond (the deadline log writes 10 rejections of a kind per
        second: five per burst, bursts 0.6 s apart, keeps every reason in it)."""
        for _ in range(n):
            for pub, msg in make(time.monotonic()):
                pub.send_copy(msg)
            self.drain()
            time.sleep(0.001)

    def wait_first(self, seconds=20.0):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not self.received:
            self.drain()
            time.sleep(0.005)
        assert self.received, "no setpoint from the daemon"

    def assert_within_limits(self):
        s = self.judge.summary()
        assert s["nonfinite"] == 0 and s["pos_violations"] == 0, s
        assert max(s["max_ratio_vel_acc_jerk"]) <= LIMIT_SLACK, s


def stamp_of(stamp):
    """None: now; a function: called per message (an offset from now); else the value."""
    if stamp is None:
        return proto.now_ns()
    return stamp() if callable(stamp) else stamp


def ahead():
    return proto.now_ns() + 1_000_000_000


def old():
    return proto.now_ns() - 1_000_000_000


def twist(seq, ang_z=0.2, lin=(0.0, 0.0, 0.0), frame=1, flags=0, stamp=None):
    m = proto.TwistCommand(seq=seq, stamp_ns=stamp_of(stamp), frame=frame, flags=flags)
    m.angular_rad_s[2] = ang_z
    for i in range(3):
        m.linear_m_s[i] = lin[i]
    return m


def jog(seq, v0=0.1, mask=0x01, stamp=None):
    m = proto.JointJogCommand(seq=seq, stamp_ns=stamp_of(stamp), mask=mask)
    m.velocities[0] = v0
    return m


def test_hostile_twists_and_jogs_are_rejected_by_name_and_the_stream_holds_the_limits(dujd_bin, tmp_path):
    d = Daemon(dujd_bin, tmp_path, "hostile")
    try:
        _p, pubs, sp, st = d.ports("twist_command", "joint_jog_command")
        pump = Pump(sp, st)
        pump.wait_first()
        seq = [0]

        def good(t):
            seq[0] += 1
            return [(pubs["twist_command"], twist(seq[0], ang_z=0.2 if int(t) % 2 == 0 else -0.2))]

        def bad(**kw):
            def make(t):
                seq[0] += 1
                return [(pubs["twist_command"], twist(seq[0], **kw))]
            return make

        hostile = {
            "non-finite twist": bad(lin=(NAN, 0.0, 0.0)),
            "unknown twist frame": bad(frame=2),
            "unknown flag bits": bad(flags=2),
            "stamp 0 (unset)": bad(stamp=0),
            "stamp ahead of the daemon's clock": bad(stamp=ahead),
            "stamp older than the stale timeout": bad(stamp=old),
        }
        pump.run(1.0, good)
        for reason, make in hostile.items():
            last = pump.received[-1].seq
            pump.burst(5, make)
            pump.run(0.6, good)
            after = [s.status for s in pump.received if s.seq > last]
            assert 4 in after, f"{reason}: no setpoint says rejected"
            assert after[-1] == 1, f"{reason}: not tracking again 0.6 s after the last bad twist"
        # Huge twists are scaled down to the configured speed, not rejected.
        pump.run(0.1, bad(lin=(1e300, 1e300, 0.0)))
        pump.run(0.2, good)
        # The twist goes stale; the jog takes over from rest, then hostile jogs.
        pump.run(1.5)
        jseq = [0]

        def good_jog(t):
            jseq[0] += 1
            return [(pubs["joint_jog_command"], jog(jseq[0]))]

        def bad_jog(**kw):
            def make(t):
                jseq[0] += 1
                return [(pubs["joint_jog_command"], jog(jseq[0], **kw))]
            return make

        pump.run(1.0, good_jog)
        assert pump.status.command_kind == 3, "the jog took over from the stale twist"
        for reason, make in {
            "non-finite jog velocity": bad_jog(v0=NAN),
            "unknown jog mask bits": bad_jog(mask=0x41),
            "stamp ahead of the daemon's clock": bad_jog(stamp=ahead),
        }.items():
            last = pump.received[-1].seq
            pump.burst(5, make)
            pump.run(0.6, good_jog)
            after = [s.status for s in pump.received if s.seq > last]
            assert 4 in after and after[-1] == 1, f"jog {reason}: {set(after)}"
        pump.run(0.3)
        rejected = pump.status.rejected_commands
        pump.assert_within_limits()
        assert d.proc.poll() is None, "the daemon died"
    finally:
        rc = d.stop()
    assert rc == 0
    assert rejected >= len(hostile) + 3, rejected
    reasons = {json.loads(line).get("reason") for line in d.log.read_text().splitlines() if '"rejected"' in line}
    for reason in list(hostile) + ["non-finite jog velocity", "unknown jog mask bits"]:
        assert any(r and r.startswith(reason) for r in reasons), f"{reason!r} not in the deadline log: {reasons}"
    warnings = [line for line in d.stderr().splitlines() if "rejected in the last" in line]
    assert warnings and not any("pose command" in w for w in warnings), warnings


def test_a_drive_flooding_bad_joint_states_still_gets_each_fault_it_causes_logged(dujd_bin, tmp_path):
    """A drive that publishes NaN positions for 300 ms, three times: each episode is hundreds of
    rejected states and then a state-stale fault; the rejected states are rate-limited, the
    faults must all be in the deadline log."""
    d = Daemon(dujd_bin, tmp_path, "drive", "--start-from", "state")
    try:
        _p, pubs, sp, st = d.ports("joint_state")
        pump = Pump(sp, st)
        home = [x * proto.DEG for x in proto.HOME_DEG]
        mode = {"nan": False}
        seq = [0]

        def drive(t):
            seq[0] += 1
            m = proto.JointState(seq=seq[0], stamp_ns=proto.now_ns(), valid=0x3F3F)
            p = list(pump.received[-1].positions) if pump.received else home
            for i in range(6):
                m.positions[i] = p[i]
            if mode["nan"]:
                m.positions[2] = NAN
            return [(pubs["joint_state"], m)]

        pump.run(1.0, drive)
        assert pump.received, "no setpoint after the first joint states"
        episodes = 3
        for _ in range(episodes):
            mode["nan"] = True
            pump.run(0.3, drive)
            mode["nan"] = False
            pump.run(1.2, drive)
        end = time.monotonic() + 5.0
        while pump.received[-1].status == 11 and time.monotonic() < end:
            pump.run(0.1, drive)
        statuses = [s.status for s in pump.received]
        assert statuses.count(11) > 0 and statuses[-1] != 11, "state-stale, then cleared"
        pump.assert_within_limits()
    finally:
        rc = d.stop()
    assert rc == 0
    records = [json.loads(line) for line in d.log.read_text().splitlines()]
    drive_records = [r for r in records if r.get("event") == "drive"]
    stale = [r for r in drive_records if r.get("what") == "state-stale"]
    rejected = [r for r in drive_records if r.get("what") == "state-rejected"]
    assert rejected, "the rejected states are logged (rate-limited)"
    # At least one per episode (a loaded host may stall this Python drive past the 50 ms
    # timeout once more: that is a fault too).
    assert len(stale) >= episodes, f"{len(stale)} state-stale records for {episodes} faults"
