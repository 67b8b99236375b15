//! `dujd replay FILE.mcap`: the controller run again, offline, on a recording's inputs and
//! times, and its setpoints compared bit for bit with the recorded ones.
//!
//! [`crate::control::Controller::tick`] is pure given its input and its budget's answers, so a
//! run is reproduced by giving it, tick by tick, what the recording says the loop gave it: the
//! same [`TickInput`] (the pose, twist and jog commands and the joint states the tick received, its `now_ns`, nominal
//! time, periods, the remote flag, the shutdown flag) and the same budget answers (the first
//! `budget_granted` questions answered yes, the next no). The config is the recorded text
//! (`--config FILE` replays with another one, to see what a change would have done), with the
//! recorded `start-from`. The recording holds the commands the loop's arbitration gave the
//! controller ([`crate::run::arbitrate`]): with a config that takes no remote commands
//! (`remote.enabled` or `remote.accept-commands` off) a tick's remote commands are not given
//! (such a daemon would not have followed them); the remote commands a recorded run dropped
//! were not recorded, so a config that accepts them where the recorded one did not replays
//! as if none had come.
//!
//! Each tick's outcome is compared with the recording: the published flag, the status, how
//! often the budget was asked, and the published setpoint, every field bit for bit (floats by
//! their bits, NaN included; `seq` and `published_ns` as the loop sets them,
//! [`crate::run::published_setpoint`]). The report says the run is identical, or names the
//! first tick that differs, the field, both values and what may explain it: a different
//! config (the keys that changed), another dujd version, ticks the recording lost, a recording
//! cut short.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::Context;
use dujd_recording::{Item, RecordedTick, Recording, RecordingEnd, RecordingInfo};
use dujd_settings::{Config, StartFrom};
use messages::{JointSetpoint, SetpointStatus};
use serde::Serialize;

use crate::control::{Controller, TickInput};
use crate::run::published_setpoint;

/// What to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The recording.
    pub file: PathBuf,
    /// Replay with this config instead of the recorded one.
    pub config: Option<PathBuf>,
}

/// The first place where the replay and the recording part.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    /// The tick (grid index, as in the deadline log).
    pub tick: u64,
    /// How many ticks were replayed before it.
    pub index: u64,
    /// Seconds into the run (from the first recorded tick's nominal time).
    pub at_s: f64,
    /// What differs (`joint_setpoint.positions[2]`, `status`, `missing ticks`, ...).
    pub what: String,
    /// The recorded value.
    pub recorded: String,
    /// The replayed value.
    pub replayed: String,
    /// What may explain it.
    pub why: Vec<String>,
}

/// The replay's findings.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The recording.
    pub file: String,
    /// The dujd that recorded it.
    pub recorded_by: String,
    /// This dujd.
    pub replayed_by: String,
    /// The manipulator.
    pub manipulator: String,
    /// `start-from` of the run.
    pub start_from: String,
    /// The config replayed with: `"recorded"` or the file given.
    pub config: String,
    /// Keys whose values differ between the recorded config and the one replayed with.
    pub config_differences: Vec<String>,
    /// Ticks in the recording (up to the first difference, if any, all read).
    pub ticks_recorded: u64,
    /// Ticks replayed and found equal.
    pub ticks_identical: u64,
    /// Setpoints compared (equal ones).
    pub setpoints_identical: u64,
    /// The commands given to the controller again, per kind (up to the first difference).
    pub commands_replayed: CommandsReplayed,
    /// Every tick equal, none missing, the recording complete.
    pub identical: bool,
    /// The first difference.
    pub first_difference: Option<Difference>,
    /// The recording's own totals (`None`: not closed: the process was killed, or it is
    /// still being written).
    pub recording_ticks_lost: Option<u64>,
    /// Why reading stopped early, if it did (a file cut short).
    pub stopped: Option<String>,
}

/// The commands a replay gave the controller, per kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CommandsReplayed {
    /// Pose commands.
    pub poses: u64,
    /// Twist commands.
    pub twists: u64,
    /// Joint jog commands.
    pub jogs: u64,
}

