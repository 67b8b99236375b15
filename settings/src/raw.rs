//! The file as written: serde mirrors of each TOML table (`deny_unknown_fields`, kebab-case
//! keys, so a typo is an error; fixed-length lists are [`FixedArray`]s, so an extra element is
//! one too), in file units (degrees, milliseconds, ...). Nothing here is checked; [`RawConfig::validate`](crate::RawConfig::validate) turns them into a [`Config`](crate::Config).

use kinematics::{DampingSchedule, SolverOptions};
use serde::Deserialize;

use crate::fixed_array::FixedArray;

/// The file, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawConfig {
    /// Manipulator name: used in service names and logs.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// The arm.
    pub arm: RawArm,
    /// The wrist.
    pub wrist: RawWrist,
    /// Joint position limits.
    #[serde(default)]
    pub limits: RawJoints<FixedArray<2>>,
    /// Joint velocity limits (deg/s or m/s), every joint.
    #[serde(default)]
    pub velocity_limits: RawJoints<f64>,
    /// Joint acceleration limits (deg/s² or m/s²), every joint.
    #[serde(default)]
    pub acceleration_limits: RawJoints<f64>,
    /// Joint jerk limits (deg/s³ or m/s³), every joint.
    #[serde(default)]
    pub jerk_limits: RawJoints<f64>,
    /// Largest distance between the measured joint state and the commanded setpoint before
    /// the daemon faults and stops (deg or m; default 5 deg, 0.01 m).
    #[serde(default)]
    pub following_error: RawJoints<f64>,
    /// Solver tolerances.
    #[serde(default)]
    pub solver: RawSolver,
    /// Singularity handling.
    #[serde(default)]
    pub singularity: RawSingularity,
    /// The control loop.
    #[serde(default, rename = "loop")]
    pub control_loop: RawLoop,
    /// Shared-memory services.
    #[serde(default)]
    pub io: RawIo,
    /// The remote copies a tunnel may bridge to another host (off by default).
    #[serde(default)]
    pub remote: RawRemote,
    /// The tool frame in {H} (identity by default).
    #[serde(default)]
    pub tool: RawFrame,
    /// The base frame {B} in the world (identity by default).
    #[serde(default)]
    pub base: RawFrame,
    /// The Cartesian limits of twist commands.
    #[serde(default)]
    pub twist: RawTwist,
    /// How far from their position limits twists and jogs slow down and stop.
    #[serde(default)]
    pub joint_guard: RawJointGuard,
    /// Planes and boxes the arm stays inside (none by default).
    #[serde(default)]
    pub fence: RawFence,
    /// The self-collision guard (off unless the table is given).
    #[serde(default)]
    pub collision: Option<RawCollision>,
}

/// `[tool]`, `[base]`: a rigid transform, position in m and roll, pitch, yaw in degrees (about
/// the fixed x, y, z axes, URDF's convention).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawFrame {
    /// Translation, m.
    pub position: FixedArray<3>,
    /// Roll, pitch, yaw, degrees.
    pub rpy: FixedArray<3>,
}

/// `[twist]`: the Cartesian limits a twist is kept within (m and degrees).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawTwist {
    /// m/s.
    pub max_linear_speed: f64,
    /// deg/s.
    pub max_angular_speed: f64,
    /// m/s².
    pub max_linear_acceleration: f64,
    /// deg/s².
    pub max_angular_acceleration: f64,
    /// m/s³.
    pub max_linear_jerk: f64,
    /// deg/s³.
    pub max_angular_jerk: f64,
}

impl Default for RawTwist {
    /// MoveIt Servo's default scales (0.4 m/s, 0.8 rad/s), with accelerations a shipped joint
    /// follows in step (1 m/s², 1 rad/s²: a wrist joint of the articulated arm needs up to about
    /// twice the hand's angular acceleration, against its 4 rad/s²) and jerks ten times them.
    fn default() -> Self {
        Self {
            max_linear_speed: 0.4,
            max_angular_speed: 45.0,
            max_linear_acceleration: 1.0,
            max_angular_acceleration: 57.3,
            max_linear_jerk: 10.0,
            max_angular_jerk: 573.0,
        }
    }
}

/// `[joint-guard]`: twists and jogs slow down within `slowdown-*` of `margin-*` from a joint's
/// position limit and stop at `margin-*` (degrees for revolute joints, m for prismatic ones).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawJointGuard {
    /// Revolute joints, degrees.
    pub margin_deg: f64,
    /// Prismatic joints, m.
    pub margin_m: f64,
    /// Revolute joints, degrees.
    pub slowdown_deg: f64,
    /// Prismatic joints, m.
    pub slowdown_m: f64,
}

impl Default for RawJointGuard {
    fn default() -> Self {
        Self { margin_deg: 2.0, margin_m: 0.005, slowdown_deg: 10.0, slowdown_m: 0.05 }
    }
}

