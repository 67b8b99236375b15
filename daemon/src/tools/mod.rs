//! Offline tools behind `dujd` subcommands.

pub mod make_trajectory;
pub mod review;
pub mod solve;
