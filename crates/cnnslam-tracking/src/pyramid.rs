//! Image pyramids: grey levels, their gradients and per-level intrinsics.

use std::sync::Arc;

use cnnslam_core::Intrinsics;

use crate::plane::Plane;
use crate::shutter::ShutterMotion;

/// One level: image, gradients, and the intrinsics of that resolution.
#[derive(Clone, Debug)]
pub struct Level {
    pub image: Plane,
    pub intrinsics: Intrinsics,
    /// `[I, ∂I/∂x, ∂I/∂y, 0]` per pixel, interleaved so that the tracker's three bilinear
    /// look-ups touch one cache line per corner instead of three.
    packed: Vec<[f32; 4]>,
}

impl Level {
    fn new(image: Plane, intrinsics: Intrinsics, detailed: bool) -> Self {
        if !detailed {
            return Self {
                image,
                intrinsics,
                packed: Vec::new(),
            };
        }
        let packed = packed_with_gradients(&image);
        Self {
            image,
            intrinsics,
            packed,
        }
    }

    /// The central-difference gradient `(∂I/∂x, ∂I/∂y)` at pixel index `i` (row-major); only on
    /// detailed levels.
    #[must_use]
    pub fn gradient(&self, i: usize) -> (f32, f32) {
        let [_, gx, gy, _] = self.packed[i];
        (gx, gy)
    }

    /// Whether gradients were computed for this level (see [`Pyramid::with_detail`]).
    #[must_use]
    pub fn is_detailed(&self) -> bool {
        !self.packed.is_empty()
    }

    /// Intensity and gradient at `(x, y)` by bilinear interpolation; the caller keeps
    /// `0 ≤ x < width − 1` and `0 ≤ y < height − 1`.
    #[inline]
    #[must_use]
    pub fn sample(&self, x: f32, y: f32) -> [f32; 3] {
        let (index, weights) = self.bilinear(x, y);
        let [i, gx, gy, _] = self.blend(index, weights);
        [i, gx, gy]
    }

    /// The top-left pixel index and the four corner weights (top-left, top-right, bottom-left,
    /// bottom-right) of a bilinear look-up at `(x, y)`; split from [`Level::blend`] so that the
    /// tracker can compute them for many points at once, as vector arithmetic.
    #[inline]
    #[must_use]
    pub fn bilinear(&self, x: f32, y: f32) -> (usize, [f32; 4]) {
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let (ix, iy) = (x as usize, y as usize);
        #[expect(clippy::cast_precision_loss)]
        let (fx, fy) = (x - ix as f32, y - iy as f32);
        let weights = [
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        ];
        (iy * self.image.width + ix, weights)
    }

    /// `[I, ∂I/∂x, ∂I/∂y, 0]` blended from the 2×2 block at `index` with `weights` (see
    /// [`Level::bilinear`]).
    #[inline]
    #[must_use]
    pub fn blend(&self, index: usize, weights: [f32; 4]) -> [f32; 4] {
        let w = self.image.width;
        // Two slices instead of four indexings: two bounds checks per look-up.
        let (top, bottom) = (
            &self.packed[index..index + 2],
            &self.packed[index + w..index + w + 2],
        );
        let mut out = [0.0f32; 4];
        // All four channels, the padding included: one 4-wide vector operation per corner.
        for ch in 0..4 {
            out[ch] = weights[0] * top[0][ch]
                + weights[1] * top[1][ch]
                + weights[2] * bottom[0][ch]
                + weights[3] * bottom[1][ch];
        }
        out
    }
}

/// `[I, ∂I/∂x, ∂I/∂y, 0]` per pixel, gradients by central differences `(I(x+1) − I(x−1)) / 2`
/// and zero on the border.
fn packed_with_gradients(image: &Plane) -> Vec<[f32; 4]> {
    let (w, h) = (image.width, image.height);
    let mut packed: Vec<[f32; 4]> = image.data.iter().map(|&i| [i, 0.0, 0.0, 0.0]).collect();
    if w < 3 || h < 3 {
        return packed;
    }
    for y in 1..h - 1 {
        let (above, row, below) = (
            &image.data[(y - 1) * w..y * w],
            &image.data[y * w..(y + 1) * w],
            &image.data[(y + 1) * w..(y + 2) * w],
        );
        let out = &mut packed[y * w + 1..(y + 1) * w - 1];
        for (x, p) in out.iter_mut().enumerate() {
            // `x` is one left of the pixel, so `row[x]` and `row[x + 2]` are its neighbours.
            p[1] = 0.5 * (row[x + 2] - row[x]);
            p[2] = 0.5 * (below[x + 1] - above[x + 1]);
        }
    }
    packed
}

/// Level 0 is the input; level k is 2^k times smaller.
#[derive(Clone, Debug)]
pub struct Pyramid {
    /// Shared, so that a copy with another [`Pyramid::shutter`] (the same frame tracked
    /// against another keyframe) costs nothing.
    pub levels: Arc<[Level]>,
    /// How the camera moved while the image's rows were read out, when tracking is to take a
    /// rolling shutter into account (none: one pose for the whole image).
    pub shutter: Option<ShutterMotion>,
}

impl Pyramid {
    /// Builds `levels` levels (at least 1) from a grey image with intrinsics `k`, all with
    /// gradients.
    #[must_use]
    pub fn new(image: Plane, k: &Intrinsics, levels: usize) -> Self {
        Self::with_detail(image, k, levels, usize::MAX)
    }

    /// As [`Pyramid::new`], but levels wider than `detail_width` get no gradients: the tracker
    /// never looks at them, and at 640×480 they would cost more than all the others together.
    #[must_use]
    pub fn with_detail(image: Plane, k: &Intrinsics, levels: usize, detail_width: usize) -> Self {
        let mut out: Vec<Level> = Vec::with_capacity(levels.max(1));
        let mut intrinsics = *k;
        let mut next = Some(image);
        while let Some(current) = next.take() {
            let small = current.width < 8 || current.height < 8;
            let coarser = (out.len() + 1 < levels.max(1) && !small).then(|| current.downsample());
            let detailed = current.width <= detail_width;
            out.push(Level::new(current, intrinsics, detailed));
            if let Some(c) = coarser {
                intrinsics = intrinsics.resized(
                    u32::try_from(c.width).unwrap_or(1),
                    u32::try_from(c.height).unwrap_or(1),
                );
                next = Some(c);
            }
        }
        Self {
            levels: out.into(),
            shutter: None,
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

    /// On a linear ramp, bilinear samples of intensity and gradient are exact.
    #[test]
    fn sample_is_exact_on_a_linear_ramp() {
        let mut p = Plane::new(8, 6);
        for y in 0..6 {
            for x in 0..8 {
                p.data[y * 8 + x] = 3.0 * x as f32 - 2.0 * y as f32 + 10.0;
            }
        }
        let k = Intrinsics {
            fx: 10.0,
            fy: 10.0,
            cx: 3.5,
            cy: 2.5,
            width: 8,
            height: 6,
        };
        let level = &Pyramid::new(p, &k, 1).levels[0];
        let [i, gx, gy] = level.sample(2.25, 3.5);
        assert!((i - (3.0 * 2.25 - 2.0 * 3.5 + 10.0)).abs() < 1e-5);
        assert!((gx - 3.0).abs() < 1e-5 && (gy + 2.0).abs() < 1e-5);
        assert_eq!(level.gradient(3 * 8 + 3), (3.0, -2.0));
        assert_eq!(level.gradient(3 * 8), (0.0, 0.0));
        assert_eq!(level.gradient(5 * 8 + 7), (0.0, 0.0));
    }
}
