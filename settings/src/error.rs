//! What can be wrong with a configuration file: [`ConfigError`], and [`Problem`], one bad
//! value named by its dotted key, its value and the rule it breaks.

use std::fmt;
use std::path::PathBuf;

/// What went wrong with a configuration file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error's text.
        message: String,
    },
    /// The file is not valid TOML or does not match the schema (unknown key, wrong type).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// Values that break a rule; every one found.
    #[error("{path}: {}", join(.problems))]
    Invalid {
        /// The file.
        path: PathBuf,
        /// One entry per bad value.
        problems: Vec<Problem>,
    },
}

pub(crate) fn join(problems: &[Problem]) -> String {
    problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")
}

/// One bad value: which key, what it was, which rule it broke.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted key, e.g. `arm.l2`.
    pub key: String,
    /// The value as written; empty for a rule on several keys together.
    pub value: String,
    /// The rule, e.g. "must be finite and > 0".
    pub rule: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.value.is_empty() {
            // A rule on several keys together (`velocity/acceleration/jerk-limits`): no one value.
            write!(f, "{}: {}", self.key, self.rule)
        } else {
            write!(f, "{} = {} {}", self.key, self.value, self.rule)
        }
    }
}

impl Problem {
    /// What the word `name` stands for among a key's `choices` (each word and its meaning), or
    /// the problem that `key = "name"` is none of them (`must be "state" or "home"`).
    pub fn choose<T: Clone>(key: &str, name: &str, choices: &[(&str, T)]) -> Result<T, Problem> {
        if let Some((_, meaning)) = choices.iter().find(|(word, _)| *word == name) {
            return Ok(meaning.clone());
        }
        let words: Vec<String> = choices.iter().map(|(word, _)| format!("{word:?}")).collect();
        let rule = match words.split_last() {
            Some((last, [])) => format!("must be {last}"),
            Some((last, others)) => format!("must be {} or {last}", others.join(", ")),
            None => "names no choice".to_string(),
        };
        Err(Problem { key: key.into(), value: format!("{name:?}"), rule })
    }
}