/// Reads the recording and replays it.
pub fn replay(options: &ReplayOptions) -> anyhow::Result<ReplayReport> {
    let recording = Recording::read(&options.file)?;
    let info = recording.info().with_context(|| format!("reading {}", options.file.display()))?;
    let start_from = match info.start_from.as_str() {
        "home" => StartFrom::Home,
        "state" => StartFrom::State,
        other => anyhow::bail!("{}: start_from {other:?} is neither state nor home", options.file.display()),
    };
    let recorded_config =
        Config::parse(&info.config_text, Path::new(&info.config_path)).with_context(|| {
            format!("the config recorded in {} ({})", options.file.display(), info.config_path)
        })?;
    let (config, config_name, config_differences) = match &options.config {
        None => (recorded_config, "recorded".to_owned(), Vec::new()),
        Some(path) => {
            let c = Config::load(path)?;
            let differences = toml_differences(&info.config_text, c.text());
            (c, path.display().to_string(), differences)
        }
    };
    let config = config.with_start_from(start_from);
    let mut run = Replay::new(&config, &info);
    let outcome = recording.items(|item| match item {
        Item::Tick(t) => run.tick(&t),
        Item::DeadlineLine(_) => ControlFlow::Continue(()),
    })?;
    let read = HowRead { end: recording.end(), stopped: outcome.stopped, damage: recording.damage() };
    Ok(run.report(options, &info, config_name, config_differences, read))
}

/// The replay in progress.
struct Replay {
    controller: Controller,
    setpoint_seq: u64,
    previous_tick: Option<u64>,
    first_nominal_ns: Option<u64>,
    ticks: u64,
    identical: u64,
    setpoints: u64,
    commands: CommandsReplayed,
    difference: Option<Difference>,
    version_differs: bool,
    /// The replayed config follows remote commands (`remote.enabled` and
    /// `remote.accept-commands`): without, a tick's remote commands are not given (module docs).
    accepts_remote: bool,
}

impl Replay {
    fn new(config: &Config, info: &RecordingInfo) -> Self {
        Self {
            controller: Controller::new(config),
            setpoint_seq: 0,
            previous_tick: None,
            first_nominal_ns: None,
            ticks: 0,
            identical: 0,
            setpoints: 0,
            commands: CommandsReplayed::default(),
            difference: None,
            version_differs: info.dujd_version != env!("CARGO_PKG_VERSION"),
            accepts_remote: config.remote().enabled && config.remote().accept_commands,
        }
    }

    fn differs(&mut self, t: &RecordedTick, what: impl Into<String>, recorded: String, replayed: String) {
        let first = self.first_nominal_ns.unwrap_or(t.record.nominal_ns);
        self.difference = Some(Difference {
            tick: t.record.tick,
            index: self.ticks - 1,
            at_s: t.record.nominal_ns.saturating_sub(first) as f64 * 1e-9,
            what: what.into(),
            recorded,
            replayed,
            why: Vec::new(),
        });
    }

