//! The bag reader fed mutated ROS 2 bags (issue 23): MCAP records (the whole file mutated,
//! its chunks uncompressed so that edits reach record lengths and opcodes) and CDR messages
//! (one image message's payload mutated inside a valid file). Every input must give frames or
//! an error: no panic, no hang, no allocation over the cap (`cnnslam-fuzz`). The long run:
//! `CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-bag --test fuzz -- --ignored`.

use std::collections::BTreeMap;
use std::path::Path;

use cnnslam_bag::{list_topics, BagOptions, BagSequence};
use cnnslam_dataset::Sequence;
use cnnslam_fuzz::{check, file, manifest_dir, mutations};

/// CDR (little-endian) as ROS 2 writes it: alignment counted from the body's start.
#[derive(Default)]
struct Cdr(Vec<u8>);

impl Cdr {
    fn align(&mut self, n: usize) {
        while !self.0.len().is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(u32::try_from(s.len() + 1).expect("short"));
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u32(u32::try_from(b.len()).expect("short"));
        self.0.extend_from_slice(b);
    }
    fn message(self) -> Vec<u8> {
        [vec![0, 1, 0, 0], self.0].concat()
    }
}

/// A 4×3 `rgb8` `sensor_msgs/msg/Image` at `t` seconds.
fn image(t: u32) -> Vec<u8> {
    let mut c = Cdr::default();
    c.u32(t);
    c.u32(0);
    c.string("camera");
    c.u32(3);
    c.u32(4);
    c.string("rgb8");
    c.0.push(0); // is_bigendian
    c.u32(12);
    c.bytes(&[128u8; 36]);
    c.message()
}

/// A bag of four images on `/cam`, the second one's payload `second`.
fn bag(second: &[u8]) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut writer = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(256))
        .create(&mut out)
        .expect("writer");
    let schema = writer
        .add_schema("sensor_msgs/msg/Image", "ros2msg", b"")
        .expect("schema");
    let channel = writer
        .add_channel(schema, "/cam", "cdr", &BTreeMap::new())
        .expect("channel");
    for i in 0..4u32 {
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i,
            log_time: u64::from(i + 1) * 1_000_000_000,
            publish_time: 0,
        };
        let payload = if i == 1 {
            second.to_vec()
        } else {
            image(i + 1)
        };
        writer
            .write_to_known_channel(&header, &payload)
            .expect("message");
    }
    writer.finish().expect("finish");
    drop(writer);
    out.into_inner()
}

/// `/cam` with a 4×3 calibration.
fn options() -> BagOptions {
    BagOptions {
        image_topic: "/cam".into(),
        camera_info_topic: None,
        depth_topic: None,
        pose_topic: None,
        calibration: Some(cnnslam_core::Calibration::pinhole(
            cnnslam_core::Intrinsics {
                fx: 4.0,
                fy: 4.0,
                cx: 1.5,
                cy: 1.0,
                width: 4,
                height: 3,
            },
        )),
    }
}

/// Lists the bag's topics and reads every frame of `/cam`.
fn read(bytes: &[u8]) {
    let dir = tempfile::tempdir().expect("tmp");
    let path = file(dir.path(), "bag.mcap", bytes);
    let _ = list_topics(&path);
    if let Ok(mut s) = BagSequence::open(Path::new(&path), options()) {
        while let Some(frame) = s.next_frame() {
            let _ = frame;
        }
    }
}

fn all() {
    let whole = bag(&image(2));
    read(&whole);
    check("MCAP records", mutations(whole), |b| read(b));
    check("CDR image message", mutations(image(2)), |payload| {
        read(&bag(payload));
    });
}

/// A bag the long run found (seed 1797620359243937287): a chunk whose last record runs past
/// it made mcap 0.25's reader index past a slice (a panic). Now a corrupt-file error.
#[test]
fn a_chunk_the_mcap_reader_panics_on_is_a_corrupt_file() {
    let path = Path::new(&manifest_dir()).join("tests/data/malformed-chunk.mcap");
    let bytes = std::fs::read(&path).expect("fixture");
    read(&bytes);
    // Its summary is intact (the topics are listed from it); reading the messages fails.
    let _ = list_topics(&path);
    let Err(e) = BagSequence::open(&path, options()) else {
        panic!("a malformed chunk was read");
    };
    let e = e.to_string();
    assert!(
        e.contains("malformed-chunk.mcap") && e.contains("corrupt or truncated MCAP"),
        "{e}"
    );
}

#[test]
fn the_bag_reader_survives_random_and_mutated_input() {
    all();
}

/// `CNNSLAM_FUZZ_SECONDS` per parser.
#[test]
#[ignore = "long: CNNSLAM_FUZZ_SECONDS=600 cargo test --release -p cnnslam-bag --test fuzz -- --ignored"]
fn the_bag_reader_survives_a_long_run() {
    cnnslam_fuzz::require_long_run();
    all();
}
