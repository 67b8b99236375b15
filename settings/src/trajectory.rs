//! Trajectory files: timed poses for soak tests and offline checks.
//!
//! Format (CSV, UTF-8): a header line `t_s,x,y,z,qx,qy,qz,qw` is required; `#` starts a comment
//! (whole line or trailing); blank lines are ignored. `t_s` is seconds from the start, strictly
//! increasing, rows at least [`MIN_ROW_SPACING_S`] apart; `x,y,z` the tool's origin in the
//! world, metres, as pose commands give it (the {H} origin in {B} for a config without `[tool]`
//! and `[base]`); `qx,qy,qz,qw` a unit quaternion (norm within 1e-3; it is normalised on
//! reading). Past the end, [`Trajectory::sample`] loops from the start. A file is at most
//! [`MAX_FILE_BYTES`].
//!
//! # Interpolation: C2, so that a jerk-limited stream can follow it
//!
//! Between rows [`Trajectory::sample`] evaluates a cubic spline through the rows: position and
//! acceleration are continuous everywhere, jerk is piecewise constant. (Linear interpolation
//! and slerp, as before, put a velocity kink at every row: unbounded acceleration and jerk in
//! the commanded joint stream, which a drive with jerk limits cannot follow.) The spline passes
//! through every row exactly.
//!
//! * Position: a cubic spline of `x`, `y`, `z`.
//! * Orientation: a cubic spline of the quaternion's four components, after flipping the signs
//!   of rows so that consecutive rows' quaternions have a non-negative dot product (q and −q
//!   are the same rotation), normalised after evaluation. Normalising is smooth wherever the
//!   spline is away from 0, which it is between rows a trajectory's step apart (it deviates
//!   from the unit sphere by about the square of the angle between rows), so the rotation is C2
//!   too.
//! * Ends: when the last row equals the first (position within [`LOOP_TOLERANCE`] m, the same
//!   rotation within [`LOOP_TOLERANCE`] per quaternion component) and there are at least four
//!   rows, the spline is **periodic**: the loop from the last row back to the first is as
//!   smooth as any other row. Every shipped file is such a loop. If the sign-aligned
//!   quaternions come back to −q₀ after a loop, the quaternion spline is anti-periodic
//!   (q(t + T) = −q(t), the same rotation). Otherwise the spline is **natural** (zero second
//!   derivative at both ends) and the loop jumps back to the first row, as it always did.
//!
//! The second derivatives are computed once, at load, in O(n) (a tridiagonal system per
//! channel; a cyclic one, by Sherman–Morrison, for a loop). [`Trajectory::sample`] is a binary
//! search and one cubic: O(log n), no allocation.
//!
//! Positions are within ±[`MAX_POSITION_M`], times at most [`MAX_TIME_S`] and rows at least
//! [`MIN_ROW_SPACING_S`] apart, so interpolation cannot overflow (the spline's second
//! derivatives divide by the rows' spacing squared). Every bad row is an error naming the row
//! (1-based line number), the column and the value.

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
/// The smallest time between two rows, s: a µs, far below any file's step (the CSV writer
/// keeps 0.1 ms), and large enough that the spline's second derivatives (differences divided
/// by the spacing squared) stay finite.
pub const MIN_ROW_SPACING_S: f64 = 1e-6;
/// How close the last row must be to the first for the file to be a loop (periodic spline):
/// metres per position component, and per quaternion component (up to the quaternion's sign).
pub const LOOP_TOLERANCE: f64 = 1e-9;
/// The largest file read, bytes: more than `dujd make-trajectory`'s most rows (a million, about
/// 80 MB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;
/// The channels splined: `x, y, z`, then `qx, qy, qz, qw` (signs aligned row to row).
const CHANNELS: usize = 7;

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
    /// A row given in memory ([`Trajectory::from_rows`]) breaks a rule.
    #[error("row {index}, column {column}: {value} {rule}")]
    Row {
        /// The row's index, from 0.
        index: usize,
        /// Column name.
        column: &'static str,
        /// The value.
        value: f64,
        /// The rule.
        rule: &'static str,
    },
}

/// The quaternion of a row `[t_s, x, y, z, qx, qy, qz, qw]`.
fn quaternion(v: &[f64; 8]) -> Quaternion<f64> {
    Quaternion::new(v[7], v[4], v[5], v[6])
}

