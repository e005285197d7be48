//! Foxglove's message schemas, in their JSON form (schema encoding `jsonschema`, message
//! encoding `json`, byte fields base64), for the messages cnnslam writes: only the fields it
//! fills, with Foxglove's names, so that Foxglove's 3D, Image and Plot panels read them.

use serde_json::{json, Value};

/// `{ sec, nsec }` of a time in seconds.
#[must_use]
pub fn time(seconds: f64) -> Value {
    let (sec, nsec) = split_seconds(seconds);
    json!({ "sec": sec, "nsec": nsec })
}

/// Whole seconds and nanoseconds (negative stamps are clamped to 0).
#[must_use]
pub fn split_seconds(seconds: f64) -> (u64, u32) {
    let seconds = seconds.max(0.0);
    let whole = seconds.floor();
    // The fraction alone keeps what precision a stamp of 1.3e9 s has (about 0.2 µs).
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let nanos = ((seconds - whole) * 1e9).round() as u32;
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let whole = whole as u64;
    if nanos >= 1_000_000_000 {
        (whole + 1, nanos - 1_000_000_000)
    } else {
        (whole, nanos)
    }
}

fn object(properties: &Value, title: &str) -> Value {
    json!({ "type": "object", "title": title, "properties": properties })
}

fn time_schema() -> Value {
    object(
        &json!({ "sec": { "type": "integer", "minimum": 0 }, "nsec": { "type": "integer", "minimum": 0 } }),
        "time",
    )
}

fn vector3() -> Value {
    object(
        &json!({ "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } }),
        "foxglove.Vector3",
    )
}

fn quaternion() -> Value {
    object(
        &json!({ "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" }, "w": { "type": "number" } }),
        "foxglove.Quaternion",
    )
}

fn pose() -> Value {
    object(
        &json!({ "position": vector3(), "orientation": quaternion() }),
        "foxglove.Pose",
    )
}

fn bytes() -> Value {
    json!({ "type": "string", "contentEncoding": "base64" })
}

fn numbers(n: usize) -> Value {
    json!({ "type": "array", "items": { "type": "number" }, "minItems": n, "maxItems": n })
}

/// The JSON schema of one of the message types this module writes.
#[must_use]
pub fn schema(name: &str) -> Option<Value> {
    let string = json!({ "type": "string" });
    let integer = json!({ "type": "integer", "minimum": 0 });
    let properties = match name {
        "foxglove.PoseInFrame" => json!({
            "timestamp": time_schema(), "frame_id": string, "pose": pose(),
        }),
        "foxglove.FrameTransform" => json!({
            "timestamp": time_schema(), "parent_frame_id": string, "child_frame_id": string,
            "translation": vector3(), "rotation": quaternion(),
        }),
        "foxglove.PointCloud" => json!({
            "timestamp": time_schema(), "frame_id": string, "pose": pose(),
            "point_stride": integer,
            "fields": { "type": "array", "items": object(&json!({
                "name": string, "offset": integer,
                "type": { "type": "integer", "description": "foxglove.NumericType: 1 UINT8, 7 FLOAT32" },
            }), "foxglove.PackedElementField") },
            "data": bytes(),
        }),
        "foxglove.CompressedImage" => json!({
            "timestamp": time_schema(), "frame_id": string, "data": bytes(), "format": string,
        }),
        "foxglove.CameraCalibration" => json!({
            "timestamp": time_schema(), "frame_id": string, "width": integer, "height": integer,
            "distortion_model": string, "D": { "type": "array", "items": { "type": "number" } },
            "K": numbers(9), "R": numbers(9), "P": numbers(12),
        }),
        _ => return None,
    };
    Some(object(&properties, name))
}

/// `foxglove.NumericType` values used in point clouds.
pub const UINT8: u8 = 1;
pub const FLOAT32: u8 = 7;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_split_into_seconds_and_nanoseconds() {
        // A TUM stamp: f64 holds it to about 0.24 µs.
        let (sec, nsec) = split_seconds(1_305_031_102.175_304);
        assert_eq!(sec, 1_305_031_102);
        assert!(nsec.abs_diff(175_304_000) < 250, "{nsec}");
        assert_eq!(split_seconds(2.999_999_999_9), (3, 0));
        assert_eq!(split_seconds(0.033), (0, 33_000_000));
        assert_eq!(split_seconds(-1.0), (0, 0));
    }

    #[test]
    fn every_written_type_has_a_schema_naming_it() {
        for name in [
            "foxglove.PoseInFrame",
            "foxglove.FrameTransform",
            "foxglove.PointCloud",
            "foxglove.CompressedImage",
            "foxglove.CameraCalibration",
        ] {
            let s = schema(name).expect(name);
            assert_eq!(s["title"], name);
            assert!(s["properties"]["timestamp"].is_object());
        }
        assert!(schema("foxglove.Grid").is_none());
    }
}
