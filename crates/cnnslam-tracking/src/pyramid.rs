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
            let (gx, gy) = current.gradients();
            out.push(Level {
                image: current.clone(),
                gx,
                gy,
                intrinsics,
            });
            if current.width < 8 || current.height < 8 {
                break;
            }
        }
        Self { levels: out }
    }
}
