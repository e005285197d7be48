//! The photometric residuals of one pyramid level linearised at a pose (ALGORITHM.md §2): the
//! normal equations `H`, `g` of the variance-weighted, Huber-weighted residuals, summed lane by
//! lane over the keyframe's points so that the compiler vectorises them.

use cnnslam_core::{se3, Pose};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::config::TrackerConfig;
use crate::pyramid::Level;
#[cfg(test)]
use crate::reference::ReferencePoint;
use crate::reference::{PointChunk, LANES};
use crate::shutter::ShutterMotion;
use crate::tracker::Brightness;

/// 6 pose + 2 brightness parameters.
pub(crate) type Vec8 = SVector<f64, 8>;
pub(crate) type Mat8 = SMatrix<f64, 8, 8>;

/// The linearised system at one estimate.
pub(crate) struct Linearisation {
    pub hessian: Mat8,
    pub gradient: Vec8,
    /// Mean of `w r²` over residuals inside the image.
    pub error: f64,
    /// Residuals that are not gross errors ([`is_gross_error`]), and those that are …
    pub good: usize,
    pub bad: usize,
    /// … and those inside the Huber threshold (weight 1).
    pub inliers: usize,
    /// Normalised cross-correlation of the keyframe's intensities and the frame's at the
    /// warped points ([`Correlation`]).
    pub correlation: f64,
    /// The frame's mean intensity over the keyframe's at the same points
    /// ([`Correlation::mean_ratio`]).
    pub intensity_ratio: f64,
    /// Points that projected inside the image.
    pub inside: usize,
}

impl Linearisation {
    /// From the upper triangle of `H`, the gradient, the summed error and the residual counts.
    fn from_sums(
        h: &[[f64; 8]; 8],
        g: &[f64; 8],
        error: f64,
        counts: Counts,
        correlation: &Correlation,
    ) -> Self {
        let Counts {
            inside: count,
            good,
            bad,
            inliers,
        } = counts;
        let mut hessian = Mat8::zeros();
        for a in 0..8 {
            for b in a..8 {
                hessian[(a, b)] = h[a][b];
                hessian[(b, a)] = h[a][b];
            }
        }
        #[expect(clippy::cast_precision_loss)]
        let mean = if count > 0 {
            error / count as f64
        } else {
            f64::INFINITY
        };
        Self {
            hessian,
            gradient: Vec8::from_column_slice(g),
            error: mean,
            good,
            bad,
            inliers,
            correlation: correlation.value(),
            intensity_ratio: correlation.mean_ratio(),
            inside: count,
        }
    }
}

/// Sums for the normalised cross-correlation of two intensity series `a` (the keyframe's)
/// and `b` (the frame's at the warped points):
///
/// ```text
/// ncc = Σ (a − ā)(b − b̄) / sqrt(Σ (a − ā)² · Σ (b − b̄)²)
/// ```
///
/// Unlike the residuals it does not depend on the images' contrast, brightness or noise
/// level: a blurred or badly exposed real frame at the right pose still correlates well with
/// its keyframe, an unrelated image of smooth rendered walls does not, though most of its
/// residuals are small.
#[derive(Clone, Copy, Debug, Default)]
struct Correlation {
    n: f64,
    a: f64,
    b: f64,
    aa: f64,
    bb: f64,
    ab: f64,
}

impl Correlation {
    #[inline]
    fn add(&mut self, a: f32, b: f32) {
        let (a, b) = (f64::from(a), f64::from(b));
        self.n += 1.0;
        self.a += a;
        self.b += b;
        self.aa += a * a;
        self.bb += b * b;
        self.ab += a * b;
    }

    /// The correlation, 0 when either series is constant or empty.
    fn value(&self) -> f64 {
        if self.n < 2.0 {
            return 0.0;
        }
        let cov = self.ab - self.a * self.b / self.n;
        let var_a = self.aa - self.a * self.a / self.n;
        let var_b = self.bb - self.b * self.b / self.n;
        if var_a <= 0.0 || var_b <= 0.0 {
            return 0.0;
        }
        cov / (var_a * var_b).sqrt()
    }

