//! The epipolar search of one keyframe pixel in one frame (LSD-SLAM's `doLineStereo`) and the
//! observation it gives: geometry of the pair, SSD matching, sub-pixel refinement,
//! triangulation and the observation's variance.

use cnnslam_core::{se3, Intrinsics, Pose};
use cnnslam_tracking::Plane;
use nalgebra::{Matrix3, Vector3};

use super::{StereoConfig, StereoKeyframe};

/// Bilinear intensity at `(x, y)`; the caller keeps `0 ≤ x < width − 1`, `0 ≤ y < height − 1`.
#[inline]
fn bilinear(p: &Plane, x: f32, y: f32) -> f32 {
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let (ix, iy) = (x as usize, y as usize);
    #[expect(clippy::cast_precision_loss)]
    let (fx, fy) = (x - ix as f32, y - iy as f32);
    let i = iy * p.width + ix;
    let (a, b, c, d) = (
        p.data[i],
        p.data[i + 1],
        p.data[i + p.width],
        p.data[i + p.width + 1],
    );
    (1.0 - fy) * ((1.0 - fx) * a + fx * b) + fy * ((1.0 - fx) * c + fx * d)
}

/// The fixed geometry of one keyframe–frame pair.
pub(super) struct Geometry {
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    /// `frame_from_keyframe` rotation and translation.
    r: Matrix3<f32>,
    t: Vector3<f32>,
    /// The frame's camera centre in the keyframe, `−Rᵀ t`.
    centre: Vector3<f32>,
}

impl Geometry {
    pub(super) fn new(k: &Intrinsics, frame_from_keyframe: &Pose) -> Self {
        let (r, t) = se3::to_f32(frame_from_keyframe);
        let (fx, fy, cx, cy) = k.f32_parts();
        Self {
            fx,
            fy,
            cx,
            cy,
            r,
            t,
            centre: -(r.transpose() * t),
        }
    }

    /// The frame pixel of keyframe pixel `(x, y)` at inverse depth `rho`, if in front.
    pub(super) fn project(&self, x: f32, y: f32, rho: f32) -> Option<(f32, f32)> {
        let a = self.ray(x, y);
        let z = a.z + rho * self.t.z;
        (z > 1e-6).then(|| {
            (
                self.fx * (a.x + rho * self.t.x) / z + self.cx,
                self.fy * (a.y + rho * self.t.y) / z + self.cy,
            )
        })
    }

    /// `R · K⁻¹ (x, y, 1)ᵀ`: the keyframe pixel's ray in frame orientation.
    fn ray(&self, x: f32, y: f32) -> Vector3<f32> {
        self.r * Vector3::new((x - self.cx) / self.fx, (y - self.cy) / self.fy, 1.0)
    }

    /// The epipolar direction at keyframe pixel `(x, y)`: from the epipole (the frame's centre
    /// seen from the keyframe) through the pixel, scaled by the baseline.
    fn epipolar_direction(&self, x: f32, y: f32) -> (f32, f32) {
        let c = &self.centre;
        (
            (x - self.cx) * c.z - self.fx * c.x,
            (y - self.cy) * c.z - self.fy * c.y,
        )
    }
}

/// Why a pixel gave no observation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejected {
    /// Too little gradient, along the line or at all, or too short a baseline: not searched.
    NotSearchable,
    /// The line or the samples leave the image, or the point is behind a camera.
    OutOfImage,
    /// No match below `max_ssd`, or an ambiguous one.
    NoMatch,
}

/// An inverse-depth observation and its variance (ALGORITHM.md §4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    pub inverse_depth: f32,
    pub variance: f32,
}