    /// Replays one recorded tick; breaks at the first difference.
    fn tick(&mut self, t: &RecordedTick) -> ControlFlow<()> {
        self.ticks += 1;
        self.first_nominal_ns.get_or_insert(t.record.nominal_ns);
        let r = &t.record;
        if let Some(prev) = self.previous_tick {
            if r.tick != prev + r.periods {
                let expected = prev + r.periods;
                self.differs(t, "missing ticks", format!("tick {}", r.tick), format!("tick {expected}"));
                return ControlFlow::Break(());
            }
        }
        self.previous_tick = Some(r.tick);
        // A config that takes no remote commands would not have been given these (the loop's
        // arbitration drops them before the controller sees them).
        let dropped = r.remote && !self.accepts_remote;
        let input = TickInput {
            now_ns: r.now_ns,
            nominal_ns: r.nominal_ns,
            periods: r.periods,
            commands: if dropped { &[] } else { &t.commands },
            twists: &t.twists,
            jogs: &t.jogs,
            remote: r.remote && !dropped,
            states: &t.states,
            shutting_down: r.shutting_down,
        };
        self.commands.poses += input.commands.len() as u64;
        self.commands.twists += t.twists.len() as u64;
        self.commands.jogs += t.jogs.len() as u64;
        let mut asked = 0u32;
        let decision = self.controller.tick(&input, &mut || {
            asked += 1;
            asked <= r.budget_granted
        });
        let status = |code: u32| {
            SetpointStatus::from_u32(code).map_or_else(|| format!("code {code}"), |s| s.as_str().to_owned())
        };
        if decision.publish != r.published {
            self.differs(t, "published", r.published.to_string(), decision.publish.to_string());
            return ControlFlow::Break(());
        }
        if decision.status.as_u32() != r.status {
            self.differs(t, "status", status(r.status), status(decision.status.as_u32()));
            return ControlFlow::Break(());
        }
        if asked != r.budget_asked {
            self.differs(t, "budget questions", r.budget_asked.to_string(), asked.to_string());
            return ControlFlow::Break(());
        }
        if decision.publish {
            self.setpoint_seq += 1;
            let replayed =
                published_setpoint(&decision.setpoint, self.setpoint_seq, r.publish_ns, input.remote);
            let Some(recorded) = t.setpoint else {
                self.differs(t, "joint_setpoint", "none".into(), "a setpoint".into());
                return ControlFlow::Break(());
            };
            if let Some((field, a, b)) = first_field_difference(&recorded, &replayed) {
                self.differs(t, format!("joint_setpoint.{field}"), a, b);
                return ControlFlow::Break(());
            }
            self.setpoints += 1;
        }
        self.identical += 1;
        ControlFlow::Continue(())
    }

    fn report(
        mut self,
        options: &ReplayOptions,
        info: &RecordingInfo,
        config: String,
        config_differences: Vec<String>,
        read: HowRead,
    ) -> ReplayReport {
        let HowRead { end, stopped, damage } = read;
        if let Some(d) = self.difference.as_mut() {
            if !config_differences.is_empty() {
                d.why.push(format!(
                    "the config differs from the recorded one: {}",
                    config_differences.join("; ")
                ));
            }
            if self.version_differs {
                d.why.push(format!(
                    "recorded by dujd {}, replayed by dujd {}: the controller may have changed",
                    info.dujd_version,
                    env!("CARGO_PKG_VERSION")
                ));
            }
            if d.what == "missing ticks" {
                let lost =
                    end.map_or_else(|| "an unknown number of".to_owned(), |e| e.ticks_lost.to_string());
                d.why.push(format!(
                    "the recording lost ticks here ({lost} in the run: its ring was full, counted in records_lost); \
                     nothing after a gap can be replayed exactly"
                ));
            }
            if d.what == "budget questions" {
                d.why.push(
                    "the full solve took a different number of units: the solver is not the recorded one"
                        .to_owned(),
                );
            }
            if d.why.is_empty() {
                d.why.push(
                    "same config and dujd version, and the chunks read hold their CRCs: the file was changed and rewritten after the run, or the controller is not deterministic here (a bug: please report it with the recording)"
                        .to_owned(),
                );
            }
            // Not a cause: reading checks each chunk's CRC before its messages, so the
            // difference lies before any damage.
            if let Some(damage) = &damage {
                d.why.push(format!(
                    "the recording is also damaged further on ({damage}), after this difference"
                ));
            }
        }
        let complete = end.is_some_and(|e| e.ticks_lost == 0 && e.write_errors == 0)
            && stopped.is_none()
            && damage.is_none();
        ReplayReport {
            file: options.file.display().to_string(),
            recorded_by: info.dujd_version.clone(),
            replayed_by: env!("CARGO_PKG_VERSION").to_owned(),
            manipulator: info.manipulator.clone(),
            start_from: info.start_from.clone(),
            config,
            config_differences,
            ticks_recorded: self.ticks,
            ticks_identical: self.identical,
            setpoints_identical: self.setpoints,
            commands_replayed: self.commands,
            identical: self.difference.is_none() && complete && self.ticks > 0,
            first_difference: self.difference,
            recording_ticks_lost: end.map(|e| e.ticks_lost),
            stopped,
        }
    }
}

