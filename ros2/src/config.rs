//! The bridge's configuration file (TOML, kebab-case keys, unknown keys refused) and its
//! validation: [`RawBridgeConfig`] mirrors the file, [`RawBridgeConfig::validate`] checks every
//! value positively (so NaN fails) and returns a [`BridgeConfig`] that is not checked again.
//! Every problem names the key, the value and the rule; all of a file's problems are reported
//! together (as `dujd check-config` does, with the same [`Problem`] type).
//!
//! ```toml
//! [ros]
//! domain-id = 0              # ROS_DOMAIN_ID
//! namespace = "/dujd"
//! node-name = "dujd_ros2"
//!
//! [arm]
//! config = "../articulated-fts.toml"   # the daemon's config (relative to this file), or
//! # name = "articulated-fts"           # the manipulator name, with
//! # service-prefix = "dujd"            # its service prefix (default: the config's io.service-prefix)
//! base-frame = "base_link"
//! tool-frame = "tool0"                # TwistStamped may be in this frame too (default: none)
//! joint-names = ["joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6"]
//!
//! [topics]                   # relative names are under the namespace, "~/x" under the node
//! pose-target = "~/pose_target_cmds"
//! twist = "~/delta_twist_cmds"                            # "" = no twist input
//! joint-jog = "~/delta_joint_cmds"                        # "" = no joint-jog input
//! joint-states = "/joint_states"                          # "" = no joint-state input
//! setpoints = "~/joint_setpoints"
//! forward-commands = "/forward_position_controller/commands"  # "" = none
//! answered-pose = "~/answered_pose"                       # "" = none
//! diagnostics = "/diagnostics"
//!
//! [qos.joint-states]         # per topic: a profile, then any override
//! profile = "sensor-data"    # "default" (reliable, volatile, keep last 10) or "sensor-data"
//! # reliability = "best-effort"   # or "reliable"
//! # depth = 5                     # keep last N
//! # durability = "volatile"       # or "transient-local"
//!
//! [stamps]
//! max-age-ms = 100           # older stamps are refused
//! max-lead-ms = 10           # stamps further ahead are refused; less is taken as now
//! zero = "arrival"           # or "reject"
//!
//! [drive]
//! forward-joint-states = true    # the bridge is the daemon's drive driver
//! extra-joints = "reject"        # or "ignore": names beyond the six configured ones
//!
//! [limits]
//! max-command-rate-hz = 1000     # default: the daemon's loop rate (1000 with `name`)
//! status-rate-hz = 2             # /diagnostics, 1-10 Hz
//! setpoint-every = 1             # forward every Nth setpoint
//! poll-interval-us = 200         # how often the daemon's setpoints are polled
//! log-interval-s = 1             # at most one log line per input and reason per interval
//! ```

use std::path::{Path, PathBuf};

use dujd_settings::{ConfigError, Problem};
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::QosProfile;
use serde::Deserialize;

use crate::stamp::{StampRules, ZeroStamp};

/// The file, as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawBridgeConfig {
    /// `[ros]`.
    #[serde(default)]
    pub ros: RawRos,
    /// `[arm]`.
    pub arm: RawArm,
    /// `[topics]`.
    #[serde(default)]
    pub topics: RawTopics,
    /// `[qos.*]`.
    #[serde(default)]
    pub qos: RawQosSet,
    /// `[stamps]`.
    #[serde(default)]
    pub stamps: RawStamps,
    /// `[drive]`.
    #[serde(default)]
    pub drive: RawDrive,
    /// `[limits]`.
    #[serde(default)]
    pub limits: RawLimits,
}

/// `[ros]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawRos {
    /// The DDS domain (ROS_DOMAIN_ID).
    pub domain_id: i64,
    /// The node's namespace.
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
}

impl Default for RawRos {
    fn default() -> Self {
        Self { domain_id: 0, namespace: "/dujd".into(), node_name: "dujd_ros2".into() }
    }
}

/// `[arm]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RawArm {
    /// The daemon's config file (relative to the bridge's).
    pub config: Option<String>,
    /// The manipulator name (instead of `config`).
    pub name: Option<String>,
    /// The service prefix (default: the arm config's `io.service-prefix`, or `"dujd"`).
    pub service_prefix: Option<String>,
    /// The frame poses must be given in.
    pub base_frame: String,
    /// The frame whose axes a twist may be given in besides the base frame's: the daemon's
    /// tool frame {T}.
    #[serde(default)]
    pub tool_frame: Option<String>,
    /// The six joint names, q1..q6.
    pub joint_names: Vec<String>,
    /// Set `PoseCommand::FLAG_ALLOW_BRANCH_CHANGE` on every command.
    #[serde(default)]
    pub allow_branch_change: bool,
}

