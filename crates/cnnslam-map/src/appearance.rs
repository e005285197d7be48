//! A compact global descriptor of an image for finding keyframes by appearance: PTAM's
//! relocaliser's small blurry image. The pyramid level about 40 pixels wide, blurred, zero
//! mean, unit norm; two images that show the same view from nearby poses correlate near 1,
//! unrelated ones near 0. As PTAM aligns its small images to get the rotation between them,
//! two thumbnails are compared at the best of small shifts (up to a fifth of the width): a
//! place seen again turned by up to about 15° still matches, and the shift is the rotation's
//! first guess.

use cnnslam_core::Pose;
use cnnslam_tracking::{Plane, Pyramid};
use nalgebra::{Translation3, UnitQuaternion, Vector3};

use crate::keyframe::Keyframe;

/// The width the thumbnail is taken at (the pyramid level closest to it).
const WIDTH: usize = 40;

/// The largest shift tried when two thumbnails are compared, as a share of the width and the
/// height (8 pixels of 40: about 15° of a 60° field of view). On the `revisit` render the
/// start seen again 9–11° off correlates 0.60–0.70 unshifted and 0.96–0.97 at this reach
/// (0.89 at a tenth), above every keyframe of elsewhere in the room (at most 0.88).
const MAX_SHIFT_FRACTION: f64 = 0.2;

/// A small blurred image, zero mean and unit norm.
#[derive(Clone, Debug, PartialEq)]
pub struct Thumbnail {
    pub width: usize,
    pub height: usize,
    pub values: Vec<f32>,
    /// The focal lengths of its pyramid level in pixels `(fx, fy)`, which turn a shift into
    /// a rotation.
    pub focal: (f64, f64),
}

/// How two thumbnails match: their normalised cross-correlation where they overlap at the
/// best shift, and that shift in thumbnail pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbnailMatch {
    pub similarity: f32,
    /// `s` such that `self(x + s) ≈ other(x)` ([`Thumbnail::best_match`]).
    pub shift: (i32, i32),
}

impl Thumbnail {
    /// The thumbnail of `pyramid` (of its level closest to 40 pixels wide).
    #[must_use]
    pub fn of(pyramid: &Pyramid) -> Option<Self> {
        let level = pyramid
            .levels
            .iter()
            .min_by_key(|l| l.image.width.abs_diff(WIDTH))?;
        let k = &level.intrinsics;
        Some(Self::from_plane(&level.image, (k.fx, k.fy)))
    }

    /// `image` blurred by a 3 × 3 box (twice: nearly a Gaussian of σ 1.2 pixels, so that a
    /// shift of a pixel or two changes little), then made zero mean and unit norm; `focal`
    /// is the plane's `(fx, fy)` in pixels.
    #[must_use]
    pub fn from_plane(image: &Plane, focal: (f64, f64)) -> Self {
        let (w, h) = (image.width, image.height);
        let mut values = box_blur(&box_blur(&image.data, w, h), w, h);
        #[expect(clippy::cast_precision_loss)]
        let mean = values.iter().sum::<f32>() / values.len().max(1) as f32;
        values.iter_mut().for_each(|v| *v -= mean);
        let norm = values.iter().map(|v| v * v).sum::<f32>().sqrt();
        if norm > 1e-6 {
            values.iter_mut().for_each(|v| *v /= norm);
        }
        Self {
            width: w,
            height: h,
            values,
            focal,
        }
    }

    /// Normalised cross-correlation with `other` (−1 to 1; 0 when the sizes differ or an image
    /// is flat), without a shift.
    #[must_use]
    pub fn similarity(&self, other: &Self) -> f32 {
        self.correlation_at(other, (0, 0))
    }

    /// The best normalised cross-correlation with `other` over shifts of up to a fifth of the
    /// width and height, each over the part where the two overlap (taken zero mean and unit
    /// norm again); the unshifted one wins ties. A similarity of 0 when the sizes differ.
    #[must_use]
    pub fn best_match(&self, other: &Self) -> ThumbnailMatch {
        let reach = |n: usize| {
            #[expect(clippy::cast_possible_truncation, clippy::cast_precision_loss)]
            let r = (n as f64 * MAX_SHIFT_FRACTION).round() as i32;
            r.max(1)
        };
        let (rx, ry) = (reach(self.width), reach(self.height));
        let mut best = ThumbnailMatch {
            similarity: self.similarity(other),
            shift: (0, 0),
        };
        for dy in -ry..=ry {
            for dx in (-rx..=rx).filter(|&dx| (dx, dy) != (0, 0)) {
                let similarity = self.correlation_at(other, (dx, dy));
                if similarity > best.similarity {
                    best = ThumbnailMatch {
                        similarity,
                        shift: (dx, dy),
                    };
                }
            }
        }
        best
    }

