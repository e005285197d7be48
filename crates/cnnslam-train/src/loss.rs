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

/// The smallest depth, metres, whose logarithm [`log_gradient_matching`] takes: a prediction
/// or target below it counts as this.
const LOG_DEPTH_FLOOR: f32 = 1e-3;

/// Multi-scale gradient matching of log depth (MegaDepth's scale-invariant gradient loss; not
/// in the dissertation, an option of the trainer):
///
/// ```text
/// R = log d̂ − log d,   L = Σ_s Σ_{pairs at scale s} (|∂x R_s| + |∂y R_s|) / N_s
/// ```
///
/// over horizontally and vertically neighbouring pixels that both have depth (`valid`), at
/// `scales` scales, each taking every second pixel of the one before. A prediction off by one
/// scale factor everywhere costs nothing: it asks for the shape (edges, slopes, which of two
/// surfaces is nearer) that BerHu on metric depth weighs little against the far pixels' errors.
#[must_use]
pub fn log_gradient_matching(
    prediction: Tensor<4>,
    target: Tensor<4>,
    valid: Tensor<4>,
    scales: usize,
) -> Tensor<1> {
    let residual = (prediction.clamp_min(LOG_DEPTH_FLOOR).log()
        - target.clamp_min(LOG_DEPTH_FLOOR).log())
        * valid.clone();
    let (mut r, mut v) = (residual, valid);
    let mut total = Tensor::<1>::zeros([1], &r.device());
    for _ in 0..scales {
        let [_, _, h, w] = r.dims();
        let (across, down) = (neighbour_steps(&r, &v, 3), neighbour_steps(&r, &v, 2));
        let (sum, pairs) = (across.0 + down.0, across.1 + down.1);
        if pairs > 0.0 {
            total = total + sum / pairs;
        }
        if h < 2 && w < 2 {
            break;
        }
        r = r.slice(s![.., .., ..;2, ..;2]);
        v = v.slice(s![.., .., ..;2, ..;2]);
    }
    total
}

/// `Σ |R(i+1) − R(i)|` over the neighbours along dimension `dim` of `r` that both have depth
/// (`v`), and how many such pairs there are: one axis of [`log_gradient_matching`].
fn neighbour_steps(r: &Tensor<4>, v: &Tensor<4>, dim: usize) -> (Tensor<1>, f32) {
    let n = r.dims()[dim];
    if n < 2 {
        return (Tensor::zeros([1], &r.device()), 0.0);
    }
    let ahead = |t: &Tensor<4>| t.clone().narrow(dim, 1, n - 1);
    let behind = |t: &Tensor<4>| t.clone().narrow(dim, 0, n - 1);
    let both = ahead(v) * behind(v);
    let steps = (ahead(r) - behind(r)).abs();
    let pairs = both.clone().sum().into_scalar::<f32>();
    ((steps * both).sum(), pairs)
}