/// `[topics]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawTopics {
    /// In: PoseStamped.
    pub pose_target: String,
    /// In: TwistStamped ("" = none).
    pub twist: String,
    /// In: JointJog ("" = none).
    pub joint_jog: String,
    /// In: JointState from the drive's driver ("" = none).
    pub joint_states: String,
    /// Out: JointState setpoints.
    pub setpoints: String,
    /// Out: Float64MultiArray ("" = none).
    pub forward_commands: String,
    /// Out: Header of the pose each setpoint first answers ("" = none).
    pub answered_pose: String,
    /// Out: DiagnosticArray.
    pub diagnostics: String,
}

impl Default for RawTopics {
    fn default() -> Self {
        Self {
            pose_target: "~/pose_target_cmds".into(),
            twist: "~/delta_twist_cmds".into(),
            joint_jog: "~/delta_joint_cmds".into(),
            joint_states: "/joint_states".into(),
            setpoints: "~/joint_setpoints".into(),
            forward_commands: "/forward_position_controller/commands".into(),
            answered_pose: "~/answered_pose".into(),
            diagnostics: "/diagnostics".into(),
        }
    }
}

/// `[qos.*]`: one entry per topic.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawQosSet {
    /// `[qos.pose-target]` (default profile: `default`).
    pub pose_target: RawQos,
    /// `[qos.twist]` (default profile: `default`).
    pub twist: RawQos,
    /// `[qos.joint-jog]` (default profile: `default`).
    pub joint_jog: RawQos,
    /// `[qos.joint-states]` (default profile: `sensor-data`).
    pub joint_states: RawQos,
    /// `[qos.setpoints]` (default profile: `default`).
    pub setpoints: RawQos,
    /// `[qos.forward-commands]` (default profile: `default`).
    pub forward_commands: RawQos,
    /// `[qos.answered-pose]` (default profile: `default`).
    pub answered_pose: RawQos,
    /// `[qos.diagnostics]` (default profile: `default`).
    pub diagnostics: RawQos,
}

/// One topic's QoS: a profile and overrides.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawQos {
    /// `"default"` or `"sensor-data"`.
    pub profile: Option<String>,
    /// `"reliable"` or `"best-effort"`.
    pub reliability: Option<String>,
    /// Keep last N.
    pub depth: Option<i64>,
    /// `"volatile"` or `"transient-local"`.
    pub durability: Option<String>,
}

/// `[stamps]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawStamps {
    /// ms.
    pub max_age_ms: f64,
    /// ms.
    pub max_lead_ms: f64,
    /// `"arrival"` or `"reject"`.
    pub zero: String,
}

impl Default for RawStamps {
    fn default() -> Self {
        Self { max_age_ms: 100.0, max_lead_ms: 10.0, zero: "arrival".into() }
    }
}

/// `[drive]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawDrive {
    /// Forward the joint-state input to the daemon.
    pub forward_joint_states: bool,
    /// `"reject"` or `"ignore"`.
    pub extra_joints: String,
}

impl Default for RawDrive {
    fn default() -> Self {
        Self { forward_joint_states: true, extra_joints: "reject".into() }
    }
}

/// `[limits]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct RawLimits {
    /// Hz (default: the daemon's loop rate).
    pub max_command_rate_hz: Option<f64>,
    /// Hz.
    pub status_rate_hz: Option<f64>,
    /// Count.
    pub setpoint_every: Option<i64>,
    /// µs.
    pub poll_interval_us: Option<f64>,
    /// s.
    pub log_interval_s: Option<f64>,
}

/// The arm, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// The manipulator name (part of the service names).
    pub name: String,
    /// The service prefix.
    pub service_prefix: String,
    /// The frame poses must be given in.
    pub base_frame: String,
    /// The frame whose axes a twist may be given in besides the base frame's (the tool's).
    pub tool_frame: Option<String>,
    /// Joint names, q1..q6.
    pub joint_names: [String; 6],
    /// The daemon's quaternion norm tolerance (`loop.quaternion-tolerance`, or its default).
    pub quaternion_tolerance: f64,
    /// The daemon's loop rate, Hz (`loop.rate-hz`, or its default).
    pub loop_rate_hz: f64,
    /// Set the branch-change flag on every command.
    pub allow_branch_change: bool,
}

/// The topics, validated: absolute ROS names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// In: PoseStamped.
    pub pose_target: String,
    /// In: TwistStamped.
    pub twist: Option<String>,
    /// In: JointJog.
    pub joint_jog: Option<String>,
    /// In: JointState from the drive's driver.
    pub joint_states: Option<String>,
    /// Out: JointState setpoints.
    pub setpoints: String,
    /// Out: Float64MultiArray.
    pub forward_commands: Option<String>,
    /// Out: answered pose headers.
    pub answered_pose: Option<String>,
    /// Out: DiagnosticArray.
    pub diagnostics: String,
}