/// The first field where two setpoints differ (floats compared by their bits): its name and
/// both values.
/// How the recording read: its closing record, where reading stopped early (cut short), and
/// the first damaged chunk ([`dujd_recording::Recording::damage`]).
struct HowRead {
    end: Option<RecordingEnd>,
    stopped: Option<String>,
    damage: Option<String>,
}

fn first_field_difference(a: &JointSetpoint, b: &JointSetpoint) -> Option<(String, String, String)> {
    first_unequal([
        ("seq", a.seq, b.seq),
        ("stamp_ns", a.stamp_ns, b.stamp_ns),
        ("published_ns", a.published_ns, b.published_ns),
        ("command_seq", a.command_seq, b.command_seq),
        ("command_stamp_ns", a.command_stamp_ns, b.command_stamp_ns),
    ])
    .or_else(|| {
        first_unequal_element(&[
            ("positions", &a.positions, &b.positions),
            ("velocities", &a.velocities, &b.velocities),
            ("accelerations", &a.accelerations, &b.accelerations),
        ])
    })
    .or_else(|| {
        [("cpe_m", a.cpe_m, b.cpe_m), ("det_j", a.det_j, b.det_j)]
            .into_iter()
            .find(|(_, x, y)| x.to_bits() != y.to_bits())
            .map(|(f, x, y)| (f.to_owned(), float_text(x), float_text(y)))
    })
    .or_else(|| {
        first_unequal_element(&[
            ("tool_position_m", &a.tool_position_m, &b.tool_position_m),
            ("tool_orientation_xyzw", &a.tool_orientation_xyzw, &b.tool_orientation_xyzw),
        ])
    })
    .or_else(|| {
        first_unequal([
            ("status", a.status, b.status),
            ("branch", a.branch, b.branch),
            ("iterations", a.iterations, b.iterations),
            ("flags", a.flags, b.flags),
        ])
    })
    .or_else(|| first_unequal([("path_time_ns", a.path_time_ns, b.path_time_ns)]))
}

/// The first of the integer `fields` whose two values differ: its name and both values.
fn first_unequal<T: PartialEq + ToString, const N: usize>(
    fields: [(&str, T, T); N],
) -> Option<(String, String, String)> {
    fields.into_iter().find(|(_, x, y)| x != y).map(|(f, x, y)| (f.to_owned(), x.to_string(), y.to_string()))
}

/// The first element of the float `arrays` whose two values differ in their bits (a NaN equals
/// itself): `name[i]` and both values ([`float_text`]).
fn first_unequal_element(arrays: &[(&str, &[f64], &[f64])]) -> Option<(String, String, String)> {
    arrays.iter().find_map(|&(f, x, y)| {
        let i = (0..x.len()).find(|&i| x[i].to_bits() != y[i].to_bits())?;
        Some((format!("{f}[{i}]"), float_text(x[i]), float_text(y[i])))
    })
}

/// A float as a difference names it: its value and its bits.
fn float_text(x: f64) -> String {
    format!("{x:e} ({:#018x})", x.to_bits())
}

/// The dotted keys whose values differ between two TOML texts (`key: a → b`; a key on one side
/// only shows as `(none)` on the other). Text that does not parse is compared as a whole.
fn toml_differences(recorded: &str, other: &str) -> Vec<String> {
    if recorded == other {
        return Vec::new();
    }
    let flat = |text: &str| -> Option<std::collections::BTreeMap<String, String>> {
        let value: toml::Table = toml::from_str(text).ok()?;
        let mut out = std::collections::BTreeMap::new();
        flatten("", &toml::Value::Table(value), &mut out);
        Some(out)
    };
    let (Some(a), Some(b)) = (flat(recorded), flat(other)) else {
        return vec!["the texts differ".to_owned()];
    };
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    let none = "(none)".to_owned();
    let diffs: Vec<String> = keys
        .into_iter()
        .filter(|k| a.get(*k) != b.get(*k))
        .map(|k| format!("{k}: {} -> {}", a.get(k).unwrap_or(&none), b.get(k).unwrap_or(&none)))
        .collect();
    if diffs.is_empty() {
        // Comments or layout only.
        vec!["the texts differ in comments or layout only".to_owned()]
    } else {
        diffs
    }
}

