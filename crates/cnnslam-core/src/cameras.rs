//! The cameras of the public benchmarks (ALGORITHM.md §9), shared by the readers and the
//! synthetic renderer.

use crate::camera::{Calibration, Distortion, Intrinsics};

/// The readout time assumed for TUM's cameras, consumer RGB-D sensors whose colour cameras have
/// a rolling shutter read out top row first. TUM publishes none: on the fr1/rpy clip every
/// readout from 15 to 35 ms tracks better than a global shutter with the Kinect's depth (five
/// starts, 1.26–2.41 cm against 2.57 cm; docs/real-data.md, "The frame's velocity from its
/// own pose"), and 25 ms is the middle of that band (the clip's best is 20–25 ms). A
/// calibration file's `rolling_shutter_secs` overrides it.
pub const TUM_READOUT_SECS: f64 = 0.025;

const fn camera(fx: f64, fy: f64, cx: f64, cy: f64, d: [f64; 5]) -> Calibration {
    Calibration {
        intrinsics: Intrinsics {
            fx,
            fy,
            cx,
            cy,
            width: 640,
            height: 480,
        },
        distortion: Distortion {
            k1: d[0],
            k2: d[1],
            p1: d[2],
            p2: d[3],
            k3: d[4],
        },
        depth_scale: 5000.0,
        rolling_shutter_secs: 0.0,
    }
}

/// A TUM camera: rows read out over [`TUM_READOUT_SECS`].
const fn tum(fx: f64, fy: f64, cx: f64, cy: f64, d: [f64; 5]) -> Calibration {
    let mut c = camera(fx, fy, cx, cy, d);
    c.rolling_shutter_secs = TUM_READOUT_SECS;
    c
}

/// TUM RGB-D freiburg1 (ALGORITHM.md §9).
pub const TUM_FR1: Calibration = tum(
    517.306408,
    516.469215,
    318.643040,
    255.313989,
    [0.262383, -0.953104, -0.005358, 0.002628, 1.163314],
);
/// TUM RGB-D freiburg2.
pub const TUM_FR2: Calibration = tum(
    520.908620,
    521.007327,
    325.141442,
    249.701764,
    [0.231222, -0.784899, -0.003257, -0.000105, 0.917205],
);
/// TUM RGB-D freiburg3 (images are already undistorted).
pub const TUM_FR3: Calibration = tum(535.4, 539.2, 320.1, 247.6, [0.0; 5]);
/// TUM's default when the camera is unknown (a global shutter: a folder in TUM's format may
/// hold renders as well as recordings).
pub const TUM_DEFAULT: Calibration = camera(525.0, 525.0, 319.5, 239.5, [0.0; 5]);
/// ICL-NUIM as published (rendered, a global shutter): note the negative fy (the renderer's y axis points up).
pub const ICL_NUIM: Calibration = camera(481.20, -480.0, 319.5, 239.5, [0.0; 5]);
