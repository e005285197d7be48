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
        // TUM publishes no readout time for its Kinects and Xtion (docs/real-data.md, "The
        // rolling shutter, row by row"): a calibration file's `rolling_shutter_secs` gives one.
        rolling_shutter_secs: 0.0,
    }
}

/// TUM RGB-D freiburg1 (ALGORITHM.md §9).
pub const TUM_FR1: Calibration = camera(
    517.306408,
    516.469215,
    318.643040,
    255.313989,
    [0.262383, -0.953104, -0.005358, 0.002628, 1.163314],
);
/// TUM RGB-D freiburg2.
pub const TUM_FR2: Calibration = camera(
    520.908620,
    521.007327,
    325.141442,
    249.701764,
    [0.231222, -0.784899, -0.003257, -0.000105, 0.917205],
);
/// TUM RGB-D freiburg3 (images are already undistorted).
pub const TUM_FR3: Calibration = camera(535.4, 539.2, 320.1, 247.6, [0.0; 5]);
/// TUM's default when the camera is unknown.
pub const TUM_DEFAULT: Calibration = camera(525.0, 525.0, 319.5, 239.5, [0.0; 5]);
/// ICL-NUIM as published: note the negative fy (the renderer's y axis points up).
pub const ICL_NUIM: Calibration = camera(481.20, -480.0, 319.5, 239.5, [0.0; 5]);
