//! Image pyramids: grey levels, their gradients and per-level intrinsics.

use cnnslam_core::Intrinsics;

use crate::plane::Plane;

/// One level: image, gradients, and the intrinsics of that resolution.
#[derive(Clone, Debug)]
pub struct Level {
    pub image: Plane,
    pub gx: Plane,
    pub gy: Plane,
    pub intrinsics: Intrinsics,
    /// `[I, ∂I/∂x, ∂I/∂y, 0]` per pixel, interleaved so that the tracker's three bilinear
    /// look-ups touch one cache line per corner instead of three.
    packed: Vec<[f32; 4]>,
}

impl Level {
    fn new(image: Plane, intrinsics: Intrinsics) -> Self {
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
            gx,
            gy,
            intrinsics,
            packed,
        }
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
        let (a, b, c, d) = (
            self.packed[i],
            self.packed[i + 1],
            self.packed[i + w],
            self.packed[i + w + 1],
        );
        let (wa, wb, wc, wd) = (
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        );
        [0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k] + wd * d[k])
    }
}

/// Level 0 is the input; level k is 2^k times smaller.
#[derive(Clone, Debug)]
pub struct Pyramid {
    pub levels: Vec<Level>,
}

impl Pyramid {
    /// Builds `levels` levels (at least 1) from a grey image with intrinsics `k`.
    #[must_use]
    pub fn new(image: Plane, k: &Intrinsics, levels: usize) -> Self {
        let mut out = Vec::with_capacity(levels.max(1));
        let mut current = image;
        let mut intrinsics = *k;
        for l in 0..levels.max(1) {
            if l > 0 {
                current = current.downsample();
                intrinsics = intrinsics.resized(
                    u32::try_from(current.width).unwrap_or(1),
                    u32::try_from(current.height).unwrap_or(1),
                );
            }
            out.push(Level::new(current.clone(), intrinsics));
            if current.width < 8 || current.height < 8 {
                break;
            }
        }
        Self { levels: out }
    }
}
