//! Point clouds as binary little-endian PLY (the format MeshLab, CloudCompare, Open3D and
//! Blender open): `x y z` (float), `red green blue` (uchar) and, for a labelled map, `label`
//! (uchar, class id 0–3, 255 none) and `confidence` (float).

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use crate::error::{DatasetError, Result};

/// A coloured, optionally labelled point cloud.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlyCloud {
    pub positions: Vec<[f32; 3]>,
    pub colours: Vec<[u8; 3]>,
    /// Per point its class id and that class's probability, for a labelled map.
    pub labels: Option<Vec<(u8, f32)>>,
}

impl PlyCloud {
    #[must_use]
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

const PROPERTIES: [&str; 6] = [
    "property float x",
    "property float y",
    "property float z",
    "property uchar red",
    "property uchar green",
    "property uchar blue",
];
const LABEL_PROPERTIES: [&str; 2] = ["property uchar label", "property float confidence"];

/// Writes `cloud` to `path` (through a temporary file in the same folder, renamed at the end,
/// so that a half-written file never has the final name). `comment` lines go in the header.
pub fn write_ply(path: &Path, cloud: &PlyCloud, comments: &[String]) -> Result<()> {
    let mut header = String::from("ply\nformat binary_little_endian 1.0\n");
    for c in comments {
        header.push_str(&format!("comment {}\n", c.replace('\n', " ")));
    }
    header.push_str(&format!("element vertex {}\n", cloud.len()));
    for p in PROPERTIES {
        header.push_str(p);
        header.push('\n');
    }
    if cloud.labels.is_some() {
        for p in LABEL_PROPERTIES {
            header.push_str(p);
            header.push('\n');
        }
    }
    header.push_str("end_header\n");
    let mut bytes = header.into_bytes();
    for (i, p) in cloud.positions.iter().enumerate() {
        for v in p {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes.extend_from_slice(&cloud.colours[i]);
        if let Some(labels) = &cloud.labels {
            bytes.push(labels[i].0);
            bytes.extend_from_slice(&labels[i].1.to_le_bytes());
        }
    }
    crate::files::write_atomic(path, &bytes)
}

/// Reads a PLY file written by [`write_ply`] (binary little-endian with exactly those
/// properties); anything else is an error naming the file and the header line.
pub fn read_ply(path: &Path) -> Result<PlyCloud> {
    let file = std::fs::File::open(path).map_err(|e| DatasetError::io(path, e))?;
    let mut reader = BufReader::new(file);
    let bad = |line: usize, message: String| DatasetError::Line {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut lines = Vec::new();
    loop {
        let mut line = String::new();
        let n = reader
            .read_line(&mut line)
            .map_err(|e| DatasetError::io(path, e))?;
        if n == 0 {
            return Err(bad(lines.len() + 1, "the header has no end_header".into()));
        }
        let line = line.trim_end().to_owned();
        let end = line == "end_header";
        lines.push(line);
        if end {
            break;
        }
        if lines.len() > 1000 {
            return Err(bad(lines.len(), "a header of over 1000 lines".into()));
        }
    }
    let expect = |i: usize, what: &str| -> Result<()> {
        match lines.get(i) {
            Some(l) if l == what => Ok(()),
            other => Err(bad(
                i + 1,
                format!(
                    "expected `{what}`, found `{}`",
                    other.map_or("", String::as_str)
                ),
            )),
        }
    };
    expect(0, "ply")?;
    expect(1, "format binary_little_endian 1.0")?;
    let mut i = 2;
    while lines[i].starts_with("comment") {
        i += 1;
    }
    let count: usize = lines[i]
        .strip_prefix("element vertex ")
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| {
            bad(
                i + 1,
                format!("expected `element vertex N`, found `{}`", lines[i]),
            )
        })?;
    i += 1;
    for p in PROPERTIES {
        expect(i, p)?;
        i += 1;
    }
    let labelled = lines[i] != "end_header";
    if labelled {
        for p in LABEL_PROPERTIES {
            expect(i, p)?;
            i += 1;
        }
    }
    expect(i, "end_header")?;
    let stride = if labelled { 20 } else { 15 };
    let mut body = Vec::new();
    reader
        .read_to_end(&mut body)
        .map_err(|e| DatasetError::io(path, e))?;
    if body.len() != count.saturating_mul(stride) {
        return Err(DatasetError::Image {
            path: path.to_path_buf(),
            message: format!(
                "the header says {count} vertices of {stride} bytes, the body has {} bytes",
                body.len()
            ),
        });
    }
    let f32_at = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let mut cloud = PlyCloud {
        labels: labelled.then(Vec::new),
        ..PlyCloud::default()
    };
    for v in body.chunks_exact(stride) {
        cloud
            .positions
            .push([f32_at(&v[0..4]), f32_at(&v[4..8]), f32_at(&v[8..12])]);
        cloud.colours.push([v[12], v[13], v[14]]);
        if let Some(labels) = cloud.labels.as_mut() {
            labels.push((v[15], f32_at(&v[16..20])));
        }
    }
    Ok(cloud)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_labelled_cloud_round_trips_and_its_header_is_standard() {
        let dir = tempfile::tempdir().expect("in the test");
        let path = dir.path().join("map.ply");
        let cloud = PlyCloud {
            positions: vec![[1.0, -2.0, 3.5], [0.0, 0.25, 1e-3]],
            colours: vec![[255, 0, 7], [1, 2, 3]],
            labels: Some(vec![(1, 0.75), (3, 1.0)]),
        };
        write_ply(&path, &cloud, &["made by a test".into()]).expect("in the test");
        assert_eq!(read_ply(&path).expect("in the test"), cloud);
        let bytes = std::fs::read(&path).expect("in the test");
        let text = String::from_utf8_lossy(&bytes);
        assert!(text.starts_with("ply\nformat binary_little_endian 1.0\ncomment made by a test\nelement vertex 2\nproperty float x\n"));
        assert!(!dir.path().join("map.ply.partial").exists());
        // 2 vertices of 3 floats, 3 bytes of colour, a label byte and a float.
        let end = b"end_header\n";
        let header = bytes
            .windows(end.len())
            .position(|w| w == end)
            .expect("in the test")
            + end.len();
        assert_eq!(bytes.len() - header, 2 * 20);
    }

    #[test]
    fn a_cloud_without_labels_has_no_label_properties() {
        let dir = tempfile::tempdir().expect("in the test");
        let path = dir.path().join("plain.ply");
        let cloud = PlyCloud {
            positions: vec![[1.0, 2.0, 3.0]],
            colours: vec![[4, 5, 6]],
            labels: None,
        };
        write_ply(&path, &cloud, &[]).expect("in the test");
        assert_eq!(read_ply(&path).expect("in the test"), cloud);
        assert!(
            !String::from_utf8_lossy(&std::fs::read(&path).expect("in the test")).contains("label")
        );
    }

    #[test]
    fn a_truncated_or_foreign_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().expect("in the test");
        let path = dir.path().join("cut.ply");
        let cloud = PlyCloud {
            positions: vec![[1.0, 2.0, 3.0]; 3],
            colours: vec![[4, 5, 6]; 3],
            labels: None,
        };
        write_ply(&path, &cloud, &[]).expect("in the test");
        let bytes = std::fs::read(&path).expect("in the test");
        std::fs::write(&path, &bytes[..bytes.len() - 4]).expect("in the test");
        let e = read_ply(&path).expect_err("an error").to_string();
        assert!(e.contains("cut.ply") && e.contains("3 vertices"), "{e}");
        std::fs::write(&path, "ply\nformat ascii 1.0\nend_header\n").expect("in the test");
        let e = read_ply(&path).expect_err("an error").to_string();
        assert!(
            e.contains("cut.ply:2") && e.contains("binary_little_endian"),
            "{e}"
        );
    }
}
