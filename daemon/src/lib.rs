//! dujd: a fixed-rate inverse-kinematics daemon for manipulators with a double universal joint
//! wrist.
//!
//! The daemon is built from the workspace's shared crates, which a controller uses too:
//! `messages` (the protocol: payloads, service names, QoS, the typed iceoryx2 ports),
//! `dujd-settings` (the configuration and trajectory files), `dujd-rt` (the period wait, thread
//! set-up, signals, the allocator pool: the only `unsafe`), `dujd-log-schema` (the deadline
//! log's schema, which `dujd review` reads) and `kinematics` (the math). What is the daemon's alone lives here:
//! [`control`] (one tick, pure given its workspace), [`path`] (the commands as a path in time),
//! [`command_clock`] (where on the path a command belongs: the controller's clock estimated),
//! [`stream`] (the setpoints' stamps and path time: one period per setpoint), [`kinds`] (one
//! command kind at a time), [`twist`] and [`jog`] (the velocity commands, integrated; [`latch`]
//! holds the newest of each), [`guard`]
//! (singularity, joint limits, fence and self-collision: speed scaling and the margins on what
//! is published), [`counters`] (the
//! run's counters, and how they map to the log, the logger and the status), [`drive`] (the measured joint state against the setpoints),
//! [`events`] (what a tick reports besides its timing, as plain data), [`remote_wake`] (the
//! helper thread that wakes a bridge when the remote copies were published), [`run`] (the loop that
//! ties ports, controller and logger), [`log`] (the non-real-time side: the deadline log, in the
//! schema of `dujd_log_schema::schema`) and [`tools`] (`solve`, `fk`, `make-trajectory`,
//! `stall-probe`; `review` is the `dujd-review` crate).
//!
//! These modules are the library's API, for the `dujd` binary (`main.rs`, a crate of its
//! own) and for the tests in `daemon/tests` (the loop's allocation test drives
//! [`run::Daemon`] and [`control::Controller`]; the log tests write records with [`log`]).
//! Nothing else is exported.

pub mod command_clock;
pub mod control;
pub mod counters;
pub mod drive;
pub mod events;
pub mod guard;
pub mod jog;
pub mod kinds;
pub mod latch;
pub mod log;
pub mod path;
pub mod placed;
pub mod record;
pub mod remote_wake;
pub mod replay;
pub mod run;
pub mod stream;
pub mod tools;
pub mod twist;

#[cfg(test)]
mod tests {
    /// The loop's clock (`dujd_rt`) and the protocol's stamp clock (`messages::clock`) are read
    /// separately (so that `dujd-rt` needs no protocol crate); they must be one time line, or
    /// every command's age would be wrong.
    #[test]
    fn the_loop_clock_is_the_protocols_stamp_clock() {
        for _ in 0..1000 {
            let before = messages::clock::monotonic_now_ns();
            let loop_now = dujd_rt::monotonic_now_ns();
            let after = messages::clock::monotonic_now_ns();
            assert!(before <= loop_now && loop_now <= after, "{before} {loop_now} {after}");
        }
    }
}
