//! FCRN's up-projection (Laina et al., 3DV 2016; dissertation §4.2, ALGORITHM.md §7).
//!
//! Doubling the resolution by unpooling (each value to the top-left of a 2×2 block of zeros)
//! and then convolving with a 5×5 kernel wastes three quarters of the multiplications on those
//! zeros. Depending on where an output pixel lies in its 2×2 block, only a 3×3, 3×2, 2×3 or 2×2
//! subset of the kernel meets non-zero inputs, so the same result comes from four small
//! convolutions of the low-resolution input whose outputs are interleaved: the *fast*
//! up-convolution, [`FastUpConv`]. [`UpProjection`] is the residual block built from two of
//! them.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{PaddingConfig2d, Relu};
use burn::prelude::*;

/// Unpooling followed by a 5×5 convolution, computed as four small convolutions on the input.
///
/// For an output pixel `(2i + r, 2j + s)` the 5×5 kernel `K` (taps −2…2) meets non-zero
/// unpooled inputs only at even offsets from its row and column, so the output is
/// `Σ_mn k_rs[m, n] · x[i − (1 − r) + m, j − (1 − s) + n]` with `k_rs[m, n] = K[2m + r, 2n + s]`:
/// 3 taps along an axis where the position is even, 2 where it is odd.
#[derive(Module, Debug)]
pub struct FastUpConv {
    /// Even row, even column: 3×3 of the kernel's even taps.
    pub even_even: Conv2d,
    /// Even row, odd column: 3×2.
    pub even_odd: Conv2d,
    /// Odd row, even column: 2×3.
    pub odd_even: Conv2d,
    /// Odd row, odd column: 2×2.
    pub odd_odd: Conv2d,
}

impl FastUpConv {
    /// `channels[0]` in, `channels[1]` out, no bias (a batch norm usually follows).
    #[must_use]
    pub fn new(channels: [usize; 2], device: &Device) -> Self {
        // Padding (top, left, bottom, right): a 3-tap axis reaches one pixel back and one
        // forward, a 2-tap axis the pixel itself and the next.
        let conv = |kernel: [usize; 2], padding: (usize, usize, usize, usize)| {
            Conv2dConfig::new(channels, kernel)
                .with_padding(PaddingConfig2d::Explicit(
                    padding.0, padding.1, padding.2, padding.3,
                ))
                .with_bias(false)
                .init(device)
        };
        Self {
            even_even: conv([3, 3], (1, 1, 1, 1)),
            even_odd: conv([3, 2], (1, 0, 1, 1)),
            odd_even: conv([2, 3], (0, 1, 1, 1)),
            odd_odd: conv([2, 2], (0, 0, 1, 1)),
        }
    }

    /// `[batch, channels, h, w]` → `[batch, channels_out, 2h, 2w]`.
    #[must_use]
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        interleave(
            self.even_even.forward(x.clone()),
            self.even_odd.forward(x.clone()),
            self.odd_even.forward(x.clone()),
            self.odd_odd.forward(x),
        )
    }
}

/// Puts four `[b, c, h, w]` maps into one `[b, c, 2h, 2w]`: `out[2i + r, 2j + s]` is map `rs`'s
/// `[i, j]`.
#[must_use]
pub fn interleave(
    even_even: Tensor<4>,
    even_odd: Tensor<4>,
    odd_even: Tensor<4>,
    odd_odd: Tensor<4>,
) -> Tensor<4> {
    let [b, c, h, w] = even_even.dims();
    let even_rows: Tensor<4> =
        Tensor::stack::<5>(vec![even_even, even_odd], 4).reshape([b, c, h, 2 * w]);
    let odd_rows: Tensor<4> =
        Tensor::stack::<5>(vec![odd_even, odd_odd], 4).reshape([b, c, h, 2 * w]);
    Tensor::stack::<5>(vec![even_rows, odd_rows], 3).reshape([b, c, 2 * h, 2 * w])
}

