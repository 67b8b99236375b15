//! Trajectory files: timed poses for soak tests and offline checks.
//!
//! Format (CSV, UTF-8): a header line `t_s,x,y,z,qx,qy,qz,qw` is required; `#` starts a comment
//! (whole line or trailing); blank lines are ignored. `t_s` is seconds from the start, strictly
//! increasing; `x,y,z` the {H} origin in {B}, metres; `qx,qy,qz,qw` a unit quaternion (norm
//! within 1e-3; it is normalised on reading). Between rows, [`Trajectory::sample`] interpolates
//! position linearly and orientation by slerp; past the end it loops from the start.
//!
//! Positions are within ±[`MAX_POSITION_M`] and times at most [`MAX_TIME_S`], so interpolation
//! cannot overflow. Every bad row is an error naming the row (1-based line number), the column and the value.

use std::fmt::Write as _;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// The header every file starts with (after comments).
pub const HEADER: &str = "t_s,x,y,z,qx,qy,qz,qw";
const COLUMNS: [&str; 8] = ["t_s", "x", "y", "z", "qx", "qy", "qz", "qw"];
/// The largest |x|, |y|, |z| a row may have, m: far past any arm's reach, and small enough that
/// interpolating between two rows cannot overflow (1e308 and -1e308 would give inf, then NaN).
pub const MAX_POSITION_M: f64 = 1000.0;
/// The largest `t_s`, s: a year; beyond, adding a period no longer changes the time.
pub const MAX_TIME_S: f64 = 3.2e7;

/// What was wrong with a trajectory file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// The file could not be read.
    #[error("{path}: cannot read: {message}")]
    Read {
        /// File.
        path: String,
        /// OS message.
        message: String,
    },
    /// The header is missing or different.
    #[error("line {line}: expected the header `{HEADER}`, found `{found}`")]
    Header {
        /// Line number.
        line: usize,
        /// What was there.
        found: String,
    },
    /// A row has the wrong number of columns.
    #[error("line {line}: expected 8 columns ({HEADER}), found {found}")]
    Columns {
        /// Line number.
        line: usize,
        /// How many.
        found: usize,
    },
    /// A value is not a finite number, or breaks a rule.
    #[error("line {line}, column {column}: `{value}` {rule}")]
    Value {
        /// Line number.
        line: usize,
        /// Column name.
        column: &'static str,
        /// The text.
        value: String,
        /// The rule.
        rule: &'static str,
    },
    /// No rows.
    #[error("no rows after the header (at least two are needed)")]
    TooShort,
}

/// One row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Seconds from the start.
    pub t_s: f64,
    /// Position, m.
    pub position: Vector3<f64>,
    /// Orientation.
    pub orientation: UnitQuaternion<f64>,
}

/// A validated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    rows: Vec<Waypoint>,
}

