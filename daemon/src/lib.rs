//! dujd: a fixed-rate inverse-kinematics daemon for manipulators with a double universal joint
//! wrist.
//!
//! The daemon is built from the workspace's shared crates, which a controller uses too:
//! `messages` (the protocol: payloads, service names, QoS, the typed iceoryx2 ports),
//! `dujd-config` (the configuration and trajectory files), `dujd-rt` (the period wait, thread
//! set-up, signals, the allocator pool: the only `unsafe`), `dujd-review` (the deadline log's
//! schema and its review) and `kinematics` (the math). What is the daemon's alone lives here:
//! [`control`] (one tick, pure given its workspace), [`path`] (the commands as a path in time,
//! sampled on the tick grid), [`drive`] (the measured joint state against the setpoints),
//! [`events`] (what a tick reports besides its timing, as plain data), [`remote_wake`] (the
//! helper thread that wakes a bridge when the remote copies were published), [`run`] (the loop that
//! ties ports, controller and logger), [`log`] (the non-real-time side: the deadline log, in the
//! schema of `dujd_review::schema`) and [`tools`] (`solve`, `fk`, `make-trajectory`, `review`).
//!
//! These eight modules are the library's API, for the `dujd` binary (`main.rs`, a crate of its
//! own) and for the tests in `daemon/tests` (the loop's allocation test drives
//! [`run::Daemon`] and [`control::Controller`]; the log tests write records with [`log`]).
//! Nothing else is exported.

pub mod control;
pub mod drive;
pub mod events;
pub mod log;
pub mod path;
pub mod remote_wake;
pub mod run;
pub mod tools;

// The shared crates under the module names the daemon's code uses (`crate::config::Config`,
// `crate::rt::Pacer`, ...): they were the daemon's own modules before a controller needed them.
use dujd_config as config;
use dujd_config::trajectory;
use dujd_rt as rt;
