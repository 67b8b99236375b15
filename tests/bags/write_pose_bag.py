"""Writes a rosbag2 MCAP bag with rosbags (PyPI; its own CDR serialiser and MCAP writer, no dujd
code): the rows of a dujd trajectory CSV as geometry_msgs/msg/PoseStamped on /teleop/pose_target,
stamped and logged at `--time-scale` times the rows' times (2: played at half speed), and a few
sensor_msgs/msg/JointState on /joint_states beside them (a bag holds more than poses).

    write_pose_bag.py TRAJECTORY.csv OUT_DIR [--time-scale 2] [--frame base_link] [--bad-stamp N]

``--bad-stamp N`` writes pose N's (from 0) header stamp malformed, ``nanosec`` = 10⁹ (outside
input the reader must refuse, naming it).

OUT_DIR must not exist; the bag is OUT_DIR/OUT_DIR.mcap (rosbag2's layout, with metadata.yaml).
Prints the MCAP file's path, the number of poses and the bag's length in seconds.
"""

import argparse
import csv
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

START_NS = 1_766_000_000_000_000_000  # a wall-clock date, as a real recording has


def rows(path):
    with open(path) as f:
        lines = [line for line in f if line.strip() and not line.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    for r in reader:
        yield [float(r[k]) for k in ("t_s", "x", "y", "z", "qx", "qy", "qz", "qw")]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("trajectory")
    p.add_argument("out")
    p.add_argument("--time-scale", type=float, default=1.0)
    p.add_argument("--frame", default="base_link")
    p.add_argument("--bad-stamp", type=int, help="this pose's stamp gets nanosec = 10^9")
    a = p.parse_args()
    ts = get_typestore(Stores.ROS2_HUMBLE)
    PoseStamped = ts.types["geometry_msgs/msg/PoseStamped"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Pose = ts.types["geometry_msgs/msg/Pose"]
    Point = ts.types["geometry_msgs/msg/Point"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    JointState = ts.types["sensor_msgs/msg/JointState"]
    import numpy as np

    poses = 0
    last_ns = START_NS
    with Writer(a.out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        pose_c = w.add_connection("/teleop/pose_target", PoseStamped.__msgtype__, typestore=ts)
        state_c = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        for i, (t, x, y, z, qx, qy, qz, qw) in enumerate(rows(a.trajectory)):
            ns = START_NS + round(t * a.time_scale * 1e9)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            pose_stamp = Time(sec=ns // 1_000_000_000, nanosec=1_000_000_000) if i == a.bad_stamp else stamp
            msg = PoseStamped(
                header=Header(stamp=pose_stamp, frame_id=a.frame),
                pose=Pose(position=Point(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
            )
            w.write(pose_c, ns, ts.serialize_cdr(msg, PoseStamped.__msgtype__))
            poses += 1
            last_ns = ns
            if i % 50 == 0:
                js = JointState(
                    header=Header(stamp=stamp, frame_id=""),
                    name=["joint_1"],
                    position=np.array([0.1 * i], dtype=np.float64),
                    velocity=np.array([], dtype=np.float64),
                    effort=np.array([], dtype=np.float64),
                )
                w.write(state_c, ns, ts.serialize_cdr(js, JointState.__msgtype__))
    out = Path(a.out)
    mcap = next(out.glob("*.mcap"))
    print(mcap, poses, (last_ns - START_NS) * 1e-9)


if __name__ == "__main__":
    main()
