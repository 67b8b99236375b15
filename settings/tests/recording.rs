//! What the flight recorder needs from the shared files: the `loop.record` key, the config's
//! own text (recorded, so a replay rebuilds the run), and trajectories from rows in memory (a
//! bag's poses), checked by the file's rules.

use std::path::{Path, PathBuf};

use dujd_settings::trajectory::{Trajectory, TrajectoryError};
use dujd_settings::Config;

fn shipped() -> (String, PathBuf) {
    let path = dujd_test_support::default_config_path();
    (std::fs::read_to_string(&path).unwrap(), path)
}

#[test]
fn loop_record_is_off_by_default_a_path_when_given_and_never_empty() {
    let (text, path) = shipped();
    let c = Config::parse(&text, &path).unwrap();
    assert_eq!(c.control_loop().record, None);
    assert_eq!(c.text(), text, "the config keeps its text");
    let on = text.replacen("[loop]\n", "[loop]\nrecord = \"runs/today.mcap\"\n", 1);
    let c = Config::parse(&on, &path).unwrap();
    assert_eq!(c.control_loop().record.as_deref(), Some(Path::new("runs/today.mcap")));
    let empty = text.replacen("[loop]\n", "[loop]\nrecord = \"\"\n", 1);
    let e = Config::parse(&empty, &path).unwrap_err().to_string();
    assert!(e.contains("loop.record = \"\" must be a file path"), "{e}");
}

#[test]
fn rows_in_memory_follow_the_file_rules_and_name_the_row_that_breaks_one() {
    let row = |t: f64, x: f64, qw: f64| [t, x, 0.2, 0.3, 0.0, 0.0, 0.0, qw];
    let t = Trajectory::from_rows([row(0.0, 0.1, 1.0), row(0.5, 0.2, 1.0), row(1.0, 0.3, 1.0)]).unwrap();
    assert_eq!(t.rows().len(), 3);
    assert!((t.sample(0.5).0[0] - 0.2).abs() < 1e-12);
    let cases: [(Vec<[f64; 8]>, &str); 5] = [
        (
            vec![row(0.0, 0.1, 1.0), row(0.0, 0.2, 1.0)],
            "row 1, column t_s: 0 must be greater than the previous",
        ),
        (vec![row(0.0, f64::NAN, 1.0), row(1.0, 0.2, 1.0)], "row 0, column x: NaN is not a finite number"),
        (vec![row(0.0, 0.1, 1.0), row(1.0, 2000.0, 1.0)], "row 1, column x: 2000 must be within +-1000 m"),
        (
            vec![row(0.0, 0.1, 1.0), row(1.0, 0.2, 0.9)],
            "row 1, column qw: 0.9 the quaternion must have norm 1",
        ),
        (vec![row(-1.0, 0.1, 1.0), row(1.0, 0.2, 1.0)], "row 0, column t_s: -1 must be >= 0"),
    ];
    for (rows, expected) in cases {
        let e = Trajectory::from_rows(rows).unwrap_err().to_string();
        assert!(e.starts_with(expected), "{e}");
    }
    assert_eq!(Trajectory::from_rows([row(0.0, 0.1, 1.0)]), Err(TrajectoryError::TooShort));
}
