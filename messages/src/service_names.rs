//! The iceoryx2 service names of one daemon instance: `{prefix}/{manipulator}/{topic}`.
//!
//! Every side (daemon, controllers, the robot driver) builds them here so that they cannot
//! disagree. The
//! prefix separates deployments (and tests); the manipulator name separates daemons running
//! side by side.

/// The longest service name iceoryx2 accepts, bytes (`iceoryx2::constants::MAX_SERVICE_NAME_LENGTH`
/// of 0.10; a test with the `ipc` feature checks that they agree). Kept here so that the names'
/// rule needs no iceoryx2: the configuration crate checks names without linking it.
pub const MAX_SERVICE_NAME_LENGTH: usize = 255;

/// Why a prefix or manipulator name was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ServiceNameError {
    /// The part is empty.
    #[error("{part} is empty")]
    Empty {
        /// `"prefix"` or `"manipulator"`.
        part: &'static str,
    },
    /// The part holds a character outside `[A-Za-z0-9_.-/]`.
    #[error("{part} {value:?} contains {ch:?}; allowed are A-Z a-z 0-9 _ . - /")]
    InvalidCharacter {
        /// `"prefix"` or `"manipulator"`.
        part: &'static str,
        /// The refused value.
        value: String,
        /// The first refused character.
        ch: char,
    },
    /// The part starts or ends with `/`, or holds an empty segment (`//`).
    #[error("{part} {value:?} must not start or end with '/' nor contain '//'")]
    BadSlash {
        /// `"prefix"` or `"manipulator"`.
        part: &'static str,
        /// The refused value.
        value: String,
    },
    /// A resulting service name is longer than iceoryx2 accepts.
    #[error("service name {name:?} is {len} bytes long; iceoryx2 accepts at most {max}")]
    TooLong {
        /// The longest resulting name.
        name: String,
        /// Its length, bytes.
        len: usize,
        /// iceoryx2's limit, bytes.
        max: usize,
    },
}

/// The service names of one daemon instance: the four of the pose protocol, and the two
/// velocity commands.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ServiceNames {
    /// `{prefix}/{manipulator}/pose_command`: [`PoseCommand`](crate::PoseCommand), controller → daemon.
    pub command: String,
    /// `{prefix}/{manipulator}/joint_setpoint`: [`JointSetpoint`](crate::JointSetpoint), daemon → controllers.
    pub setpoint: String,
    /// `{prefix}/{manipulator}/loop_status`: [`LoopStatus`](crate::LoopStatus), daemon → monitors.
    pub status: String,
    /// `{prefix}/{manipulator}/joint_state`: [`JointState`](crate::JointState), robot driver → daemon.
    pub state: String,
    /// `{prefix}/{manipulator}/twist_command`: [`TwistCommand`](crate::TwistCommand), teleop
    /// controller → daemon.
    pub twist: String,
    /// `{prefix}/{manipulator}/joint_jog_command`: [`JointJogCommand`](crate::JointJogCommand),
    /// jog controller → daemon.
    pub jog: String,
}

impl ServiceNames {
    /// Topic suffix of the command service.
    pub const COMMAND_TOPIC: &'static str = "pose_command";
    /// Topic suffix of the setpoint service.
    pub const SETPOINT_TOPIC: &'static str = "joint_setpoint";
    /// Topic suffix of the status service.
    pub const STATUS_TOPIC: &'static str = "loop_status";
    /// Topic suffix of the joint-state service.
    pub const STATE_TOPIC: &'static str = "joint_state";
    /// Topic suffix of the twist command service.
    pub const TWIST_TOPIC: &'static str = "twist_command";
    /// Topic suffix of the joint jog command service.
    pub const JOG_TOPIC: &'static str = "joint_jog_command";
    /// The path segment of the remote copies: `{prefix}/{manipulator}/remote/{topic}`
    /// ([`ServiceNames::remote`]).
    pub const REMOTE_SEGMENT: &'static str = "remote";

    /// Builds the names after checking both parts: non-empty, characters `[A-Za-z0-9_.-/]`, no
    /// leading or trailing `/` and no empty segment `//`, and every resulting name within
    /// iceoryx2's length limit.
    pub fn new(prefix: &str, manipulator: &str) -> Result<Self, ServiceNameError> {
        validate_part("prefix", prefix)?;
        validate_part("manipulator", manipulator)?;
        let name = |topic: &str| format!("{prefix}/{manipulator}/{topic}");
        let names = Self {
            command: name(Self::COMMAND_TOPIC),
            setpoint: name(Self::SETPOINT_TOPIC),
            status: name(Self::STATUS_TOPIC),
            state: name(Self::STATE_TOPIC),
            twist: name(Self::TWIST_TOPIC),
            jog: name(Self::JOG_TOPIC),
        };
        names.within_length()
    }