impl Trajectory {
    /// Reads and validates a file.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrajectoryError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse(&text)
    }

    /// Parses and validates CSV text.
    pub fn parse(text: &str) -> Result<Self, TrajectoryError> {
        let mut rows: Vec<Waypoint> = Vec::new();
        let mut header_seen = false;
        for (i, raw) in text.lines().enumerate() {
            let line = i + 1;
            let content = raw.split('#').next().unwrap_or("").trim();
            if content.is_empty() {
                continue;
            }
            if !header_seen {
                let normalized: String = content.chars().filter(|c| !c.is_whitespace()).collect();
                if normalized != HEADER {
                    return Err(TrajectoryError::Header { line, found: content.to_owned() });
                }
                header_seen = true;
                continue;
            }
            let fields: Vec<&str> = content.split(',').map(str::trim).collect();
            if fields.len() != 8 {
                return Err(TrajectoryError::Columns { line, found: fields.len() });
            }
            let mut v = [0.0; 8];
            for (k, f) in fields.iter().enumerate() {
                v[k] = f.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| {
                    TrajectoryError::Value {
                        line,
                        column: COLUMNS[k],
                        value: (*f).to_owned(),
                        rule: "is not a finite number",
                    }
                })?;
            }
            for k in 1..4 {
                if v[k].abs() > MAX_POSITION_M {
                    return Err(TrajectoryError::Value {
                        line,
                        column: COLUMNS[k],
                        value: fields[k].to_owned(),
                        rule: "must be within +-1000 m",
                    });
                }
            }
            if v[0] > MAX_TIME_S {
                return Err(TrajectoryError::Value {
                    line,
                    column: "t_s",
                    value: fields[0].to_owned(),
                    rule: "must be at most 3.2e7 s (a year)",
                });
            }
            if let Some(prev) = rows.last() {
                if v[0] <= prev.t_s {
                    return Err(TrajectoryError::Value {
                        line,
                        column: "t_s",
                        value: fields[0].to_owned(),
                        rule: "must be greater than the previous row's t_s",
                    });
                }
            } else if v[0] < 0.0 {
                return Err(TrajectoryError::Value {
                    line,
                    column: "t_s",
                    value: fields[0].to_owned(),
                    rule: "must be >= 0",
                });
            }
            let q = Quaternion::new(v[7], v[4], v[5], v[6]);
            if (q.norm() - 1.0).abs() > 1e-3 {
                return Err(TrajectoryError::Value {
                    line,
                    column: "qw",
                    value: format!("{} (norm {:.6})", fields[7], q.norm()),
                    rule: "the quaternion must have norm 1 within 1e-3",
                });
            }
            rows.push(Waypoint {
                t_s: v[0],
                position: Vector3::new(v[1], v[2], v[3]),
                orientation: UnitQuaternion::from_quaternion(q),
            });
        }
        if !header_seen {
            return Err(TrajectoryError::Header { line: 1, found: String::new() });
        }
        if rows.len() < 2 {
            return Err(TrajectoryError::TooShort);
        }
        Ok(Self { rows })
    }

    /// The rows.
    pub fn rows(&self) -> &[Waypoint] {
        &self.rows
    }

    /// Duration from the first to the last row, s.
    pub fn duration_s(&self) -> f64 {
        self.rows[self.rows.len() - 1].t_s - self.rows[0].t_s
    }

    /// The pose at time `t` (s from the start), looping; position `[x,y,z]` and `[qx,qy,qz,qw]`.
    pub fn sample(&self, t: f64) -> ([f64; 3], [f64; 4]) {
        let t0 = self.rows[0].t_s;
        let t = t0 + (t.max(0.0) % self.duration_s().max(f64::MIN_POSITIVE));
        let k = self.rows.partition_point(|r| r.t_s <= t).clamp(1, self.rows.len() - 1);
        let (a, b) = (&self.rows[k - 1], &self.rows[k]);
        let s = ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
        let p = a.position.lerp(&b.position, s);
        let q = a.orientation.try_slerp(&b.orientation, s, 1e-12).unwrap_or(a.orientation);
        ([p.x, p.y, p.z], [q.i, q.j, q.k, q.w])
    }

    /// Writes the CSV form, with `comment` lines on top.
    pub fn to_csv(rows: &[Waypoint], comment: &str) -> String {
        let mut out = String::new();
        for c in comment.lines() {
            let _ = writeln!(out, "# {c}");
        }
        let _ = writeln!(out, "{HEADER}");
        for r in rows {
            let q = r.orientation;
            let _ = writeln!(
                out,
                "{:.4},{:.6},{:.6},{:.6},{:.9},{:.9},{:.9},{:.9}",
                r.t_s, r.position.x, r.position.y, r.position.z, q.i, q.j, q.k, q.w
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str =
        "# a comment\nt_s,x,y,z,qx,qy,qz,qw\n0,0.5,0,0.5,0,0,0,1 # start\n\n1.0,0.6,0,0.5,0,0,0,1\n";

    #[test]
    fn a_good_file_parses_and_interpolates() {
        let t = Trajectory::parse(GOOD).unwrap();
        assert_eq!(t.rows().len(), 2);
        let (p, q) = t.sample(0.5);
        assert!((p[0] - 0.55).abs() < 1e-12);
        assert!((q[3] - 1.0).abs() < 1e-12);
        // Loops.
        let (p, _) = t.sample(1.25);
        assert!((p[0] - 0.525).abs() < 1e-12);
    }

    #[test]
    fn bad_rows_name_line_column_and_value() {
        let e = Trajectory::parse(&GOOD.replace("0.6,0,0.5", "0.6,abc,0.5")).unwrap_err().to_string();
        assert_eq!(e, "line 5, column y: `abc` is not a finite number");
        let e = Trajectory::parse(&GOOD.replace("1.0,0.6", "0.0,0.6")).unwrap_err().to_string();
        assert!(e.starts_with("line 5, column t_s: `0.0` must be greater"), "{e}");
        let e = Trajectory::parse(&GOOD.replace("0,0,0,1 # start", "0,0,0,2")).unwrap_err().to_string();
        assert!(e.contains("column qw") && e.contains("norm 2"), "{e}");
        let e = Trajectory::parse(&GOOD.replace("t_s,x,y,z,qx,qy,qz,qw", "t,x,y,z")).unwrap_err().to_string();
        assert!(e.starts_with("line 2: expected the header"), "{e}");
        let e = Trajectory::parse(&GOOD.replace("1.0,0.6,0,0.5,0,0,0,1", "1.0,0.6,0,0.5"))
            .unwrap_err()
            .to_string();
        assert_eq!(e, "line 5: expected 8 columns (t_s,x,y,z,qx,qy,qz,qw), found 4");
        let e = Trajectory::parse(&GOOD.replace("0.5,0,0.5,0,0,0,1 # start", "NaN,0,0.5,0,0,0,1"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("column x") && e.contains("NaN"), "{e}");
    }

    #[test]
    fn huge_finite_values_are_refused_before_they_can_overflow() {
        let e =
            Trajectory::parse(&GOOD.replace("1.0,0.6,0,0.5", "1.0,-1e308,0,0.5")).unwrap_err().to_string();
        assert_eq!(e, "line 5, column x: `-1e308` must be within +-1000 m");
        let e = Trajectory::parse(&GOOD.replace("1.0,0.6,0,0.5", "1e300,0.6,0,0.5")).unwrap_err().to_string();
        assert!(e.starts_with("line 5, column t_s: `1e300` must be at most"), "{e}");
    }
}
