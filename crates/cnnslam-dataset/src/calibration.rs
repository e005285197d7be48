//! Calibration files (YAML or TOML) and the known cameras of TUM RGB-D and ICL-NUIM.
//!
//! Three spellings are accepted, so that files made for other tools work as they are:
//! - flat keys: `fx fy cx cy width height`, `distortion: [k1, k2, p1, p2, k3]` (or `k1`… keys),
//!   `depth_scale` (what cnnslam writes);
//! - ORB-SLAM settings: `Camera.fx` (or `Camera1.fx`), `Camera.k1`…, `Camera.width`,
//!   `DepthMapFactor`, with or without OpenCV's `%YAML:1.0` line;
//! - ROS `camera_info` YAML: `image_width`, `image_height`, `camera_matrix.data`,
//!   `distortion_coefficients.data`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use cnnslam_core::{Calibration, Distortion, Intrinsics, TUM_FR1, TUM_FR2, TUM_FR3};

use crate::error::{DatasetError, Result};
use crate::text::read_text;

/// The TUM camera a folder name points to (`freiburg1`/`fr1`, …), with its name.
#[must_use]
pub fn tum_camera_from_name(folder: &Path) -> Option<(&'static str, Calibration)> {
    let name = folder.file_name()?.to_string_lossy().to_lowercase();
    [
        ("freiburg1", "fr1", TUM_FR1),
        ("freiburg2", "fr2", TUM_FR2),
        ("freiburg3", "fr3", TUM_FR3),
    ]
    .into_iter()
    .find(|(long, short, _)| {
        name.contains(long)
            || name
                .split(|c: char| !c.is_ascii_alphanumeric())
                .any(|t| t == *short)
    })
    .map(|(long, _, c)| (long, c))
}

/// The calibration file a sequence folder carries, if any.
#[must_use]
pub fn find_calibration_file(dir: &Path) -> Option<PathBuf> {
    [
        "calibration.yaml",
        "calibration.yml",
        "calibration.toml",
        "camera.yaml",
        "camera.toml",
    ]
    .iter()
    .map(|n| dir.join(n))
    .find(|p| p.is_file())
}

/// A scalar or list value of a calibration file, keyed by its dotted path.
#[derive(Clone, Debug)]
enum Value {
    Number(f64),
    List(Vec<f64>),
    Other,
}

fn flatten_yaml(prefix: &str, v: &serde_yaml::Value, out: &mut BTreeMap<String, Value>) {
    use serde_yaml::Value as Y;
    match v {
        Y::Mapping(m) => {
            for (k, v) in m {
                let key = match k {
                    Y::String(s) => s.clone(),
                    other => serde_yaml::to_string(other)
                        .unwrap_or_default()
                        .trim()
                        .to_owned(),
                };
                let full = if prefix.is_empty() {
                    key
                } else {
                    format!("{prefix}.{key}")
                };
                flatten_yaml(&full, v, out);
            }
        }
        Y::Tagged(t) => flatten_yaml(prefix, &t.value, out),
        Y::Number(n) => {
            out.insert(
                prefix.to_owned(),
                n.as_f64().map_or(Value::Other, Value::Number),
            );
        }
        Y::Sequence(s) => {
            let nums: Option<Vec<f64>> = s.iter().map(serde_yaml::Value::as_f64).collect();
            out.insert(prefix.to_owned(), nums.map_or(Value::Other, Value::List));
        }
        _ => {
            out.insert(prefix.to_owned(), Value::Other);
        }
    }
}

fn flatten_toml(prefix: &str, v: &toml::Value, out: &mut BTreeMap<String, Value>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let full = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten_toml(&full, v, out);
            }
        }
        toml::Value::Integer(i) => {
            #[expect(clippy::cast_precision_loss)]
            out.insert(prefix.to_owned(), Value::Number(*i as f64));
        }
        toml::Value::Float(f) => {
            out.insert(prefix.to_owned(), Value::Number(*f));
        }
        toml::Value::Array(a) => {
            #[expect(clippy::cast_precision_loss)]
            let nums: Option<Vec<f64>> = a
                .iter()
                .map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)))
                .collect();
            out.insert(prefix.to_owned(), nums.map_or(Value::Other, Value::List));
        }
        _ => {
            out.insert(prefix.to_owned(), Value::Other);
        }
    }
}

