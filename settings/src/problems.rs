//! The rules a value can break, written once: [`Problems`] collects what a file breaks, and
//! formats values and bounds for the messages (`num`, `show`).

use std::fmt;

use crate::error::Problem;
use crate::plausible;
use crate::raw::RawJoints;

/// A bound for a message: six significant digits, plain for ordinary magnitudes, else in
/// exponent form (`0.0001`, `572958`, `5.72958e-5`, `1e-12`).
pub(crate) fn num(v: f64) -> String {
    let r: f64 = format!("{v:.5e}").parse().unwrap_or(v);
    if r == 0.0 || (1e-4..1e7).contains(&r.abs()) {
        r.to_string()
    } else {
        format!("{r:e}")
    }
}

/// A value for a message: as Rust prints it, except very large or small magnitudes, which are
/// printed in exponent form (`1e308`, not 309 digits).
pub(crate) fn show(v: f64) -> String {
    if v.is_finite() && v != 0.0 && !(1e-4..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// The problems found so far, and the rules that find them: each check records a [`Problem`]
/// naming the key when its value breaks the rule, and returns the value, so validation goes on
/// and reports every problem of a file at once.
#[derive(Debug, Default)]
pub(crate) struct Problems {
    found: Vec<Problem>,
}

impl Problems {
    /// Whether nothing was found yet.
    pub fn is_empty(&self) -> bool {
        self.found.is_empty()
    }

    /// Everything found.
    pub fn into_vec(self) -> Vec<Problem> {
        self.found
    }

    /// What `check` returns, and whether it found nothing: the rules across tables run on a
    /// part only when the part passed its own.
    pub fn passes<T>(&mut self, check: impl FnOnce(&mut Self) -> T) -> (T, bool) {
        let before = self.found.len();
        let value = check(self);
        (value, self.found.len() == before)
    }

    /// Records that `key = value` breaks `rule`.
    pub fn fail(&mut self, key: &str, value: impl fmt::Display, rule: &str) {
        self.found.push(Problem { key: key.into(), value: value.to_string(), rule: rule.into() });
    }

    /// What the word `name` stands for among `choices`; `None` and a problem when it is none of
    /// them (see [`Problem::choose`]).
    pub fn choice<T: Clone>(&mut self, key: &str, name: &str, choices: &[(&str, T)]) -> Option<T> {
        Problem::choose(key, name, choices).map_err(|problem| self.found.push(problem)).ok()
    }

    /// Finite and > 0.
    pub fn positive(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key, show(v), "must be finite and > 0");
        }
        v
    }

    /// Finite and >= 0.
    pub fn non_negative(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v >= 0.0) {
            self.fail(key, show(v), "must be finite and >= 0");
        }
        v
    }

    /// `min <= v <= max` (written positively, so NaN fails); `what` names the unit and the
    /// reason, as in "m (a plausible link length)".
    pub fn within(&mut self, key: &str, v: f64, min: f64, max: f64, what: &str) -> f64 {
        if !(v >= min && v <= max) {
            self.fail(key, show(v), &format!("must be between {} and {} {what}", num(min), num(max)));
        }
        v
    }

    /// A `[table]` of per-joint values `q1..q6` in file units, converted to internal units (rad
    /// for a revolute joint when `unit(i)` says degrees). Each value must be finite, > 0 and
    /// within `range` (internal units; shown in file units). Without `default`, every joint is
    /// required; with it, a missing joint takes `default(i)`'s value and range.
    pub fn per_joint(
        &mut self,
        table: &str,
        raw: &RawJoints<f64>,
        range: (f64, f64),
        unit: impl Fn(usize) -> (String, bool),
        what: &str,
        default: Option<&dyn Fn(usize) -> (f64, f64)>,
    ) -> [f64; 6] {
        let mut out = [f64::NAN; 6];
        for (i, v) in raw.get().into_iter().enumerate() {
            let key = format!("{table}.q{}", i + 1);
            let (unit, degrees) = unit(i);
            let (min, max, fallback) = match default {
                Some(d) => {
                    let (value, max) = d(i);
                    (range.0, max, Some(value))
                }
                None => (range.0, range.1, None),
            };
            let Some(v) = v else {
                match fallback {
                    Some(value) => out[i] = value,
                    None => self.fail(
                        &key,
                        "(missing)",
                        &format!("is required ({unit}); dujd run plans within it"),
                    ),
                }
                continue;
            };
            let v = self.positive(&key, v);
            let to_file = |x: f64| if degrees { x.to_degrees() } else { x };
            if v.is_finite() && v > 0.0 {
                let range_text = if degrees {
                    let internal = unit.replacen("deg", "rad", 1);
                    format!("{unit} ({} to {} {internal}, {what})", num(min), num(max))
                } else {
                    format!("{unit} ({what})")
                };
                self.within(&key, v, to_file(min), to_file(max), &range_text);
            }
            out[i] = if degrees { v.to_radians() } else { v };
        }
        out
    }

    /// A length that must be positive: finite and > 0 (the basic rule), then plausible.
    pub fn length(&mut self, key: &str, v: f64) -> f64 {
        if !(v.is_finite() && v > 0.0) {
            self.fail(key, show(v), "must be finite and > 0");
        } else {
            self.within(key, v, plausible::LINK_MIN_M, plausible::LINK_MAX_M, "m (a plausible link length)");
        }
        v
    }
}
