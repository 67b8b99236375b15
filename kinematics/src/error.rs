//! Errors raised when a manipulator or solver is built from invalid parameters.
//!
//! Solving never returns an error: a pose that cannot be solved is reported in the
//! [`crate::Solution`] status, which is `Copy` and allocation-free.

/// What was wrong with the parameters of a manipulator or solver.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// A length that must be finite and positive (or non-negative) was not.
    #[error("{name} = {value} must be finite and {rule}")]
    BadLength {
        /// Which parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The rule it broke, e.g. "> 0".
        rule: &'static str,
    },
    /// A joint limit was not an ordered pair of numbers.
    #[error("joint q{joint} limits [{min}, {max}] must satisfy min < max (both not NaN)")]
    BadLimit {
        /// 1-based joint number.
        joint: usize,
        /// Lower bound given.
        min: f64,
        /// Upper bound given.
        max: f64,
    },
    /// A solver option was out of its range.
    #[error("solver option {name} = {value} {rule}")]
    BadOption {
        /// Which option.
        name: &'static str,
        /// The value given.
        value: f64,
        /// The rule it broke.
        rule: &'static str,
    },
    /// The joint limits admit no wrist solution family of Table B.1.
    #[error("the wrist limits admit none of the four Table B.1 solutions")]
    NoWristFamily,
}

/// `Result` with [`KinematicsError`].
pub type Result<T> = std::result::Result<T, KinematicsError>;