struct Keys<'a> {
    path: &'a Path,
    map: BTreeMap<String, Value>,
}

impl Keys<'_> {
    fn error(&self, message: String) -> DatasetError {
        DatasetError::Calibration {
            path: self.path.to_owned(),
            message,
        }
    }

    /// The first of `names` present, as a number.
    fn number(&self, names: &[&str]) -> Result<Option<f64>> {
        for name in names {
            match self.map.get(*name) {
                Some(Value::Number(v)) if v.is_finite() => return Ok(Some(*v)),
                Some(_) => return Err(self.error(format!("`{name}` must be a finite number"))),
                None => {}
            }
        }
        Ok(None)
    }

    fn list(&self, names: &[&str]) -> Result<Option<Vec<f64>>> {
        for name in names {
            match self.map.get(*name) {
                Some(Value::List(v)) if v.iter().all(|x| x.is_finite()) => {
                    return Ok(Some(v.clone()))
                }
                Some(_) => {
                    return Err(self.error(format!("`{name}` must be a list of finite numbers")))
                }
                None => {}
            }
        }
        Ok(None)
    }

    fn required(&self, what: &str, names: &[&str], from_matrix: Option<f64>) -> Result<f64> {
        self.number(names)?.or(from_matrix).ok_or_else(|| {
            self.error(format!(
                "missing `{what}` (expected one of {}; see docs/datasets.md)",
                names.join(", ")
            ))
        })
    }

    fn size(&self, what: &str, names: &[&str]) -> Result<u32> {
        let v = self.required(what, names, None)?;
        if !(1.0..=65535.0).contains(&v) || v.fract() != 0.0 {
            return Err(self.error(format!(
                "`{what}` must be a whole number of pixels, got {v}"
            )));
        }
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        Ok(v as u32)
    }
}