/// The QoS of every topic, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QosSet {
    /// In: PoseStamped.
    pub pose_target: QosProfile,
    /// In: TwistStamped.
    pub twist: QosProfile,
    /// In: JointJog.
    pub joint_jog: QosProfile,
    /// In: JointState.
    pub joint_states: QosProfile,
    /// Out: setpoints.
    pub setpoints: QosProfile,
    /// Out: forward commands.
    pub forward_commands: QosProfile,
    /// Out: answered pose.
    pub answered_pose: QosProfile,
    /// Out: diagnostics.
    pub diagnostics: QosProfile,
}

/// What to do with joint names beyond the six configured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExtraJoints {
    /// Refuse the message.
    Reject,
    /// Use the six configured joints, ignore the rest (a gripper's fingers).
    Ignore,
}

/// `[drive]`, validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Drive {
    /// Forward the joint-state input to the daemon.
    pub forward_joint_states: bool,
    /// Names beyond the six configured.
    pub extra_joints: ExtraJoints,
}

/// `[limits]`, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Commands per second forwarded at most (sustained), Hz.
    pub max_command_rate_hz: f64,
    /// Commands forwarded back to back before the rate applies: the daemon's command buffer
    /// (`messages::qos::Qos::COMMAND`), so a burst the daemon can hold is not cut.
    pub command_burst: u32,
    /// Between two DiagnosticArrays, ns.
    pub status_period_ns: u64,
    /// Forward every Nth setpoint.
    pub setpoint_every: u64,
    /// Between two polls of the daemon's setpoints, ns.
    pub poll_interval_ns: u64,
    /// At most one log line per input and reason per this, ns.
    pub log_interval_ns: u64,
}

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// Where it came from.
    pub path: PathBuf,
    /// The DDS domain.
    pub domain_id: u16,
    /// The node's namespace (absolute).
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// The arm.
    pub arm: Arm,
    /// The topics.
    pub topics: Topics,
    /// Their QoS.
    pub qos: QosSet,
    /// The bounds on incoming stamps.
    pub stamps: StampRules,
    /// The drive side.
    pub drive: Drive,
    /// Rates and limits.
    pub limits: Limits,
}

/// The plausible ranges of values.
pub mod plausible {
    /// ROS 2's largest domain id (the RTPS port mapping allows 0..=232).
    pub const DOMAIN_ID_MAX: i64 = 232;
    /// `stamps.max-age-ms` at most a minute.
    pub const STAMP_AGE_MAX_MS: f64 = 60_000.0;
    /// `limits.status-rate-hz` range: the issue's 1-10 Hz.
    pub const STATUS_RATE_HZ: (f64, f64) = (1.0, 10.0);
    /// `limits.max-command-rate-hz` at most.
    pub const COMMAND_RATE_MAX_HZ: f64 = 100_000.0;
    /// `limits.poll-interval-us` range.
    pub const POLL_INTERVAL_US: (f64, f64) = (20.0, 100_000.0);
    /// `limits.setpoint-every` at most.
    pub const SETPOINT_EVERY_MAX: i64 = 10_000;
    /// Keep-last depth at most.
    pub const DEPTH_MAX: i64 = 10_000;
}

/// Reads, parses and validates a bridge configuration file (and the arm config it names).
pub fn load(path: &Path) -> Result<BridgeConfig, ConfigError> {
    let text = dujd_settings::file::read_bounded(path, dujd_settings::file::MAX_CONFIG_BYTES)
        .map_err(|message| ConfigError::Read { path: path.to_owned(), message })?;
    parse(&text, path)
}

/// Parses and validates TOML text; `path` names the file in messages and anchors a relative
/// `arm.config`.
pub fn parse(text: &str, path: &Path) -> Result<BridgeConfig, ConfigError> {
    let raw: RawBridgeConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    raw.validate(path)
}

struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn fail(&mut self, key: &str, value: impl std::fmt::Display, rule: &str) {
        self.problems.push(Problem { key: key.into(), value: value.to_string(), rule: rule.into() });
    }

    /// `v` if it lies in `[lo, hi]` (NaN fails), else a problem and `fallback`.
    fn within(&mut self, key: &str, v: f64, lo: f64, hi: f64, fallback: f64) -> f64 {
        if v.is_finite() && v >= lo && v <= hi {
            v
        } else {
            self.fail(key, v, &format!("must be finite and within {lo}..={hi}"));
            fallback
        }
    }

    /// What the word `name` stands for among `choices`; `None` and a problem when it is none of
    /// them (see [`Problem::choose`]).
    fn choice<T: Clone>(&mut self, key: &str, name: &str, choices: &[(&str, T)]) -> Option<T> {
        Problem::choose(key, name, choices).map_err(|problem| self.problems.push(problem)).ok()
    }
}

