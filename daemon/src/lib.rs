//! dujd: a fixed-rate inverse-kinematics daemon for manipulators with a double universal joint
//! wrist.
//!
//! The library holds everything but `main`: [`config`] (TOML → validated types), [`control`]
//! (one tick, pure given its workspace), [`rt`] (affinity, priority, mlock, the period wait:
//! the daemon's only `unsafe`), [`io`] (iceoryx2 ports), [`events`] (what a tick reports besides
//! its timing, as plain data), [`log`] (the non-real-time side: the deadline log, in the schema
//! of `dujd_review::schema`), [`run`] (the loop that ties them) and [`tools`]
//! (`solve`, `fk`, `check-config`, `review`); [`term`] keeps every process's output clean (colour
//! only on a terminal, iceoryx2's log quiet below warnings).

pub mod config;
pub mod control;
pub mod events;
pub mod io;
pub mod log;
pub mod rt;
pub mod run;
pub mod term;
pub mod tools;
pub mod trajectory;
