//! The text formats of TUM RGB-D: `timestamp path` lists and `timestamp tx ty tz qx qy qz qw`
//! trajectories, with `#` comments.

use std::fs;
use std::path::Path;

use cnnslam_core::Pose;
use nalgebra::{Quaternion, Translation3, UnitQuaternion};

use crate::error::{DatasetError, Result};

/// One entry of an image list: stamp, path relative to the list's folder, and its line number.
#[derive(Clone, Debug, PartialEq)]
pub struct ListEntry {
    pub timestamp: f64,
    pub path: String,
    pub line: usize,
}

pub(crate) fn read_text(path: &Path) -> Result<String> {
    fs::read_to_string(path).map_err(|e| DatasetError::io(path, e))
}

/// The non-comment, non-blank lines with their 1-based numbers.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

fn parse_stamp(token: &str, path: &Path, line: usize) -> Result<f64> {
    match token.parse::<f64>() {
        Ok(t) if t.is_finite() => Ok(t),
        _ => Err(DatasetError::line(
            path,
            line,
            format!("expected a timestamp in seconds, found `{token}`"),
        )),
    }
}

/// Checks that stamps strictly increase, naming the first line where they do not.
fn check_increasing<'a>(
    path: &Path,
    stamps: impl Iterator<Item = (f64, usize)> + 'a,
) -> Result<()> {
    let mut previous: Option<(f64, usize)> = None;
    for (t, line) in stamps {
        if let Some((p, pl)) = previous {
            if t <= p {
                return Err(DatasetError::line(
                    path,
                    line,
                    format!("timestamps out of order: {t} does not come after {p} (line {pl})"),
                ));
            }
        }
        previous = Some((t, line));
    }
    Ok(())
}

/// Reads a TUM list file (`rgb.txt`, `depth.txt`): `timestamp path` per line.
pub fn read_list(path: &Path) -> Result<Vec<ListEntry>> {
    let text = read_text(path)?;
    let mut entries = Vec::new();
    for (line, content) in data_lines(&text) {
        let mut tokens = content.split_whitespace();
        let (Some(stamp), Some(file), None) = (tokens.next(), tokens.next(), tokens.next()) else {
            return Err(DatasetError::line(
                path,
                line,
                format!("expected `timestamp path`, found `{content}`"),
            ));
        };
        entries.push(ListEntry {
            timestamp: parse_stamp(stamp, path, line)?,
            path: file.to_owned(),
            line,
        });
    }
    check_increasing(path, entries.iter().map(|e| (e.timestamp, e.line)))?;
    Ok(entries)
}

/// Parses a TUM trajectory (`timestamp tx ty tz qx qy qz qw`, camera-to-world). Quaternions are
/// normalised; one whose norm is far from 1 is reported in `warnings` with its line.
pub fn parse_trajectory(
    text: &str,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Vec<(f64, Pose)>> {
    let mut poses = Vec::new();
    let mut lines = Vec::new();
    for (line, content) in data_lines(text) {
        let values: Vec<&str> = content
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|t| !t.is_empty())
            .collect();
        if values.len() != 8 {
            return Err(DatasetError::line(
                path,
                line,
                format!(
                    "expected 8 values `timestamp tx ty tz qx qy qz qw`, found {}",
                    values.len()
                ),
            ));
        }
        let mut v = [0.0f64; 8];
        for (slot, token) in v.iter_mut().zip(&values) {
            *slot = token
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    DatasetError::line(
                        path,
                        line,
                        format!("expected a finite number, found `{token}`"),
                    )
                })?;
        }
        let q = Quaternion::new(v[7], v[4], v[5], v[6]);
        let norm = q.norm();
        if norm < 1e-6 {
            return Err(DatasetError::line(path, line, "the quaternion is zero"));
        }
        if (norm - 1.0).abs() > 1e-3 {
            warnings.push(format!(
                "{}:{line}: quaternion norm {norm:.6}, normalised",
                path.display()
            ));
        }
        let pose = Pose::from_parts(
            Translation3::new(v[1], v[2], v[3]),
            UnitQuaternion::from_quaternion(q),
        );
        poses.push((v[0], pose));
        lines.push(line);
    }
    // Motion-capture files repeat a stamp now and then (fr2/desk does at line 10863). The TUM
    // tools read trajectories into a dictionary, so the later line wins; do the same, and say so.
    let mut kept: Vec<(f64, Pose)> = Vec::with_capacity(poses.len());
    let mut kept_lines: Vec<usize> = Vec::with_capacity(poses.len());
    for (pose, line) in poses.into_iter().zip(lines) {
        if let (Some(last), Some(&last_line)) = (kept.last_mut(), kept_lines.last()) {
            if last.0 == pose.0 {
                warnings.push(format!(
                    "{}:{line}: timestamp {} repeats line {last_line}; the later pose is used",
                    path.display(),
                    pose.0
                ));
                *last = pose;
                continue;
            }
        }
        kept.push(pose);
        kept_lines.push(line);
    }
    check_increasing(
        path,
        kept.iter().map(|p| p.0).zip(kept_lines.iter().copied()),
    )?;
    Ok(kept)
}