impl RawBridgeConfig {
    /// Checks every value; all problems are reported together.
    pub fn validate(self, path: &Path) -> Result<BridgeConfig, ConfigError> {
        let mut c = Checker { problems: Vec::new() };

        // [ros]
        let domain_id = if (0..=plausible::DOMAIN_ID_MAX).contains(&self.ros.domain_id) {
            self.ros.domain_id as u16
        } else {
            c.fail(
                "ros.domain-id",
                self.ros.domain_id,
                &format!("must be within 0..={}", plausible::DOMAIN_ID_MAX),
            );
            0
        };
        let namespace = self.ros.namespace.clone();
        if ros2_client::NodeName::new(&namespace, &self.ros.node_name).is_err() {
            if !(namespace == "/" || (namespace.starts_with('/') && valid_segments(&namespace[1..]))) {
                c.fail(
                    "ros.namespace",
                    format!("{namespace:?}"),
                    "must be \"/\" or absolute, segments of A-Z a-z 0-9 _ starting with a letter or _, no trailing /",
                );
            } else {
                c.fail(
                    "ros.node-name",
                    format!("{:?}", self.ros.node_name),
                    "must be A-Z a-z 0-9 _, starting with a letter or _",
                );
            }
        }

        // [arm]
        let arm = self.validate_arm(path, &mut c);

        // [topics]
        let resolve = |c: &mut Checker, key: &str, name: &str, optional: bool| -> Option<String> {
            if name.is_empty() && optional {
                return None;
            }
            match resolve_topic(name, &namespace, &self.ros.node_name) {
                Some(full) => Some(full),
                None => {
                    c.fail(
                        key,
                        format!("{name:?}"),
                        &format!(
                            "must be a ROS topic name (absolute \"/a/b\", relative \"a/b\" or private \"~/a\"; segments of A-Z a-z 0-9 _ starting with a letter or _, no \"__\"){}",
                            if optional { ", or \"\" for none" } else { "" }
                        ),
                    );
                    Some(String::new())
                }
            }
        };
        let t = &self.topics;
        let topics = Topics {
            pose_target: resolve(&mut c, "topics.pose-target", &t.pose_target, false).unwrap_or_default(),
            twist: resolve(&mut c, "topics.twist", &t.twist, true),
            joint_jog: resolve(&mut c, "topics.joint-jog", &t.joint_jog, true),
            joint_states: resolve(&mut c, "topics.joint-states", &t.joint_states, true),
            setpoints: resolve(&mut c, "topics.setpoints", &t.setpoints, false).unwrap_or_default(),
            forward_commands: resolve(&mut c, "topics.forward-commands", &t.forward_commands, true),
            answered_pose: resolve(&mut c, "topics.answered-pose", &t.answered_pose, true),
            diagnostics: resolve(&mut c, "topics.diagnostics", &t.diagnostics, false).unwrap_or_default(),
        };
        let mut seen: Vec<(&str, &str)> = Vec::new();
        for (key, name) in [
            ("topics.pose-target", Some(&topics.pose_target)),
            ("topics.twist", topics.twist.as_ref()),
            ("topics.joint-jog", topics.joint_jog.as_ref()),
            ("topics.joint-states", topics.joint_states.as_ref()),
            ("topics.setpoints", Some(&topics.setpoints)),
            ("topics.forward-commands", topics.forward_commands.as_ref()),
            ("topics.answered-pose", topics.answered_pose.as_ref()),
            ("topics.diagnostics", Some(&topics.diagnostics)),
        ] {
            let Some(name) = name.filter(|n| !n.is_empty()) else { continue };
            if let Some((other, _)) = seen.iter().find(|(_, n)| *n == name.as_str()) {
                c.fail(
                    key,
                    format!("{name:?}"),
                    &format!("is the same topic as {other}: each topic carries one type"),
                );
            }
            seen.push((key, name));
        }

        // [qos.*]
        let q = &self.qos;
        let qos = QosSet {
            pose_target: q.pose_target.validate(&mut c, "qos.pose-target", "default"),
            twist: q.twist.validate(&mut c, "qos.twist", "default"),
            joint_jog: q.joint_jog.validate(&mut c, "qos.joint-jog", "default"),
            joint_states: q.joint_states.validate(&mut c, "qos.joint-states", "sensor-data"),
            setpoints: q.setpoints.validate(&mut c, "qos.setpoints", "default"),
            forward_commands: q.forward_commands.validate(&mut c, "qos.forward-commands", "default"),
            answered_pose: q.answered_pose.validate(&mut c, "qos.answered-pose", "default"),
            diagnostics: q.diagnostics.validate(&mut c, "qos.diagnostics", "default"),
        };

        // [stamps]
        let s = &self.stamps;
        let max_age_ms = c.within("stamps.max-age-ms", s.max_age_ms, 1.0, plausible::STAMP_AGE_MAX_MS, 100.0);
        let max_lead_ms =
            c.within("stamps.max-lead-ms", s.max_lead_ms, 0.0, plausible::STAMP_AGE_MAX_MS, 10.0);
        let zero = c
            .choice("stamps.zero", &s.zero, &[("arrival", ZeroStamp::Arrival), ("reject", ZeroStamp::Reject)])
            .unwrap_or(ZeroStamp::Arrival);
        let stamps = StampRules {
            max_age_ns: (max_age_ms * 1e6) as i64,
            max_lead_ns: (max_lead_ms * 1e6) as i64,
            zero,
        };

        // [drive]
        let extra_joints = c
            .choice(
                "drive.extra-joints",
                &self.drive.extra_joints,
                &[("reject", ExtraJoints::Reject), ("ignore", ExtraJoints::Ignore)],
            )
            .unwrap_or(ExtraJoints::Reject);
        if self.drive.forward_joint_states && topics.joint_states.is_none() {
            c.fail(
                "drive.forward-joint-states",
                "true",
                "needs topics.joint-states (set it false, or name the joint-state topic)",
            );
        }
        let drive = Drive { forward_joint_states: self.drive.forward_joint_states, extra_joints };

        // [limits]
        let l = &self.limits;
        let loop_rate = arm.as_ref().map_or(1000.0, |a| a.loop_rate_hz);
        let max_command_rate_hz = c.within(
            "limits.max-command-rate-hz",
            l.max_command_rate_hz.unwrap_or(loop_rate),
            1.0,
            plausible::COMMAND_RATE_MAX_HZ,
            loop_rate,
        );
        let (lo, hi) = plausible::STATUS_RATE_HZ;
        let status_rate_hz = c.within("limits.status-rate-hz", l.status_rate_hz.unwrap_or(2.0), lo, hi, 2.0);
        let setpoint_every = match l.setpoint_every.unwrap_or(1) {
            n @ 1..=plausible::SETPOINT_EVERY_MAX => n as u64,
            n => {
                c.fail(
                    "limits.setpoint-every",
                    n,
                    &format!("must be within 1..={}", plausible::SETPOINT_EVERY_MAX),
                );
                1
            }
        };
        let (lo, hi) = plausible::POLL_INTERVAL_US;
        let poll_interval_us =
            c.within("limits.poll-interval-us", l.poll_interval_us.unwrap_or(200.0), lo, hi, 200.0);
        let log_interval_s =
            c.within("limits.log-interval-s", l.log_interval_s.unwrap_or(1.0), 0.01, 3600.0, 1.0);
        let limits = Limits {
            max_command_rate_hz,
            command_burst: messages::qos::Qos::COMMAND.subscriber_max_buffer_size as u32,
            status_period_ns: (1e9 / status_rate_hz) as u64,
            setpoint_every,
            poll_interval_ns: (poll_interval_us * 1e3) as u64,
            log_interval_ns: (log_interval_s * 1e9) as u64,
        };

        match (arm, c.problems.is_empty()) {
            (Some(arm), true) => Ok(BridgeConfig {
                path: path.to_owned(),
                domain_id,
                namespace,
                node_name: self.ros.node_name,
                arm,
                topics,
                qos,
                stamps,
                drive,
                limits,
            }),
            _ => Err(ConfigError::Invalid { path: path.to_owned(), problems: c.problems }),
        }
    }