/// Checks a row of finite values against the rules (module docs), after `prev`: the waypoint,
/// or the column that breaks a rule and the rule.
fn check_row(v: &[f64; 8], prev: Option<&Waypoint>) -> Result<Waypoint, (usize, &'static str)> {
    if let Some(k) = (1..4).find(|&k| v[k].abs() > MAX_POSITION_M) {
        return Err((k, "must be within +-1000 m"));
    }
    if v[0] > MAX_TIME_S {
        return Err((0, "must be at most 3.2e7 s (a year)"));
    }
    match prev {
        Some(prev) if v[0] - prev.t_s < MIN_ROW_SPACING_S => {
            return Err((0, "must be greater than the previous row's t_s by at least 1e-6 s"));
        }
        None if v[0] < 0.0 => return Err((0, "must be >= 0")),
        _ => {}
    }
    let q = quaternion(v);
    if (q.norm() - 1.0).abs() > 1e-3 {
        return Err((7, "the quaternion must have norm 1 within 1e-3"));
    }
    Ok(Waypoint {
        t_s: v[0],
        position: Vector3::new(v[1], v[2], v[3]),
        orientation: UnitQuaternion::from_quaternion(q),
    })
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

/// How the spline ends (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ends {
    /// Zero second derivative at the first and last row; the loop jumps back to the first row.
    Natural,
    /// The last row equals the first: the loop is as smooth as any row.
    Periodic,
}

/// A validated trajectory, with its spline.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    rows: Vec<Waypoint>,
    /// Per row, the values splined: position, then the quaternion with its sign made to agree
    /// with the previous row's (for a loop, the last row is the first row's values, times the
    /// quaternion's sign after the loop).
    values: Vec<[f64; CHANNELS]>,
    /// Per row, the spline's second derivative of each channel (per s²).
    second: Vec<[f64; CHANNELS]>,
    ends: Ends,
}