    /// The rotation `self_from_other` that a match's `shift` stands for: the direction `other`
    /// sees at its centre is where `self` sees its centre moved by the shift (the smallest
    /// such rotation, no roll about the axis), as a pose turned about the camera centre.
    #[must_use]
    pub fn rotation_for(&self, shift: (i32, i32)) -> Pose {
        let (fx, fy) = self.focal;
        let seen = Vector3::new(f64::from(shift.0) / fx, f64::from(shift.1) / fy, 1.0);
        let rotation = UnitQuaternion::rotation_between(&Vector3::z(), &seen)
            .unwrap_or_else(UnitQuaternion::identity);
        Pose::from_parts(Translation3::identity(), rotation)
    }

    /// The normalised cross-correlation of `self(x + shift)` with `other(x)` over the pixels
    /// where both exist.
    fn correlation_at(&self, other: &Self, shift: (i32, i32)) -> f32 {
        if (self.width, self.height) != (other.width, other.height) {
            return 0.0;
        }
        let (w, h) = (self.width, self.height);
        let span = |n: usize, d: i32| {
            let d = d.unsigned_abs() as usize;
            (d < n).then(|| n - d)
        };
        let (Some(cols), Some(rows)) = (span(w, shift.0), span(h, shift.1)) else {
            return 0.0;
        };
        // The overlap's first column (row) in `self` and in `other`.
        let first = |d: i32| {
            let d_abs = d.unsigned_abs() as usize;
            if d >= 0 {
                (d_abs, 0)
            } else {
                (0, d_abs)
            }
        };
        let ((sx, ox), (sy, oy)) = (first(shift.0), first(shift.1));
        let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0_f64, 0.0, 0.0, 0.0, 0.0);
        for y in 0..rows {
            let a = &self.values[(sy + y) * w + sx..][..cols];
            let b = &other.values[(oy + y) * w + ox..][..cols];
            for (&a, &b) in a.iter().zip(b) {
                let (a, b) = (f64::from(a), f64::from(b));
                sa += a;
                sb += b;
                saa += a * a;
                sbb += b * b;
                sab += a * b;
            }
        }
        #[expect(clippy::cast_precision_loss)]
        let n = (rows * cols) as f64;
        let var_a = saa - sa * sa / n;
        let var_b = sbb - sb * sb / n;
        if var_a <= 1e-12 || var_b <= 1e-12 {
            return 0.0;
        }
        #[expect(clippy::cast_possible_truncation)]
        let r = ((sab - sa * sb / n) / (var_a * var_b).sqrt()).clamp(-1.0, 1.0) as f32;
        r
    }
}

/// `keyframes` that have a thumbnail, with how they match `thumbnail` (each keyframe's
/// thumbnail as `self` of [`Thumbnail::best_match`], so the shift's rotation is
/// `keyframe_from_image`), most alike first (equal ones by id).
pub fn most_alike<'a>(
    thumbnail: &Thumbnail,
    keyframes: impl IntoIterator<Item = &'a Keyframe>,
) -> Vec<(ThumbnailMatch, usize)> {
    let mut alike: Vec<(ThumbnailMatch, usize)> = keyframes
        .into_iter()
        .filter_map(|k| Some((k.thumbnail.as_ref()?.best_match(thumbnail), k.id)))
        .collect();
    alike.sort_by(|a, b| {
        b.0.similarity
            .total_cmp(&a.0.similarity)
            .then(a.1.cmp(&b.1))
    });
    alike
}

