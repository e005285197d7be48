//! A compact global descriptor of an image for finding keyframes by appearance: PTAM's
//! relocaliser's small blurry image. The pyramid level about 40 pixels wide, blurred, zero
//! mean, unit norm; two images that show the same view from nearby poses have a dot product
//! near 1, unrelated ones near 0.

use cnnslam_tracking::{Plane, Pyramid};

use crate::keyframe::Keyframe;

/// The width the thumbnail is taken at (the pyramid level closest to it).
const WIDTH: usize = 40;

/// A small blurred image, zero mean and unit norm.
#[derive(Clone, Debug, PartialEq)]
pub struct Thumbnail {
    pub width: usize,
    pub height: usize,
    pub values: Vec<f32>,
}

impl Thumbnail {
    /// The thumbnail of `pyramid` (of its level closest to 40 pixels wide).
    #[must_use]
    pub fn of(pyramid: &Pyramid) -> Option<Self> {
        let level = pyramid
            .levels
            .iter()
            .min_by_key(|l| l.image.width.abs_diff(WIDTH))?;
        Some(Self::from_plane(&level.image))
    }

    /// `image` blurred by a 3 × 3 box (twice: nearly a Gaussian of σ 1.2 pixels, so that a
    /// shift of a pixel or two changes little), then made zero mean and unit norm.
    #[must_use]
    pub fn from_plane(image: &Plane) -> Self {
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
        }
    }

    /// Normalised cross-correlation with `other` (−1 to 1; 0 when the sizes differ or an image
    /// is flat).
    #[must_use]
    pub fn similarity(&self, other: &Self) -> f32 {
        if (self.width, self.height) != (other.width, other.height) {
            return 0.0;
        }
        self.values
            .iter()
            .zip(&other.values)
            .map(|(a, b)| a * b)
            .sum()
    }
}

/// `keyframes` that have a thumbnail, with how much they look like `thumbnail`, most alike first
/// (equal ones by id): `(similarity, id)`.
pub fn most_alike<'a>(
    thumbnail: &Thumbnail,
    keyframes: impl IntoIterator<Item = &'a Keyframe>,
) -> Vec<(f32, usize)> {
    let mut alike: Vec<(f32, usize)> = keyframes
        .into_iter()
        .filter_map(|k| Some((k.thumbnail.as_ref()?.similarity(thumbnail), k.id)))
        .collect();
    alike.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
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
        let a = Thumbnail::from_plane(&plane(40, 30, |x, y| scene(x as f32, y as f32)));
        // The same scene a pixel to the side and a little brighter.
        let b = Thumbnail::from_plane(&plane(40, 30, |x, y| {
            10.0 + scene(x as f32 + 1.0, y as f32)
        }));
        let other = Thumbnail::from_plane(&plane(40, 30, |_, y| {
            100.0 + 50.0 * (0.9 * y as f32).sin() - 3.0 * y as f32
        }));
        assert!((a.similarity(&a) - 1.0).abs() < 1e-5);
        assert!(a.similarity(&b) > 0.9, "{}", a.similarity(&b));
        assert!(a.similarity(&other).abs() < 0.5, "{}", a.similarity(&other));
        let flat = Thumbnail::from_plane(&plane(40, 30, |_, _| 7.0));
        assert_eq!(a.similarity(&flat), 0.0);
    }
}
