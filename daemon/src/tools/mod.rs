//! Offline tools behind `dujd` subcommands. `review` is the `dujd-review` crate (the deadline
//! log's schema and its review), re-exported under its old path.

pub mod make_trajectory;
pub mod solve;
pub mod stall_probe;

pub use dujd_review as review;
