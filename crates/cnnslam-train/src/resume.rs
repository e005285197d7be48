//! What a training run keeps after each epoch so that `cnnslam-train --continue RUN` goes on
//! exactly where it stopped: the weights, Adam's moments, the random generator (the order of
//! the views and the augmentations) and the loss log up to that epoch.

use std::fs;
use std::path::{Path, PathBuf};

use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::checkpoint;
use crate::train::Trainer;

/// The bookkeeping of the training loop at the end of an epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochState {
    pub epoch: usize,
    /// Steps taken so far (the `step` column of `losses.csv`).
    pub step: usize,
    /// The generator as the next epoch finds it.
    pub rng: Pcg64Mcg,
    /// The order of the views, which each epoch shuffles further.
    pub order: Vec<usize>,
}

#[must_use]
pub fn model_path(run: &Path, epoch: usize) -> PathBuf {
    run.join(format!("model-epoch-{epoch:03}.bpk"))
}

#[must_use]
pub fn optimizer_path(run: &Path, epoch: usize) -> PathBuf {
    run.join(format!("optimizer-epoch-{epoch:03}.bpk"))
}

#[must_use]
pub fn state_path(run: &Path, epoch: usize) -> PathBuf {
    run.join(format!("state-epoch-{epoch:03}.json"))
}

/// Writes the weights, the optimiser and `state` of the epoch just finished, each under a
/// temporary name first: a run killed while saving leaves no half file under a final name
/// (and nothing that a `--continue` would refuse to overwrite).
pub fn save_epoch(run: &Path, trainer: &Trainer, state: &EpochState) -> Result<(), String> {
    save_whole(&model_path(run, state.epoch), |p| {
        checkpoint::save(&trainer.model, p)
    })?;
    save_whole(&optimizer_path(run, state.epoch), |p| {
        trainer.save_optimizer(p)
    })?;
    let path = state_path(run, state.epoch);
    let json = serde_json::to_string(state).map_err(|e| format!("{}: {e}", path.display()))?;
    // Written last and whole: an epoch counts as saved only when its state file exists.
    cnnslam_dataset::write_atomic(&path, json.as_bytes()).map_err(|e| e.to_string())
}

/// Calls `save` on a temporary name beside `path` that keeps its extension (burn's stores
/// add theirs to a name without it), then renames it to `path`.
fn save_whole(path: &Path, save: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), String> {
    let partial = cnnslam_dataset::partial_name_keeping_extension(path);
    let _ = fs::remove_file(&partial);
    save(&partial)?;
    fs::rename(&partial, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The last epoch of `run` with all three files (a later one may have been cut short).
#[must_use]
pub fn latest_epoch(run: &Path) -> Option<usize> {
    let entries = fs::read_dir(run).ok()?;
    entries
        .filter_map(|e| {
            let name = e.ok()?.file_name().into_string().ok()?;
            name.strip_prefix("state-epoch-")?
                .strip_suffix(".json")?
                .parse::<usize>()
                .ok()
        })
        .filter(|&epoch| model_path(run, epoch).is_file() && optimizer_path(run, epoch).is_file())
        .max()
}

/// Loads epoch `epoch` of `run` into `trainer` (its network must be of the run's size) and
/// returns the loop's state.
pub fn load_epoch(run: &Path, epoch: usize, trainer: &mut Trainer) -> Result<EpochState, String> {
    checkpoint::load(&mut trainer.model, &model_path(run, epoch))?;
    trainer.load_optimizer(&optimizer_path(run, epoch))?;
    let path = state_path(run, epoch);
    let text = fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let state: EpochState = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not an epoch state: {e}", path.display()))?;
    if state.epoch != epoch {
        return Err(format!(
            "{}: says epoch {}, expected {epoch}",
            path.display(),
            state.epoch
        ));
    }
    Ok(state)
}

/// `losses.csv` up to the end of `epoch`: the header and the rows of epochs 1…`epoch`; the rows
/// of an epoch that was cut short are dropped.
#[must_use]
pub fn log_through(text: &str, epoch: usize) -> String {
    let mut out = String::new();
    for (n, line) in text.lines().enumerate() {
        let keep = n == 0
            || line
                .split(',')
                .next()
                .and_then(|e| e.parse::<usize>().ok())
                .is_some_and(|e| e <= epoch);
        if keep {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_keeps_the_finished_epochs() {
        let text = "epoch,step,a\n1,1,x\n1,2,y\n1,2,,s\n2,3,z\n";
        assert_eq!(log_through(text, 1), "epoch,step,a\n1,1,x\n1,2,y\n1,2,,s\n");
        assert_eq!(log_through(text, 2), text);
    }

    #[test]
    fn the_state_reads_back() {
        use rand::{RngCore, SeedableRng};
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        rng.next_u64();
        let state = EpochState {
            epoch: 3,
            step: 12,
            rng,
            order: vec![2, 0, 1],
        };
        let back: EpochState =
            serde_json::from_str(&serde_json::to_string(&state).expect("json")).expect("back");
        assert_eq!(back, state);
        let (mut a, mut b) = (state.rng.clone(), back.rng);
        assert_eq!(a.next_u64(), b.next_u64());
    }
}
