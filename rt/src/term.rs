//! Output hygiene for every dujd process (`dujd`, `duj-client`, `dujd-ros2`, `dujd-bridge`):
//! colour only on a terminal, `NO_COLOR` respected, and iceoryx2's own log kept quiet below
//! warnings unless asked for.
//!
//! Call [`init_process_output`] first thing in `main`, before any thread starts and before
//! iceoryx2 is touched:
//!
//! - **Colour.** When stderr is not a terminal (a pipe, a file, journald) or `NO_COLOR` is set to
//!   a non-empty value, colour is off for the whole process: `NO_COLOR=1` is set, which
//!   tracing-subscriber's layers read when they are built (so `dujd run`'s console log writes
//!   plain text to a log file), and the iceoryx2 logger below writes no escape codes.
//! - **iceoryx2's log.** iceoryx2 logs through its own logger; [`init_process_output`]
//!   installs [`Iceoryx2Log`] in its place: one plain line per message on stderr,
//!   `iceoryx2 WARN origin: message`, at warn and above unless `DUJD_IOX2_LOG` (or iceoryx2's
//!   own `IOX2_LOG_LEVEL`) asks for another level (`trace`, `debug`, `info`, `warn`, `error`,
//!   `fatal`, `off`). Real warnings still show. The one warning every process used to print,
//!   "No config file was loaded, a config with default values will be used.", is demoted to
//!   info: running on iceoryx2's defaults is dujd's normal case (see docs/iceoryx2-tools.md), not
//!   a fault; `DUJD_IOX2_LOG=info` shows it again.
//! - **tracing.** [`init_stderr_tracing`] is the subscriber of the processes that log to stderr
//!   only (the bridges): `RUST_LOG`, or each process's own default filter, and colour as above.

use std::fmt;
use std::io::{IsTerminal as _, Write as _};

use iceoryx2::prelude::{set_log_level, set_logger, LogLevel};

/// The environment variable that sets iceoryx2's log level for dujd processes.
pub const IOX2_LOG_ENV: &str = "DUJD_IOX2_LOG";

/// The start of the iceoryx2 message demoted to info (see the module docs).
const NO_CONFIG_FILE: &str = "No config file was loaded";

/// Whether stderr gets colour: it is a terminal and `NO_COLOR` is unset or empty
/// (<https://no-color.org>).
pub fn colour_on_stderr() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

/// A level name (`trace` .. `fatal`, or `off`), case-insensitive; `Some(None)` is `off`.
pub fn parse_level(name: &str) -> Option<Option<LogLevel>> {
    Some(Some(match name.trim().to_ascii_lowercase().as_str() {
        "trace" => LogLevel::Trace,
        "debug" => LogLevel::Debug,
        "info" => LogLevel::Info,
        "warn" | "warning" => LogLevel::Warn,
        "error" => LogLevel::Error,
        "fatal" => LogLevel::Fatal,
        "off" | "none" => return Some(None),
        _ => return None,
    }))
}

/// iceoryx2's log, on stderr: one line per message, colour only when [`colour_on_stderr`], the
/// missing-config-file notice demoted to info.
#[derive(Debug)]
pub struct Iceoryx2Log {
    /// Messages below this level are dropped; `None` drops all.
    pub threshold: Option<LogLevel>,
    /// Write ANSI colour codes.
    pub colour: bool,
}

impl Iceoryx2Log {
    /// The line written for a message (without the newline), or `None` when it is filtered out.
    pub fn format(&self, level: LogLevel, origin: &str, message: &str) -> Option<String> {
        let level = if message.starts_with(NO_CONFIG_FILE) { LogLevel::Info.min(level) } else { level };
        if self.threshold.is_none_or(|t| level < t) {
            return None;
        }
        let (name, colour) = match level {
            LogLevel::Trace => ("TRACE", "\x1b[90m"),
            LogLevel::Debug => ("DEBUG", "\x1b[34m"),
            LogLevel::Info => ("INFO", "\x1b[32m"),
            LogLevel::Warn => ("WARN", "\x1b[33m"),
            LogLevel::Error => ("ERROR", "\x1b[31m"),
            LogLevel::Fatal => ("FATAL", "\x1b[1;31m"),
        };
        let origin = if origin.is_empty() { String::new() } else { format!(" {origin}:") };
        Some(if self.colour {
            format!("iceoryx2 {colour}{name}\x1b[0m{origin} {message}")
        } else {
            format!("iceoryx2 {name}{origin} {message}")
        })
    }
}