fn flatten(prefix: &str, value: &toml::Value, out: &mut std::collections::BTreeMap<String, String>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        other => {
            out.insert(prefix.to_owned(), other.to_string());
        }
    }
}

/// The report as text.
pub fn render(r: &ReplayReport) -> String {
    let mut out = format!(
        "replay of {} (recorded by dujd {} on {}, start-from {}; config: {})\n",
        r.file, r.recorded_by, r.manipulator, r.start_from, r.config
    );
    out.push_str(&format!(
        "ticks: {} read, {} identical; setpoints: {} identical, bit for bit; commands given again: {} poses, \
         {} twists, {} jogs\n",
        r.ticks_recorded,
        r.ticks_identical,
        r.setpoints_identical,
        r.commands_replayed.poses,
        r.commands_replayed.twists,
        r.commands_replayed.jogs
    ));
    if let Some(s) = &r.stopped {
        out.push_str(&format!("the recording ends early: {s}\n"));
    }
    match (r.recording_ticks_lost, r.stopped.is_some()) {
        (None, _) => out.push_str("the recording was not closed (the daemon did not stop cleanly)\n"),
        (Some(n), _) if n > 0 => out.push_str(&format!("the recording lost {n} ticks (its ring was full)\n")),
        _ => {}
    }
    match &r.first_difference {
        None if r.identical => {
            out.push_str("result: IDENTICAL: every setpoint, status and budget answer as recorded\n")
        }
        None => {
            out.push_str("result: no difference in what was recorded, but the recording is not complete\n")
        }
        Some(d) => {
            out.push_str(&format!(
                "result: DIFFERS at tick {} ({} ticks in, {:.3} s into the run): {}: recorded {}, replayed {}\n",
                d.tick, d.index, d.at_s, d.what, d.recorded, d.replayed
            ));
            for w in &d.why {
                out.push_str(&format!("  why: {w}\n"));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_differences_name_the_dotted_keys_that_changed() {
        let a = "name = \"x\"\n[solver]\neps = 1e-5\n";
        let b = "name = \"x\"\n# a comment\n[solver]\neps = 1e-3\nmax-iterations = 4\n";
        assert_eq!(
            toml_differences(a, b),
            ["solver.eps: 0.00001 -> 0.001", "solver.max-iterations: (none) -> 4"].map(String::from)
        );
        assert_eq!(
            toml_differences(a, &format!("# c\n{a}")),
            ["the texts differ in comments or layout only"]
        );
        assert!(toml_differences(a, a).is_empty());
    }

    #[test]
    fn the_first_differing_setpoint_field_is_named_with_both_values() {
        let a = JointSetpoint { cpe_m: f64::NAN, ..JointSetpoint::default() };
        assert_eq!(first_field_difference(&a, &a), None, "NaN equals itself by its bits");
        let mut b = a;
        b.positions[3] = 1e-300;
        let (field, x, y) = first_field_difference(&a, &b).unwrap();
        assert_eq!((field.as_str(), x.as_str()), ("positions[3]", "0e0 (0x0000000000000000)"));
        assert!(y.starts_with("1e-300"), "{y}");
        b = a;
        b.tool_orientation_xyzw[3] = 1.0;
        assert_eq!(first_field_difference(&a, &b).map(|d| d.0), Some("tool_orientation_xyzw[3]".to_owned()));
        b = a;
        b.flags = 4;
        assert_eq!(first_field_difference(&a, &b).map(|d| d.0), Some("flags".to_owned()));
    }
}