    fn validate_arm(&self, path: &Path, c: &mut Checker) -> Option<Arm> {
        let a = &self.arm;
        // The daemon's own defaults when only a name is given.
        let defaults = dujd_settings::RawLoop::default();
        let (name, prefix, quaternion_tolerance, loop_rate_hz) = match (&a.config, &a.name) {
            (Some(file), None) => {
                let file_path = path.parent().unwrap_or(Path::new(".")).join(file);
                match dujd_settings::Config::load(&file_path) {
                    Ok(cfg) => (
                        cfg.name().to_owned(),
                        cfg.service_prefix().to_owned(),
                        cfg.control_loop().quaternion_tolerance,
                        cfg.control_loop().rate_hz,
                    ),
                    Err(e) => {
                        c.fail(
                            "arm.config",
                            format!("{file:?}"),
                            &format!("must be a valid dujd config: {e}"),
                        );
                        return None;
                    }
                }
            }
            (None, Some(name)) => {
                (name.clone(), "dujd".to_owned(), defaults.quaternion_tolerance, defaults.rate_hz)
            }
            (Some(_), Some(name)) => {
                c.fail(
                    "arm.name",
                    format!("{name:?}"),
                    "must not be given with arm.config (the config names the arm)",
                );
                return None;
            }
            (None, None) => {
                c.fail(
                    "arm",
                    "(neither config nor name)",
                    "needs arm.config (the daemon's config file) or arm.name",
                );
                return None;
            }
        };
        let service_prefix = a.service_prefix.clone().unwrap_or(prefix);
        let mut ok = true;
        if let Err(e) = messages::ServiceNames::new(&service_prefix, &name) {
            let key = if a.service_prefix.is_some() { "arm.service-prefix" } else { "arm.name" };
            c.fail(
                key,
                format!("{service_prefix:?} / {name:?}"),
                &format!("must make valid service names: {e}"),
            );
            ok = false;
        }
        if !valid_frame(&a.base_frame) {
            c.fail(
                "arm.base-frame",
                format!("{:?}", a.base_frame),
                "must be a tf2 frame id: non-empty, no leading '/', no whitespace",
            );
            ok = false;
        }
        if let Some(tool) = &a.tool_frame {
            if !valid_frame(tool) {
                c.fail(
                    "arm.tool-frame",
                    format!("{tool:?}"),
                    "must be a tf2 frame id: non-empty, no leading '/', no whitespace",
                );
                ok = false;
            } else if *tool == a.base_frame {
                c.fail("arm.tool-frame", format!("{tool:?}"), "must differ from arm.base-frame");
                ok = false;
            }
        }
        let names = &a.joint_names;
        if names.len() != 6 {
            c.fail("arm.joint-names", format!("{names:?}"), "must name exactly 6 joints, q1..q6 in order");
            ok = false;
        }
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() || n.chars().any(char::is_whitespace) {
                c.fail(
                    &format!("arm.joint-names[{i}]"),
                    format!("{n:?}"),
                    "must be non-empty, without whitespace",
                );
                ok = false;
            } else if names[..i].contains(n) {
                c.fail(
                    &format!("arm.joint-names[{i}]"),
                    format!("{n:?}"),
                    "must differ from every other joint name",
                );
                ok = false;
            }
        }
        let joint_names: [String; 6] = names.clone().try_into().ok()?;
        ok.then_some(Arm {
            name,
            service_prefix,
            base_frame: a.base_frame.clone(),
            tool_frame: a.tool_frame.clone(),
            joint_names,
            quaternion_tolerance,
            loop_rate_hz,
            allow_branch_change: a.allow_branch_change,
        })
    }
}