impl iceoryx2_log::Log for Iceoryx2Log {
    fn log(&self, level: LogLevel, origin: fmt::Arguments<'_>, message: fmt::Arguments<'_>) {
        if let Some(line) = self.format(level, &origin.to_string(), &message.to_string()) {
            // One write per line; a closed stderr is not worth a panic.
            let _ = writeln!(std::io::stderr().lock(), "{line}");
        }
    }
}

/// See the module docs. Call it at the start of `main`, while the process has one thread (it
/// may set `NO_COLOR`).
pub fn init_process_output() {
    let colour = colour_on_stderr();
    if !colour && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty()) {
        // Single-threaded here (the contract above), so setting the environment is sound.
        std::env::set_var("NO_COLOR", "1");
    }
    let asked = [IOX2_LOG_ENV, "IOX2_LOG_LEVEL"]
        .iter()
        .find_map(|var| std::env::var(var).ok().filter(|v| !v.trim().is_empty()).map(|v| (*var, v)));
    let threshold = match asked {
        None => Some(LogLevel::Warn),
        Some((var, value)) => parse_level(&value).unwrap_or_else(|| {
            eprintln!(
                "warning: {var}={value:?} is not a log level (trace, debug, info, warn, error, fatal, off); using warn"
            );
            Some(LogLevel::Warn)
        }),
    };
    // iceoryx2 filters before formatting; the demoted notice needs Warn to reach the logger.
    set_log_level(threshold.unwrap_or(LogLevel::Fatal).min(LogLevel::Warn));
    let logger: &'static Iceoryx2Log = Box::leak(Box::new(Iceoryx2Log { threshold, colour }));
    let _ = set_logger(logger);
}

/// Sets up tracing for a process that logs to stderr only: events filtered by `RUST_LOG`, or by
/// `default_filter` (directives such as `info,zenoh=warn`) when it is unset or not a filter;
/// colour only when [`colour_on_stderr`]. A subscriber set up before stays.
pub fn init_stderr_tracing(default_filter: &str) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default_filter));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(colour_on_stderr())
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(threshold: Option<LogLevel>) -> Iceoryx2Log {
        Iceoryx2Log { threshold, colour: false }
    }

    #[test]
    fn the_missing_config_notice_shows_only_at_info() {
        let msg = "No config file was loaded, a config with default values will be used.";
        assert_eq!(log(Some(LogLevel::Warn)).format(LogLevel::Warn, "Config::global_config()", msg), None);
        let line = log(Some(LogLevel::Info)).format(LogLevel::Warn, "Config::global_config()", msg);
        assert_eq!(line.as_deref(), Some(format!("iceoryx2 INFO Config::global_config(): {msg}").as_str()));
    }

    #[test]
    fn real_warnings_still_show_without_escape_codes_when_colour_is_off() {
        let line = log(Some(LogLevel::Warn)).format(LogLevel::Warn, "Node", "stale node removed").unwrap();
        assert_eq!(line, "iceoryx2 WARN Node: stale node removed");
        assert!(!line.contains('\x1b'));
        assert_eq!(log(Some(LogLevel::Warn)).format(LogLevel::Info, "Node", "created"), None);
        assert_eq!(log(None).format(LogLevel::Fatal, "Node", "x"), None);
        let coloured = Iceoryx2Log { threshold: Some(LogLevel::Warn), colour: true };
        assert!(coloured.format(LogLevel::Error, "", "x").unwrap().contains('\x1b'));
    }

    #[test]
    fn level_names_parse() {
        assert_eq!(parse_level("INFO"), Some(Some(LogLevel::Info)));
        assert_eq!(parse_level("off"), Some(None));
        assert_eq!(parse_level("loud"), None);
    }
}