/// Cross-entropy of the class logits (`[n, classes]`), weighted per pixel (FCRN's softmax
/// loss, dissertation §4.3, with class balancing):
///
/// ```text
/// L = −Σ_i w_i log softmax(z_i)[y_i] / Σ_i w_i
/// ```
///
/// `weights` holds `w_i`: the weight of pixel `i`'s class (1 for all, or
/// [`crate::data::median_frequency_weights`]), 0 for a pixel without a class (255 in the
/// data: nothing was rendered there), which then neither counts nor pulls and whose `targets`
/// entry may be any valid class index.
#[must_use]
pub fn masked_cross_entropy(
    logits: Tensor<2>,
    targets: Tensor<1, Int>,
    weights: Tensor<1>,
) -> Tensor<1> {
    let [n, _] = logits.dims();
    let log_p = burn::tensor::activation::log_softmax(logits, 1);
    let picked = log_p.gather(1, targets.reshape([n, 1])).reshape([n]);
    let total = weights.clone().sum().into_scalar::<f32>();
    // A batch without a labelled pixel contributes nothing (and no division by 0).
    -(picked * weights).sum() / if total > 0.0 { total } else { 1.0 }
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

    fn image(values: &[f32], h: usize, w: usize, device: &Device) -> Tensor<4> {
        Tensor::from_data(TensorData::new(values.to_vec(), [1, 1, h, w]), device)
    }

    /// A 2×3 prediction `[[1, 2, 4], [1, 1, 1]]` against depth 1 everywhere: log residuals
    /// `[[0, ln 2, ln 4], [0, 0, 0]]`. Scale 1: horizontal steps ln 2, ln 2, 0, 0 and vertical
    /// ones 0, ln 2, 2 ln 2 over 7 pairs; scale 2 keeps pixels (0, 0) and (0, 2), one step of
    /// 2 ln 2. Without depth at (0, 2) its three pairs drop out: 2 ln 2 over 5 pairs, and
    /// nothing at scale 2. Scaling the prediction changes nothing.
    #[test]
    fn log_gradient_matching_by_hand() {
        let device = Device::flex();
        let prediction = image(&[1.0, 2.0, 4.0, 1.0, 1.0, 1.0], 2, 3, &device);
        let target = image(&[1.0; 6], 2, 3, &device);
        let all = image(&[1.0; 6], 2, 3, &device);
        let ln2 = 2f32.ln();
        let value = |p: Tensor<4>, v: Tensor<4>, scales: usize| {
            log_gradient_matching(p, target.clone(), v, scales).into_scalar::<f32>()
        };
        let one = value(prediction.clone(), all.clone(), 1);
        assert!((one - 5.0 * ln2 / 7.0).abs() < 1e-5, "{one}");
        let two = value(prediction.clone(), all.clone(), 2);
        assert!((two - (5.0 * ln2 / 7.0 + 2.0 * ln2)).abs() < 1e-5, "{two}");
        let hole = image(&[1.0, 1.0, 0.0, 1.0, 1.0, 1.0], 2, 3, &device);
        let holed = value(prediction.clone(), hole, 2);
        assert!((holed - 2.0 * ln2 / 5.0).abs() < 1e-5, "{holed}");
        let scaled = value(prediction * 3.7, all, 2);
        assert!((scaled - two).abs() < 1e-5, "{scaled} against {two}");
    }

    #[test]
    fn cross_entropy_by_hand_without_the_unknown_pixels() {
        let device = Device::flex().autodiff();
        // Two known pixels and one without a class, four classes.
        let values = [
            0.0f32, 1.0, 2.0, 3.0, 1.0, 1.0, 1.0, 1.0, 9.0, -9.0, 4.0, 0.0,
        ];
        let logits: Tensor<2> =
            Tensor::from_data(TensorData::new(values.to_vec(), [3, 4]), &device).require_grad();
        let targets = Tensor::<1, Int>::from_data(TensorData::new(vec![3i64, 0, 1], [3]), &device);
        let known = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0], [3]), &device);
        let loss = masked_cross_entropy(logits.clone(), targets, known);
        // −log softmax: row 0, class 3: log(e⁰+e¹+e²+e³) − 3; row 1, uniform: log 4.
        let row0 = (1.0f32 + 1f32.exp() + 2f32.exp() + 3f32.exp()).ln() - 3.0;
        let expected = (row0 + 4f32.ln()) / 2.0;
        let value = loss.clone().into_scalar::<f32>();
        assert!(
            (value - expected).abs() < 1e-5,
            "{value} against {expected}"
        );
        let grads = loss.backward();
        let g = logits
            .grad(&grads)
            .expect("gradient")
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        // (softmax − one-hot) / 2 on the known rows; nothing on the unknown one.
        assert!((g[4] - (0.25 - 1.0) / 2.0).abs() < 1e-5, "{g:?}");
        assert!((g[5] - 0.125).abs() < 1e-5, "{g:?}");
        assert!(g[8..].iter().all(|&v| v == 0.0), "{g:?}");
    }

    /// Weights 3 on the first pixel's class and 1 on the second's: the loss is their weighted
    /// mean, `(3·ℓ₀ + ℓ₁) / 4`, and the gradient of each row scales with its weight.
    #[test]
    fn class_weighted_cross_entropy_by_hand() {
        let device = Device::flex().autodiff();
        let values = [0.0f32, 1.0, 2.0, 3.0, 1.0, 1.0, 1.0, 1.0];
        let logits: Tensor<2> =
            Tensor::from_data(TensorData::new(values.to_vec(), [2, 4]), &device).require_grad();
        let targets = Tensor::<1, Int>::from_data(TensorData::new(vec![3i64, 0], [2]), &device);
        let weights = Tensor::<1>::from_data(TensorData::new(vec![3.0f32, 1.0], [2]), &device);
        let loss = masked_cross_entropy(logits.clone(), targets, weights);
        let row0 = (1.0f32 + 1f32.exp() + 2f32.exp() + 3f32.exp()).ln() - 3.0;
        let expected = (3.0 * row0 + 4f32.ln()) / 4.0;
        let value = loss.clone().into_scalar::<f32>();
        assert!(
            (value - expected).abs() < 1e-5,
            "{value} against {expected}"
        );
        let g = logits
            .grad(&loss.backward())
            .expect("gradient")
            .into_data()
            .try_to_vec::<f32>()
            .expect("f32");
        // Row 1 (uniform softmax, class 0): (0.25 − 1) / 4 and 0.25 / 4.
        assert!((g[4] - (0.25 - 1.0) / 4.0).abs() < 1e-5, "{g:?}");
        assert!((g[5] - 0.0625).abs() < 1e-5, "{g:?}");
        // Row 0, class 3: 3 · (softmax₃ − 1) / 4.
        let p3 = 3f32.exp() / (1.0 + 1f32.exp() + 2f32.exp() + 3f32.exp());
        assert!((g[3] - 3.0 * (p3 - 1.0) / 4.0).abs() < 1e-5, "{g:?}");
    }

    #[test]
    fn cross_entropy_with_every_class_known_is_burns() {
        let device = Device::flex();
        let values: Vec<f32> = (0..20).map(|i| ((i * 7) % 11) as f32 * 0.3 - 1.0).collect();
        let logits: Tensor<2> = Tensor::from_data(TensorData::new(values, [5, 4]), &device);
        let targets =
            Tensor::<1, Int>::from_data(TensorData::new(vec![0i64, 3, 2, 1, 3], [5]), &device);
        let known = Tensor::<1>::ones([5], &device);
        let ours =
            masked_cross_entropy(logits.clone(), targets.clone(), known).into_scalar::<f32>();
        let burns = burn::nn::loss::CrossEntropyLossConfig::new()
            .init(&device)
            .forward(logits, targets)
            .into_scalar::<f32>();
        assert!((ours - burns).abs() < 1e-6, "{ours} against {burns}");
    }
}
