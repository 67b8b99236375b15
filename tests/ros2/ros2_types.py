"""ROS 2 message types as a ROS 2 node puts them on the wire, declared for Cyclone DDS's Python
binding (``cyclonedds`` from PyPI, which carries its own C library: no ROS installation).

A ROS 2 node with rmw_cyclonedds or rmw_fastrtps publishes topic ``/x`` as DDS topic ``rt/x``,
with type ``<pkg>::msg::dds_::<Type>_``, CDR little-endian, every struct ``@final`` with ROS's
fields in order. These declarations follow the ``.msg`` files of Humble and Jazzy (identical for
these types); ``rmw_dds_common``'s graph message differs between them (the GID: 24 bytes up to
Humble, 16 from Iron), so it comes in both layouts (:func:`participant_entities_info`).

Each type is built by :func:`ros_msg` from its fields as the ``.msg`` file lists them. No
``from __future__ import annotations`` here: Cyclone resolves the field types at run time.
"""


import types
from dataclasses import dataclass

import cyclonedds.idl.annotations as annotate
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32


def ros_msg(package: str, name: str, fields: dict, typename: str | None = None) -> type:
    """The ROS 2 message ``package/msg/name`` with ``fields`` (name -> type, in the ``.msg``
    file's order) as a Cyclone ``@final`` dataclass with ROS 2's DDS type name."""

    def body(ns: dict) -> None:
        ns.update(__annotations__=dict(fields), __module__=__name__, __qualname__=name)

    kwds = {"typename": typename or f"{package}::msg::dds_::{name}_"}
    return dataclass(annotate.final(types.new_class(name, (IdlStruct,), kwds, body)))


XYZ = {"x": float64, "y": float64, "z": float64}

Time = ros_msg("builtin_interfaces", "Time", {"sec": int32, "nanosec": uint32})
Header = ros_msg("std_msgs", "Header", {"stamp": Time, "frame_id": str})
Point = ros_msg("geometry_msgs", "Point", XYZ)
Vector3 = ros_msg("geometry_msgs", "Vector3", XYZ)
Quaternion = ros_msg("geometry_msgs", "Quaternion", {**XYZ, "w": float64})
Pose = ros_msg("geometry_msgs", "Pose", {"position": Point, "orientation": Quaternion})
PoseStamped = ros_msg("geometry_msgs", "PoseStamped", {"header": Header, "pose": Pose})
Twist = ros_msg("geometry_msgs", "Twist", {"linear": Vector3, "angular": Vector3})
TwistStamped = ros_msg("geometry_msgs", "TwistStamped", {"header": Header, "twist": Twist})
JointJog = ros_msg(
    "control_msgs",
    "JointJog",
    {"header": Header, "joint_names": sequence[str], "displacements": sequence[float64], "velocities": sequence[float64], "duration": float64},
)
JointState = ros_msg(
    "sensor_msgs",
    "JointState",
    {"header": Header, "name": sequence[str], "position": sequence[float64], "velocity": sequence[float64], "effort": sequence[float64]},
)
MultiArrayDimension = ros_msg("std_msgs", "MultiArrayDimension", {"label": str, "size": uint32, "stride": uint32})
MultiArrayLayout = ros_msg("std_msgs", "MultiArrayLayout", {"dim": sequence[MultiArrayDimension], "data_offset": uint32})
Float64MultiArray = ros_msg("std_msgs", "Float64MultiArray", {"layout": MultiArrayLayout, "data": sequence[float64]})
KeyValue = ros_msg("diagnostic_msgs", "KeyValue", {"key": str, "value": str})
DiagnosticStatus = ros_msg(
    "diagnostic_msgs",
    "DiagnosticStatus",
    {"level": uint8, "name": str, "message": str, "hardware_id": str, "values": sequence[KeyValue]},
)
DiagnosticArray = ros_msg("diagnostic_msgs", "DiagnosticArray", {"header": Header, "status": sequence[DiagnosticStatus]})

# Not a ROS type: a publisher that declares PoseStamped with its header only (another definition
# under the same name), whose samples a PoseStamped reader cannot decode.
TruncatedPoseStamped = ros_msg("geometry_msgs", "TruncatedPoseStamped", {"header": Header}, typename="geometry_msgs::msg::dds_::PoseStamped_")


def participant_entities_info(distro: str):
    """``rmw_dds_common/msg/ParticipantEntitiesInfo`` (topic ``ros_discovery_info``) as the
    distribution defines it: the GID holds 24 bytes in Humble, 16 in Iron and later."""
    gid_bytes = {"humble": 24, "jazzy": 16}[distro]
    gid = ros_msg("rmw_dds_common", "Gid", {"data": array[uint8, gid_bytes]})
    node = ros_msg(
        "rmw_dds_common",
        "NodeEntitiesInfo",
        {"node_namespace": str, "node_name": str, "reader_gid_seq": sequence[gid], "writer_gid_seq": sequence[gid]},
    )
    info = ros_msg("rmw_dds_common", "ParticipantEntitiesInfo", {"gid": gid, "node_entities_info_seq": sequence[node]})
    return info, gid_bytes