impl RawQos {
    fn validate(&self, c: &mut Checker, key: &str, default_profile: &str) -> QosProfile {
        let profile = self.profile.as_deref().unwrap_or(default_profile);
        let profiles = [("default", default_profile_qos()), ("sensor-data", sensor_data_qos())];
        let mut q =
            c.choice(&format!("{key}.profile"), profile, &profiles).unwrap_or_else(default_profile_qos);
        if let Some(name) = self.reliability.as_deref() {
            let reliabilities = [
                ("reliable", Reliability::Reliable { when_full: WhenFull::Fail }),
                ("best-effort", Reliability::BestEffort),
            ];
            if let Some(reliability) = c.choice(&format!("{key}.reliability"), name, &reliabilities) {
                q = q.reliability(reliability);
            }
        }
        match self.depth {
            None => {}
            Some(d @ 1..=plausible::DEPTH_MAX) => q = q.history(History::KeepLast { depth: d as usize }),
            Some(d) => {
                c.fail(&format!("{key}.depth"), d, &format!("must be within 1..={}", plausible::DEPTH_MAX))
            }
        }
        if let Some(name) = self.durability.as_deref() {
            let durabilities =
                [("volatile", Durability::Volatile), ("transient-local", Durability::TransientLocal)];
            if let Some(durability) = c.choice(&format!("{key}.durability"), name, &durabilities) {
                q = q.durability(durability);
            }
        }
        q
    }
}

/// ROS 2's default profile (`rmw_qos_profile_default`): reliable, volatile, keep last 10. A
/// reliable writer of the bridge never waits for a full send window ([`WhenFull::Fail`]): the
/// sample is counted as a failed publish and the loop goes on.
pub fn default_profile_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// ROS 2's sensor-data profile (`rmw_qos_profile_sensor_data`): best effort, volatile, keep
/// last 5.
pub fn sensor_data_qos() -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::BestEffort)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 5 })
}

/// Whether every `/`-separated segment is a ROS name token: `[A-Za-z_][A-Za-z0-9_]*` without
/// `__`.
fn valid_segments(s: &str) -> bool {
    !s.is_empty()
        && s.split('/').all(|seg| {
            seg.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && seg.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !seg.contains("__")
        })
}

/// A topic name resolved to an absolute one: `/a/b` as is, `a/b` under the namespace, `~/a`
/// under the node (`{namespace}/{node}/a`); `None` if it is not a valid ROS name.
pub fn resolve_topic(name: &str, namespace: &str, node: &str) -> Option<String> {
    let base = namespace.trim_end_matches('/');
    let full = if let Some(rest) = name.strip_prefix('/') {
        valid_segments(rest).then(|| format!("/{rest}"))?
    } else if let Some(rest) = name.strip_prefix("~/") {
        valid_segments(rest).then(|| format!("{base}/{node}/{rest}"))?
    } else {
        valid_segments(name).then(|| format!("{base}/{name}"))?
    };
    ros2_client::Name::parse(&full).ok().map(|_| full)
}