    /// `b̄ / ā`, the frame's mean intensity over the keyframe's (1 when empty): the exposure
    /// change between them, for gamma-encoded intensities scale with the exposure until they
    /// clip. Unlike an affine fit of one on the other it is not biased by a misregistered
    /// warp, which moves intensities between points but keeps their mean (the fit's gain
    /// shrinks with the correlation, docs/real-data.md).
    fn mean_ratio(&self) -> f64 {
        if self.a > 0.0 {
            self.b / self.a
        } else {
            1.0
        }
    }
}

/// Residual counts of one linearisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Counts {
    inside: usize,
    good: usize,
    bad: usize,
    inliers: usize,
}

impl Counts {
    #[inline]
    fn add(&mut self, gross: bool, inlier: bool) {
        self.inside += 1;
        if gross {
            self.bad += 1;
        } else {
            self.good += 1;
        }
        if inlier {
            self.inliers += 1;
        }
    }
}

/// LSD-SLAM's test for a residual that is a gross error (an occlusion, a wrong match) rather
/// than noise, blur or a small misalignment: `r² ≥ c + m ‖∇I‖²`, with `∇I` the frame's
/// gradient at the warped point (intensity per pixel of the level). A real camera's residuals
/// are mostly outside the Huber threshold and yet not gross errors; the tracker's quality
/// check counts these, not the Huber inliers.
#[inline]
fn is_gross_error(residual: f32, gradient2: f32, constant: f32, gradient_weight: f32) -> bool {
    residual * residual >= constant + gradient_weight * gradient2
}

/// The Huber weight of a residual `r` of variance `σ²` (ALGORITHM.md §2): 1 when
/// `|r/σ| < k`, `k / |r/σ|` outside; written with squares so that inliers need no square root.
#[cfg(test)]
#[inline]
fn huber_weight(residual: f32, sigma2: f32, k: f32) -> f32 {
    let normalised2 = residual * residual / sigma2;
    if normalised2 < k * k {
        1.0
    } else {
        k / normalised2.sqrt()
    }
}

/// A level's intrinsics and the pose, in the f32 the residuals are computed in, and the largest
/// coordinates a bilinear look-up with its gradient may start from.
struct LevelCamera {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    r: Matrix3<f32>,
    t: Vector3<f32>,
    max_x: f32,
    max_y: f32,
    /// The frame's rolling shutter at this level: `τ = row · per_row + at_row_0`, and the
    /// velocity `[v; ω]` that moves a point seen at `τ` by `−τ (v + ω × X)`: the velocity at
    /// `pose` ([`crate::Velocity::Since`] follows the estimate; the Jacobian leaves that
    /// dependence out, a term of order `τ`, a few milliseconds).
    shutter: Option<LevelShutter>,
}

#[derive(Clone, Copy)]
struct LevelShutter {
    per_row: f32,
    at_row_0: f32,
    v: [f32; 3],
    w: [f32; 3],
}

impl LevelCamera {
    #[expect(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
    fn new(level: &Level, pose: &Pose, shutter: Option<&ShutterMotion>) -> Self {
        let (fx, fy, cx, cy) = level.intrinsics.f32_parts();
        let (r, t) = se3::to_f32(pose);
        let rows = level.image.height;
        let shutter = shutter
            .filter(|s| s.readout_secs != 0.0 && rows > 1)
            .map(|s| {
                let xi = s.velocity.at(pose).map(|c| c as f32);
                LevelShutter {
                    per_row: (s.readout_secs / (rows - 1) as f64) as f32,
                    at_row_0: (-0.5 * s.readout_secs) as f32,
                    v: [xi[0], xi[1], xi[2]],
                    w: [xi[3], xi[4], xi[5]],
                }
            });
        Self {
            fx,
            fy,
            cx,
            cy,
            r,
            t,
            max_x: (level.image.width - 2) as f32,
            max_y: (level.image.height - 2) as f32,
            shutter,
        }
    }
}

