"""A remote Python controller (``DujdClient(..., remote=True)``) notifies its command copy's wake
event after every pose, as ``messages::ControllerPorts`` does on the remote copies: the bridge on
its host waits on that event and forwards each command at once, instead of at its fallback poll
(``dujd-bridge --poll-ms``, 10 ms). No daemon is needed: a listener on the event, opened with the
protocol's ``remote_wake`` QoS, stands in for the bridge."""

from __future__ import annotations

import glob
import os
import uuid

import iceoryx2 as iox2

from dujd_client import DujdClient, _create_node
from dujd_messages import REMOTE_WAKE_QOS

MANIPULATOR = "articulated-fts"


def test_a_remote_python_controller_wakes_the_bridge_after_every_pose():
    tag = uuid.uuid4().hex[:12]
    service_prefix, iceoryx_prefix = f"test/{tag}", f"{tag}_"
    try:
        with DujdClient(service_prefix, MANIPULATOR, iceoryx_prefix=iceoryx_prefix, remote=True) as client:
            bridge = _create_node("pytest_bridge", iceoryx_prefix)
            q = REMOTE_WAKE_QOS
            event = (
                bridge.service_builder(iox2.ServiceName.new(client.names.command))
                .event()
                .max_notifiers(q.max_notifiers)
                .max_listeners(q.max_listeners)
                .max_nodes(q.max_nodes)
                .open()
            )
            listener = event.listener_builder().create()
            try:
                assert listener.try_wait() == [], "a wake before any command"
                for k in range(3):
                    client.publish_pose([0.5, 0.1 * k, 0.6])
                    assert len(listener.try_wait()) == 1, f"pose {k + 1} woke no one"
                assert listener.try_wait() == [], "a wake with no command behind it"
            finally:
                listener.delete()
    finally:
        for path in glob.glob(f"/dev/shm/{iceoryx_prefix}*") + glob.glob(f"/tmp/iceoryx2/*/{iceoryx_prefix}*"):
            os.remove(path)
