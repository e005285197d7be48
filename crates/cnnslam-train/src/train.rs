//! One training step: the forward pass, FCRN's losses, the backward pass and an Adam update.

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use crate::loss::{berhu, log_gradient_matching, masked_cross_entropy};
use crate::model::{Fcrn, FcrnOutput};

/// A batch: images at the network's input resolution, targets at its output resolution (half).
#[derive(Debug, Clone)]
pub struct Batch {
    /// `[b, 3, h, w]`, normalised RGB.
    pub images: Tensor<4>,
    /// `[b, 1, h/2, w/2]`, metres (0 where unknown).
    pub depth: Tensor<4>,
    /// `[b, 1, h/2, w/2]`: 1 where the depth is known.
    pub valid: Tensor<4>,
    /// `[b, h/2, w/2]`: the class of each pixel (0 where it has none).
    pub labels: Tensor<3, Int>,
    /// `[b, h/2, w/2]`: the weight of the pixel's class in the loss (0 where it has none).
    pub label_weight: Tensor<3>,
}

/// The losses of one batch.
#[derive(Debug, Clone)]
pub struct Losses {
    /// What is minimised: `depth_weight · depth + class_weight · classes`.
    pub total: Tensor<1>,
    pub depth: f32,
    pub classes: f32,
}

/// How much each loss counts: both heads on the shared decoder (FCRN's joint training), or one
/// head alone (a depth-only or a segmentation-only network, for the shared-against-two
/// comparison).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    pub depth: f32,
    pub classes: f32,
    /// Of [`log_gradient_matching`] against BerHu within the depth loss (0: BerHu alone).
    pub gradient: f32,
}

/// The scales of [`log_gradient_matching`]: the output's resolution and three halvings (144×112
/// down to 18×14 for the default crop), as MegaDepth uses four.
pub const GRADIENT_SCALES: usize = 4;

/// BerHu on depth (with `weights.gradient` above 0, plus that much of the gradient matching of
/// log depth) and cross-entropy on the classes (dissertation §4.3).
#[must_use]
pub fn losses(output: FcrnOutput, batch: &Batch, weights: Weights) -> Losses {
    let mut depth = berhu(
        output.depth.clone(),
        batch.depth.clone(),
        batch.valid.clone(),
    );
    if weights.gradient > 0.0 {
        let shape = log_gradient_matching(
            output.depth,
            batch.depth.clone(),
            batch.valid.clone(),
            GRADIENT_SCALES,
        );
        depth = depth + shape * weights.gradient;
    }
    let [b, c, h, w] = output.logits.dims();
    let logits = output.logits.permute([0, 2, 3, 1]).reshape([b * h * w, c]);
    let targets = batch.labels.clone().reshape([b * h * w]);
    let label_weight = batch.label_weight.clone().reshape([b * h * w]);
    let classes = masked_cross_entropy(logits, targets, label_weight);
    let (d, k) = (
        depth.clone().into_scalar::<f32>(),
        classes.clone().into_scalar::<f32>(),
    );
    Losses {
        total: depth * weights.depth + classes * weights.classes,
        depth: d,
        classes: k,
    }
}

/// The network and its optimiser state.
pub struct Trainer {
    pub model: Fcrn,
    optimizer: ModuleOptimizer,
    pub weights: Weights,
    /// Train the decoder and heads only ([`Fcrn::forward_frozen_encoder`]).
    pub frozen_encoder: bool,
}

impl Trainer {
    /// Adam with FCRN's default moments; `model` must live on an autodiff device.
    #[must_use]
    pub fn new(model: Fcrn, weights: Weights) -> Self {
        Self {
            model,
            optimizer: AdamConfig::new().init(),
            weights,
            frozen_encoder: false,
        }
    }

    /// Writes Adam's state (its moments and step counts per weight) to `path` (burnpack).
    pub fn save_optimizer(&self, path: &std::path::Path) -> Result<(), String> {
        self.optimizer
            .save(path)
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Reads Adam's state from `path`, as [`Trainer::save_optimizer`] wrote it for this network.
    pub fn load_optimizer(&mut self, path: &std::path::Path) -> Result<(), String> {
        let optimizer = std::mem::replace(&mut self.optimizer, AdamConfig::new().init());
        self.optimizer = optimizer
            .load(path)
            .map_err(|e| format!("{}: not an optimiser state: {e}", path.display()))?;
        Ok(())
    }

    /// One step at learning rate `lr`; returns the losses before the update.
    pub fn step(&mut self, batch: &Batch, lr: f64) -> Losses {
        let output = if self.frozen_encoder {
            self.model.forward_frozen_encoder(batch.images.clone())
        } else {
            self.model.forward(batch.images.clone())
        };
        let l = losses(output, batch, self.weights);
        let grads = GradientsParams::from_grads(l.total.backward(), &self.model);
        let model = self.model.clone();
        self.model = self.optimizer.step(lr, model, grads);
        l
    }
}
