//! Offline tools behind `dujd` subcommands.

pub mod review;
pub mod solve;