impl LevelShutter {
    /// Moves the points `(x, y, z)` (frame camera at its timestamp) to the camera of the row
    /// they project to, `X − τ(v) (v + ω × X)` with `v` the row at the timestamp's pose
    /// (first order in `τ`; the row is not iterated, a pixel's worth of `τ` is microseconds).
    #[inline]
    fn shift_to_rows(
        &self,
        (fy, cy): (f32, f32),
        x: &mut [f32; LANES],
        y: &mut [f32; LANES],
        z: &mut [f32; LANES],
    ) {
        let [vx, vy, vz] = self.v;
        let [wx, wy, wz] = self.w;
        for i in 0..LANES {
            let z_inv = if z[i] > 1e-4 { 1.0 / z[i] } else { 0.0 };
            let tau = (fy * y[i] * z_inv + cy) * self.per_row + self.at_row_0;
            let (px, py, pz) = (x[i], y[i], z[i]);
            x[i] = px - tau * (vx + wy * pz - wz * py);
            y[i] = py - tau * (vy + wz * px - wx * pz);
            z[i] = pz - tau * (vz + wx * py - wy * px);
        }
    }
}

/// Residuals, weights and normal equations of one level at `pose`, `brightness` (eq. of
/// ALGORITHM.md §2):
///
/// ```text
/// X' = T X,  p' = π(K X'),  r = I_t(p') − (a I_k(p) + b)
/// σ² = 2 σ_I² + (∂r/∂ρ)² V_ρ,   w = huber(r / σ) / σ²
/// J  = ∇I_t(p') · ∂π/∂X' · [I | −[X']×]  (left perturbation T ← exp(ξ) T),  ∂r/∂a = −I_k,  ∂r/∂b = −1
/// ```
///
/// computed over chunks of [`LANES`] points: the arithmetic runs over arrays, which the
/// compiler turns into vector instructions; only the image look-ups stay scalar. The test-only
/// `linearise_scalar` is the point-by-point definition it is checked against.
pub(crate) fn linearise(
    chunks: &[PointChunk],
    level: &Level,
    pose: &Pose,
    (brightness, frame_shutter): (Brightness, Option<&ShutterMotion>),
    config: &TrackerConfig,
) -> Linearisation {
    let LevelCamera {
        fx,
        fy,
        cx,
        cy,
        r,
        t,
        max_x,
        max_y,
        shutter,
    } = LevelCamera::new(level, pose, frame_shutter);
    let two_sigma_i2 = 2.0 * config.photometric_variance;
    let huber = config.huber_threshold;
    let (gross_c, gross_m) = (
        config.gross_error_constant,
        config.gross_error_gradient_weight,
    );
    let n = if config.affine_brightness { 8 } else { 6 };
    // Lane-wise f32 sums, reduced into f64 every few hundred points (see `flush_lanes`).
    let mut h_lanes = [[[0.0f32; LANES]; 8]; 8];
    let mut g_lanes = [[0.0f32; LANES]; 8];
    let mut h = [[0.0f64; 8]; 8];
    let mut g = [0.0f64; 8];
    let mut error = 0.0f64;
    let mut counts = Counts::default();
    let mut correlation = Correlation::default();
    for (chunk_index, c) in chunks.iter().enumerate() {
        let mut x = [0.0f32; LANES];
        let mut y = [0.0f32; LANES];
        let mut z = [0.0f32; LANES];
        for i in 0..LANES {
            x[i] = r[(0, 0)] * c.x[i] + r[(0, 1)] * c.y[i] + r[(0, 2)] * c.z[i] + t.x;
            y[i] = r[(1, 0)] * c.x[i] + r[(1, 1)] * c.y[i] + r[(1, 2)] * c.z[i] + t.y;
            z[i] = r[(2, 0)] * c.x[i] + r[(2, 1)] * c.y[i] + r[(2, 2)] * c.z[i] + t.z;
        }
        if let Some(s) = &shutter {
            s.shift_to_rows((fy, cy), &mut x, &mut y, &mut z);
        }
        let (key_z, key_i, key_var) = (&c.z, &c.intensity, &c.variance);
        // Projection for all lanes (branch-free, vectorised), then the image look-ups.
        let mut z_inv = [0.0f32; LANES];
        let mut u = [0.0f32; LANES];
        let mut v = [0.0f32; LANES];
        let mut valid = [false; LANES];
        for i in 0..LANES {
            // Unused lanes have z = 0 in the keyframe; points behind the camera are dropped.
            let in_front = key_z[i] > 0.0 && z[i] > 1e-4;
            z_inv[i] = if in_front { 1.0 / z[i] } else { 0.0 };
            u[i] = fx * x[i] * z_inv[i] + cx;
            v[i] = fy * y[i] * z_inv[i] + cy;
            valid[i] = in_front && u[i] >= 1.0 && v[i] >= 1.0 && u[i] < max_x && v[i] < max_y;
        }
        let mut intensity = [0.0f32; LANES];
        let mut gx = [0.0f32; LANES];
        let mut gy = [0.0f32; LANES];
        let mut gradient2 = [0.0f32; LANES];
        let mut index = [0usize; LANES];
        let mut weights = [[0.0f32; 4]; LANES];
        for i in 0..LANES {
            (index[i], weights[i]) = level.bilinear(u[i], v[i]);
        }
        let mut samples = [[0.0f32; 4]; LANES];
        for i in 0..LANES {
            if valid[i] {
                samples[i] = level.blend(index[i], weights[i]);
            }
        }
        for i in 0..LANES {
            let [value, dx, dy, _] = samples[i];
            (intensity[i], gx[i], gy[i]) = (value, dx * fx, dy * fy);
            gradient2[i] = dx * dx + dy * dy;
        }
        // Residual, variance (ALGORITHM.md §2), Huber weight and Jacobian, lane by lane.
        let mut w = [0.0f32; LANES];
        let mut residual = [0.0f32; LANES];
        let mut inlier = [false; LANES];
        let mut j = [[0.0f32; LANES]; 8];
        for i in 0..LANES {
            let res = intensity[i] - (brightness.a * key_i[i] + brightness.b);
            let (dx, dy, dz) = (
                -(x[i] - t.x) * key_z[i],
                -(y[i] - t.y) * key_z[i],
                -(z[i] - t.z) * key_z[i],
            );
            let (xz, yz) = (x[i] * z_inv[i], y[i] * z_inv[i]);
            let dr_drho = gx[i] * z_inv[i] * (dx - xz * dz) + gy[i] * z_inv[i] * (dy - yz * dz);
            let sigma2 = two_sigma_i2 + dr_drho * dr_drho * key_var[i];
            let normalised2 = res * res / sigma2;
            inlier[i] = normalised2 < huber * huber;
            let hw = if inlier[i] {
                1.0
            } else {
                huber / normalised2.sqrt()
            };
            w[i] = if valid[i] { hw / sigma2 } else { 0.0 };
            residual[i] = res;
            j[0][i] = gx[i] * z_inv[i];
            j[1][i] = gy[i] * z_inv[i];
            j[2][i] = -(gx[i] * xz + gy[i] * yz) * z_inv[i];
            j[3][i] = -gx[i] * xz * yz - gy[i] * (1.0 + yz * yz);
            j[4][i] = gx[i] * (1.0 + xz * xz) + gy[i] * xz * yz;
            j[5][i] = -gx[i] * yz + gy[i] * xz;
            j[6][i] = -key_i[i];
            j[7][i] = -1.0;
        }
        for i in 0..LANES {
            if valid[i] {
                error += f64::from(w[i] * residual[i] * residual[i]);
                let gross = is_gross_error(residual[i], gradient2[i], gross_c, gross_m);
                counts.add(gross, inlier[i]);
                correlation.add(key_i[i], intensity[i]);
            }
        }
        if n == 8 {
            accumulate::<8>(&w, &j, &residual, &mut h_lanes, &mut g_lanes);
        } else {
            accumulate::<6>(&w, &j, &residual, &mut h_lanes, &mut g_lanes);
        }
        if chunk_index % 64 == 63 {
            flush_lanes(&mut h, &mut g, &mut h_lanes, &mut g_lanes);
        }
    }
    flush_lanes(&mut h, &mut g, &mut h_lanes, &mut g_lanes);
    Linearisation::from_sums(&h, &g, error, counts, &correlation)
}