/// `[fence]`: half-spaces and boxes in {B} that every link of the arm stays inside.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawFence {
    /// Published setpoints keep at least this distance, m.
    pub margin: f64,
    /// Approaches within this of the margin slow down, m.
    pub slowdown_distance: f64,
    /// `[[fence.plane]]`.
    pub plane: Vec<RawPlane>,
    /// `[[fence.box]]`.
    #[serde(rename = "box")]
    pub boxes: Vec<RawBox>,
}

impl Default for RawFence {
    fn default() -> Self {
        Self { margin: 0.02, slowdown_distance: 0.1, plane: Vec::new(), boxes: Vec::new() }
    }
}

/// `[[fence.plane]]`: the arm stays on the `normal` side of the plane through `point`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawPlane {
    /// A point of the plane, m.
    pub point: FixedArray<3>,
    /// Toward the allowed side (need not be unit).
    pub normal: FixedArray<3>,
}

/// `[[fence.box]]`: the arm stays inside the axis-aligned box.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBox {
    /// The lowest corner, m.
    pub min: FixedArray<3>,
    /// The highest corner, m.
    pub max: FixedArray<3>,
}

/// `[collision]`: the self-collision guard on the arm's links as capsules.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawCollision {
    /// Published setpoints keep at least this distance between capsules, m.
    pub margin: f64,
    /// Approaches within this of the margin slow down, m.
    pub slowdown_distance: f64,
    /// Radius of every arm link's capsule, m.
    pub link_radius: f64,
    /// Radius of the tool's capsule, m.
    pub tool_radius: f64,
    /// `[[collision.fixed]]`: obstacles fixed in {B}.
    pub fixed: Vec<RawFixedCapsule>,
}

impl Default for RawCollision {
    fn default() -> Self {
        Self {
            margin: 0.01,
            slowdown_distance: 0.05,
            link_radius: 0.05,
            tool_radius: 0.03,
            fixed: Vec::new(),
        }
    }
}

/// `[[collision.fixed]]`: a capsule fixed in {B} (a column, a camera post).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawFixedCapsule {
    /// One end of its segment, m.
    pub from: FixedArray<3>,
    /// The other end, m.
    pub to: FixedArray<3>,
    /// Its radius, m.
    pub radius: f64,
}

/// `[arm]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawArm {
    /// cartesian | cylindrical-1 | cylindrical-2 | spherical | articulated
    #[serde(rename = "type")]
    pub kind: String,
    /// Articulated: L1, L2, L3, L4 (m).
    pub l1: Option<f64>,
    /// L2 (m).
    pub l2: Option<f64>,
    /// L3 (m).
    pub l3: Option<f64>,
    /// L4 (m), default 0.
    pub l4: Option<f64>,
}

/// `[wrist]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawWrist {
    /// L (m).
    pub offset: f64,
}

/// Per-joint values `q1`..`q6`, each optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawJoints<T> {
    /// Joint 1.
    pub q1: Option<T>,
    /// Joint 2.
    pub q2: Option<T>,
    /// Joint 3.
    pub q3: Option<T>,
    /// Joint 4 (θ4).
    pub q4: Option<T>,
    /// Joint 5 (θ5).
    pub q5: Option<T>,
    /// Joint 6 (θ6).
    pub q6: Option<T>,
}

impl<T> Default for RawJoints<T> {
    fn default() -> Self {
        Self { q1: None, q2: None, q3: None, q4: None, q5: None, q6: None }
    }
}

impl<T: Copy> RawJoints<T> {
    /// The six values in joint order.
    pub(crate) fn get(&self) -> [Option<T>; 6] {
        [self.q1, self.q2, self.q3, self.q4, self.q5, self.q6]
    }
}

/// `[solver]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawSolver {
    /// ε (m).
    pub eps: f64,
    /// N bound.
    pub max_iterations: u32,
    /// Whether the full solve is the complete search (default) or the paper's iteration alone.
    pub complete_search: Option<bool>,
    /// The old name of `complete-search`, read as a switch: 0 = off, 1..=100 = on. Accepted so
    /// that files written for earlier versions keep working; giving both keys is an error.
    pub newton_iterations: Option<u32>,
    /// Rotation error tolerance.
    pub orientation_tolerance: f64,
    /// Section 6 shift (m).
    pub zero_offset_shift: f64,
    /// Time a tick may spend on a full solve before the solve resumes next tick, the arm
    /// stopping under control meanwhile (status `solving`) (µs); default 20 % of the period.
    pub tick_budget_us: Option<f64>,
}

impl Default for RawSolver {
    fn default() -> Self {
        let d = SolverOptions::default();
        Self {
            eps: d.eps,
            max_iterations: d.max_iterations,
            complete_search: None,
            newton_iterations: None,
            orientation_tolerance: d.orientation_tolerance,
            zero_offset_shift: d.zero_offset_shift,
            tick_budget_us: None,
        }
    }
}

