#!/usr/bin/env python3
"""Track a horizontal circle with a running dujd and print the FK error of its setpoints.

The circle is centred on the pose the daemon holds before the first command (its ``loop.home``,
read from the first setpoint: FK of its positions), keeps that orientation, and its radius ramps
up over the first second so the arm is never asked to jump. Every received setpoint is matched
to the command it answers (``command_seq``) and checked independently of the daemon: FK of its
positions by ``dujd fk --config FILE`` (a child process), compared with the commanded position.

Terminal 1:  ./target/debug/dujd run --config config/articulated-fts.toml
Terminal 2:  .venv/bin/python client-example/python/track_circle.py --config config/articulated-fts.toml
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from dujd_client import DujdClient, Fk, command_delay_ns, orientation_error_rad, path_position  # noqa: E402
from dujd_messages import JointSetpoint, LoopStatus, PoseCommand, SetpointStatus  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@dataclass
class SetpointCheck:
    """One received setpoint, checked against the command it answers."""

    t_s: float  # sent (published_ns) since the first command, s
    seq: int
    command_seq: int
    status: SetpointStatus | None
    flags: int
    cpe_m: float  # the daemon's own position error (against the path point it aimed at)
    fk_error_m: float  # |FK(positions) - the commanded path at path_time_ns|, by `dujd fk`
    fk_orientation_error_rad: float


@dataclass
class CircleRun:
    """What a run received."""

    center_m: list[float]
    orientation_xyzw: list[float]
    commands: int = 0
    setpoints: int = 0  # received, including those before the first command
    checks: list[SetpointCheck] = field(default_factory=list)
    seq_gaps: int = 0  # setpoints lost between two received ones (buffer overflow)
    # (t_s, gap_s): this client sent nothing for gap_s > 40 ms before the command at t_s
    command_gaps: list[tuple[float, float]] = field(default_factory=list)
    # (seq, stamp_ns - the grid time its point is for): how late each command was stamped
    # (with ``stamp="send"``; 0 with "grid"; empty with "pose")
    stamp_lateness_ns: list[tuple[int, int]] = field(default_factory=list)

    def settled(self, after_s: float, stall_s: float) -> list[SetpointCheck]:
        """Tracking (not damped) setpoints after ``after_s`` that no position limit clamped, judged
        against the commanded path whatever else their flags say (motion-limited: the generator
        rounding the corners of a path of chords; extrapolated: the path is known here). Not
        judged: 0.5 s after any other status (a stop, e.g. stale, and its catch-up), and 0.5 s
        after this client went silent for longer than ``stall_s`` (the delay plus the daemon's
        extrapolation: the path stood still meanwhile)."""
        stalls = [(t - gap, t + 0.5) for t, gap in self.command_gaps if gap > stall_s]
        settled, judged_from = [], after_s
        for c in self.checks:
            if c.status != SetpointStatus.TRACKING:
                judged_from = max(judged_from, c.t_s + 0.5)
            elif (
                c.t_s >= judged_from
                and not c.flags & JointSetpoint.FLAG_POSITION_LIMITED
                and not any(begin <= c.t_s <= end for begin, end in stalls)
            ):
                settled.append(c)
        return settled

    def lateness_floor_ns(self, window: int, lag: int) -> dict[int, int]:
        """For each command ``seq`` (with ``stamp="send"``): the highest, over the ``lag`` commands
        up to it, of the lowest stamp lateness over the ``window`` commands up to each.

        A receiver that lays a grid on the stamps' lower envelope over ``window`` commands (dujd:
        ``command_clock::WINDOW``) cannot tell a loop that is never less than this late from a grid
        this much later: it places the loop's points up to this floor late, and follows a change of
        the floor within about ``lag`` commands."""
        ordered = sorted(self.stamp_lateness_ns)
        lows = [min(late for _, late in ordered[max(0, i - window + 1) : i + 1]) for i in range(len(ordered))]
        return {seq: max(lows[max(0, i - lag) : i + 1]) for i, (seq, _) in enumerate(ordered)}


def circle_point(center, radius_m: float, period_s: float, ramp_s: float, t: float) -> list[float]:
    """The circle in the {B} x-y plane through ``center``, radius ramped linearly over ``ramp_s``."""
    r = radius_m * min(1.0, t / ramp_s) if ramp_s > 0 else radius_m
    phase = 2.0 * math.pi * t / period_s
    return [center[0] + r * math.cos(phase), center[1] + r * math.sin(phase), center[2]]


def track_circle(
    client: DujdClient,
    fk: Fk,
    *,
    radius_m: float = 0.05,
    period_s: float = 4.0,
    duration_s: float = 5.0,
    rate_hz: float = 100.0,
    ramp_s: float = 1.0,
    wait_s: float = 5.0,
    delay_ns: int = 2_000_000,
    on_second=None,
    stamp: str = "pose",
    send_jitter_s: float = 0.0,
    hold_up_every: int = 0,
) -> CircleRun:
    """Publishes the circle for ``duration_s`` at ``rate_hz`` and checks every setpoint against the
    commanded path at its ``path_time_ns`` (``delay_ns``, the daemon's ``loop.command-delay-ms``, is
    kept for the settling time).

    Waits up to ``wait_s`` for the daemon's first setpoint (its home pose is the centre).
    ``on_second(run, t)`` is called about once a second, for progress output.

    ``stamp`` says how each command is stamped. ``"pose"``: with the instant its point is for
    (the loop's own wake time; the README's rule). ``"send"``: a fixed-rate loop on a grid of
    ``rate_hz`` that computes the point for its tick's grid time and stamps the command when it
    sends it, ``send_jitter_s`` (uniform, 0 to this) plus the loop's own lateness after that time
    (``seq`` counts grid periods: a period the loop missed skips a number). ``"grid"``: the same
    loop, stamping each command with its grid time exactly. Either way the path a setpoint is
    judged against is the points at the times they were for.

    ``hold_up_every`` (with ``"send"`` or ``"grid"``; 0: never): at one tick in that many, on
    average, the loop is held up for 10-30 ms (a loaded host), and it then catches up, sending
    the points due meanwhile as fast as it goes, none skipped.
    """
    import random
    first = client.wait_for_setpoint(wait_s)
    if first is None:
        raise TimeoutError(f"no setpoint on {client.names.setpoint!r} within {wait_s} s: is dujd running?")
    home = fk.forward(list(first.positions))
    run = CircleRun(center_m=list(home["position"]), orientation_xyzw=list(home["quaternion"]))
    sent: dict[int, PoseCommand] = {}
    history: list[PoseCommand] = []  # the commanded path: the last commands, oldest first
    times: list[int] = []  # the time each of them is for, ns
    carried: list[JointSetpoint] = []  # setpoints whose path point is past the newest command yet
    last_seq = first.seq
    period = 1.0 / rate_hz
    start = time.monotonic_ns() * 1e-9
    next_tick = start
    next_report = start + 1.0
    t0_ns = None  # stamp of the first command
    last_k = -1
    while True:
        now_ns = time.monotonic_ns()
        now = now_ns * 1e-9
        t = now - start
        if t >= duration_s:
            break
        if stamp in ("send", "grid"):
            # The grid tick this iteration serves (a missed one skips its seq), its point, then
            # the send a little later, stamped when it goes.
            k = math.floor(t * rate_hz)
            if hold_up_every > 0 and run.commands:
                # Catches up: every tick served, the ones due meanwhile sent at once.
                k = last_k + 1
                time.sleep(max(0.0, start + k * period - time.monotonic_ns() * 1e-9))
                if random.random() < 1.0 / hold_up_every:
                    time.sleep(random.uniform(0.010, 0.030))
            elif run.commands and k <= last_k:
                # Still in the tick already served (this loop caught up after falling behind):
                # wait for the next one, never send a point before the time it is for.
                k = last_k + 1
                time.sleep(max(0.0, start + k * period - time.monotonic_ns() * 1e-9))
            last_k = k
            due_ns = int(start * 1e9) + int(k * period * 1e9)
            point = circle_point(run.center_m, radius_m, period_s, ramp_s, k * period)
            if send_jitter_s > 0:
                time.sleep(random.uniform(0.0, send_jitter_s))
            exact = due_ns if stamp == "grid" else None  # None: stamped when sent
            cmd = client.publish_pose(point, run.orientation_xyzw, seq=k + 1, stamp_ns=exact)
        else:
            # Stamped with the instant the point is for: the daemon follows commands by their stamps.
            due_ns = now_ns
            point = circle_point(run.center_m, radius_m, period_s, ramp_s, t)
            cmd = client.publish_pose(point, run.orientation_xyzw, stamp_ns=now_ns)
        sent[cmd.seq] = cmd
        history.append(cmd)
        times.append(due_ns)
        del history[: max(0, len(history) - 1000)]
        del times[: max(0, len(times) - 1000)]
        run.commands += 1
        if stamp in ("send", "grid"):
            run.stamp_lateness_ns.append((cmd.seq, cmd.stamp_ns - due_ns))
        if t0_ns is None:
            t0_ns = cmd.stamp_ns
        if len(history) >= 2 and cmd.stamp_ns - history[-2].stamp_ns > 40_000_000:
            run.command_gaps.append(((cmd.stamp_ns - t0_ns) * 1e-9, (cmd.stamp_ns - history[-2].stamp_ns) * 1e-9))

        received = list(client.receive_setpoints())
        run.setpoints += len(received)
        answered = carried + [sp for sp in received if sp.command_seq in sent]
        for sp in received:
            if sp.seq > last_seq + 1:
                run.seq_gaps += sp.seq - last_seq - 1
            last_seq = max(last_seq, sp.seq)
        # A setpoint answers the path at its path time: judged once this client has
        # sent the command after that time.
        judged = [(sp, path_position(history, sp.path_time_ns, times)) for sp in answered if sp.path_time_ns]
        judged = [(sp, at) for sp, at in judged if at is not None]
        pending = [sp for sp in answered if times and sp.path_time_ns >= times[-1]]
        for (sp, at), pose in zip(judged, fk.forward_many([list(sp.positions) for sp, _ in judged])):
            c = sent[sp.command_seq]
            run.checks.append(
                SetpointCheck(
                    t_s=(sp.published_ns - t0_ns) * 1e-9,
                    seq=sp.seq,
                    command_seq=sp.command_seq,
                    status=SetpointStatus.decode(sp.status),
                    flags=sp.flags,
                    cpe_m=sp.cpe_m,
                    fk_error_m=math.dist(pose["position"], at),
                    fk_orientation_error_rad=orientation_error_rad(pose, c),
                )
            )
        # Commands older than the newest answered one are never answered again (the setpoints
        # still waiting for the path past their time keep theirs).
        if answered:
            newest = min([answered[-1].command_seq] + [sp.command_seq for sp in pending])
            for s in [s for s in sent if s < newest]:
                del sent[s]
        carried = pending

        if on_second is not None and now >= next_report:
            on_second(run, t)
            next_report += 1.0
        if hold_up_every > 0 and stamp in ("send", "grid"):
            continue  # the next tick's wait is above
        next_tick += period
        delay = next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            next_tick = time.monotonic()  # fell behind: do not burst
    return run


def motion_limited_share(checks: list[SetpointCheck]) -> float:
    """The share of ``checks`` the generator could not put on their IK target (``FLAG_MOTION_LIMITED``)."""
    return sum(1 for c in checks if c.flags & JointSetpoint.FLAG_MOTION_LIMITED) / max(1, len(checks))


def _summary(checks: list[SetpointCheck]) -> str:
    if not checks:
        return "no setpoints"
    errs = sorted(c.fk_error_m for c in checks)
    p99 = errs[min(len(errs) - 1, int(0.99 * len(errs)))]
    return (
        f"{len(checks)} setpoints, FK error median {errs[len(errs) // 2]:.2e} m, p99 {p99:.2e} m, max {errs[-1]:.2e} m,"
        f" {100 * motion_limited_share(checks):.1f} % motion-limited"
    )


def default_dujd() -> str:
    """$DUJD_BIN, else the newer of the debug and release builds, else dujd on PATH."""
    env = os.environ.get("DUJD_BIN")
    if env:
        return env
    builds = [p for p in (REPO / "target/debug/dujd", REPO / "target/release/dujd") if p.is_file()]
    if builds:
        return str(max(builds, key=lambda p: p.stat().st_mtime))
    return shutil.which("dujd") or "dujd"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--config", default=str(REPO / "config/articulated-fts.toml"), help="the daemon's config (for dujd fk and the manipulator name)")
    p.add_argument("--dujd", default=default_dujd(), help="the dujd binary (default: $DUJD_BIN, the newer of target/debug/dujd and target/release/dujd, PATH)")
    p.add_argument("--service-prefix", default=None, help="io.service-prefix of the daemon (default: from --config)")
    p.add_argument("--manipulator", default=None, help="the daemon's manipulator name (default: name in --config)")
    p.add_argument("--iceoryx-prefix", default=None, help="iceoryx2 global.prefix, as dujd run --iceoryx-prefix")
    p.add_argument("--remote", action="store_true", help="use the remote copies (PREFIX/NAME/remote/*): a controller on another host, through the Zenoh tunnel")
    p.add_argument("--radius", type=float, default=0.05, help="m")
    p.add_argument("--period", type=float, default=4.0, help="s per revolution")
    p.add_argument("--duration", type=float, default=8.0, help="s")
    p.add_argument("--rate", type=float, default=100.0, help="command rate, Hz")
    p.add_argument("--settle", type=float, default=1.5, help="s after which errors are judged")
    p.add_argument("--tolerance", type=float, default=1e-4, help="max FK error of settled tracking setpoints, m")
    p.add_argument("--stamp", choices=("pose", "grid", "send"), default="pose", help="stamp each command with the instant its point is for (pose), or, as a fixed-rate loop on a grid, with its grid time (grid) or its send time (send)")
    p.add_argument("--send-jitter-ms", type=float, default=0.0, help="with --stamp send: wait uniformly 0..this before each send, ms")
    p.add_argument("--hold-up-every", type=int, default=0, help="with --stamp send or grid: hold the loop up for 10-30 ms at one tick in this many, then catch up, no tick skipped (0: never)")
    a = p.parse_args(argv)
    if not Path(a.dujd).is_file() and shutil.which(a.dujd) is None:
        p.error(f"no dujd binary at {a.dujd!r} (it computes the FK): build it (cargo build --release --bins), or give --dujd or $DUJD_BIN")

    cfg = {}
    if a.service_prefix is None or a.manipulator is None:
        import tomllib  # Python 3.11+; give --service-prefix and --manipulator on older ones

        with open(a.config, "rb") as f:
            cfg = tomllib.load(f)
    prefix = a.service_prefix or cfg.get("io", {}).get("service-prefix", "dujd")
    manipulator = a.manipulator or cfg["name"]

    newest_status: list[LoopStatus] = []  # the newest LoopStatus read, once there is one

    def progress(run: CircleRun, t: float) -> None:
        recent = [c for c in run.checks if c.t_s >= t - 1.0]
        statuses = {}
        for c in recent:
            key = c.status.label if c.status is not None else "?"
            statuses[key] = statuses.get(key, 0) + 1
        s = client.latest_status()
        if s is not None:
            newest_status[:] = [s]
        clock = ""
        if newest_status:
            s = newest_status[0]
            base = {0: "stamps", 1: "grid"}.get(s.command_clock, s.command_clock)
            clock = f"  commands on their {base}, period {s.command_period_ns / 1e6:.3f} ms, delay {s.command_delay_ns / 1e6:.1f} ms"
        print(f"t={t:4.1f} s  {_summary(recent)}  status {statuses}{clock}", flush=True)

    delay_ns = command_delay_ns(a.config)
    with DujdClient(prefix, manipulator, iceoryx_prefix=a.iceoryx_prefix, remote=a.remote) as client, Fk(a.config, a.dujd) as fk:
        print(f"commanding {client.names.command}, reading {client.names.setpoint}", flush=True)
        run = track_circle(
            client,
            fk,
            radius_m=a.radius,
            period_s=a.period,
            duration_s=a.duration,
            rate_hz=a.rate,
            delay_ns=delay_ns,
            on_second=progress,
            stamp=a.stamp,
            send_jitter_s=a.send_jitter_ms * 1e-3,
            hold_up_every=a.hold_up_every,
        )
        status = client.latest_status() or (newest_status[0] if newest_status else None)
    print(f"centre {[round(v, 4) for v in run.center_m]} m, orientation xyzw {[round(v, 4) for v in run.orientation_xyzw]}")
    print(f"{run.commands} commands, {run.setpoints} setpoints received, {run.seq_gaps} lost to buffer overflow")
    settled = run.settled(a.settle, stall_s=delay_ns * 1e-9 + 0.030)
    print(f"settled (t >= {a.settle} s, tracking, not clamped): {_summary(settled)}")
    if status is not None:
        print(
            f"daemon: {status.ticks} ticks, {status.deadline_misses} misses, wake p99 {status.wake_lateness_ns[1] / 1e3:.0f} us,"
            f" mode {SetpointStatus.decode(status.mode).label if SetpointStatus.decode(status.mode) else status.mode}"
        )
    worst = max((c.fk_error_m for c in settled), default=math.inf)
    if worst >= a.tolerance:
        print(f"FAIL: FK error {worst:.2e} m >= {a.tolerance:.0e} m", file=sys.stderr)
        return 1
    print(f"ok: every settled setpoint within {a.tolerance:.0e} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