impl Trajectory {
    /// Reads and validates a file.
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let text = crate::file::read_bounded(path, MAX_FILE_BYTES)
            .map_err(|message| TrajectoryError::Read { path: path.display().to_string(), message })?;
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
            let row = check_row(&v, rows.last()).map_err(|(k, rule)| TrajectoryError::Value {
                line,
                column: COLUMNS[k],
                value: if k == 7 {
                    format!("{} (norm {:.6})", fields[7], quaternion(&v).norm())
                } else {
                    fields[k].to_owned()
                },
                rule,
            })?;
            rows.push(row);
        }
        if !header_seen {
            return Err(TrajectoryError::Header { line: 1, found: String::new() });
        }
        if rows.len() < 2 {
            return Err(TrajectoryError::TooShort);
        }
        Ok(Self::with_spline(rows))
    }

    /// A trajectory from rows in memory, `[t_s, x, y, z, qx, qy, qz, qw]` each (a recorded bag's
    /// poses: `duj-client soak --trajectory X.mcap`), by the same rules as a file's rows; a
    /// row that breaks one is named by its index (0-based) and column.
    pub fn from_rows(samples: impl IntoIterator<Item = [f64; 8]>) -> Result<Self, TrajectoryError> {
        let mut rows: Vec<Waypoint> = Vec::new();
        for (index, v) in samples.into_iter().enumerate() {
            let bad = |k: usize, rule| TrajectoryError::Row { index, column: COLUMNS[k], value: v[k], rule };
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(bad(k, "is not a finite number"));
            }
            rows.push(check_row(&v, rows.last()).map_err(|(k, rule)| bad(k, rule))?);
        }
        if rows.len() < 2 {
            return Err(TrajectoryError::TooShort);
        }
        Ok(Self::with_spline(rows))
    }

    /// Computes the spline through validated rows (at least two, times strictly increasing by
    /// at least [`MIN_ROW_SPACING_S`]): O(n).
    fn with_spline(rows: Vec<Waypoint>) -> Self {
        let n = rows.len();
        let mut values: Vec<[f64; CHANNELS]> = Vec::with_capacity(n);
        for r in &rows {
            let q = r.orientation;
            let mut v = [r.position.x, r.position.y, r.position.z, q.i, q.j, q.k, q.w];
            if let Some(prev) = values.last() {
                let dot: f64 = (3..CHANNELS).map(|c| prev[c] * v[c]).sum();
                if dot < 0.0 {
                    v[3..].iter_mut().for_each(|x| *x = -*x);
                }
            }
            values.push(v);
        }
        let (first, last) = (values[0], values[n - 1]);
        let close = |sign: f64, range: std::ops::Range<usize>| {
            range.into_iter().all(|c| (last[c] - sign * first[c]).abs() <= LOOP_TOLERANCE)
        };
        // The quaternion's sign after one loop: +1, or −1 when the aligned path ends at −q₀.
        let loop_sign = if close(1.0, 3..CHANNELS) {
            Some(1.0)
        } else if close(-1.0, 3..CHANNELS) {
            Some(-1.0)
        } else {
            None
        };
        let ends = match loop_sign {
            // A loop needs three intervals for the cyclic solve; with fewer rows it is natural.
            Some(_) if n >= 4 && close(1.0, 0..3) => Ends::Periodic,
            _ => Ends::Natural,
        };
        let t: Vec<f64> = rows.iter().map(|r| r.t_s).collect();
        let mut second = vec![[0.0; CHANNELS]; n];
        let mut y = vec![0.0; n];
        for c in 0..CHANNELS {
            let sign = if c < 3 { 1.0 } else { loop_sign.unwrap_or(1.0) };
            if ends == Ends::Periodic {
                // Exactly the first row's value (it equals the last within the tolerance).
                values[n - 1][c] = sign * values[0][c];
            }
            y.iter_mut().zip(&values).for_each(|(y, v)| *y = v[c]);
            let m = match ends {
                Ends::Natural => natural_second_derivatives(&t, &y),
                Ends::Periodic => periodic_second_derivatives(&t, &y, sign),
            };
            second.iter_mut().zip(m).for_each(|(s, m)| s[c] = m);
        }
        Self { rows, values, second, ends }
    }

    /// The rows.
    pub fn rows(&self) -> &[Waypoint] {
        &self.rows
    }

    /// Duration from the first to the last row, s.
    pub fn duration_s(&self) -> f64 {
        self.rows[self.rows.len() - 1].t_s - self.rows[0].t_s
    }

    /// How the spline ends: periodic when the file is a loop.
    pub fn ends(&self) -> Ends {
        self.ends
    }

    /// The pose at time `t` (s from the start), looping; position `[x,y,z]` and `[qx,qy,qz,qw]`
    /// (a unit quaternion; its sign may differ from the file's, the rotation is the same). The
    /// cubic spline of the module docs: exact at the rows, C2 between them. O(log n), no
    /// allocation.
    pub fn sample(&self, t: f64) -> ([f64; 3], [f64; 4]) {
        let t0 = self.rows[0].t_s;
        let t = t0 + (t.max(0.0) % self.duration_s().max(f64::MIN_POSITIVE));
        let k = self.rows.partition_point(|r| r.t_s <= t).clamp(1, self.rows.len() - 1);
        let (ta, tb) = (self.rows[k - 1].t_s, self.rows[k].t_s);
        let h = tb - ta;
        // y(t) = a·y₀ + b·y₁ + ((a³ − a)·M₀ + (b³ − b)·M₁)·h²/6, with b = (t − t₀)/h, a = 1 − b.
        let b = ((t - ta) / h).clamp(0.0, 1.0);
        let a = 1.0 - b;
        let ca = (a * a * a - a) * h * h / 6.0;
        let cb = (b * b * b - b) * h * h / 6.0;
        let (ya, yb) = (&self.values[k - 1], &self.values[k]);
        let (ma, mb) = (&self.second[k - 1], &self.second[k]);
        let y = |c: usize| a * ya[c] + b * yb[c] + ca * ma[c] + cb * mb[c];
        let q = [y(3), y(4), y(5), y(6)];
        let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        // The spline stays near the unit sphere; should it not (rows ~180° apart), the nearer
        // row's orientation is returned rather than a division by ~0.
        let q = if norm > 1e-6 {
            q.map(|x| x / norm)
        } else {
            let r = if b < 0.5 { ya } else { yb };
            [r[3], r[4], r[5], r[6]]
        };
        ([y(0), y(1), y(2)], q)
    }

    /// Writes the CSV form, with `comment` lines on top: times to 0.1 ms, positions to the
    /// nanometre, quaternions to 1e-9. (Rounding is noise the spline passes through: at a 10 ms
    /// step, rows rounded to the micrometre alone give it up to 24 µm / (10 ms)³ = 24 m/s³ of
    /// jerk; to the nanometre, 0.024 m/s³.)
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
                "{:.4},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
                r.t_s, r.position.x, r.position.y, r.position.z, q.i, q.j, q.k, q.w
            );
        }
        out
    }
}

