//! The cameras of the public benchmarks (ALGORITHM.md §9), shared by the readers and the
//! synthetic renderer.

use crate::camera::{Calibration, Distortion, Intrinsics};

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

/// The readout time assumed for the Microsoft Kinect's colour camera (TUM freiburg1 and
/// freiburg2): its rows are exposed one after another. TUM publishes no readout time; 25 ms is
/// what `cnnslam synth --realistic` renders, and on the fr1/rpy clip 20 ms and 30 ms track
/// about as well as each other and far better than a global shutter (docs/real-data.md). A
/// calibration file's `rolling_shutter_secs` overrides it.
pub const KINECT_READOUT_SECS: f64 = 0.025;

const fn rolling(c: Calibration, readout_secs: f64) -> Calibration {
    Calibration {
        rolling_shutter_secs: readout_secs,
        ..c
    }
}

/// TUM RGB-D freiburg1 (ALGORITHM.md §9), a Kinect.
pub const TUM_FR1: Calibration = rolling(
    camera(
        517.306408,
        516.469215,
        318.643040,
        255.313989,
        [0.262383, -0.953104, -0.005358, 0.002628, 1.163314],
    ),
    KINECT_READOUT_SECS,
);
/// TUM RGB-D freiburg2, a Kinect.
pub const TUM_FR2: Calibration = rolling(
    camera(
        520.908620,
        521.007327,
        325.141442,
        249.701764,
        [0.231222, -0.784899, -0.003257, -0.000105, 0.917205],
    ),
    KINECT_READOUT_SECS,
);
/// TUM RGB-D freiburg3 (images are already undistorted), an Asus Xtion: no readout time is
/// assumed for it (none measured here).
pub const TUM_FR3: Calibration = camera(535.4, 539.2, 320.1, 247.6, [0.0; 5]);
/// TUM's default when the camera is unknown.
pub const TUM_DEFAULT: Calibration = camera(525.0, 525.0, 319.5, 239.5, [0.0; 5]);
/// ICL-NUIM as published: note the negative fy (the renderer's y axis points up).
pub const ICL_NUIM: Calibration = camera(481.20, -480.0, 319.5, 239.5, [0.0; 5]);
