//! Training losses (dissertation §4.3, ALGORITHM.md §7).

use burn::prelude::*;

/// The threshold of [`berhu`] as a share of the batch's largest absolute error (FCRN's 0.2).
pub const BERHU_THRESHOLD_SHARE: f32 = 0.2;

/// The reverse Huber (BerHu) loss, averaged over the pixels where `valid` is 1:
///
/// ```text
/// B(x) = |x|                  for |x| ≤ c
///        (x² + c²) / (2c)     for |x| > c,     c = 0.2 · max |x| over the batch
/// ```
///
/// with `x = prediction − target`: L1 for small errors (which keeps their gradients alive),
/// L2 for large ones (which weighs them more). `c` is treated as a constant, as in FCRN.
#[must_use]
pub fn berhu(prediction: Tensor<4>, target: Tensor<4>, valid: Tensor<4>) -> Tensor<1> {
    let error = (prediction - target) * valid.clone();
    let magnitude = error.clone().abs();
    let c = magnitude.clone().max().detach().into_scalar::<f32>() * BERHU_THRESHOLD_SHARE;
    let count = valid.sum().into_scalar::<f32>().max(1.0);
    if c <= 0.0 {
        return magnitude.sum() / count;
    }
    let quadratic = (error.clone() * error + c * c) / (2.0 * c);
    let small = magnitude.clone().lower_equal_elem(c);
    quadratic.mask_where(small, magnitude).sum() / count
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tensor(values: &[f32], device: &Device) -> Tensor<4> {
        Tensor::from_data(
            TensorData::new(values.to_vec(), [1, 1, 1, values.len()]),
            device,
        )
    }

    #[test]
    fn berhu_value_and_gradient_by_hand() {
        let device = Device::flex().autodiff();
        // Errors 0.1, −0.5, 1.0, 2.0 and one masked pixel: c = 0.2 · 2 = 0.4.
        let prediction = tensor(&[1.1, 0.5, 2.0, 4.0, 9.0], &device).require_grad();
        let target = tensor(&[1.0, 1.0, 1.0, 2.0, 0.0], &device);
        let valid = tensor(&[1.0, 1.0, 1.0, 1.0, 0.0], &device);
        let loss = berhu(prediction.clone(), target, valid);
        // (0.1 + (0.25 + 0.16)/0.8 + (1 + 0.16)/0.8 + (4 + 0.16)/0.8) / 4
        let value = loss.clone().into_scalar::<f32>();
        assert!((value - 1.815_625).abs() < 1e-5, "{value}");
        let grads = loss.backward();
        let g = prediction
            .grad(&grads)
            .expect("gradient")
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        // sign(x)/4 inside c, x/(4c) outside, 0 where masked.
        let expected = [0.25, -0.3125, 0.625, 1.25, 0.0];
        for (a, b) in g.iter().zip(expected) {
            assert!((a - b).abs() < 1e-5, "{g:?}");
        }
    }
}