/// `[singularity]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawSingularity {
    /// |det J| below which the damped step is used.
    pub det_threshold: f64,
    /// λ at det J = 0.
    pub lambda_max: f64,
    /// What the twist guard measures: `"det"` (|det J|) or `"condition"` (the condition number).
    pub measure: String,
    /// Where a twist starts slowing down (default: 10 × det-threshold, or 17).
    pub slowdown: Option<f64>,
    /// Where it stops (default: 2 × det-threshold, or 30).
    pub halt: Option<f64>,
}

impl Default for RawSingularity {
    fn default() -> Self {
        let d = DampingSchedule::default();
        Self {
            det_threshold: d.det_threshold,
            lambda_max: d.lambda_max,
            measure: "det".into(),
            slowdown: None,
            halt: None,
        }
    }
}

/// The default of `loop.command-delay-max-ms`, ms (bounded by 512 periods and half the stale
/// timeout).
pub const DEFAULT_COMMAND_DELAY_MAX_MS: f64 = 20.0;

/// `[loop]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawLoop {
    /// Tick rate (Hz).
    pub rate_hz: f64,
    /// Relative deadline (µs); default = the period.
    pub deadline_us: Option<f64>,
    /// CPU to pin the loop thread to.
    pub cpu: Option<i64>,
    /// SCHED_FIFO priority 1..99; omitted = normal scheduling.
    pub priority: Option<i64>,
    /// mlockall.
    pub lock_memory: bool,
    /// Fail instead of warning when pinning, priority or mlock is refused.
    pub strict: bool,
    /// A command older than this is stale (ms).
    pub stale_timeout_ms: f64,
    /// The setpoints follow the commanded path at least this far behind the tick, interpolating
    /// between commands by their stamps (ms); 0 = the newest command as it is.
    pub command_delay_ms: f64,
    /// ... and at most this far, when the controller's commands arrive later (ms); default: 20,
    /// or `command-delay-ms` if that is longer. Equal to `command-delay-ms`: a fixed delay.
    pub command_delay_max_ms: Option<f64>,
    /// How long past the newest command the path goes on at its last velocity (ms).
    pub command_extrapolation_ms: f64,
    /// Allowed |‖q‖ − 1| for command quaternions.
    pub quaternion_tolerance: f64,
    /// LoopStatus rate (Hz).
    pub status_rate_hz: f64,
    /// With `start-from = "home"`: the first setpoint, at rest until the first command (deg / m
    /// per joint); with `start-from = "state"` the daemon does not use it (`duj-client drive`
    /// starts there).
    pub home: Option<FixedArray<6>>,
    /// Where the first setpoint comes from: `"state"` (the measured joint state from the
    /// drive, the default) or `"home"` (for runs without a robot).
    pub start_from: String,
    /// A joint state older than this is stale: a fault and a controlled stop (ms).
    pub state_timeout_ms: f64,
    /// The loop losing the CPU for longer than this is a fault and a controlled stop (ms).
    pub stall_timeout_ms: f64,
    /// Deadline log path.
    pub deadline_log: String,
    /// Flight recording (MCAP) path; none by default.
    pub record: Option<String>,
    /// Summary interval (s).
    pub summary_interval_s: f64,
}

impl Default for RawLoop {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            deadline_us: None,
            cpu: None,
            priority: None,
            lock_memory: false,
            strict: false,
            stale_timeout_ms: 100.0,
            command_delay_ms: 2.0,
            command_delay_max_ms: None,
            command_extrapolation_ms: 30.0,
            quaternion_tolerance: 1e-3,
            status_rate_hz: 10.0,
            home: None,
            start_from: "state".into(),
            state_timeout_ms: 50.0,
            stall_timeout_ms: 50.0,
            deadline_log: "dujd-deadline.log".into(),
            record: None,
            summary_interval_s: 1.0,
        }
    }
}

/// `[io]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawIo {
    /// Service name prefix: services are `{prefix}/{name}/pose_command` etc.
    pub service_prefix: String,
}

impl Default for RawIo {
    fn default() -> Self {
        Self { service_prefix: "dujd".into() }
    }
}

/// `[remote]`: the copies of the daemon's services that a Zenoh tunnel may bridge to another
/// host (`PREFIX/NAME/remote/TOPIC`; docs/deployment.md, section 9).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawRemote {
    /// Open the remote copies and publish setpoints, status and joint state there.
    pub enabled: bool,
    /// Follow pose commands from `remote/pose_command` while no local controller is present.
    pub accept_commands: bool,
    /// Copy every Nth setpoint (1 = every one).
    pub setpoint_every: Option<i64>,
}