/// `H += Σ w J Jᵀ`, `g += Σ w J r` over the lanes, for the first `N` parameters (a constant, so
/// that the loops unroll).
#[inline]
fn accumulate<const N: usize>(
    w: &[f32; LANES],
    j: &[[f32; LANES]; 8],
    residual: &[f32; LANES],
    h_lanes: &mut [[[f32; LANES]; 8]; 8],
    g_lanes: &mut [[f32; LANES]; 8],
) {
    for a in 0..N {
        let mut wj = [0.0f32; LANES];
        for i in 0..LANES {
            wj[i] = w[i] * j[a][i];
            g_lanes[a][i] += wj[i] * residual[i];
        }
        for b in a..N {
            for i in 0..LANES {
                h_lanes[a][b][i] += wj[i] * j[b][i];
            }
        }
    }
}

/// Adds the lane-wise f32 sums into the f64 totals and clears them.
fn flush_lanes(
    h: &mut [[f64; 8]; 8],
    g: &mut [f64; 8],
    h_lanes: &mut [[[f32; LANES]; 8]; 8],
    g_lanes: &mut [[f32; LANES]; 8],
) {
    for a in 0..8 {
        g[a] += g_lanes[a].iter().map(|&v| f64::from(v)).sum::<f64>();
        g_lanes[a] = [0.0; LANES];
        for b in a..8 {
            h[a][b] += h_lanes[a][b].iter().map(|&v| f64::from(v)).sum::<f64>();
            h_lanes[a][b] = [0.0; LANES];
        }
    }
}