    /// The names of the remote copies, the services a tunnel to another host may bridge:
    /// `{prefix}/{manipulator}/remote/{topic}` for the same four topics (the QoS is
    /// [`Qos::REMOTE`](crate::qos::Qos::REMOTE), see [`qos::REMOTE_SERVICES`](crate::qos::REMOTE_SERVICES)).
    /// The daemon publishes copies of its setpoints, status and the drive's joint state there
    /// and reads remote pose commands from there; the drive-facing services above are never
    /// bridged, nor are the velocity commands (a twist through a tunnel's 25 ms is no teleop):
    /// their names here follow the same pattern but no service is opened on them. Fails only
    /// when a name gets longer than iceoryx2 accepts.
    pub fn remote(&self) -> Result<Self, ServiceNameError> {
        let insert = |local: &str| {
            let (base, topic) = local.rsplit_once('/').unwrap_or(("", local));
            format!("{base}/{}/{topic}", Self::REMOTE_SEGMENT)
        };
        let names = Self {
            command: insert(&self.command),
            setpoint: insert(&self.setpoint),
            status: insert(&self.status),
            state: insert(&self.state),
            twist: insert(&self.twist),
            jog: insert(&self.jog),
        };
        names.within_length()
    }

    /// `self`, if every name is within iceoryx2's length limit.
    fn within_length(self) -> Result<Self, ServiceNameError> {
        for n in [&self.command, &self.setpoint, &self.status, &self.state, &self.twist, &self.jog] {
            if n.len() > MAX_SERVICE_NAME_LENGTH {
                return Err(ServiceNameError::TooLong {
                    name: n.clone(),
                    len: n.len(),
                    max: MAX_SERVICE_NAME_LENGTH,
                });
            }
        }
        Ok(self)
    }
}

fn validate_part(part: &'static str, value: &str) -> Result<(), ServiceNameError> {
    if value.is_empty() {
        return Err(ServiceNameError::Empty { part });
    }
    if let Some(ch) =
        value.chars().find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-' | '/')))
    {
        return Err(ServiceNameError::InvalidCharacter { part, value: value.to_owned(), ch });
    }
    if value.starts_with('/') || value.ends_with('/') || value.contains("//") {
        return Err(ServiceNameError::BadSlash { part, value: value.to_owned() });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(feature = "ipc")]
    #[test]
    fn the_length_limit_is_iceoryx2s() {
        assert_eq!(MAX_SERVICE_NAME_LENGTH, iceoryx2::constants::MAX_SERVICE_NAME_LENGTH);
    }

    /// The six names are `{base}/{topic}`.
    fn assert_topics(n: &ServiceNames, base: &str) {
        let topics = [
            "pose_command",
            "joint_setpoint",
            "loop_status",
            "joint_state",
            "twist_command",
            "joint_jog_command",
        ];
        let names = [&n.command, &n.setpoint, &n.status, &n.state, &n.twist, &n.jog];
        for (name, topic) in names.into_iter().zip(topics) {
            assert_eq!(*name, format!("{base}/{topic}"));
        }
    }

    #[test]
    fn names_join_prefix_manipulator_and_topic() {
        assert_topics(&ServiceNames::new("dujd/lab-1", "arm_2.a").unwrap(), "dujd/lab-1/arm_2.a");
    }

    #[test]
    fn remote_names_insert_the_remote_segment_before_the_topic() {
        let n = ServiceNames::new("dujd/lab-1", "arm_2.a").unwrap().remote().unwrap();
        assert_topics(&n, "dujd/lab-1/arm_2.a/remote");
    }

    #[test]
    fn remote_names_longer_than_iceoryx2_accepts_are_refused() {
        // Fits locally ("/joint_jog_command" is the longest topic), not with "/remote" inserted.
        let prefix = "p".repeat(MAX_SERVICE_NAME_LENGTH - "/a/joint_jog_command".len());
        let local = ServiceNames::new(&prefix, "a").unwrap();
        assert!(matches!(local.remote(), Err(ServiceNameError::TooLong { .. })));
    }

    #[test]
    fn empty_parts_are_refused() {
        assert_eq!(ServiceNames::new("", "arm"), Err(ServiceNameError::Empty { part: "prefix" }));
        assert_eq!(ServiceNames::new("dujd", ""), Err(ServiceNameError::Empty { part: "manipulator" }));
    }

    #[test]
    fn characters_outside_the_set_are_refused() {
        for bad in ["a b", "a:b", "ä", "a\\b", "a*"] {
            assert!(
                matches!(
                    ServiceNames::new(bad, "arm"),
                    Err(ServiceNameError::InvalidCharacter { part: "prefix", .. })
                ),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn leading_trailing_and_double_slashes_are_refused() {
        for bad in ["/dujd", "dujd/", "du//jd", "/"] {
            assert!(
                matches!(
                    ServiceNames::new("dujd", bad),
                    Err(ServiceNameError::BadSlash { part: "manipulator", .. })
                ),
                "{bad:?}"
            );
        }
    }

    #[test]
    fn names_longer_than_iceoryx2_accepts_are_refused() {
        let long = "a".repeat(MAX_SERVICE_NAME_LENGTH);
        assert!(matches!(ServiceNames::new(&long, "arm"), Err(ServiceNameError::TooLong { .. })));
    }
}
