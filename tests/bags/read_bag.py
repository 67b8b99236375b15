"""Reads an MCAP file as a rosbag2 bag with rosbags (PyPI; its own MCAP reader and CDR
deserialiser, the schemas taken from the file) and deserialises every message.

    read_bag.py FILE.mcap

Prints one JSON object: each topic's message type and count, for the sensor_msgs/JointState
and PoseStamped topics the first message's fields, and for dujd_msgs/msg/Tick how many ticks'
phases add up (tick_ns = finished_ns - woke_ns ...), so a test can compare them with its own.
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader


def main():
    out = {}
    with AnyReader([Path(sys.argv[1])]) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            entry = out.setdefault(connection.topic, {"type": connection.msgtype, "count": 0})
            entry["count"] += 1
            if connection.msgtype == "dujd_msgs/msg/Tick":
                # The phases follow four bools: wrong alignment would break these sums.
                ok = msg.tick_ns == msg.finished_ns - msg.woke_ns and msg.compute_ns == msg.publish_ns - msg.now_ns
                entry["consistent"] = entry.get("consistent", 0) + int(ok)
            if entry["count"] == 1 and connection.msgtype == "sensor_msgs/msg/JointState":
                entry["first"] = {"name": list(msg.name), "position": [float(x) for x in msg.position]}
            if entry["count"] == 1 and connection.msgtype == "geometry_msgs/msg/PoseStamped":
                p = msg.pose.position
                entry["first"] = {"frame_id": msg.header.frame_id, "position": [p.x, p.y, p.z]}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