/// The mean of each pixel's 3 × 3 neighbourhood (clamped at the borders).
fn box_blur(data: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut out = vec![0.0; data.len()];
    for y in 0..h {
        for x in 0..w {
            let (mut sum, mut n) = (0.0, 0.0);
            for yy in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for xx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    sum += data[yy * w + xx];
                    n += 1.0;
                }
            }
            out[y * w + x] = sum / n;
        }
    }
    out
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

    fn plane(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Plane {
        let mut p = Plane::new(w, h);
        for y in 0..h {
            for x in 0..w {
                p.data[y * w + x] = f(x, y);
            }
        }
        p
    }

    #[test]
    fn similar_views_score_high_and_unrelated_ones_low() {
        let scene = |x: f32, y: f32| 100.0 + 50.0 * (0.3 * x).sin() * (0.2 * y).cos() + 2.0 * x;
        let a = Thumbnail::from_plane(&plane(40, 30, |x, y| scene(x as f32, y as f32)), F);
        // The same scene a pixel to the side and a little brighter.
        let b = Thumbnail::from_plane(
            &plane(40, 30, |x, y| 10.0 + scene(x as f32 + 1.0, y as f32)),
            F,
        );
        let other = Thumbnail::from_plane(
            &plane(40, 30, |_, y| {
                100.0 + 50.0 * (0.9 * y as f32).sin() - 3.0 * y as f32
            }),
            F,
        );
        assert!((a.similarity(&a) - 1.0).abs() < 1e-5);
        assert!(a.similarity(&b) > 0.9, "{}", a.similarity(&b));
        assert!(a.similarity(&other).abs() < 0.5, "{}", a.similarity(&other));
        let flat = Thumbnail::from_plane(&plane(40, 30, |_, _| 7.0), F);
        assert_eq!(a.similarity(&flat), 0.0);
        assert_eq!(a.best_match(&flat).similarity, 0.0);
        let smaller = Thumbnail::from_plane(&plane(20, 15, |x, y| scene(x as f32, y as f32)), F);
        assert_eq!(a.best_match(&smaller).similarity, 0.0);
    }

    /// The focal lengths of a 40 × 30 thumbnail of a camera with a 60° horizontal field of view.
    const F: (f64, f64) = (34.64, 34.64);

    #[test]
    fn a_shifted_view_matches_at_its_shift_and_the_shift_is_the_rotation() {
        let scene = |x: f32, y: f32| {
            100.0 + 40.0 * (0.35 * x).sin() * (0.25 * y + 0.1 * x).cos() + 30.0 * (0.13 * y).sin()
        };
        let a = Thumbnail::from_plane(&plane(40, 30, |x, y| scene(x as f32, y as f32)), F);
        // What `a` sees 3 pixels right and 2 down, `b` sees at the pixel itself.
        let b = Thumbnail::from_plane(
            &plane(40, 30, |x, y| scene(x as f32 + 3.0, y as f32 + 2.0)),
            F,
        );
        let unshifted = a.similarity(&b);
        let m = a.best_match(&b);
        assert_eq!(m.shift, (3, 2), "{m:?}");
        assert!(m.similarity > 0.98, "{m:?}");
        assert!(unshifted < m.similarity - 0.2, "{unshifted} {m:?}");
        // The other way round, the opposite shift.
        assert_eq!(b.best_match(&a).shift, (-3, -2));
        // A view identical to itself at no shift, however flat its overlaps elsewhere.
        assert_eq!(a.best_match(&a).shift, (0, 0));
        // Shifts beyond a fifth of the size are not tried.
        let far = Thumbnail::from_plane(&plane(40, 30, |x, y| scene(x as f32 + 12.0, y as f32)), F);
        assert!(a.best_match(&far).shift.0 <= 8);

        // The rotation: `b`'s centre ray lands 3 and 2 pixels off `a`'s centre.
        let r = a.rotation_for(m.shift);
        let ray = r * nalgebra::Vector3::z();
        assert!((ray.x / ray.z * F.0 - 3.0).abs() < 1e-9, "{ray}");
        assert!((ray.y / ray.z * F.1 - 2.0).abs() < 1e-9, "{ray}");
        let expected = ((3.0_f64 / F.0).powi(2) + (2.0_f64 / F.1).powi(2))
            .sqrt()
            .atan();
        assert!((r.rotation.angle() - expected).abs() < 1e-9);
        assert_eq!(r.translation.vector, Vector3::zeros());
        assert_eq!(a.rotation_for((0, 0)), Pose::identity());
    }
}