/// The natural cubic spline's second derivatives at the knots `t` for the values `y` (zero at
/// both ends): the tridiagonal system
/// `h₋ M₋ + 2 (h₋ + h₊) M + h₊ M₊ = 6 ((y₊ − y)/h₊ − (y − y₋)/h₋)` at every inner knot.
fn natural_second_derivatives(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    let mut m = vec![0.0; n];
    if n < 3 {
        return m;
    }
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let slope: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    let inner = 1..n - 1;
    let sub: Vec<f64> = inner.clone().map(|i| h[i - 1]).collect();
    let diag: Vec<f64> = inner.clone().map(|i| 2.0 * (h[i - 1] + h[i])).collect();
    let sup: Vec<f64> = inner.clone().map(|i| h[i]).collect();
    let rhs: Vec<f64> = inner.map(|i| 6.0 * (slope[i] - slope[i - 1])).collect();
    m[1..n - 1].copy_from_slice(&thomas(&sub, &diag, &sup, &rhs));
    m
}

/// The periodic cubic spline's second derivatives at the knots `t` for the values `y`, where
/// `y[n−1] = sign · y[0]` closes the loop (`sign` = −1: anti-periodic, `y(t + T) = −y(t)`):
/// the same equations as [`natural_second_derivatives`] at every knot but the last, knot 0's
/// neighbour before it being knot n−2 (times `sign`); a cyclic tridiagonal system. `n ≥ 4`.
fn periodic_second_derivatives(t: &[f64], y: &[f64], sign: f64) -> Vec<f64> {
    let n = t.len();
    debug_assert!(n >= 4, "a periodic spline needs three intervals");
    let k = n - 1; // unknowns M₀..M_{k−1}; M_k = sign · M₀
    let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let slope: Vec<f64> = (0..k).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    let before = |i: usize| if i == 0 { k - 1 } else { i - 1 };
    let sub: Vec<f64> = (0..k).map(|i| h[before(i)]).collect();
    let diag: Vec<f64> = (0..k).map(|i| 2.0 * (h[before(i)] + h[i])).collect();
    let sup: Vec<f64> = h.clone();
    // The slope before knot 0 is the last interval's, seen one period earlier: times `sign`.
    let rhs: Vec<f64> =
        (0..k).map(|i| 6.0 * (slope[i] - if i == 0 { sign * slope[k - 1] } else { slope[i - 1] })).collect();
    let corner = sign * h[k - 1];
    let mut m = cyclic(&sub, &diag, &sup, corner, corner, &rhs);
    m.push(sign * m[0]);
    m
}

/// Solves `sub[i] x[i−1] + diag[i] x[i] + sup[i] x[i+1] = rhs[i]` (`sub[0]` and `sup[n−1]`
/// unused) by the Thomas algorithm; the systems here are strictly diagonally dominant, so no
/// pivoting is needed.
fn thomas(sub: &[f64], diag: &[f64], sup: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let mut c = vec![0.0; n];
    let mut x = vec![0.0; n];
    let mut beta = diag[0];
    x[0] = rhs[0] / beta;
    for i in 1..n {
        c[i] = sup[i - 1] / beta;
        beta = diag[i] - sub[i] * c[i];
        x[i] = (rhs[i] - sub[i] * x[i - 1]) / beta;
    }
    for i in (0..n - 1).rev() {
        x[i] -= c[i + 1] * x[i + 1];
    }
    x
}

