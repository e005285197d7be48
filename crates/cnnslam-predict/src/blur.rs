//! Gaussian-like blurs for the degraded ground truth: three box passes per axis.

/// Box blur of radius `r` along rows then columns, in place; borders average what exists.
fn box_blur(data: &mut [f32], w: usize, h: usize, r: usize, scratch: &mut Vec<f32>) {
    if r == 0 {
        return;
    }
    scratch.resize(w.max(h), 0.0);
    for line in data.chunks_exact_mut(w) {
        blur_line(line, 1, w, r, scratch);
    }
    for x in 0..w {
        blur_line(&mut data[x..], w, h, r, scratch);
    }
}

/// Blurs `n` values spaced `stride` apart starting at `data[0]` with a running sum.
fn blur_line(data: &mut [f32], stride: usize, n: usize, r: usize, scratch: &mut [f32]) {
    for i in 0..n {
        scratch[i] = data[i * stride];
    }
    let mut sum: f32 = scratch[..=r.min(n - 1)].iter().sum();
    let mut count = r.min(n - 1) + 1;
    for i in 0..n {
        #[expect(clippy::cast_precision_loss)]
        let mean = sum / count as f32;
        data[i * stride] = mean;
        if i + r + 1 < n {
            sum += scratch[i + r + 1];
            count += 1;
        }
        if i >= r {
            sum -= scratch[i - r];
            count -= 1;
        }
    }
}

/// Approximately Gaussian blur of standard deviation `sigma` pixels: three box passes whose
/// widths (the two odd widths around the ideal one, in the mix that matches the variance) sum
/// to the variance `σ²` (each box of width `b` adds `(b² − 1) / 12`).
pub fn gaussian_blur(data: &mut [f32], w: usize, h: usize, sigma: f32) {
    if sigma <= 0.0 || w == 0 || h == 0 {
        return;
    }
    let passes = 3.0f32;
    let ideal = (12.0 * sigma * sigma / passes + 1.0).sqrt();
    #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let mut lower = ideal.floor() as usize;
    if lower & 1 == 0 {
        lower = lower.saturating_sub(1).max(1);
    }
    #[expect(clippy::cast_precision_loss)]
    let wl = lower as f32;
    // Passes with the lower width, so that the variances add up to σ².
    let m = ((12.0 * sigma * sigma - passes * wl * wl - 4.0 * passes * wl - 3.0 * passes)
        / (-4.0 * wl - 4.0))
        .round();
    let mut scratch = Vec::new();
    for pass in 0..3 {
        #[expect(clippy::cast_precision_loss)]
        let width = if (pass as f32) < m { lower } else { lower + 2 };
        box_blur(data, w, h, width / 2, &mut scratch);
    }
}

/// Blur that ignores invalid (0) values: blur of `value · valid` over blur of `valid`; pixels
/// with no valid value nearby get `fallback`.
pub fn blur_valid(data: &[f32], w: usize, h: usize, sigma: f32, fallback: f32) -> Vec<f32> {
    let mut weighted: Vec<f32> = data.to_vec();
    let mut mask: Vec<f32> = data
        .iter()
        .map(|&v| if v > 0.0 { 1.0 } else { 0.0 })
        .collect();
    gaussian_blur(&mut weighted, w, h, sigma);
    gaussian_blur(&mut mask, w, h, sigma);
    weighted
        .iter()
        .zip(&mask)
        .map(|(&v, &m)| if m > 1e-3 { v / m } else { fallback })
        .collect()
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

    #[test]
    fn blur_keeps_constants_and_spreads_a_spike() {
        let mut flat = vec![3.0; 30 * 20];
        gaussian_blur(&mut flat, 30, 20, 2.0);
        assert!(flat.iter().all(|&v| (v - 3.0).abs() < 1e-5));
        let mut spike = vec![0.0; 31 * 31];
        spike[15 * 31 + 15] = 1.0;
        gaussian_blur(&mut spike, 31, 31, 2.0);
        let total: f32 = spike.iter().sum();
        assert!((total - 1.0).abs() < 1e-4, "mass kept: {total}");
        // The spread along a row matches σ = 2 (variance 4) to within the box approximation.
        let row = &spike[15 * 31..16 * 31];
        let mass: f32 = row.iter().sum();
        let var: f32 = row
            .iter()
            .enumerate()
            .map(|(x, &v)| (x as f32 - 15.0).powi(2) * v)
            .sum::<f32>()
            / mass;
        assert!((var - 4.0).abs() < 0.7, "variance {var}");
    }

    #[test]
    fn invalid_values_do_not_drag_the_blur_to_zero() {
        let mut d = vec![2.0; 20 * 20];
        for v in d.iter_mut().step_by(3) {
            *v = 0.0;
        }
        let b = blur_valid(&d, 20, 20, 3.0, 1.0);
        assert!(b.iter().all(|&v| (v - 2.0).abs() < 1e-4));
        assert!(blur_valid(&[0.0; 4], 2, 2, 1.0, 7.0)
            .iter()
            .all(|&v| v == 7.0));
    }
}
