//! `dujd-ros2`: any ROS 2 node can drive a dujd arm and watch it. A bridge process outside the
//! daemon's real-time loop speaks ROS 2's wire protocol (DDS/RTPS through `ros2-client` and
//! RustDDS: no ROS installation, no rcl) on one side and dujd's protocol (the `messages`
//! crate's typed iceoryx2 ports) on the other.
//!
//! | direction | ROS 2 topic (default)                       | type                              | dujd side                      |
//! |-----------|---------------------------------------------|-----------------------------------|--------------------------------|
//! | in        | `~/pose_target_cmds`                        | `geometry_msgs/msg/PoseStamped`   | `PoseCommand` (controller)     |
//! | in        | `~/delta_twist_cmds`                        | `geometry_msgs/msg/TwistStamped`  | `TwistCommand` (controller)    |
//! | in        | `~/delta_joint_cmds`                        | `control_msgs/msg/JointJog`       | `JointJogCommand` (controller) |
//! | in        | `/joint_states`                             | `sensor_msgs/msg/JointState`      | `JointState` (drive)           |
//! | out       | `~/joint_setpoints`                         | `sensor_msgs/msg/JointState`      | every `JointSetpoint`          |
//! | out       | `/forward_position_controller/commands`     | `std_msgs/msg/Float64MultiArray`  | every `JointSetpoint`          |
//! | out       | `~/answered_pose`                           | `std_msgs/msg/Header`             | the pose a setpoint first answers |
//! | out       | `/diagnostics`                              | `diagnostic_msgs/msg/DiagnosticArray` | `LoopStatus` + the bridge's counts |
//!
//! The ROS message types are `dujd-ros-msgs`'s (shared with the flight recorder). Modules, pure
//! ones first:
//! - [`config`]: the TOML file and its validation;
//! - [`stamp`]: ROS time ↔ the daemon's `CLOCK_MONOTONIC` stamps (read its docs for the rule);
//! - [`inbound`]: every check an incoming message must pass, and its conversion;
//! - [`outbound`]: setpoints and status as ROS messages;
//! - [`counters`]: what is counted (and the rate limit on the log);
//! - [`bridge`]: the loop, the only module with I/O.
//!
//! The ROS 2 distribution is a Cargo feature: `jazzy` (default) or `humble`
//! (`--no-default-features --features humble`); they differ on the wire in the ROS graph's
//! discovery messages (`ros_discovery_info`'s GID size), not in the topics above.

pub mod bridge;
pub mod config;
pub mod counters;
pub mod inbound;
pub mod outbound;
pub mod stamp;