/// The point-by-point definition of [`linearise`] (ALGORITHM.md §2), its test reference.
#[cfg(test)]
fn linearise_scalar(
    points: &[ReferencePoint],
    level: &Level,
    pose: &Pose,
    brightness: Brightness,
    config: &TrackerConfig,
) -> Linearisation {
    let LevelCamera {
        fx,
        fy,
        cx,
        cy,
        r,
        t,
        max_x,
        max_y,
        ..
    } = LevelCamera::new(level, pose, None);
    let two_sigma_i2 = 2.0 * config.photometric_variance;
    // Sums are kept in f32 over blocks of points (fast, vectorisable) and flushed into f64 (so
    // that tens of thousands of terms do not lose precision).
    let n = if config.affine_brightness { 8 } else { 6 };
    let mut h = [[0.0f64; 8]; 8];
    let mut g = [0.0f64; 8];
    let mut hb = [[0.0f32; 8]; 8];
    let mut gb = [0.0f32; 8];
    let mut in_block = 0usize;
    let mut error = 0.0f64;
    let mut counts = Counts::default();
    let mut correlation = Correlation::default();
    for p in points {
        let [px, py, pz] = p.point;
        let x = r[(0, 0)] * px + r[(0, 1)] * py + r[(0, 2)] * pz + t.x;
        let y = r[(1, 0)] * px + r[(1, 1)] * py + r[(1, 2)] * pz + t.y;
        let z = r[(2, 0)] * px + r[(2, 1)] * py + r[(2, 2)] * pz + t.z;
        if z <= 1e-4 {
            continue;
        }
        let z_inv = 1.0 / z;
        let u = fx * x * z_inv + cx;
        let v = fy * y * z_inv + cy;
        if !(u >= 1.0 && v >= 1.0 && u < max_x && v < max_y) {
            continue;
        }
        let [intensity, dx_image, dy_image] = level.sample(u, v);
        let (gx, gy) = (dx_image * fx, dy_image * fy);
        let residual = intensity - (brightness.a * p.intensity + brightness.b);
        // ∂X'/∂ρ = −(X' − t) / ρ = −(X' − t) · z_keyframe; ∂r/∂ρ through the projection.
        let (dx, dy, dz) = (-(x - t.x) * pz, -(y - t.y) * pz, -(z - t.z) * pz);
        let dr_drho = gx * z_inv * (dx - x * z_inv * dz) + gy * z_inv * (dy - y * z_inv * dz);
        let sigma2 = two_sigma_i2 + dr_drho * dr_drho * p.inverse_depth_variance;
        let hw = huber_weight(residual, sigma2, config.huber_threshold);
        let w = hw / sigma2;
        error += f64::from(w * residual * residual);
        let gradient2 = dx_image * dx_image + dy_image * dy_image;
        counts.add(
            is_gross_error(
                residual,
                gradient2,
                config.gross_error_constant,
                config.gross_error_gradient_weight,
            ),
            hw >= 1.0,
        );
        correlation.add(p.intensity, intensity);
        let (xz, yz) = (x * z_inv, y * z_inv);
        let j = [
            gx * z_inv,
            gy * z_inv,
            -(gx * xz + gy * yz) * z_inv,
            -gx * xz * yz - gy * (1.0 + yz * yz),
            gx * (1.0 + xz * xz) + gy * xz * yz,
            -gx * yz + gy * xz,
            -p.intensity,
            -1.0,
        ];
        for a in 0..n {
            let wa = w * j[a];
            gb[a] += wa * residual;
            for b in a..n {
                hb[a][b] += wa * j[b];
            }
        }
        in_block += 1;
        if in_block == 256 {
            flush(&mut h, &mut g, &mut hb, &mut gb);
            in_block = 0;
        }
    }
    flush(&mut h, &mut g, &mut hb, &mut gb);
    Linearisation::from_sums(&h, &g, error, counts, &correlation)
}

