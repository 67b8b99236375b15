//! `dujd-settings`: the files dujd's processes share. The crate root is the manipulator
//! configuration (TOML files → validated types), which the daemon runs on and a controller
//! reads for the same geometry, limits and names; [`trajectory`] is the trajectory file format
//! (CSV) that `dujd make-trajectory` writes and `duj-client replay`/`soak` read. Neither
//! depends on the daemon: a controller needs this crate, `messages` (the protocol) and
//! `kinematics`, nothing else.
//!
//! The modules, in the order a file goes through them:
//!
//! | module | what |
//! |---|---|
//! | [`raw`] | the file as written: serde mirrors of the tables (`deny_unknown_fields`, kebab-case keys, so a typo is an error) |
//! | [`fixed_array`] | the fixed-length lists (`[min, max]`, `loop.home`, points), read from arrays of exactly that length |
//! | `diagnostics` | every syntax error, unknown key and wrongly typed value, by line and dotted key |
//! | `validate` | [`RawConfig::validate`]: one function per table, each value checked positively (so NaN fails); the rules a library owns are asked of it |
//! | `problems` | the rules' building blocks and the messages' number formats |
//! | [`plausible`] | the ranges a real manipulator and loop can have |
//! | [`cell`] | the cell around the arm and the velocity commands' limits: `[tool]`, `[base]`, `[twist]`, `[joint-guard]`, the twist guard of `[singularity]`, `[fence]`, `[collision]` |
//! | `config` | [`Config`], read-only once validated, and the validated parts of its tables |
//! | [`error`] | [`ConfigError`], [`Problem`] |
//!
//! Every error names the key, the value and the rule, and all errors of a file are reported at
//! once.
//!
//! Units in files: metres for lengths, degrees for angles (joint limits, home posture,
//! following-error bounds), degrees/s, degrees/s² and degrees/s³ (metres/s, /s², /s³ for a
//! prismatic joint) for the velocity, acceleration and jerk limits. Inside: metres and radians.
//!
//! The motion limits (`[velocity-limits]`, `[acceleration-limits]`, `[jerk-limits]`) are
//! required for every joint: `dujd run` streams setpoints to drives that reject motion beyond
//! them, and its trajectory generator plans within them.

pub mod cell;
pub mod error;
pub mod file;
pub mod fixed_array;
pub mod plausible;
pub mod raw;
pub mod trajectory;

mod config;
mod diagnostics;
mod problems;
mod validate;

pub use config::{Config, LoopConfig, MotionLimits, RemoteConfig, StartFrom};
pub use error::{ConfigError, Problem};
pub use fixed_array::FixedArray;
pub use raw::DEFAULT_COMMAND_DELAY_MAX_MS;
pub use raw::{
    RawArm, RawBox, RawCollision, RawConfig, RawFence, RawFixedCapsule, RawFrame, RawIo, RawJointGuard,
    RawJoints, RawLoop, RawPlane, RawRemote, RawSingularity, RawSolver, RawTwist, RawWrist,
};

#[cfg(test)]
mod shipped_tests;
#[cfg(test)]
mod tests;
