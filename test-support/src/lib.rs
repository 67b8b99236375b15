//! What the tests of this workspace share, so that each rule of a test lives once: where the
//! workspace and its shipped files are ([`repo_root`], [`config_path`], [`trajectory_path`],
//! [`DEFAULT_CONFIG`]), a seeded random number generator whose seed is printed so a failure can
//! be replayed ([`Rng`]), and a pose command built from a pose ([`pose_command`]).
//!
//! A dev-dependency only. Isolation of iceoryx2 peers (unique prefixes) is
//! `messages::testing::TestEnv`, which needs the ports; the end-to-end harness (processes,
//! scenarios) is the `tests/` crate's.

use std::path::{Path, PathBuf};

use kinematics::Pose;
use messages::PoseCommand;

mod rng;

pub use rng::{seed_from_env_or_clock, Rng};

/// The shipped default configuration (`config/`): the articulated arm that reproduces the
/// paper's tables, which the README's run command uses.
pub const DEFAULT_CONFIG: &str = "articulated-fts.toml";

/// The workspace root.
pub fn repo_root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// A shipped configuration file, `config/FILE`.
pub fn config_path(file: &str) -> PathBuf {
    repo_root().join("config").join(file)
}

/// The shipped default configuration, `config/`[`DEFAULT_CONFIG`].
pub fn default_config_path() -> PathBuf {
    config_path(DEFAULT_CONFIG)
}

/// A shipped trajectory file, `config/trajectories/FILE`.
pub fn trajectory_path(file: &str) -> PathBuf {
    repo_root().join("config").join("trajectories").join(file)
}

/// The command numbered `seq`, stamped `stamp_ns`, to `pose`.
pub fn pose_command(seq: u64, stamp_ns: u64, pose: &Pose) -> PoseCommand {
    PoseCommand {
        seq,
        stamp_ns,
        position_m: pose.position.into(),
        orientation_xyzw: pose.quaternion_xyzw(),
        ..PoseCommand::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_files_are_found() {
        assert!(default_config_path().is_file(), "{}", default_config_path().display());
        assert!(trajectory_path("tour-articulated-fts.csv").is_file());
        assert!(repo_root().join("Cargo.toml").is_file());
    }

    #[test]
    fn a_pose_command_carries_the_pose() {
        let pose = Pose::paper_eq16();
        let c = pose_command(7, 9, &pose);
        assert_eq!((c.seq, c.stamp_ns), (7, 9));
        assert_eq!(c.position_m, <[f64; 3]>::from(pose.position));
        assert_eq!(c.orientation_xyzw, pose.quaternion_xyzw());
    }
}
