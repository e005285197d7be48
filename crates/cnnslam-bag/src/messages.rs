//! The ROS 2 messages cnnslam reads, as serde structs decoded from CDR (rerun's `re_cdr`, which
//! the Rerun SDK already builds): field order and types as in their `.msg` definitions.

// CDR has no field names: every field must be declared, in order, to decode the ones after
// it, whether or not cnnslam reads it.
#![allow(dead_code)]

use serde::Deserialize;

#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// Seconds; `None` for the zero stamp (publishers that leave it unset).
    #[must_use]
    pub fn seconds(self) -> Option<f64> {
        (self.sec != 0 || self.nanosec != 0)
            .then(|| f64::from(self.sec) + f64::from(self.nanosec) * 1e-9)
    }
}

#[derive(Clone, Debug, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`.
#[derive(Clone, Debug, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    pub step: u32,
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Clone, Debug, Deserialize)]
pub struct CompressedImage {
    pub header: Header,
    pub format: String,
    pub data: Vec<u8>,
}

#[derive(Clone, Copy, Debug, Deserialize)]
pub struct RegionOfInterest {
    pub x_offset: u32,
    pub y_offset: u32,
    pub height: u32,
    pub width: u32,
    pub do_rectify: bool,
}

/// `sensor_msgs/msg/CameraInfo`.
#[derive(Clone, Debug, Deserialize)]
pub struct CameraInfo {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub distortion_model: String,
    pub d: Vec<f64>,
    pub k: [f64; 9],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub binning_x: u32,
    pub binning_y: u32,
    pub roi: RegionOfInterest,
}

#[derive(Clone, Copy, Debug, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Clone, Copy, Debug, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

#[derive(Clone, Copy, Debug, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

/// Decodes one CDR-encoded message: the 4-byte encapsulation header (`00 01` little-endian,
/// `00 00` big-endian, as ROS 2 writes them), then the body.
pub fn decode<'de, T: Deserialize<'de>>(data: &'de [u8]) -> Result<T, String> {
    let (header, body) = data
        .split_at_checked(4)
        .ok_or("shorter than the 4-byte CDR encapsulation header")?;
    let decoded = match (header[0], header[1]) {
        (0, 1) => re_cdr::from_bytes::<T, re_cdr::LittleEndian>(body),
        (0, 0) => re_cdr::from_bytes::<T, re_cdr::BigEndian>(body),
        (a, b) => {
            return Err(format!(
            "unsupported CDR representation {a:02x} {b:02x} (expected plain CDR, 00 01 or 00 00)"
        ))
        }
    };
    decoded
        .map(|(value, _)| value)
        .map_err(|e| format!("cannot decode CDR: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_little_endian_pose_decodes() {
        // geometry_msgs/PoseStamped: stamp (1, 5), frame_id "w", position (1, 2, 3), orientation
        // (0, 0, 0, 1); doubles aligned to 8 bytes from the body's start.
        let mut body = Vec::new();
        body.extend(1i32.to_le_bytes());
        body.extend(5u32.to_le_bytes());
        body.extend(2u32.to_le_bytes()); // string length with its NUL
        body.extend(b"w\0");
        body.extend([0u8; 2]); // pad from 14 to 16
        for v in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
            body.extend(v.to_le_bytes());
        }
        let mut data = vec![0, 1, 0, 0];
        data.extend(&body);
        let p: PoseStamped = decode(&data).expect("decodes");
        assert_eq!(p.header.stamp.seconds(), Some(1.0 + 5e-9));
        assert_eq!(p.header.frame_id, "w");
        assert_eq!(p.pose.position.z, 3.0);
        assert_eq!(p.pose.orientation.w, 1.0);
        assert!(decode::<PoseStamped>(&data[..20]).is_err());
        assert!(decode::<PoseStamped>(&[0, 9, 0, 0])
            .expect_err("an unknown representation")
            .contains("representation"));
    }
}
