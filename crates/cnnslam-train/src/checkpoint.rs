//! Checkpoints of the network (burnpack files): written by `cnnslam-train` after every epoch,
//! read back by `--resume` and by `cnnslam-export`.

use std::path::Path;

use burn::store::{BurnpackStore, ModuleSnapshot};

use crate::model::Fcrn;

/// Writes `model`'s weights to `path`.
pub fn save(model: &Fcrn, path: &Path) -> Result<(), String> {
    let mut store = BurnpackStore::from_file(path);
    model
        .save_into(&mut store)
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// Loads the weights at `path` into `model`; a checkpoint of another network size (weights
/// missing, left over or of other shapes) is an error naming the file.
pub fn load(model: &mut Fcrn, path: &Path) -> Result<(), String> {
    let mut store = BurnpackStore::from_file(path);
    let loaded = model.load_from(&mut store).map_err(|e| {
        let detail: String = e.to_string().chars().take(240).collect();
        format!(
            "{}: not a checkpoint of this network (was it trained with another --base-channels?): {detail}…",
            path.display()
        )
    })?;
    if !(loaded.missing.is_empty() && loaded.unused.is_empty() && loaded.errors.is_empty()) {
        return Err(format!(
            "{}: not a checkpoint of this network ({} weights missing, {} unused, {} mismatched; was it trained with another --base-channels?)",
            path.display(),
            loaded.missing.len(),
            loaded.unused.len(),
            loaded.errors.len()
        ));
    }
    Ok(())
}
