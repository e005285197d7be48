//! Loading an ONNX graph with tract against its model card, and running it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cnnslam_predict::model_card::{Layout, ModelCard};
use tract_onnx::prelude::{
    tvec, Datum, Framework, InferenceFact, InferenceModelExt, Tensor, TypedRunnableModel,
};

/// What can go wrong with a network.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    #[error("{}: {message}", path.display())]
    Load { path: PathBuf, message: String },
    #[error("{name}: {message}")]
    Run { name: String, message: String },
}

/// One output tensor as it came out: its shape and values.
#[derive(Clone, Debug, PartialEq)]
pub struct RawOutput {
    pub shape: Vec<usize>,
    pub values: Vec<f32>,
}

impl RawOutput {
    /// The last two axes (height, width) of an output, the map it holds.
    #[must_use]
    pub fn map_size(&self) -> Option<(usize, usize)> {
        let n = self.shape.len();
        (n >= 2).then(|| (self.shape[n - 2], self.shape[n - 1]))
    }

    /// The channels of a `[1, c, h, w]` (or `[c, h, w]`) output; 1 for `[h, w]`.
    #[must_use]
    pub fn channels(&self) -> usize {
        let n = self.shape.len();
        if n >= 3 {
            self.shape[n - 3]
        } else {
            1
        }
    }
}

/// A network, optimised for its card's input size and checked against the card.
pub struct OnnxNetwork {
    pub card: ModelCard,
    /// What reports call it: the model file's name.
    pub name: String,
    plan: Arc<TypedRunnableModel>,
}

impl std::fmt::Debug for OnnxNetwork {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxNetwork")
            .field("name", &self.name)
            .field("card", &self.card)
            .finish_non_exhaustive()
    }
}

/// The card of `path`: `path` itself when it is a `.toml`, else the `.toml` of the same name
/// beside the `.onnx`.
#[must_use]
pub fn card_path(path: &Path) -> PathBuf {
    if path.extension().is_some_and(|e| e == "toml") {
        path.to_path_buf()
    } else {
        path.with_extension("toml")
    }
}

/// The input tensor's shape for `card`: one image of its size and layout.
fn input_shape(card: &ModelCard) -> [usize; 4] {
    let (w, h) = (card.input.width, card.input.height);
    match card.input.layout {
        Layout::Nchw => [1, 3, h, w],
        Layout::Nhwc => [1, h, w, 3],
    }
}

impl OnnxNetwork {
    /// Opens `MODEL.onnx` with its card `MODEL.toml` beside it (or the card itself, whose
    /// `model.file` names the graph).
    pub fn open(path: &Path) -> Result<Self, NetError> {
        let card_file = card_path(path);
        let card = ModelCard::read(&card_file).map_err(|e| NetError::Load {
            path: card_file.clone(),
            message: format!("the model card beside the network: {e}"),
        })?;
        let graph = std::fs::read(&card.model.file).map_err(|e| NetError::Load {
            path: card.model.file.clone(),
            message: format!(
                "cannot read the network (named by {}): {e}",
                card_file.display()
            ),
        })?;
        let file = card.model.file.clone();
        Self::from_bytes(card, &graph, &file)
    }

    /// The network shipped with the project (`models/fcrn-small.onnx`, built into the binary).
    pub fn shipped() -> Result<Self, NetError> {
        let path = Path::new("models/fcrn-small.toml");
        let card = ModelCard::parse(crate::shipped::CARD).map_err(|message| NetError::Load {
            path: path.to_path_buf(),
            message,
        })?;
        Self::from_bytes(
            card,
            crate::shipped::ONNX,
            Path::new("models/fcrn-small.onnx"),
        )
    }

    /// Loads `graph` (ONNX protobuf) for `card`; `path` names it in errors.
    pub fn from_bytes(card: ModelCard, graph: &[u8], path: &Path) -> Result<Self, NetError> {
        let load = |message: String| NetError::Load {
            path: path.to_path_buf(),
            message,
        };
        let mut model = tract_onnx::onnx()
            .model_for_read(&mut &*graph)
            .map_err(|e| load(format!("tract cannot read this ONNX graph: {e:#}")))?;
        let (w, h) = (card.input.width, card.input.height);
        let shape = input_shape(&card);
        let declared = model
            .input_fact(0)
            .map_err(|e| load(format!("the graph has no input: {e}")))?
            .shape
            .as_concrete_finite()
            .ok()
            .flatten();
        if let Some(declared) = declared {
            if declared.as_slice() != shape {
                return Err(load(format!(
                    "the model card says the input is {w}×{h} ({:?} as {:?}), the graph takes {declared:?}",
                    card.input.layout, shape
                )));
            }
        }
        model = model
            .with_input_fact(0, InferenceFact::dt_shape(f32::datum_type(), shape))
            .map_err(|e| load(format!("cannot set the input to {shape:?}: {e:#}")))?;
        let plan = model
            .into_optimized()
            .and_then(tract_onnx::prelude::IntoRunnable::into_runnable)
            .map_err(|e| {
                load(format!(
                    "tract cannot run this graph at the card's input size {shape:?} (an unsupported operator or a size the graph does not take): {e:#}"
                ))
            })?;
        let name = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let network = Self { card, name, plan };
        network.check_outputs().map_err(load)?;
        Ok(network)
    }

    /// Runs the network once on a blank input and checks its outputs against the card.
    fn check_outputs(&self) -> Result<(), String> {
        let i = &self.card.input;
        let outputs = self
            .run(&vec![0.0; 3 * i.width * i.height])
            .map_err(|e| e.to_string())?;
        let d = &self.card.depth;
        let depth = outputs.get(d.output).ok_or_else(|| {
            format!(
                "the card's depth.output is {}, the graph has {} outputs",
                d.output,
                outputs.len()
            )
        })?;
        if depth.map_size() != Some((d.height, d.width)) || depth.channels() != 1 {
            return Err(format!(
                "the card says the depth output is 1 channel of {}×{}, the graph gives {:?}",
                d.width, d.height, depth.shape
            ));
        }
        if let Some(l) = &self.card.labels {
            let labels = outputs.get(l.output).ok_or_else(|| {
                format!(
                    "the card's labels.output is {}, the graph has {} outputs",
                    l.output,
                    outputs.len()
                )
            })?;
            if labels.channels() != l.classes.len() || labels.map_size().is_none() {
                return Err(format!(
                    "the card lists {} classes, the label output is {:?} ([1, classes, h, w] expected)",
                    l.classes.len(),
                    labels.shape
                ));
            }
        }
        Ok(())
    }

    /// Runs the network on `input`: the card's input size and layout, normalised.
    pub fn run(&self, input: &[f32]) -> Result<Vec<RawOutput>, NetError> {
        let run = |message: String| NetError::Run {
            name: self.name.clone(),
            message,
        };
        let shape = input_shape(&self.card);
        let tensor = Tensor::from_shape(&shape, input).map_err(|e| {
            run(format!(
                "input of {} values for {shape:?}: {e}",
                input.len()
            ))
        })?;
        let outputs = self
            .plan
            .run(tvec!(tensor.into()))
            .map_err(|e| run(format!("inference failed: {e:#}")))?;
        outputs
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let values = t
                    .cast_to::<f32>()
                    .map_err(|e| run(format!("output {k} is not a number tensor: {e}")))?;
                let values = values
                    .to_plain_array_view::<f32>()
                    .map_err(|e| run(format!("output {k}: {e}")))?
                    .iter()
                    .copied()
                    .collect();
                Ok(RawOutput {
                    shape: t.shape().to_vec(),
                    values,
                })
            })
            .collect()
    }
}