/// Reads a TUM trajectory file (see [`parse_trajectory`]).
pub fn read_trajectory(path: &Path, warnings: &mut Vec<String>) -> Result<Vec<(f64, Pose)>> {
    parse_trajectory(&read_text(path)?, path, warnings)
}

/// Formats one trajectory line: `timestamp tx ty tz qx qy qz qw`.
#[must_use]
pub fn trajectory_line(timestamp: f64, pose: &Pose) -> String {
    let t = pose.translation.vector;
    let q = pose.rotation.coords; // (x, y, z, w)
    format!(
        "{timestamp:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
        t.x, t.y, t.z, q.x, q.y, q.z, q.w
    )
}

/// Writes a TUM trajectory file with a header comment.
pub fn write_trajectory(path: &Path, poses: &[(f64, Pose)], header: &str) -> Result<()> {
    let mut out = String::new();
    for line in header.lines() {
        out.push_str("# ");
        out.push_str(line);
        out.push('\n');
    }
    out.push_str("# timestamp tx ty tz qx qy qz qw\n");
    for (t, p) in poses {
        out.push_str(&trajectory_line(*t, p));
        out.push('\n');
    }
    crate::files::write_atomic(path, out.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> &'static Path {
        Path::new("groundtruth.txt")
    }

    #[test]
    fn trajectory_lines_round_trip() {
        let pose = Pose::from_parts(
            Translation3::new(1.0, -2.0, 0.5),
            UnitQuaternion::from_euler_angles(0.1, -0.4, 2.0),
        );
        let line = trajectory_line(12.5, &pose);
        let mut w = Vec::new();
        let back = parse_trajectory(&format!("# header\n{line}\n"), p(), &mut w).expect("parses");
        assert!(w.is_empty());
        assert!((back[0].0 - 12.5).abs() < 1e-9);
        assert!((back[0].1.translation.vector - pose.translation.vector).norm() < 1e-8);
        assert!(back[0].1.rotation.angle_to(&pose.rotation) < 1e-8);
    }

    #[test]
    fn bad_trajectory_lines_name_their_line() {
        let mut w = Vec::new();
        let e = parse_trajectory("# c\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n", p(), &mut w)
            .expect_err("7 values");
        assert_eq!(
            e.to_string(),
            "groundtruth.txt:3: expected 8 values `timestamp tx ty tz qx qy qz qw`, found 7"
        );
        let e = parse_trajectory("1 0 0 nan 0 0 0 1\n", p(), &mut w).expect_err("nan");
        assert!(
            e.to_string()
                .starts_with("groundtruth.txt:1: expected a finite number"),
            "{e}"
        );
        let e =
            parse_trajectory("2 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n", p(), &mut w).expect_err("order");
        assert!(
            e.to_string()
                .starts_with("groundtruth.txt:2: timestamps out of order"),
            "{e}"
        );
        let e = parse_trajectory("1 0 0 0 0 0 0 0\n", p(), &mut w).expect_err("zero q");
        assert!(e.to_string().contains("zero"), "{e}");
        let dup = parse_trajectory(
            "1 0 0 0 0 0 0 1\n1 5 0 0 0 0 0 1\n2 0 0 0 0 0 0 1\n",
            p(),
            &mut w,
        )
        .expect("repeated stamp");
        assert_eq!(dup.len(), 2);
        assert!(
            (dup[0].1.translation.x - 5.0).abs() < 1e-12,
            "the later line wins, as in the TUM tools"
        );
        assert!(w
            .pop()
            .is_some_and(|m| m.contains(":2: timestamp 1 repeats line 1")));
        let ok = parse_trajectory("1 0 0 0 0 0 0 2\n", p(), &mut w).expect("normalised");
        assert!((ok[0].1.rotation.norm() - 1.0).abs() < 1e-12);
        assert_eq!(w.len(), 1);
        assert!(w[0].contains(":1: quaternion norm 2.000000"));
    }
}
