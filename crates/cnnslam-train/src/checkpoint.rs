//! Checkpoints of the network (burnpack files): written by `cnnslam-train` after every epoch,
//! read back by `--resume` and by `cnnslam-export`. With the `onnx` feature `--resume` also
//! takes a graph written by `cnnslam-export` (the shipped network included), whose weights are
//! named by their module path.

use std::path::Path;

use burn::module::Module;
use burn::store::{BurnpackStore, KeyRemapper, ModuleSnapshot};

use crate::model::Fcrn;

/// Writes `model`'s weights to `path`.
pub fn save(model: &Fcrn, path: &Path) -> Result<(), String> {
    // Batch norm's running statistics keep the last training step's update pending until the
    // next forward pass or `valid()` folds it in, and saving reads them without folding: the
    // checkpoint would lag one step behind the network that was scored, and a `--continue`d
    // run would score differently from the run that did not stop. `valid()` folds it in (the
    // statistics are shared with the copy it makes).
    let _ = model.valid();
    let mut store = BurnpackStore::from_file(path);
    model
        .save_into(&mut store)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Loads the weights at `path` into `model`; a checkpoint of another network size (weights
/// missing, left over or of other shapes) is an error naming the file.
pub fn load(model: &mut Fcrn, path: &Path) -> Result<(), String> {
    if path.extension().is_some_and(|e| e == "onnx") {
        return load_onnx(model, path);
    }
    let mut store = BurnpackStore::from_file(path).remap(resnet_before_encoders()?);
    let loaded = model.load_from(&mut store).map_err(|e| {
        let detail: String = e.to_string().chars().take(240).collect();
        format!(
            "{}: not a checkpoint of this network (was it trained with another --base-channels?): {detail}…",
            path.display()
        )
    })?;
    check_complete(&loaded, path)
}

/// Checkpoints and graphs from before the encoder became a choice name the ResNet's weights
/// at the top (`stem.weight`, `stages.3.conv1.weight`); they are now under
/// `encoder.Resnet.`. Names already there are left alone.
fn resnet_before_encoders() -> Result<KeyRemapper, String> {
    KeyRemapper::new()
        .add_pattern(r"^(stem|stem_norm|stages)\.", "encoder.Resnet.$1.")
        .map_err(|e| e.to_string())
}

/// Every weight of the network was found, none left over, every shape right.
fn check_complete(loaded: &burn::store::ApplyResult, path: &Path) -> Result<(), String> {
    if !(loaded.missing.is_empty() && loaded.unused.is_empty() && loaded.errors.is_empty()) {
        return Err(format!(
            "{}: not a checkpoint of this network ({} weights missing, e.g. {:?}; {} unused, e.g. {:?}; {} mismatched; was it trained with another --base-channels or --encoder?)",
            path.display(),
            loaded.missing.len(),
            loaded.missing.first().map(|(name, _)| name),
            loaded.unused.len(),
            loaded.unused.first(),
            loaded.errors.len()
        ));
    }
    Ok(())
}

#[cfg(not(feature = "onnx"))]
fn load_onnx(_: &mut Fcrn, path: &Path) -> Result<(), String> {
    Err(format!(
        "{}: starting from an ONNX graph needs cnnslam-train built with --features onnx",
        path.display()
    ))
}

/// The weights of a graph that `cnnslam-export` wrote from a network of this size: its float
/// initializers, which the exporter names by module path (`decoder.0.up_a.even_even.weight`,
/// `bottleneck_norm.running_var`, …). The graph's other constants (pads, shapes) are not
/// weights and are left out.
#[cfg(feature = "onnx")]
fn load_onnx(model: &mut Fcrn, path: &Path) -> Result<(), String> {
    use burn::store::burn_pack::{Bytes, DType, Tensor as PackTensor};
    use onnx_ir::{Message, ModelProto};
    const FLOAT: i32 = 1;
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let graph = ModelProto::parse_from_bytes(&bytes)
        .map_err(|e| format!("{}: not an ONNX model: {e}", path.display()))?
        .graph
        .into_option()
        .ok_or_else(|| format!("{}: the ONNX model has no graph", path.display()))?;
    let mut weights = Vec::new();
    for initializer in graph.initializer {
        // Weights are named by module path (`decoder.0.conv.weight`), the graph's own
        // constants by node (ReLU6's 6 is `node_105_scalar`).
        if initializer.data_type != FLOAT || !initializer.name.contains('.') {
            continue;
        }
        let shape: Vec<usize> = initializer
            .dims
            .iter()
            .map(|&d| usize::try_from(d))
            .collect::<Result<_, _>>()
            .map_err(|_| {
                format!(
                    "{}: {} has a negative dimension",
                    path.display(),
                    initializer.name
                )
            })?;
        let count: usize = shape.iter().product();
        let raw = if initializer.raw_data.is_empty() {
            initializer
                .float_data
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect()
        } else {
            initializer.raw_data.to_vec()
        };
        if raw.len() != count * 4 {
            return Err(format!(
                "{}: {} holds {} bytes for {count} floats",
                path.display(),
                initializer.name,
                raw.len()
            ));
        }
        weights.push(PackTensor::new(
            initializer.name,
            DType::F32,
            shape,
            None,
            Bytes::from_bytes_vec(raw),
        ));
    }
    let (weights, _) = resnet_before_encoders()?.remap(weights);
    let loaded = model.apply(weights, None, None, false);
    check_complete(&loaded, path)
}