/// A tf2 frame id as ROS 2 uses them: non-empty, no leading `/` (tf2 refuses it), no
/// whitespace.
fn valid_frame(f: &str) -> bool {
    !f.is_empty() && !f.starts_with('/') && !f.chars().any(|c| c.is_whitespace() || c.is_control())
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[arm]
name = "articulated-fts"
base-frame = "base_link"
joint-names = ["j1", "j2", "j3", "j4", "j5", "j6"]
"#;

    fn parse_str(text: &str) -> Result<BridgeConfig, ConfigError> {
        parse(text, Path::new("test.toml"))
    }

    fn problems(text: &str) -> Vec<Problem> {
        match parse_str(text) {
            Err(ConfigError::Invalid { problems, .. }) => problems,
            other => panic!("expected invalid, got {other:?}"),
        }
    }

    #[test]
    fn a_minimal_file_gets_ros_defaults() {
        let c = parse_str(GOOD).unwrap();
        assert_eq!(c.domain_id, 0);
        assert_eq!(c.arm.service_prefix, "dujd");
        assert_eq!(c.topics.pose_target, "/dujd/dujd_ros2/pose_target_cmds");
        assert_eq!(c.topics.twist.as_deref(), Some("/dujd/dujd_ros2/delta_twist_cmds"));
        assert_eq!(c.topics.joint_jog.as_deref(), Some("/dujd/dujd_ros2/delta_joint_cmds"));
        assert_eq!(c.arm.tool_frame, None);
        assert_eq!(c.qos.twist, c.qos.pose_target);
        assert_eq!(c.qos.joint_jog, c.qos.pose_target);
        assert_eq!(c.topics.joint_states.as_deref(), Some("/joint_states"));
        assert_eq!(c.topics.setpoints, "/dujd/dujd_ros2/joint_setpoints");
        assert_eq!(c.topics.forward_commands.as_deref(), Some("/forward_position_controller/commands"));
        assert_eq!(c.topics.diagnostics, "/diagnostics");
        assert_eq!(c.qos.pose_target.history, History::KeepLast { depth: 10 });
        assert_eq!(c.qos.pose_target.reliability, Reliability::Reliable { when_full: WhenFull::Fail });
        assert_eq!(c.qos.joint_states.reliability, Reliability::BestEffort);
        assert_eq!(c.qos.joint_states.history, History::KeepLast { depth: 5 });
        assert_eq!(c.limits.max_command_rate_hz, 1000.0);
        assert_eq!(c.limits.command_burst, 32);
        assert_eq!(c.stamps.zero, ZeroStamp::Arrival);
    }

    #[test]
    fn the_shipped_bridge_configs_are_valid_and_name_their_arm() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ros2");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let c = load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(!c.arm.name.is_empty());
                n += 1;
            }
        }
        assert!(n >= 1, "no bridge config in {}", dir.display());
    }

    #[test]
    fn the_shipped_bad_bridge_configs_are_refused() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ros2/bad");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            assert!(load(&path).is_err(), "{} was accepted", path.display());
            n += 1;
        }
        assert!(n >= 3);
    }

    #[test]
    fn every_problem_is_reported_with_key_value_and_rule() {
        let text = r#"
[ros]
domain-id = 300
namespace = "dujd"
[arm]
name = "a"
base-frame = "/base"
joint-names = ["j1", "j2", "j2"]
[topics]
pose-target = "bad name"
[stamps]
max-age-ms = nan
zero = "sometimes"
[qos.setpoints]
reliability = "maybe"
depth = 0
[limits]
status-rate-hz = 50
"#;
        let p = problems(text);
        let keys: Vec<&str> = p.iter().map(|p| p.key.as_str()).collect();
        for key in [
            "ros.domain-id",
            "ros.namespace",
            "arm.base-frame",
            "arm.joint-names",
            "arm.joint-names[2]",
            "topics.pose-target",
            "stamps.max-age-ms",
            "stamps.zero",
            "qos.setpoints.reliability",
            "qos.setpoints.depth",
            "limits.status-rate-hz",
        ] {
            assert!(keys.contains(&key), "{key} not reported in {p:#?}");
        }
        let age = p.iter().find(|p| p.key == "stamps.max-age-ms").unwrap();
        assert_eq!(age.value, "NaN");
        assert!(age.rule.contains("finite"), "{age:?}");
        let shown: Vec<String> = p.iter().map(ToString::to_string).collect();
        for message in [
            "stamps.zero = \"sometimes\" must be \"arrival\" or \"reject\"",
            "qos.setpoints.reliability = \"maybe\" must be \"reliable\" or \"best-effort\"",
        ] {
            assert!(shown.iter().any(|s| s == message), "{message} not in {shown:#?}");
        }
    }

    #[test]
    fn the_teleop_inputs_have_their_topics_qos_and_a_tool_frame_that_is_not_the_base() {
        let text =
            GOOD.replace("base-frame = \"base_link\"", "base-frame = \"base_link\"\ntool-frame = \"tool0\"");
        let text = format!("{text}\n[topics]\ntwist = \"/servo/twist\"\njoint-jog = \"\"\n[qos.twist]\nprofile = \"sensor-data\"\n");
        let c = parse_str(&text).unwrap();
        assert_eq!(c.arm.tool_frame.as_deref(), Some("tool0"));
        assert_eq!(c.topics.twist.as_deref(), Some("/servo/twist"));
        assert_eq!(c.topics.joint_jog, None);
        assert_eq!(c.qos.twist.reliability, Reliability::BestEffort);
        let same = GOOD
            .replace("base-frame = \"base_link\"", "base-frame = \"base_link\"\ntool-frame = \"base_link\"");
        assert!(problems(&same).iter().any(|p| p.key == "arm.tool-frame" && p.rule.contains("differ")));
        let bad = format!("{GOOD}\n[topics]\njoint-jog = \"jog cmds\"\ntwist = \"/joint_states\"\n[qos.joint-jog]\ndepth = 0\n");
        let keys: Vec<String> = problems(&bad).into_iter().map(|p| p.key).collect();
        for key in ["topics.joint-jog", "topics.joint-states", "qos.joint-jog.depth"] {
            assert!(keys.iter().any(|k| k == key), "{key} not in {keys:?}");
        }
    }

    #[test]
    fn unknown_keys_are_refused_with_their_name() {
        let e = parse_str(&format!("{GOOD}\n[limits]\nstatus-rate = 2\n")).unwrap_err();
        assert!(matches!(e, ConfigError::Parse { .. }));
        assert!(e.to_string().contains("status-rate"), "{e}");
    }

    #[test]
    fn topic_names_resolve_like_ros() {
        assert_eq!(resolve_topic("/joint_states", "/ns", "node").as_deref(), Some("/joint_states"));
        assert_eq!(resolve_topic("cmds", "/ns", "node").as_deref(), Some("/ns/cmds"));
        assert_eq!(resolve_topic("~/cmds", "/ns", "node").as_deref(), Some("/ns/node/cmds"));
        assert_eq!(resolve_topic("~/cmds", "/", "node").as_deref(), Some("/node/cmds"));
        assert_eq!(resolve_topic("a/b", "/", "node").as_deref(), Some("/a/b"));
        for bad in ["", "/", "a//b", "1abc", "a b", "a__b", "~cmds", "a/"] {
            assert_eq!(resolve_topic(bad, "/ns", "node"), None, "{bad:?}");
        }
    }

    #[test]
    fn config_and_name_are_exclusive_and_one_is_needed() {
        let both = GOOD.replace("name = ", "config = \"x.toml\"\nname = ");
        assert!(problems(&both).iter().any(|p| p.key == "arm.name"));
        let neither = GOOD.replace("name = \"articulated-fts\"\n", "");
        assert!(problems(&neither).iter().any(|p| p.key == "arm"));
    }

    #[test]
    fn an_arm_config_that_does_not_load_is_named() {
        let text = GOOD.replace("name = \"articulated-fts\"", "config = \"does-not-exist.toml\"");
        let p = problems(&text);
        assert_eq!(p[0].key, "arm.config");
        assert!(p[0].rule.contains("cannot read"), "{p:?}");
    }

    #[test]
    fn the_arm_config_gives_name_prefix_rate_and_quaternion_tolerance() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ros2");
        let text = GOOD.replace("name = \"articulated-fts\"", "config = \"../articulated-fts.toml\"");
        let c = parse(&text, &dir.join("x.toml")).unwrap();
        assert_eq!((c.arm.name.as_str(), c.arm.service_prefix.as_str()), ("articulated-fts", "dujd"));
        assert_eq!(c.arm.loop_rate_hz, 1000.0);
        assert_eq!(c.arm.quaternion_tolerance, 1e-3);
    }

    #[test]
    fn two_topics_with_one_name_are_refused() {
        let text = format!("{GOOD}\n[topics]\nsetpoints = \"/joint_states\"\n");
        assert!(problems(&text)
            .iter()
            .any(|p| p.key == "topics.setpoints" && p.rule.contains("topics.joint-states")));
    }

    #[test]
    fn forwarding_joint_states_needs_the_topic() {
        let text = format!("{GOOD}\n[topics]\njoint-states = \"\"\n");
        assert!(problems(&text).iter().any(|p| p.key == "drive.forward-joint-states"));
        let text = format!("{GOOD}\n[topics]\njoint-states = \"\"\n[drive]\nforward-joint-states = false\n");
        assert_eq!(parse_str(&text).unwrap().topics.joint_states, None);
    }
}