/// Solves the tridiagonal system of [`thomas`] with the corners `low` (row n−1, column 0) and
/// `high` (row 0, column n−1) added, by Sherman–Morrison (Numerical Recipes' `cyclic`). `n ≥ 3`.
fn cyclic(sub: &[f64], diag: &[f64], sup: &[f64], low: f64, high: f64, rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let gamma = -diag[0];
    let mut d = diag.to_vec();
    d[0] -= gamma;
    d[n - 1] -= low * high / gamma;
    let mut x = thomas(sub, &d, sup, rhs);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = low;
    let z = thomas(sub, &d, sup, &u);
    let fact = (x[0] + high * x[n - 1] / gamma) / (1.0 + z[0] + high * z[n - 1] / gamma);
    x.iter_mut().zip(&z).for_each(|(x, z)| *x -= fact * z);
    x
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

    /// A smooth closed path, period `period` s: position, and Euler angles whose yaw turns by
    /// `turns` full turns per period (1 = the quaternion comes back as −q₀).
    fn closed_path(t: f64, period: f64, turns: f64) -> Waypoint {
        let w = std::f64::consts::TAU * t / period;
        Waypoint {
            t_s: t,
            position: Vector3::new(0.5 + 0.1 * w.sin(), 0.2 * w.cos(), 0.3 + 0.05 * (2.0 * w).sin()),
            orientation: UnitQuaternion::from_euler_angles(
                0.3 * w.sin(),
                0.2 * w.cos(),
                turns * w + 0.5 * (w + 1.0).sin(),
            ),
        }
    }

    /// Rows of [`closed_path`] at the times `times`, unrounded (a file's 1 µm rounding alone
    /// gives a 10 ms spline a jerk of up to 24 µm / (10 ms)³ = 24 m/s³, see the module docs).
    fn path(times: impl Iterator<Item = f64>, period: f64, turns: f64) -> Trajectory {
        Trajectory::with_spline(times.map(|t| closed_path(t, period, turns)).collect())
    }

    /// Position and rotation matrix (the latter does not depend on the quaternion's sign).
    fn pose_channels(tr: &Trajectory, t: f64) -> [f64; 12] {
        let (p, q) = tr.sample(t);
        let r = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])).to_rotation_matrix();
        let m = r.matrix();
        [p[0], p[1], p[2], m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]]
    }

    /// The largest |third difference| / d³ over `[from, to]` sampled every `d` s, per channel:
    /// the jerk a 1 kHz stream of these poses would have.
    fn max_jerk(f: impl Fn(f64) -> [f64; 12], from: f64, to: f64, d: f64) -> [f64; 12] {
        let mut worst = [0.0f64; 12];
        let steps = ((to - from) / d).round() as usize;
        for k in 0..steps.saturating_sub(2) {
            let t = from + k as f64 * d;
            let (a, b, c, e) = (f(t), f(t + d), f(t + 2.0 * d), f(t + 3.0 * d));
            for i in 0..12 {
                worst[i] = worst[i].max(((e[i] - 3.0 * c[i] + 3.0 * b[i] - a[i]) / d.powi(3)).abs());
            }
        }
        worst
    }

    #[test]
    fn the_spline_passes_through_every_row_exactly() {
        // Uneven spacing, a loop and not a loop.
        let jitter = |k: usize| if k % 200 == 0 { 0.0 } else { 0.004 * (k as f64).sin() };
        let times = (0..=200).map(move |k| k as f64 / 100.0 + jitter(k));
        for (tr, ends) in [
            (path(times.clone(), 2.0, 0.0), Ends::Periodic),
            (path(times.take(150), 2.0, 0.0), Ends::Natural),
        ] {
            assert_eq!(tr.ends(), ends);
            let last = tr.rows().len() - 1;
            for (i, r) in tr.rows().iter().enumerate() {
                // At the last row the loop is back at the first.
                let row = if i == last { &tr.rows()[0] } else { r };
                let (p, q) = tr.sample(r.t_s);
                assert!((Vector3::from(p) - row.position).norm() < 1e-12, "row {i}: {p:?}");
                let q = Quaternion::new(q[3], q[0], q[1], q[2]);
                let dot = q.coords.dot(&row.orientation.coords).abs();
                assert!((dot - 1.0).abs() < 1e-12, "row {i}: {q:?} vs {:?}", row.orientation);
            }
        }
    }

    #[test]
    fn acceleration_is_continuous_across_rows_at_1_khz() {
        let d = 1e-3;
        let tr = path((0..=200).map(|k| k as f64 * 0.01), 2.0, 0.0);
        // Finite-difference acceleration centred just before and just after each knot (one 1 kHz
        // sample either side): for a C2 curve they differ by about 2 d × jerk; linear
        // interpolation would differ by the slope change / d, about 4 m/s² here.
        let acc = |t: f64| {
            let (a, b, c) = (pose_channels(&tr, t - d), pose_channels(&tr, t), pose_channels(&tr, t + d));
            std::array::from_fn::<f64, 12, _>(|i| (a[i] - 2.0 * b[i] + c[i]) / (d * d))
        };
        for r in &tr.rows()[1..tr.rows().len() - 1] {
            let (before, after) = (acc(r.t_s - d), acc(r.t_s + d));
            for i in 0..12 {
                assert!(
                    (after[i] - before[i]).abs() < 0.2,
                    "t = {} channel {i}: {before:?} vs {after:?}",
                    r.t_s
                );
            }
        }
        // And the jerk of the 1 kHz stream stays near the path's own, knots included.
        let exact = |t: f64| {
            let w = closed_path(t, 2.0, 0.0);
            let m = w.orientation.to_rotation_matrix();
            let m = m.matrix();
            let p = w.position;
            [p.x, p.y, p.z, m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]]
        };
        let (spline, path) = (max_jerk(|t| pose_channels(&tr, t), 0.0, 2.0, d), max_jerk(exact, 0.0, 2.0, d));
        for i in 0..12 {
            assert!(spline[i] < 1.2 * path[i] + 0.1, "channel {i}: spline {} vs path {}", spline[i], path[i]);
        }
    }

    #[test]
    fn a_loop_is_as_smooth_across_its_end_as_anywhere() {
        let d = 1e-3;
        for turns in [0.0, 1.0] {
            // turns = 1: the quaternions come back as −q₀, an anti-periodic spline.
            let tr = path((0..=200).map(|k| k as f64 * 0.01), 2.0, turns);
            assert_eq!(tr.ends(), Ends::Periodic);
            let f = |t: f64| pose_channels(&tr, t);
            let across = max_jerk(f, 1.9, 2.1, d);
            let inside = max_jerk(f, 0.9, 1.1, d);
            let whole = max_jerk(f, 0.0, 4.0, d);
            for i in 0..12 {
                assert!(
                    across[i] < 2.0 * whole[i].max(1.0) && whole[i] < 200.0,
                    "turns {turns} channel {i}: across the end {} inside {} whole {}",
                    across[i],
                    inside[i],
                    whole[i]
                );
            }
            // Position and rotation are continuous at the seam.
            let (a, b) = (f(2.0 - 1e-9), f(2.0));
            assert!(a.iter().zip(&b).all(|(a, b)| (a - b).abs() < 1e-6), "{a:?} vs {b:?}");
        }
        // Not a loop: natural ends.
        assert_eq!(path((0..=150).map(|k| k as f64 * 0.01), 2.0, 0.0).ends(), Ends::Natural);
        // A loop written to a file (rounded) is still one.
        let rows: Vec<Waypoint> = (0..=200).map(|k| closed_path(k as f64 * 0.01, 2.0, 1.0)).collect();
        assert_eq!(Trajectory::parse(&Trajectory::to_csv(&rows, "loop")).unwrap().ends(), Ends::Periodic);
    }

    #[test]
    fn orientation_follows_a_rotation_and_ignores_the_rows_quaternion_signs() {
        // A rotation about a fixed axis by θ(t) = 1.5 sin(t): the spline recovers the rotation
        // between rows to 1e-8 rad away from the ends (slerp between the rows: about 1e-5;
        // near the natural ends, 1e-5), and rows written as −q give the same poses.
        let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, -2.0, 0.5));
        let rows: Vec<Waypoint> = (0..=100)
            .map(|k| {
                let t = k as f64 * 0.01;
                let q = UnitQuaternion::from_axis_angle(&axis, 1.5 * t.sin());
                // Every third row with the other sign.
                let q = if k % 3 == 1 { UnitQuaternion::new_unchecked(-q.into_inner()) } else { q };
                Waypoint { t_s: t, position: Vector3::new(0.5, 0.0, 0.5), orientation: q }
            })
            .collect();
        let tr = Trajectory::parse(&Trajectory::to_csv(&rows, "axis")).unwrap();
        let mut previous: Option<UnitQuaternion<f64>> = None;
        for k in 0..1000 {
            let t = k as f64 * 1e-3;
            let (_, q) = tr.sample(t);
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-12, "t = {t}: norm {norm}");
            let q = UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]));
            let expected = UnitQuaternion::from_axis_angle(&axis, 1.5 * t.sin());
            let error = q.angle_to(&expected);
            let tolerance = if (0.1..0.9).contains(&t) { 1e-8 } else { 1e-5 };
            assert!(error < tolerance, "t = {t}: {error} rad off");
            // The sampled quaternions keep one sign: no jump between ticks.
            if let Some(p) = previous {
                assert!(p.coords.dot(&q.coords) > 0.99, "t = {t}: sign flip");
            }
            previous = Some(q);
        }
    }

    #[test]
    fn rows_closer_than_a_microsecond_are_refused() {
        let e = Trajectory::parse(&GOOD.replace("1.0,0.6", "0.0000001,0.6")).unwrap_err().to_string();
        assert_eq!(
            e,
            "line 5, column t_s: `0.0000001` must be greater than the previous row's t_s by at least 1e-6 s"
        );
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
