//! dujd: a fixed-rate inverse-kinematics daemon for manipulators with a double universal joint wrist.

pub mod io;
pub mod rt;
pub mod tools;
