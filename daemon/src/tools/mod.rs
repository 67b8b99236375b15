//! Offline tools behind `dujd` subcommands: `solve`, `fk` ([`solve`]), `make-trajectory`,
//! `stall-probe`. (`dujd review` is the `dujd-review` crate, called from `main.rs`.)

pub mod make_trajectory;
pub mod solve;
pub mod stall_probe;
