//! Bringing a network's low-resolution output maps to the keyframe's resolution.

/// `values` (`w`×`h`, row-major) resampled bilinearly to `out_w`×`out_h`, pixel centres aligned
/// (a pixel's centre is at `i + 0.5` at both resolutions; borders repeat).
#[must_use]
pub fn upsample_bilinear(
    values: &[f32],
    w: usize,
    h: usize,
    out_w: usize,
    out_h: usize,
) -> Vec<f32> {
    #[expect(clippy::cast_precision_loss)]
    let axis = |n: usize, out: usize| -> Vec<(usize, usize, f32)> {
        (0..out)
            .map(|i| {
                let s = ((i as f32 + 0.5) * n as f32 / out as f32 - 0.5).clamp(0.0, (n - 1) as f32);
                #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let i0 = s.floor() as usize;
                let i1 = (i0 + 1).min(n - 1);
                (i0, i1, s - i0 as f32)
            })
            .collect()
    };
    if w == 0 || h == 0 {
        return vec![0.0; out_w * out_h];
    }
    let (xs, ys) = (axis(w, out_w), axis(h, out_h));
    // Separably: every source row interpolated along x once, then each output row blended
    // from two of them (the same products in the same order as per pixel, so the same bits,
    // at a fraction of the work).
    let mut rows = Vec::with_capacity(h * out_w);
    for row in values.chunks_exact(w).take(h) {
        rows.extend(
            xs.iter()
                .map(|&(x0, x1, fx)| row[x0] * (1.0 - fx) + row[x1] * fx),
        );
    }
    let mut out = Vec::with_capacity(out_w * out_h);
    for &(y0, y1, fy) in &ys {
        let top = &rows[y0 * out_w..(y0 + 1) * out_w];
        let bottom = &rows[y1 * out_w..(y1 + 1) * out_w];
        out.extend(top.iter().zip(bottom).map(|(t, b)| t * (1.0 - fy) + b * fy));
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

    #[test]
    fn a_ramp_stays_a_ramp_and_constants_stay_constant() {
        // Values at pixel centres x + 0.5 of a 4-wide ramp: v = x + 0.5.
        let ramp: Vec<f32> = (0..4).map(|x| x as f32 + 0.5).collect();
        let up = upsample_bilinear(&ramp, 4, 1, 8, 1);
        // At 8 wide, centre i + 0.5 is at (i + 0.5) / 2 in the source: v = (i + 0.5) / 2 inside,
        // the borders repeat the outer values.
        for (i, v) in up.iter().enumerate() {
            let expected = ((i as f32 + 0.5) / 2.0).clamp(0.5, 3.5);
            assert!((v - expected).abs() < 1e-6, "{i}: {v} vs {expected}");
        }
        // A 2-D field against the per-pixel formula, bit for bit.
        let (w, h, ow, oh) = (5, 3, 13, 8);
        let field: Vec<f32> = (0..w * h)
            .map(|i| ((i * 37) % 11) as f32 * 0.3 - 1.0)
            .collect();
        let up = upsample_bilinear(&field, w, h, ow, oh);
        let source = |i: usize, n: usize, out: usize| {
            let s = ((i as f32 + 0.5) * n as f32 / out as f32 - 0.5).clamp(0.0, (n - 1) as f32);
            let i0 = s.floor() as usize;
            (i0, (i0 + 1).min(n - 1), s - i0 as f32)
        };
        for y in 0..oh {
            let (y0, y1, fy) = source(y, h, oh);
            for x in 0..ow {
                let (x0, x1, fx) = source(x, w, ow);
                let top = field[y0 * w + x0] * (1.0 - fx) + field[y0 * w + x1] * fx;
                let bottom = field[y1 * w + x0] * (1.0 - fx) + field[y1 * w + x1] * fx;
                assert_eq!(
                    up[y * ow + x].to_bits(),
                    (top * (1.0 - fy) + bottom * fy).to_bits()
                );
            }
        }
        let flat = upsample_bilinear(&[2.5; 6], 3, 2, 7, 5);
        assert_eq!(flat.len(), 35);
        assert!(flat.iter().all(|v| (v - 2.5).abs() < 1e-6));
    }
}
