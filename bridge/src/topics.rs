//! Which remote copies a side carries, their names (the iceoryx2 service and the Zenoh key are
//! the same string), and the payload types behind them, erased so one loop carries all four.

use messages::ports::{BridgeNode, CopyPublisher, CopySubscriber, OpenError, PortError};
use messages::qos::{Service, REMOTE_SERVICES};
use messages::{JointSetpoint, JointState, LoopStatus, PoseCommand, ServiceNames};

use crate::Side;

/// The arms a bridge carries: every one under `service_prefix`, or only `arms`.
#[derive(Debug, Clone)]
pub(crate) struct Scope {
    pub service_prefix: String,
    pub arms: Vec<String>,
}

impl Scope {
    /// Whether the bridge carries `arm`.
    pub fn admits(&self, arm: &str) -> bool {
        self.arms.is_empty() || self.arms.iter().any(|a| a == arm)
    }

    /// The remote copies' names of `arm`.
    pub fn names(&self, arm: &str) -> Result<ServiceNames, messages::ServiceNameError> {
        ServiceNames::new(&self.service_prefix, arm)?.remote()
    }

    /// The arm and the remote service a Zenoh key `{prefix}/{arm}/remote/{topic}` names, if it
    /// is one this scope carries.
    pub fn parse<'k>(&self, key: &'k str) -> Option<(&'k str, &'static Service)> {
        let rest = key.strip_prefix(self.service_prefix.as_str())?.strip_prefix('/')?;
        let (arm, topic) = rest.split_once('/')?;
        let service = REMOTE_SERVICES.iter().find(|s| s.topic == topic)?;
        (!arm.contains('/') && self.admits(arm)).then_some((arm, service))
    }
}

/// The copies a side puts on Zenoh.
pub(crate) fn exported(side: Side) -> &'static [Service] {
    match side {
        Side::Arm => &REMOTE_SERVICES[1..],
        Side::Supervisor => &REMOTE_SERVICES[..1],
    }
}

/// The copies a side takes from Zenoh.
pub(crate) fn imported(side: Side) -> &'static [Service] {
    exported(match side {
        Side::Arm => Side::Supervisor,
        Side::Supervisor => Side::Arm,
    })
}

/// The copy whose wake event the exporting side waits on: the one its local publisher
/// notifies (the daemon: the setpoint copy, once per tick; a remote controller: the command).
pub(crate) fn wake(side: Side) -> &'static Service {
    &exported(side)[0]
}

/// The service name of `service` in `names` (the remote copies of one arm).
pub(crate) fn service_name<'n>(names: &'n ServiceNames, service: &Service) -> &'n str {
    match service.type_name {
        PoseCommand::TYPE_NAME => &names.command,
        JointSetpoint::TYPE_NAME => &names.setpoint,
        LoopStatus::TYPE_NAME => &names.status,
        _ => &names.state,
    }
}

/// A subscriber on one exported copy, whatever its payload: hands out each sample's bytes.
pub(crate) trait Source {
    /// Calls `f` with the bytes of every pending sample, oldest first; returns how many.
    fn drain(&self, f: &mut dyn FnMut(&[u8])) -> Result<usize, PortError>;
}

impl<T: bytemuck::Pod + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend> Source for CopySubscriber<T> {
    fn drain(&self, f: &mut dyn FnMut(&[u8])) -> Result<usize, PortError> {
        self.receive_all(|v| f(bytemuck::bytes_of(v)))
    }
}

/// Why an imported sample was not published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Refused {
    /// Not the payload's size.
    Size,
    /// The encoding's schema is not the payload's type name.
    TypeName,
    /// The iceoryx2 publish failed.
    Publish(PortError),
}

/// A publisher on one imported copy, whatever its payload: publishes a sample from its bytes.
pub(crate) trait Sink {
    /// Publishes the sample `bytes`.
    fn publish_bytes(&self, bytes: &[u8]) -> Result<(), Refused>;
    /// The payload's size, bytes.
    fn size(&self) -> usize;
}