/// Searches keyframe pixel `(x, y)` along its epipolar line in `frame` (LSD-SLAM's
/// `doLineStereo`): five keyframe samples spaced one pixel along the line against five frame
/// samples slid along the segment of inverse depths `prior ± 2σ` (or `[0, max]` without a
/// prior); the best SSD, refined by [`subpixel_offset`], [`triangulate`]d to an inverse depth
/// with the variance of [`observation_variance`].
#[allow(clippy::too_many_lines, clippy::too_many_arguments)]
pub(super) fn observe(
    key: &StereoKeyframe,
    frame: &Plane,
    g: &Geometry,
    x: usize,
    y: usize,
    prior: Option<(f32, f32)>,
    typical_inverse_depth: f32,
    c: &StereoConfig,
) -> Result<Observation, Rejected> {
    let (w, h) = (key.image.width, key.image.height);
    let i = y * w + x;
    let (gx, gy) = key.gradient(i);
    let g2 = gx * gx + gy * gy;
    #[expect(clippy::cast_precision_loss)]
    let (xf, yf) = (x as f32, y as f32);
    let (ex, ey) = g.epipolar_direction(xf, yf);
    let e2 = ex * ex + ey * ey;
    if g2 < c.min_gradient * c.min_gradient || e2 < c.min_epipolar_length_squared {
        return Err(Rejected::NotSearchable);
    }
    let along2 = (gx * ex + gy * ey).powi(2) / e2;
    if along2 < c.min_epipolar_gradient_squared || along2 / g2 < c.min_epipolar_angle_squared {
        return Err(Rejected::NotSearchable);
    }
    let norm = e2.sqrt();
    let (mut ux, mut uy) = (ex / norm, ey / norm);
    #[expect(clippy::cast_precision_loss)]
    let inside_key =
        |px: f32, py: f32| px >= 1.0 && py >= 1.0 && px < (w - 2) as f32 && py < (h - 2) as f32;
    if !inside_key(xf + 2.0 * ux, yf + 2.0 * uy) || !inside_key(xf - 2.0 * ux, yf - 2.0 * uy) {
        return Err(Rejected::OutOfImage);
    }
    // The inverse depths to search; without a prior, all of them, with the map's typical one
    // for the scale check below.
    let (rho_far, rho_mid, mut rho_near) = match prior {
        Some((rho, var)) => {
            let s = var.sqrt();
            (
                (rho - 2.0 * s).max(0.0),
                rho,
                (rho + 2.0 * s).min(c.max_inverse_depth),
            )
        }
        None => (0.0, typical_inverse_depth, c.max_inverse_depth),
    };
    // Moving towards the points, the nearest ones may be behind the frame: stop short of it.
    let a = g.ray(xf, yf);
    if g.t.z < 0.0 {
        rho_near = rho_near.min(-0.9 * a.z / g.t.z);
    }
    if rho_near <= rho_far {
        return Err(Rejected::OutOfImage);
    }
    let far = g.project(xf, yf, rho_far).ok_or(Rejected::OutOfImage)?;
    let near = g.project(xf, yf, rho_near).ok_or(Rejected::OutOfImage)?;
    let (mut dx, mut dy) = (near.0 - far.0, near.1 - far.1);
    let length = (dx * dx + dy * dy).sqrt();
    if length.is_nan() || length <= 1e-4 {
        return Err(Rejected::NotSearchable);
    }
    (dx, dy) = (dx / length, dy / length);
    // The keyframe's step along its line seen in the frame: its direction orders the keyframe
    // samples like the frame's, its length is the frame's sample spacing (LSD's rescale factor,
    // the change of scale between the views).
    let mid = g.project(xf, yf, rho_mid).ok_or(Rejected::OutOfImage)?;
    let step_end = g
        .project(xf + ux, yf + uy, rho_mid)
        .ok_or(Rejected::OutOfImage)?;
    let (sx, sy) = (step_end.0 - mid.0, step_end.1 - mid.1);
    let spacing = (sx * sx + sy * sy).sqrt();
    if !(0.7..=1.4).contains(&spacing) {
        return Err(Rejected::OutOfImage);
    }
    if sx * dx + sy * dy < 0.0 {
        (ux, uy) = (-ux, -uy);
    }
    // The segment inside the frame (with room for the outer samples), cropped to
    // `max_search_pixels` around the prior (from the far end without one) and extended to
    // `min_search_pixels`.
    #[expect(clippy::cast_precision_loss)]
    let (lo, hi) = clip_to_rectangle(
        far,
        (dx, dy),
        length,
        (4.0, 4.0),
        ((frame.width - 5) as f32, (frame.height - 5) as f32),
    )
    .ok_or(Rejected::OutOfImage)?;
    let (mut start, mut span) = (lo, hi - lo);
    if span > c.max_search_pixels {
        let centre = if prior.is_some() {
            (mid.0 - far.0) * dx + (mid.1 - far.1) * dy
        } else {
            lo + 0.5 * c.max_search_pixels
        };
        start = (centre - 0.5 * c.max_search_pixels).clamp(lo, hi - c.max_search_pixels);
        span = c.max_search_pixels;
    }
    if span < c.min_search_pixels {
        start -= 0.5 * (c.min_search_pixels - span);
        span = c.min_search_pixels;
    }
    let key_samples: [f32; 5] = std::array::from_fn(|k| {
        #[expect(clippy::cast_precision_loss)]
        let o = k as f32 - 2.0;
        bilinear(&key.image, xf + o * ux, yf + o * uy)
    });
    // Frame samples every `spacing` pixels from two before the segment to two after.
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let positions = (span / spacing).floor() as usize + 1;
    let origin = (far.0 + start * dx, far.1 + start * dy);
    let (fw, fh) = (frame.width, frame.height);
    #[expect(clippy::cast_precision_loss)]
    let inside_frame =
        |px: f32, py: f32| px >= 1.0 && py >= 1.0 && px < (fw - 2) as f32 && py < (fh - 2) as f32;
    let at = |j: f32| (origin.0 + j * spacing * dx, origin.1 + j * spacing * dy);
    #[expect(clippy::cast_precision_loss)]
    let (first, last) = (at(-2.0), at(positions as f32 + 1.0));
    if !inside_frame(first.0, first.1) || !inside_frame(last.0, last.1) {
        return Err(Rejected::OutOfImage);
    }
    let mut samples = [0.0f32; 40];
    let count = positions + 4;
    if count > samples.len() {
        return Err(Rejected::OutOfImage);
    }
    for (j, s) in samples.iter_mut().take(count).enumerate() {
        #[expect(clippy::cast_precision_loss)]
        let (px, py) = at(j as f32 - 2.0);
        *s = bilinear(frame, px, py);
    }
    let mut ssd = [0.0f32; 36];
    let (mut best, mut best_i) = (f32::INFINITY, 0usize);
    let key_mean = if c.zero_mean {
        key_samples.iter().sum::<f32>() / 5.0
    } else {
        0.0
    };
    for (p, e) in ssd.iter_mut().take(positions).enumerate() {
        let offset = if c.zero_mean {
            samples[p..p + 5].iter().sum::<f32>() / 5.0 - key_mean
        } else {
            0.0
        };
        *e = (0..5)
            .map(|k| (samples[p + k] - offset - key_samples[k]).powi(2))
            .sum();
        if *e < best {
            (best, best_i) = (*e, p);
        }
    }
    let second = (0..positions)
        .filter(|&p| p.abs_diff(best_i) > 1)
        .map(|p| ssd[p])
        .fold(f32::INFINITY, f32::min);
    if best > c.max_ssd || second < c.ambiguity_ratio * best {
        return Err(Rejected::NoMatch);
    }
    let offset = if best_i > 0 && best_i + 1 < positions {
        subpixel_offset(ssd[best_i - 1], ssd[best_i], ssd[best_i + 1])
    } else {
        0.0
    };
    #[expect(clippy::cast_precision_loss)]
    let (mx, my) = at(best_i as f32 + offset);
    let (rho, alpha) = triangulate(g, &a, (mx, my), (dx, dy));
    if !(rho > 0.0 && rho.is_finite() && alpha.is_finite()) {
        return Err(Rejected::NoMatch);
    }
    let grad_along_line: f32 = key_samples
        .windows(2)
        .map(|p| (p[1] - p[0]) * (p[1] - p[0]))
        .sum();
    Ok(Observation {
        inverse_depth: rho,
        variance: observation_variance(alpha, spacing, g2, along2, grad_along_line, c),
    })
}