/// The up-projection block: `relu(conv3×3(relu(up_a(x))) + up_b(x))`, both up-convolutions
/// fast, halving the channels while doubling the resolution.
#[derive(Module, Debug)]
pub struct UpProjection {
    pub up_a: FastUpConv,
    pub refine: Conv2d,
    pub up_b: FastUpConv,
    pub relu: Relu,
}

impl UpProjection {
    #[must_use]
    pub fn new(channels: [usize; 2], device: &Device) -> Self {
        Self {
            up_a: FastUpConv::new(channels, device),
            refine: Conv2dConfig::new([channels[1], channels[1]], [3, 3])
                .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
                .init(device),
            up_b: FastUpConv::new(channels, device),
            relu: Relu::new(),
        }
    }

    #[must_use]
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let a = self
            .refine
            .forward(self.relu.forward(self.up_a.forward(x.clone())));
        self.relu.forward(a + self.up_b.forward(x))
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
    use burn::module::Param;
    use burn::tensor::module::conv2d;
    use burn::tensor::ops::ConvOptions;

    /// Deterministic values in −1…1.
    fn values(n: usize, seed: u32) -> Vec<f32> {
        let mut state = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        (0..n)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 8) as f32 / (1u32 << 23) as f32 - 1.0
            })
            .collect()
    }

    #[test]
    fn fast_up_convolution_equals_unpooling_and_a_5x5_convolution() {
        let device = Device::flex();
        let (b, ci, co, h, w) = (2, 3, 4, 5, 7);
        let x = values(b * ci * h * w, 1);
        let kernel = values(co * ci * 25, 2);
        // The reference, built element by element: unpooled input, then a 5×5 convolution.
        let mut unpooled = vec![0.0f32; b * ci * 4 * h * w];
        for n in 0..b * ci {
            for i in 0..h {
                for j in 0..w {
                    unpooled[n * 4 * h * w + (2 * i) * 2 * w + 2 * j] = x[n * h * w + i * w + j];
                }
            }
        }
        let reference = conv2d(
            Tensor::<4>::from_data(TensorData::new(unpooled, [b, ci, 2 * h, 2 * w]), &device),
            Tensor::<4>::from_data(TensorData::new(kernel.clone(), [co, ci, 5, 5]), &device),
            None,
            ConvOptions::new([1, 1], [2, 2], [1, 1], 1),
        );
        // The fast block with the matching sub-kernels K[2m + r, 2n + s].
        let sub = |r: usize, s: usize| {
            let (rows, cols) = (3 - r, 3 - s);
            let mut k = Vec::with_capacity(co * ci * rows * cols);
            for oc in 0..co {
                for ic in 0..ci {
                    for m in 0..rows {
                        for n in 0..cols {
                            k.push(kernel[((oc * ci + ic) * 5 + 2 * m + r) * 5 + 2 * n + s]);
                        }
                    }
                }
            }
            Param::from_tensor(Tensor::<4>::from_data(
                TensorData::new(k, [co, ci, rows, cols]),
                &device,
            ))
        };
        let mut fast = FastUpConv::new([ci, co], &device);
        fast.even_even.weight = sub(0, 0);
        fast.even_odd.weight = sub(0, 1);
        fast.odd_even.weight = sub(1, 0);
        fast.odd_odd.weight = sub(1, 1);
        let input = Tensor::<4>::from_data(TensorData::new(x, [b, ci, h, w]), &device);
        let out = fast.forward(input);
        assert_eq!(out.dims(), [b, co, 2 * h, 2 * w]);
        let (got, want) = (
            out.into_data().try_to_vec::<f32>().expect("f32"),
            reference.into_data().try_to_vec::<f32>().expect("f32"),
        );
        let largest = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(largest < 1e-5, "largest difference {largest}");
    }

    #[test]
    fn the_block_doubles_the_resolution() {
        let device = Device::flex();
        let block = UpProjection::new([8, 4], &device);
        let y = block.forward(Tensor::<4>::ones([1, 8, 6, 10], &device));
        assert_eq!(y.dims(), [1, 4, 12, 20]);
    }
}