impl<T: bytemuck::Pod + std::fmt::Debug + iceoryx2::prelude::ZeroCopySend> Sink for CopyPublisher<T> {
    fn publish_bytes(&self, bytes: &[u8]) -> Result<(), Refused> {
        let value: T = bytemuck::try_pod_read_unaligned(bytes).map_err(|_| Refused::Size)?;
        self.publish(&value).map(drop).map_err(Refused::Publish)
    }

    fn size(&self) -> usize {
        size_of::<T>()
    }
}

/// `$body` with `$T` the payload type of a remote copy whose type name is `$type_name`: the one
/// list of the four payloads the copies carry, for the code that must name the type.
macro_rules! with_payload {
    ($type_name:expr, $T:ident => $body:expr) => {
        match $type_name {
            PoseCommand::TYPE_NAME => {
                type $T = PoseCommand;
                $body
            }
            JointSetpoint::TYPE_NAME => {
                type $T = JointSetpoint;
                $body
            }
            LoopStatus::TYPE_NAME => {
                type $T = LoopStatus;
                $body
            }
            _ => {
                type $T = JointState;
                $body
            }
        }
    };
}

/// Opens a subscriber on the copy `name` of `service`.
pub(crate) fn source(node: &BridgeNode, service: &Service, name: &str) -> Result<Box<dyn Source>, OpenError> {
    Ok(with_payload!(service.type_name, T => Box::new(node.subscriber::<T>(name)?)))
}

/// Opens a publisher on the copy `name` of `service`.
pub(crate) fn sink(node: &BridgeNode, service: &Service, name: &str) -> Result<Box<dyn Sink>, OpenError> {
    Ok(with_payload!(service.type_name, T => Box::new(node.publisher::<T>(name)?)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scope(arms: &[&str]) -> Scope {
        Scope { service_prefix: "dujd/cell".into(), arms: arms.iter().map(|a| a.to_string()).collect() }
    }

    #[test]
    fn a_key_is_carried_only_if_it_is_a_remote_copy_of_an_admitted_arm() {
        let all = scope(&[]);
        let (arm, s) = all.parse("dujd/cell/a1/remote/joint_setpoint").unwrap();
        assert_eq!((arm, s.type_name), ("a1", JointSetpoint::TYPE_NAME));
        // A drive-facing service is never a remote copy.
        assert!(all.parse("dujd/cell/a1/joint_setpoint").is_none());
        assert!(all.parse("dujd/cell/a1/pose_command").is_none());
        assert!(all.parse("dujd/cell/a1/remote/unknown").is_none());
        assert!(all.parse("dujd/other/a1/remote/joint_setpoint").is_none());
        assert!(all.parse("dujd/cell/a/b/remote/joint_setpoint").is_none());
        assert!(all.parse("dujd/cellx/a1/remote/joint_setpoint").is_none());
        let one = scope(&["a2"]);
        assert!(one.parse("dujd/cell/a1/remote/pose_command").is_none());
        assert!(one.parse("dujd/cell/a2/remote/pose_command").is_some());
    }

    #[test]
    fn each_copy_has_one_direction_and_the_two_sides_mirror_each_other() {
        for side in [Side::Arm, Side::Supervisor] {
            assert_eq!(exported(side).len() + imported(side).len(), 4);
            for s in exported(side) {
                assert!(!imported(side).contains(s), "{side:?} both exports and imports {}", s.topic);
            }
        }
        assert_eq!(wake(Side::Arm).topic, "remote/joint_setpoint");
        assert_eq!(wake(Side::Supervisor).topic, "remote/pose_command");
        let names = scope(&[]).names("a1").unwrap();
        for s in REMOTE_SERVICES {
            assert_eq!(service_name(&names, &s), format!("dujd/cell/a1/{}", s.topic));
        }
    }

    #[test]
    fn a_sample_of_the_wrong_size_is_refused_before_any_publish() {
        // The conversion the sink runs first; a wrong size never reaches iceoryx2.
        let bytes = [0u8; 7];
        assert!(bytemuck::try_pod_read_unaligned::<PoseCommand>(&bytes).is_err());
        let c = PoseCommand { seq: 9, ..PoseCommand::default() };
        let back: PoseCommand = bytemuck::try_pod_read_unaligned(bytemuck::bytes_of(&c)).unwrap();
        assert_eq!(back, c);
    }
}