/// The sub-pixel offset of an SSD minimum `b` between neighbours `a` and `c`: the vertex of the
/// parabola through them (where its gradient is zero), within half a step.
fn subpixel_offset(a: f32, b: f32, c: f32) -> f32 {
    let curvature = a - 2.0 * b + c;
    if curvature > 0.0 {
        (0.5 * (a - c) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// The inverse depth of the keyframe ray `a = R K⁻¹ p` matched at frame pixel `(mx, my)`:
/// `x' = (a_x + ρ t_x) / (a_z + ρ t_z)` solved for `ρ` along the image axis the epipolar line
/// `(dx, dy)` runs closer to, and `α = |∂ρ/∂(pixel along the line)|`.
fn triangulate(
    g: &Geometry,
    a: &Vector3<f32>,
    (mx, my): (f32, f32),
    (dx, dy): (f32, f32),
) -> (f32, f32) {
    let t = &g.t;
    if dx.abs() > dy.abs() {
        let xn = (mx - g.cx) / g.fx;
        let denominator = xn * t.z - t.x;
        let rho = (a.x - xn * a.z) / denominator;
        let d_rho = (a.z * t.x - a.x * t.z) / (denominator * denominator);
        (rho, (d_rho * dx / g.fx).abs())
    } else {
        let yn = (my - g.cy) / g.fy;
        let denominator = yn * t.z - t.y;
        let rho = (a.y - yn * a.z) / denominator;
        let d_rho = (a.z * t.y - a.y * t.z) / (denominator * denominator);
        (rho, (d_rho * dy / g.fy).abs())
    }
}

/// An observation's inverse-depth variance (ALGORITHM.md §4, LSD-SLAM):
///
/// ```text
/// σ_ρ² = α² (c · spacing² + σ_l² ‖g‖² / (g·ê)² + 4 σ_I² / Σ(ΔI along the line)²)
/// ```
///
/// sampling, geometric (the epipolar line's position error seen across the gradient) and
/// photometric (image noise over the gradient along the line) disparity errors.
fn observation_variance(
    alpha: f32,
    spacing: f32,
    gradient2: f32,
    along2: f32,
    grad_along_line: f32,
    c: &StereoConfig,
) -> f32 {
    let photometric = 4.0 * c.photometric_variance / (grad_along_line + 1e-6);
    let geometric = c.epipolar_line_sigma * c.epipolar_line_sigma * gradient2 / along2.max(1e-6);
    let sampling = c.subpixel_error_factor * spacing * spacing;
    alpha * alpha * (sampling + geometric + photometric)
}

/// The part `[lo, hi]` of the segment `origin + s · direction`, `0 ≤ s ≤ length`, inside the
/// rectangle `min`–`max` (Liang–Barsky clipping), if any.
fn clip_to_rectangle(
    origin: (f32, f32),
    direction: (f32, f32),
    length: f32,
    min: (f32, f32),
    max: (f32, f32),
) -> Option<(f32, f32)> {
    let (mut lo, mut hi) = (0.0f32, length);
    for (o, d, a, b) in [
        (origin.0, direction.0, min.0, max.0),
        (origin.1, direction.1, min.1, max.1),
    ] {
        if d.abs() < 1e-9 {
            if o < a || o > b {
                return None;
            }
            continue;
        }
        let (s0, s1) = ((a - o) / d, (b - o) / d);
        lo = lo.max(s0.min(s1));
        hi = hi.min(s0.max(s1));
    }
    (lo <= hi).then_some((lo, hi))
}
