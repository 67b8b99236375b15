//! Offline tools behind `dujd` subcommands.

pub mod review;
