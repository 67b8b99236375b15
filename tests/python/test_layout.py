"""The Python ``ctypes`` mirrors agree with the Rust payloads field by field, and the Python
client's QoS is the protocol's.

iceoryx2 only compares type name, size and alignment when a Python peer opens a service; two
fields swapped, or a field renamed or retyped at the same size, would pass it and corrupt every
message. So this compares everything ``messages::layout::describe()`` reports (type names,
sizes, alignments, field names, offsets, sizes, kinds, and the set of types) with the mirrors
in ``client-example/python/dujd_messages.py``, and fails when either side has a field the
other lacks. The QoS the Python client requests (read from ``dujd_protocol.json`` beside it)
must equal the services' QoS the Rust side reports (``messages::qos``), value by value.

The Rust side comes from ``cargo run -q -p messages --example layout`` (the protocol JSON:
``{"payloads": [...], "services": [...]}``), or from ``$DUJD_LAYOUT_BIN`` (a prebuilt example)
or ``$DUJD_LAYOUT_JSON`` (a file) when set.
"""

from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys

import iceoryx2 as iox2
import pytest

from conftest import REPO
import dujd_messages
from dujd_messages import (
    PAYLOADS,
    CommandKind,
    JointJogCommand,
    JointSetpoint,
    JointState,
    LoopStatus,
    PoseCommand,
    SetpointStatus,
    TwistCommand,
    ctypes_layout,
)


