//! Image pyramids: grey levels, their gradients and per-level intrinsics.

use cnnslam_core::Intrinsics;

use crate::plane::Plane;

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
        let (gx, gy) = image.gradients();
        let packed = image
            .data
            .iter()
            .zip(&gx.data)
            .zip(&gy.data)
            .map(|((&i, &x), &y)| [i, x, y, 0.0])
            .collect();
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
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let (ix, iy) = (x as usize, y as usize);
        #[allow(clippy::cast_precision_loss)]
        let (fx, fy) = (x - ix as f32, y - iy as f32);
        let w = self.image.width;
        let i = iy * w + ix;
        // Two slices instead of four indexings: two bounds checks per sample.
        let (top, bottom) = (&self.packed[i..i + 2], &self.packed[i + w..i + w + 2]);
        let (a, b, c, d) = (top[0], top[1], bottom[0], bottom[1]);
        let (wa, wb, wc, wd) = (
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        );
        [
            wa * a[0] + wb * b[0] + wc * c[0] + wd * d[0],
            wa * a[1] + wb * b[1] + wc * c[1] + wd * d[1],
            wa * a[2] + wb * b[2] + wc * c[2] + wd * d[2],
        ]
    }
}

/// Level 0 is the input; level k is 2^k times smaller.
#[derive(Clone, Debug)]
pub struct Pyramid {
    pub levels: Vec<Level>,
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
        Self { levels: out }
    }
}

#[cfg(test)]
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
    }
}