/// Adds the f32 block sums into the f64 totals and clears them.
#[cfg(test)]
fn flush(h: &mut [[f64; 8]; 8], g: &mut [f64; 8], hb: &mut [[f32; 8]; 8], gb: &mut [f32; 8]) {
    for a in 0..8 {
        g[a] += f64::from(gb[a]);
        gb[a] = 0.0;
        for b in a..8 {
            h[a][b] += f64::from(hb[a][b]);
            hb[a][b] = 0.0;
        }
    }
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    use super::*;
    use crate::{KeyframeReference, Plane, Pyramid};
    use cnnslam_core::Intrinsics;
    use nalgebra::Vector6;

    /// LSD-SLAM's constants, c = 40², m = 0.5²: a 45-level residual is a gross error on a flat
    /// patch but not beside a gradient of 60 levels per pixel (1600 + 0.25 · 3600 = 2500 > 2025).
    #[test]
    fn gross_errors_allow_more_where_the_gradient_is_steep() {
        assert!(is_gross_error(45.0, 0.0, 1600.0, 0.25));
        assert!(!is_gross_error(45.0, 3600.0, 1600.0, 0.25));
        assert!(!is_gross_error(-39.0, 0.0, 1600.0, 0.25));
        assert!(is_gross_error(-40.0, 0.0, 1600.0, 0.25));
    }

    /// A series correlates perfectly with itself under any gain and offset, negatively with
    /// its negative, and not at all with a constant.
    #[test]
    fn correlation_ignores_gain_and_offset() {
        let a: Vec<f32> = (0..50)
            .map(|i| (i as f32 * 0.7).sin() * 40.0 + 100.0)
            .collect();
        let of = |f: &dyn Fn(f32) -> f32| {
            let mut c = Correlation::default();
            for &x in &a {
                c.add(x, f(x));
            }
            c.value()
        };
        assert!((of(&|x| 0.6 * x + 30.0) - 1.0).abs() < 1e-9);
        assert!((of(&|x| 255.0 - x) + 1.0).abs() < 1e-9);
        assert_eq!(of(&|_| 7.0), 0.0);
    }

    /// The mean ratio is the exposure gain, and a misregistration (the frame's intensities
    /// taken two points along, a quarter of the series' period: correlation 0.54) leaves it
    /// where the affine fit's gain falls with the correlation: for a pure gain of 1.2 both
    /// give 1.2; shifted, the ratio stays within 0.2 % of it (the series' ends differ) while
    /// the fit's slope `cov / var_a` drops to about 0.54 · 1.2.
    #[test]
    fn mean_ratio_is_the_gain_whatever_the_registration() {
        let a: Vec<f32> = (0..600)
            .map(|i| (i as f32 * 0.5).sin() * 40.0 + 100.0)
            .collect();
        let sums = |shift: usize| {
            let mut c = Correlation::default();
            for i in 0..a.len() - shift {
                c.add(a[i], 1.2 * a[i + shift]);
            }
            c
        };
        assert!((sums(0).mean_ratio() - 1.2).abs() < 1e-6);
        let shifted = sums(2);
        assert!(
            (shifted.mean_ratio() - 1.2).abs() < 0.002,
            "{}",
            shifted.mean_ratio()
        );
        let slope = (shifted.ab - shifted.a * shifted.b / shifted.n)
            / (shifted.aa - shifted.a * shifted.a / shifted.n);
        assert!((slope - 0.54 * 1.2).abs() < 0.03, "{slope}");
        assert_eq!(Correlation::default().mean_ratio(), 1.0);
    }

    /// The lane-wise normal equations equal the point-by-point ones (same sums, other order).
    #[test]
    fn lanes_match_the_scalar_definition() {
        let k = Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 39.5,
            cy: 29.5,
            width: 80,
            height: 60,
        };
        let mut image = Plane::new(80, 60);
        for (i, v) in image.data.iter_mut().enumerate() {
            let (x, y) = ((i % 80) as f32, (i / 80) as f32);
            *v = 128.0 + 60.0 * (0.3 * x).sin() * (0.2 * y).cos() + 20.0 * (0.05 * x * y).sin();
        }
        let pyramid = Pyramid::new(image, &k, 2);
        let rho: Vec<f32> = (0..80 * 60)
            .map(|i| 0.4 + 0.001 * (i % 97) as f32)
            .collect();
        let var = vec![1e-4f32; rho.len()];
        for affine in [false, true] {
            let config = TrackerConfig {
                affine_brightness: affine,
                ..TrackerConfig::default()
            };
            let reference = KeyframeReference::new(&pyramid, &rho, &var, &config);
            let pose = se3::exp(&Vector6::new(0.02, -0.01, 0.03, 0.01, -0.02, 0.005));
            let b = Brightness { a: 1.05, b: -3.0 };
            let fast = linearise(
                &reference.chunks[0],
                &pyramid.levels[0],
                &pose,
                (b, None),
                &config,
            );
            let slow =
                linearise_scalar(&reference.levels[0], &pyramid.levels[0], &pose, b, &config);
            assert_eq!(
                (fast.good, fast.bad, fast.inliers, fast.inside),
                (slow.good, slow.bad, slow.inliers, slow.inside)
            );
            assert!(
                fast.inliers < fast.good,
                "the pose is off: some residuals are large"
            );
            assert!(fast.inside > 1000);
            assert!((fast.correlation - slow.correlation).abs() < 1e-9);
            assert!(
                fast.correlation > 0.3 && fast.correlation < 0.999,
                "{}",
                fast.correlation
            );
            assert!((fast.error - slow.error).abs() <= 1e-4 * slow.error.abs());
            let scale = slow.hessian.norm();
            assert!(
                (fast.hessian - slow.hessian).norm() <= 1e-4 * scale,
                "{affine}"
            );
            assert!(
                (fast.gradient - slow.gradient).norm() <= 1e-4 * slow.gradient.norm().max(1e-9)
            );
        }
    }
}
