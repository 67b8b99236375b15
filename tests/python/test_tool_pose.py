"""The tool pose a Python client reads from each setpoint (``JointSetpoint.tool_position_m``,
``tool_orientation_xyzw``) is the forward kinematics of the setpoint's joints at the tool point
in the world frame: checked against ``dujd fk`` of a config without ``[tool]`` and ``[base]``
(the hand in the base frame, the paper's FK) composed here, in Python, with the config's mount
and tool, on a daemon whose mount and tool are both rotated and offset, while a Python jog moves
every joint; and against ``dujd fk`` of the daemon's own config, which answers the tool's pose in
the world as the setpoints carry it (and as pose commands give it).
"""

from __future__ import annotations

import math
import time

from conftest import REPO
from dujd_client import DujdTeleop, Fk
from test_roundtrip import Daemon

CELL = REPO / "config" / "articulated-fts-cell.toml"
MANIPULATOR = "articulated-fts-cell"
# Positions in m, rpy in degrees (as the config takes them).
BASE = ([0.4, -0.3, 0.8], [5.0, -3.0, 70.0])
TOOL = ([0.02, 0.1, 0.01], [17.0, -11.0, 29.0])
TOLERANCE = 1e-12


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def apply(r, v):
    return [sum(r[i][k] * v[k] for k in range(3)) for i in range(3)]


def rpy_matrix(roll: float, pitch: float, yaw: float):
    """URDF's fixed-axis roll, pitch, yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    rz = [[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]
    ry = [[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]]
    rx = [[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]]
    return matmul(rz, matmul(ry, rx))


def quaternion_matrix(x: float, y: float, z: float, w: float):
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


IDENTITY = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def cell_config(tmp_path, name: str, base, tool):
    """The cell config with its mount ``base`` and tool ``tool``."""
    text = CELL.read_text()
    tool_old = "[tool]\nposition = [0.0, 0.1, 0.0]\nrpy = [0.0, 0.0, 0.0]\n"
    base_old = "[base]\nposition = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]\n"
    assert tool_old in text and base_old in text, "the cell file's [tool] and [base] changed"
    table = lambda name, frame: f"[{name}]\nposition = {frame[0]}\nrpy = {frame[1]}\n"
    path = tmp_path / name
    path.write_text(text.replace(tool_old, table("tool", tool)).replace(base_old, table("base", base)))
    return path


def test_the_setpoints_tool_pose_is_fk_times_the_tool_in_the_world(dujd_bin, tmp_path):
    config = cell_config(tmp_path, "cell-mounted.toml", BASE, TOOL)
    daemon = Daemon(dujd_bin, tmp_path)
    daemon.config = config
    daemon.start()
    try:
        with DujdTeleop(
            daemon.service_prefix, MANIPULATOR, kind="jog", iceoryx_prefix=daemon.iceoryx_prefix, node_name="pytest_jog"
        ) as jog:
            assert jog.wait_for_setpoint(10.0) is not None, daemon.stderr()
            setpoints = []
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                jog.publish_jog([0.3, -0.2, 0.25, 0.5, -0.4, 0.35])
                setpoints.extend(jog.receive_setpoints())
                time.sleep(0.005)
            setpoints.extend(jog.receive_setpoints())
    finally:
        daemon.stop()
        daemon.remove_files()
    assert len(setpoints) > 500, f"{len(setpoints)} setpoints"
    checked = setpoints[::5]
    rb, pb = rpy_matrix(*map(math.radians, BASE[1])), BASE[0]
    rt, pt = rpy_matrix(*map(math.radians, TOOL[1])), TOOL[0]
    with Fk(cell_config(tmp_path, "cell-bare.toml", IDENTITY, IDENTITY), dujd_bin) as fk:
        hands = fk.forward_many([list(s.positions) for s in checked])
    with Fk(config, dujd_bin) as fk:
        tools = fk.forward_many([list(s.positions) for s in checked])
    worst_p = worst_r = worst_fk = 0.0
    for s, hand, tool in zip(checked, hands, tools):
        rh, ph = hand["rotation"], hand["position"]
        r = matmul(rb, matmul(rh, rt))
        p = [a + b for a, b in zip(pb, apply(rb, [u + v for u, v in zip(ph, apply(rh, pt))]))]
        got_r = quaternion_matrix(*s.tool_orientation_xyzw)
        worst_p = max(worst_p, max(abs(a - b) for a, b in zip(s.tool_position_m, p)))
        worst_r = max(worst_r, max(abs(got_r[i][j] - r[i][j]) for i in range(3) for j in range(3)))
        worst_fk = max(worst_fk, max(abs(a - b) for a, b in zip(s.tool_position_m, tool["position"])))
        worst_fk = max(worst_fk, max(abs(got_r[i][j] - tool["rotation"][i][j]) for i in range(3) for j in range(3)))
    moved = max(math.dist(s.tool_position_m, checked[0].tool_position_m) for s in checked)
    print(f"{len(checked)} setpoints checked, tool moved {moved:.3f} m: position {worst_p:.1e} m, rotation {worst_r:.1e}; "
          f"against dujd fk of the cell: {worst_fk:.1e}")
    assert moved > 0.02, f"the jog moved the tool {moved} m only"
    assert worst_p <= TOLERANCE, worst_p
    assert worst_r <= TOLERANCE, worst_r
    assert worst_fk <= TOLERANCE, f"dujd fk of the daemon's config is not the setpoints' tool pose: {worst_fk}"