def rust_protocol() -> dict:
    path = os.environ.get("DUJD_LAYOUT_JSON")
    if path:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    binary = os.environ.get("DUJD_LAYOUT_BIN")
    cmd = [binary] if binary else ["cargo", "run", "-q", "-p", "messages", "--example", "layout"]
    out = subprocess.run(cmd, cwd=REPO, check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def layout_differences(rust: list[dict], python: list[dict]) -> list[str]:
    """Every way the two layout lists disagree, as readable lines (empty when they agree)."""
    diffs = []
    by_name_r = {t["type_name"]: t for t in rust}
    by_name_p = {t["type_name"]: t for t in python}
    for name in by_name_r.keys() - by_name_p.keys():
        diffs.append(f"{name}: in Rust, no Python mirror")
    for name in by_name_p.keys() - by_name_r.keys():
        diffs.append(f"{name}: Python mirror of a type Rust does not have")
    for name in [n for n in by_name_r if n in by_name_p]:
        r, p = by_name_r[name], by_name_p[name]
        for key in ("size", "align"):
            if r[key] != p[key]:
                diffs.append(f"{name}: {key} Rust {r[key]} != Python {p[key]}")
        rf = {f["name"]: f for f in r["fields"]}
        pf = {f["name"]: f for f in p["fields"]}
        for f in r["fields"]:
            if f["name"] not in pf:
                diffs.append(f"{name}.{f['name']}: in Rust ({f['kind']} at {f['offset']}), missing in Python")
        for f in p["fields"]:
            if f["name"] not in rf:
                diffs.append(f"{name}.{f['name']}: in Python ({f['kind']} at {f['offset']}), missing in Rust")
        for f in r["fields"]:
            q = pf.get(f["name"])
            if q is None:
                continue
            for key in ("offset", "size", "kind"):
                if f[key] != q[key]:
                    diffs.append(f"{name}.{f['name']}: {key} Rust {f[key]} != Python {q[key]}")
        order_r = [f["name"] for f in r["fields"]]
        order_p = [f["name"] for f in p["fields"]]
        if set(order_r) == set(order_p) and order_r != order_p:
            diffs.append(f"{name}: field order Rust {order_r} != Python {order_p}")
    return diffs


@pytest.fixture(scope="module")
def protocol() -> dict:
    return rust_protocol()


@pytest.fixture(scope="module")
def rust(protocol) -> list[dict]:
    return protocol["payloads"]


def test_python_mirrors_match_the_rust_layout_field_by_field(rust):
    python = [ctypes_layout(t) for t in PAYLOADS]
    diffs = layout_differences(rust, python)
    assert not diffs, "Python ctypes mirrors disagree with messages::layout::describe():\n  " + "\n  ".join(diffs)


def test_mirrors_are_listed_in_the_rust_order_with_the_protocol_sizes(rust):
    assert [t["type_name"] for t in rust] == [t.type_name() for t in PAYLOADS]
    assert [(ctypes.sizeof(t), ctypes.alignment(t)) for t in PAYLOADS] == [
        (80, 8), (280, 8), (360, 8), (120, 8), (72, 8), (72, 8)
    ]


def test_iceoryx2_sees_the_rust_type_names():
    # What the bindings put into the service's type details (get_type_name prefers type_name()).
    assert [iox2.get_type_name(t) for t in PAYLOADS] == [
        "dujd.PoseCommand.v1",
        "dujd.JointSetpoint.v4",
        "dujd.LoopStatus.v5",
        "dujd.JointState.v1",
        "dujd.TwistCommand.v1",
        "dujd.JointJogCommand.v1",
    ]


# One value written through a mirror, and the offset the protocol gives its field: (payload,
# field, element of an array field or None, value, the field's offset in bytes).
PLACEMENTS = [
    (JointSetpoint, "seq", None, 0x0102030405060708, 0),
    (JointSetpoint, "published_ns", None, 22, 16),
    (JointSetpoint, "positions", 5, 1.5, 40),
    (JointSetpoint, "velocities", 0, -2.5, 88),
    (JointSetpoint, "accelerations", 5, 3.25, 136),
    (JointSetpoint, "flags", None, 0xA1B2C3D4, 212),
    (JointSetpoint, "path_time_ns", None, 0x1112131415161718, 216),
    (JointSetpoint, "tool_position_m", 1, 0.75, 224),
    (JointSetpoint, "tool_orientation_xyzw", 3, -1.0, 248),  # w, the last field
    (JointState, "stamp_ns", None, 0x1122334455667788, 8),
    (JointState, "positions", 0, 0.5, 16),
    (JointState, "velocities", 5, -1.25, 64),
    (JointState, "valid", None, JointState.VALID_POSITIONS | JointState.VALID_VELOCITIES, 112),
    (TwistCommand, "linear_m_s", 2, -0.5, 16),
    (TwistCommand, "angular_rad_s", 0, 0.25, 40),
    (TwistCommand, "frame", None, TwistCommand.FRAME_TOOL, 64),
    (TwistCommand, "flags", None, TwistCommand.FLAG_UNITLESS, 68),
    (JointJogCommand, "velocities", 5, 1.5, 16),
    (JointJogCommand, "mask", None, JointJogCommand.MASK_ALL, 64),
    (JointJogCommand, "flags", None, JointJogCommand.FLAG_UNITLESS, 68),
    (LoopStatus, "tool_orientation_xyzw", 3, 1.0, 272),
    (LoopStatus, "kind_refused_commands", None, 0x0102030405060708, 304),
    (LoopStatus, "kind_switches", None, 2, 312),
    (LoopStatus, "guard_decelerate_ticks", None, 3, 320),
    (LoopStatus, "guard_halt_ticks", None, 4, 328),
    (LoopStatus, "guard_stops", None, 5, 336),
    (LoopStatus, "speed_limited_ticks", None, 6, 344),
    (LoopStatus, "velocity_receive_errors", None, 0x1112131415161718, 352),  # the last field
]


@pytest.mark.parametrize(
    "payload, field, element, value, offset",
    PLACEMENTS,
    ids=[f"{p.__name__}.{f}" + ("" if e is None else f"[{e}]") for p, f, e, _, _ in PLACEMENTS],
)
def test_a_value_lands_in_the_bytes_where_the_rust_offset_says(rust, payload, field, element, value, offset):
    msg = payload()
    ctype = dict(payload._fields_)[field]
    if element is None:
        setattr(msg, field, value)
    else:
        getattr(msg, field)[element] = value
        ctype = ctype._type_
    at = offset + (element or 0) * ctypes.sizeof(ctype)
    assert _field(rust, payload.type_name(), field)["offset"] == offset
    raw = bytes(msg)
    assert raw[at : at + ctypes.sizeof(ctype)] == bytes(ctype(value))
    assert not any(raw[:at] + raw[at + ctypes.sizeof(ctype) :]), "the value landed elsewhere too"


def test_the_teleop_counters_of_a_status_read_from_its_bytes():
    raw = bytearray(ctypes.sizeof(LoopStatus))
    for i, name in enumerate(LoopStatus.TELEOP_COUNTERS):
        offset = getattr(LoopStatus, name).offset
        raw[offset : offset + 8] = (1000 + i).to_bytes(8, sys.byteorder)
    status = LoopStatus.from_buffer_copy(bytes(raw))
    assert status.teleop_counters() == {name: 1000 + i for i, name in enumerate(LoopStatus.TELEOP_COUNTERS)}
    assert [getattr(LoopStatus, n).offset for n in LoopStatus.TELEOP_COUNTERS] == list(range(304, 360, 8))
    assert status.ticks == 0 and status.command_kind == 0


def test_command_kinds_are_the_rust_numbers():
    assert [int(k) for k in CommandKind] == [0, 1, 2, 3]


def _field(rust: list[dict], type_name: str, field: str) -> dict:
    t = next(t for t in rust if t["type_name"] == type_name)
    return next(f for f in t["fields"] if f["name"] == field)


def test_joint_state_valid_bits_are_positions_0_to_5_and_velocities_8_to_13():
    st = JointState()
    assert not any(st.position_valid(i) or st.velocity_valid(i) for i in range(6))
    st.valid = (1 << 2) | (1 << (8 + 4))
    assert [i for i in range(6) if st.position_valid(i)] == [2]
    assert [i for i in range(6) if st.velocity_valid(i)] == [4]
    st.valid = JointState.VALID_POSITIONS | JointState.VALID_VELOCITIES
    assert all(st.position_valid(i) and st.velocity_valid(i) for i in range(6))
    assert not st.position_valid(6) and not st.velocity_valid(-1)
    assert (JointState.VALID_POSITIONS, JointState.VALID_VELOCITIES) == (0x3F, 0x3F00)


def test_flags_are_the_rust_bits():
    assert (
        JointSetpoint.FLAG_MOTION_LIMITED,
        JointSetpoint.FLAG_POSITION_LIMITED,
        JointSetpoint.FLAG_STOPPING,
        JointSetpoint.FLAG_EXTRAPOLATED,
        JointSetpoint.FLAG_REMOTE_COMMAND,
        JointSetpoint.FLAG_SPEED_LIMITED,
    ) == (1, 2, 4, 8, 16, 32)
    assert JointSetpoint.KNOWN_FLAGS == 0b111111
    assert (TwistCommand.FLAG_UNITLESS, JointJogCommand.FLAG_UNITLESS, JointJogCommand.MASK_ALL) == (1, 1, 0x3F)
    assert (PoseCommand.FLAG_ALLOW_BRANCH_CHANGE, PoseCommand.KNOWN_FLAGS) == (1, 1)
    assert not hasattr(JointSetpoint, "FLAG_VELOCITY_LIMITED"), "renamed FLAG_MOTION_LIMITED in v2"


def test_status_codes_match_the_rust_enum():
    assert [s.label for s in SetpointStatus] == [
        "waiting",
        "tracking",
        "damped",
        "holding-stale",
        "rejected",
        "unreachable",
        "not-converged",
        "solving",
        "waiting-for-state",
        "shutting-down",
        "following-error",
        "state-stale",
        "branch-change-needed",
        "stalled",
        "decelerate-singularity",
        "halt-singularity",
        "decelerate-collision",
        "halt-collision",
        "decelerate-fence",
        "halt-fence",
        "decelerate-joint-limit",
        "halt-joint-limit",
    ]
    assert [int(s) for s in SetpointStatus] == list(range(22))
    assert SetpointStatus.decode(13) == SetpointStatus.STALLED
    assert SetpointStatus.decode(22) is None
    assert [s.label for s in SetpointStatus if s.is_tracking] == [
        "tracking", "damped", "decelerate-singularity", "decelerate-collision", "decelerate-fence", "decelerate-joint-limit"
    ]
    assert SetpointStatus.HALT_FENCE.guard == ("fence", True)
    assert SetpointStatus.DECELERATE_JOINT_LIMIT.guard == ("joint-limit", False)
    assert SetpointStatus.TRACKING.guard is None
    assert [s for s in SetpointStatus if s.is_fault] == [SetpointStatus.FOLLOWING_ERROR, SetpointStatus.STATE_STALE, SetpointStatus.STALLED]


def test_the_comparison_reports_a_field_present_on_one_side_only():
    # The comparison itself must not be blind. Checked on the Python layouts alone, so this
    # test does not depend on the two sides agreeing.
    base = [ctypes_layout(t) for t in PAYLOADS]
    extra = json.loads(json.dumps(base))
    extra[1]["fields"].append({"name": "torque_limit", "offset": 280, "size": 8, "kind": "f64"})
    extra[1]["size"] = 288
    assert layout_differences(base, base) == []
    assert "dujd.JointSetpoint.v4.torque_limit: in Rust (f64 at 280), missing in Python" in layout_differences(extra, base)
    assert "dujd.JointSetpoint.v4.torque_limit: in Python (f64 at 280), missing in Rust" in layout_differences(base, extra)
    swapped = json.loads(json.dumps(base))
    f = swapped[1]["fields"]
    assert (f[11]["name"], f[12]["name"]) == ("branch", "iterations")
    f[11], f[12] = {**f[12], "offset": 204}, {**f[11], "offset": 208}  # branch <-> iterations, same size
    assert any("field order" in d for d in layout_differences(swapped, base))
    # The same for the joint state: velocities <-> positions, same size.
    swapped = json.loads(json.dumps(base))
    f = swapped[3]["fields"]
    f[2], f[3] = {**f[3], "offset": 16}, {**f[2], "offset": 64}
    assert any("dujd.JointState.v1: field order" in d for d in layout_differences(swapped, base))


def test_the_python_client_requests_exactly_the_rust_qos_of_every_service(protocol):
    rust_qos = {s["topic"]: s["qos"] for s in protocol["services"]}
    python_qos = {
        "pose_command": dujd_messages.COMMAND_QOS,
        "joint_setpoint": dujd_messages.SETPOINT_QOS,
        "loop_status": dujd_messages.STATUS_QOS,
        "joint_state": dujd_messages.STATE_QOS,
        "twist_command": dujd_messages.TWIST_QOS,
        "joint_jog_command": dujd_messages.JOG_QOS,
    }
    assert rust_qos.keys() == python_qos.keys()
    for topic, qos in python_qos.items():
        assert dujd_messages.TopicQos(**rust_qos[topic]) == qos, topic
    # The shipped copy the client reads is the Rust output, payloads included.
    assert dujd_messages.load_protocol() == protocol, (
        "client-example/python/dujd_protocol.json is out of date: "
        "cargo run -q -p messages --example layout > client-example/python/dujd_protocol.json"
    )


def test_services_name_the_python_topics_payloads_and_publishers(protocol):
    names = dujd_messages.ServiceNames.new("p", "arm")
    all_names = (names.command, names.setpoint, names.status, names.state, names.twist, names.jog)
    topics = [n.rsplit("/", 1)[1] for n in all_names]
    assert topics == ["pose_command", "joint_setpoint", "loop_status", "joint_state", "twist_command", "joint_jog_command"]
    assert [s["topic"] for s in protocol["services"]] == topics
    assert [s["type_name"] for s in protocol["services"]] == [t.type_name() for t in PAYLOADS]
    assert [s["publisher"] for s in protocol["services"]] == [
        "controller", "daemon", "daemon", "driver", "controller", "controller"
    ]
    for s in protocol["services"]:
        assert s["qos"]["max_publishers"] == 1, s["topic"]


def test_qos_from_json_rejects_a_value_this_client_does_not_know():
    extra = {"services": [{"topic": "t", "qos": {**vars(dujd_messages.COMMAND_QOS), "max_listeners": 3}}]}
    with pytest.raises(TypeError):
        dujd_messages.services_qos(extra)
