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

import iceoryx2 as iox2
import pytest

from conftest import REPO
import dujd_messages
from dujd_messages import PAYLOADS, JointSetpoint, LoopStatus, PoseCommand, SetpointStatus, ctypes_layout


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
    assert [(ctypes.sizeof(t), ctypes.alignment(t)) for t in PAYLOADS] == [(80, 8), (112, 8), (176, 8)]


def test_iceoryx2_sees_the_rust_type_names():
    # What the bindings put into the service's type details (get_type_name prefers type_name()).
    assert [iox2.get_type_name(t) for t in (PoseCommand, JointSetpoint, LoopStatus)] == [
        "dujd.PoseCommand.v1",
        "dujd.JointSetpoint.v1",
        "dujd.LoopStatus.v2",
    ]


def test_bytes_land_where_the_rust_offsets_say():
    sp = JointSetpoint()
    sp.seq = 0x0102030405060708
    sp.joints[5] = 1.5
    sp.flags = 0xA1B2C3D4
    raw = bytes(sp)
    assert raw[0:8] == (0x0102030405060708).to_bytes(8, "little")
    assert raw[72:80] == bytes(ctypes.c_double(1.5))  # joints at 32, element 5 at 32 + 40
    assert raw[108:112] == (0xA1B2C3D4).to_bytes(4, "little")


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
    ]
    assert SetpointStatus.decode(8) is None


def test_the_comparison_reports_a_field_present_on_one_side_only():
    # The comparison itself must not be blind. Checked on the Python layouts alone, so this
    # test does not depend on the two sides agreeing.
    base = [ctypes_layout(t) for t in PAYLOADS]
    extra = json.loads(json.dumps(base))
    extra[1]["fields"].append({"name": "torque_limit", "offset": 112, "size": 8, "kind": "f64"})
    extra[1]["size"] = 120
    assert layout_differences(base, base) == []
    assert "dujd.JointSetpoint.v1.torque_limit: in Rust (f64 at 112), missing in Python" in layout_differences(extra, base)
    assert "dujd.JointSetpoint.v1.torque_limit: in Python (f64 at 112), missing in Rust" in layout_differences(base, extra)
    swapped = json.loads(json.dumps(base))
    f = swapped[1]["fields"]
    f[8], f[9] = {**f[9], "offset": 100}, {**f[8], "offset": 104}  # branch <-> iterations, same size
    assert any("field order" in d for d in layout_differences(swapped, base))


def test_the_python_client_requests_exactly_the_rust_qos_of_every_service(protocol):
    rust_qos = {s["topic"]: s["qos"] for s in protocol["services"]}
    python_qos = {
        "pose_command": dujd_messages.COMMAND_QOS,
        "joint_setpoint": dujd_messages.SETPOINT_QOS,
        "loop_status": dujd_messages.STATUS_QOS,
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
    topics = [n.rsplit("/", 1)[1] for n in (names.command, names.setpoint, names.status)]
    assert [s["topic"] for s in protocol["services"]] == topics
    assert [s["type_name"] for s in protocol["services"]] == [t.type_name() for t in PAYLOADS]
    assert [s["publisher"] for s in protocol["services"]] == ["controller", "daemon", "daemon"]
    for s in protocol["services"]:
        assert s["qos"]["max_publishers"] == 1, s["topic"]


def test_qos_from_json_rejects_a_value_this_client_does_not_know():
    extra = {"services": [{"topic": "t", "qos": {**vars(dujd_messages.COMMAND_QOS), "max_listeners": 3}}]}
    with pytest.raises(TypeError):
        dujd_messages.services_qos(extra)