/// Reads a YAML (`.yaml`, `.yml`) or TOML (`.toml`) calibration file.
pub fn read_calibration(path: &Path) -> Result<Calibration> {
    let text = read_text(path)?;
    let mut map = BTreeMap::new();
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        let value: toml::Value = toml::from_str(&text).map_err(|e| DatasetError::Calibration {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        flatten_toml("", &value, &mut map);
    } else {
        // OpenCV writes a `%YAML:1.0` directive that YAML parsers reject.
        let cleaned: String = text
            .lines()
            .map(|l| if l.starts_with('%') { "" } else { l })
            .collect::<Vec<_>>()
            .join("\n");
        let value: serde_yaml::Value =
            serde_yaml::from_str(&cleaned).map_err(|e| DatasetError::Calibration {
                path: path.to_owned(),
                message: e.to_string(),
            })?;
        flatten_yaml("", &value, &mut map);
    }
    parse_keys(&Keys { path, map })
}

fn parse_keys(keys: &Keys) -> Result<Calibration> {
    let matrix = keys.list(&["camera_matrix.data", "K"])?;
    if matrix.as_ref().is_some_and(|m| m.len() != 9) {
        return Err(keys.error("`camera_matrix.data` must hold 9 values (row-major 3×3)".into()));
    }
    let m = |i: usize| matrix.as_ref().map(|m| m[i]);
    let intrinsics = Intrinsics {
        fx: keys.required("fx", &["fx", "Camera.fx", "Camera1.fx"], m(0))?,
        fy: keys.required("fy", &["fy", "Camera.fy", "Camera1.fy"], m(4))?,
        cx: keys.required("cx", &["cx", "Camera.cx", "Camera1.cx"], m(2))?,
        cy: keys.required("cy", &["cy", "Camera.cy", "Camera1.cy"], m(5))?,
        width: keys.size(
            "width",
            &["width", "image_width", "Camera.width", "Camera1.width"],
        )?,
        height: keys.size(
            "height",
            &["height", "image_height", "Camera.height", "Camera1.height"],
        )?,
    };
    if intrinsics.fx == 0.0 || intrinsics.fy == 0.0 {
        return Err(keys.error("focal lengths must be non-zero".into()));
    }
    let distortion =
        if let Some(list) = keys.list(&["distortion", "distortion_coefficients.data", "D"])? {
            if list.len() > 5 || list.len() < 4 {
                return Err(keys.error(format!(
                    "distortion needs 4 or 5 coefficients `[k1, k2, p1, p2, k3]`, got {}",
                    list.len()
                )));
            }
            let mut c = [0.0; 5];
            c[..list.len()].copy_from_slice(&list);
            Distortion::from_opencv(c)
        } else {
            let mut c = [0.0; 5];
            for (slot, name) in c.iter_mut().zip(["k1", "k2", "p1", "p2", "k3"]) {
                let names = [
                    name.to_owned(),
                    format!("Camera.{name}"),
                    format!("Camera1.{name}"),
                ];
                let refs: Vec<&str> = names.iter().map(String::as_str).collect();
                *slot = keys.number(&refs)?.unwrap_or(0.0);
            }
            Distortion::from_opencv(c)
        };
    let depth_scale = keys
        .number(&["depth_scale", "DepthMapFactor"])?
        .unwrap_or(5000.0);
    if depth_scale <= 0.0 {
        return Err(keys.error(format!("`depth_scale` must be positive, got {depth_scale}")));
    }
    let rolling_shutter_secs = keys.number(&["rolling_shutter_secs"])?.unwrap_or(0.0);
    if !(0.0..1.0).contains(&rolling_shutter_secs) {
        return Err(keys.error(format!(
            "`rolling_shutter_secs` (the readout time, first row to last) must be in [0, 1) s, got {rolling_shutter_secs}"
        )));
    }
    Ok(Calibration {
        intrinsics,
        distortion,
        depth_scale,
        rolling_shutter_secs,
    })
}

/// The YAML text cnnslam writes for a calibration.
#[must_use]
pub fn calibration_yaml(c: &Calibration, comment: &str) -> String {
    let k = &c.intrinsics;
    let d = c.distortion.to_opencv();
    format!(
        "# {comment}\n# Pinhole intrinsics in pixels; distortion in OpenCV order [k1, k2, p1, p2, k3];\n# depth_scale: depth PNG units per metre;\n# rolling_shutter_secs: readout time of the rows, top to bottom (0: global shutter).\nfx: {}\nfy: {}\ncx: {}\ncy: {}\nwidth: {}\nheight: {}\ndistortion: [{}, {}, {}, {}, {}]\ndepth_scale: {}\nrolling_shutter_secs: {}\n",
        k.fx, k.fy, k.cx, k.cy, k.width, k.height, d[0], d[1], d[2], d[3], d[4], c.depth_scale,
        c.rolling_shutter_secs
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        fs::write(&p, text).expect("write");
        p
    }

    #[test]
    fn flat_yaml_round_trips() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = write(dir.path(), "c.yaml", &calibration_yaml(&TUM_FR1, "fr1"));
        assert_eq!(read_calibration(&p).expect("parses"), TUM_FR1);
    }

    #[test]
    fn orb_slam_opencv_yaml() {
        let dir = tempfile::tempdir().expect("tmp");
        let text = "%YAML:1.0\n---\nCamera.type: \"PinHole\"\nCamera.fx: 517.306408\nCamera.fy: 516.469215\nCamera.cx: 318.643040\nCamera.cy: 255.313989\nCamera.k1: 0.262383\nCamera.k2: -0.953104\nCamera.p1: -0.005358\nCamera.p2: 0.002628\nCamera.k3: 1.163314\nCamera.width: 640\nCamera.height: 480\nDepthMapFactor: 5000.0\n";
        let c = read_calibration(&write(dir.path(), "orb.yaml", text)).expect("parses");
        // ORB-SLAM's settings have no readout time: a global shutter.
        assert_eq!(
            c,
            Calibration {
                rolling_shutter_secs: 0.0,
                ..TUM_FR1
            }
        );
        let rolling = format!("{text}rolling_shutter_secs: 0.03\n");
        let c = read_calibration(&write(dir.path(), "orb-rs.yaml", &rolling)).expect("parses");
        assert!((c.rolling_shutter_secs - 0.03).abs() < 1e-12);
    }

    #[test]
    fn ros_camera_info_and_toml() {
        let dir = tempfile::tempdir().expect("tmp");
        // Neither gives a readout time: a global shutter.
        let fr3_global = Calibration {
            rolling_shutter_secs: 0.0,
            ..TUM_FR3
        };
        let ros = "image_width: 640\nimage_height: 480\ncamera_name: rgb\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [535.4, 0, 320.1, 0, 539.2, 247.6, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n";
        assert_eq!(
            read_calibration(&write(dir.path(), "ros.yaml", ros)).expect("ros"),
            fr3_global
        );
        let toml = "fx = 535.4\nfy = 539.2\ncx = 320.1\ncy = 247.6\nwidth = 640\nheight = 480\ndistortion = [0, 0, 0, 0, 0]\ndepth_scale = 5000\n";
        assert_eq!(
            read_calibration(&write(dir.path(), "c.toml", toml)).expect("toml"),
            fr3_global
        );
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = write(
            dir.path(),
            "a.yaml",
            "fx: 500\nfy: 500\ncx: 320\nwidth: 640\nheight: 480\n",
        );
        let e = read_calibration(&p).expect_err("no cy").to_string();
        assert!(e.contains("a.yaml") && e.contains("missing `cy`"), "{e}");
        let p = write(dir.path(), "b.yaml", "fx: 500\nfy: [1]\n");
        assert!(read_calibration(&p)
            .expect_err("list")
            .to_string()
            .contains("`fy` must be a finite number"));
        let p = write(dir.path(), "c.yaml", "fx: 500\n  fy: : 3\n");
        let e = read_calibration(&p).expect_err("syntax").to_string();
        assert!(e.contains("c.yaml") && e.contains("line"), "{e}");
        let p = write(
            dir.path(),
            "d.toml",
            "fx = 500\nfy = 500\ncx = 1\ncy = 1\nwidth = 640.5\nheight = 480\n",
        );
        assert!(read_calibration(&p)
            .expect_err("width")
            .to_string()
            .contains("whole number"));
        let p = write(
            dir.path(),
            "e.yaml",
            "fx: 1\nfy: 1\ncx: 1\ncy: 1\nwidth: 2\nheight: 2\ndistortion: [1, 2]\n",
        );
        assert!(read_calibration(&p)
            .expect_err("d")
            .to_string()
            .contains("4 or 5 coefficients"));
        let p = write(
            dir.path(),
            "f.yaml",
            "fx: 1\nfy: 1\ncx: 1\ncy: 1\nwidth: 2\nheight: 2\nrolling_shutter_secs: -0.01\n",
        );
        let e = read_calibration(&p).expect_err("readout").to_string();
        assert!(
            e.contains("f.yaml") && e.contains("rolling_shutter_secs"),
            "{e}"
        );
        assert!(read_calibration(&dir.path().join("missing.yaml")).is_err());
    }

    #[test]
    fn tum_camera_from_folder_name() {
        let name = |s: &str| tum_camera_from_name(Path::new(s)).map(|(n, _)| n);
        assert_eq!(name("/data/rgbd_dataset_freiburg1_xyz"), Some("freiburg1"));
        assert_eq!(name("/data/fr2-desk"), Some("freiburg2"));
        assert_eq!(
            name("/data/rgbd_dataset_freiburg3_long_office_household"),
            Some("freiburg3")
        );
        assert_eq!(name("/data/office0"), None);
        assert_eq!(name("/data/frame_fr10"), None);
    }
}
