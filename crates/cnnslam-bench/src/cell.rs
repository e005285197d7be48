//! Cells: every sequence × method × predictor × seed of a suite, in one fixed order, so that
//! ids, shards and reports agree between machines.

use sha2::{Digest, Sha256};

use crate::suite::{Sequence, Suite};

/// One run of the suite.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// Position in the suite's order (what shards split).
    pub index: usize,
    /// `sequence/method/predictor[/sSEED]`: the cell's id and its folder under `cells/`.
    pub id: String,
    pub sequence: String,
    pub method: String,
    pub predictor: String,
    pub seed: Option<u64>,
    /// `cnnslam run` arguments besides `--dataset`, `--out` and `--config`.
    pub run_arguments: Vec<String>,
    /// The cell's settings file (`--config`): the suite's settings and the seed.
    pub settings: String,
    /// SHA-256 of everything that decides the cell's result but the binary: the sequence,
    /// the run arguments and the settings.
    pub settings_hash: String,
}

impl Suite {
    /// Every cell, sequences outermost, then methods, predictors and seeds in file order.
    ///
    /// # Panics
    /// Never for a checked suite (its settings are a TOML table).
    #[must_use]
    pub fn cells(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        for sequence in &self.sequences {
            for method in &self.methods {
                let allowed = |name: &str| {
                    method
                        .predictors
                        .as_ref()
                        .is_none_or(|only| only.iter().any(|p| p == name))
                };
                for predictor in self.predictors.iter().filter(|p| allowed(&p.name)) {
                    let seeds: Vec<Option<u64>> = if predictor.seeds.is_empty() {
                        vec![None]
                    } else {
                        predictor.seeds.iter().copied().map(Some).collect()
                    };
                    for seed in seeds {
                        let mut id =
                            format!("{}/{}/{}", sequence.name, method.name, predictor.name);
                        if let Some(s) = seed {
                            id.push_str(&format!("/s{s}"));
                        }
                        // The stereo-only baseline takes no depth source (`run` refuses
                        // --depth with --no-cnn).
                        let mut run_arguments = if method.uses_predictor() {
                            vec!["--depth".to_owned(), predictor.depth.clone()]
                        } else {
                            Vec::new()
                        };
                        run_arguments.extend(method.flags.iter().cloned());
                        let settings = settings_text(&self.settings, seed);
                        let settings_hash = hash(sequence, &run_arguments, &settings);
                        cells.push(Cell {
                            index: cells.len(),
                            id,
                            sequence: sequence.name.clone(),
                            method: method.name.clone(),
                            predictor: predictor.name.clone(),
                            seed,
                            run_arguments,
                            settings,
                            settings_hash,
                        });
                    }
                }
            }
        }
        cells
    }
}

/// The suite's settings with `[degraded_gt] seed` set, as a TOML file.
fn settings_text(settings: &toml::Table, seed: Option<u64>) -> String {
    let mut table = settings.clone();
    if let Some(seed) = seed {
        let entry = table
            .entry("degraded_gt")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = entry {
            #[expect(clippy::cast_possible_wrap)]
            t.insert("seed".into(), toml::Value::Integer(seed as i64));
        }
    }
    toml::to_string(&table).unwrap_or_default()
}

fn hash(sequence: &Sequence, run_arguments: &[String], settings: &str) -> String {
    let mut h = Sha256::new();
    h.update(format!(
        "{:?}\n{run_arguments:?}\n{settings}",
        sequence.source()
    ));
    h.update(format!(
        "{:?}{:?}",
        sequence.synth_arguments(),
        sequence.arguments
    ));
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// Which part of the cells one machine runs: every `count`-th, starting at `number − 1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub number: usize,
    pub count: usize,
}

impl Shard {
    /// `K/N` with 1 ≤ K ≤ N.
    ///
    /// # Errors
    /// Anything else, with what was expected.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("--shard {text:?}: expected K/N with 1 <= K <= N, for example 1/4");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (number, count) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if number == 0 || count == 0 || number > count {
            return Err(bad());
        }
        Ok(Self { number, count })
    }

    /// The shard of a Slurm array task: `SLURM_ARRAY_TASK_ID` counted from
    /// `SLURM_ARRAY_TASK_MIN` (0 when unset) out of `SLURM_ARRAY_TASK_COUNT`; `None` outside
    /// an array job.
    ///
    /// # Errors
    /// Variables that are set but not numbers, or an id outside the count.
    pub fn from_slurm(get: impl Fn(&str) -> Option<String>) -> Result<Option<Self>, String> {
        let (Some(id), Some(count)) = (get("SLURM_ARRAY_TASK_ID"), get("SLURM_ARRAY_TASK_COUNT"))
        else {
            return Ok(None);
        };
        let number = |name: &str, v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("{name}={v:?} is not a number"))
        };
        let min =
            get("SLURM_ARRAY_TASK_MIN").map_or(Ok(0), |v| number("SLURM_ARRAY_TASK_MIN", &v))?;
        let (id, count) = (
            number("SLURM_ARRAY_TASK_ID", &id)?,
            number("SLURM_ARRAY_TASK_COUNT", &count)?,
        );
        let k = id.checked_sub(min).map(|k| k + 1);
        match k {
            Some(k) if k <= count && count > 0 => Ok(Some(Self { number: k, count })),
            _ => Err(format!(
                "SLURM_ARRAY_TASK_ID={id} is not within {min}..{} (SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT)",
                min + count
            )),
        }
    }
}

/// The cells of `shard` (all without one).
#[must_use]
pub fn shard(cells: &[Cell], shard: Option<Shard>) -> Vec<&Cell> {
    cells
        .iter()
        .filter(|c| shard.is_none_or(|s| c.index % s.count == s.number - 1))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn small() -> Suite {
        Suite::from_toml(crate::suite::tests::SMALL, "small.toml").expect("suite")
    }

    #[test]
    fn cells_cover_every_combination_once_with_seeds_in_their_settings() {
        let cells = small().cells();
        // 2 sequences × (cnn-slam: degraded-gt ×2 seeds + cnn; lsd-bs: degraded-gt ×2).
        assert_eq!(cells.len(), 10);
        assert_eq!(cells[0].id, "office0/cnn-slam/degraded-gt/s7");
        assert_eq!(cells[2].id, "office0/cnn-slam/cnn");
        assert_eq!(cells[3].id, "office0/lsd-bs/degraded-gt/s7");
        assert_eq!(cells[3].run_arguments, ["--no-cnn"]);
        assert!(
            cells[1].settings.contains("seed = 8"),
            "{}",
            cells[1].settings
        );
        assert!(cells[1].settings.contains("enabled = false"));
        assert!(!cells[2].settings.contains("seed"));
        let hashes: std::collections::BTreeSet<_> =
            cells.iter().map(|c| &c.settings_hash).collect();
        assert_eq!(hashes.len(), cells.len());
        assert!(cells.iter().enumerate().all(|(i, c)| c.index == i));
    }

    #[test]
    fn shards_cover_every_cell_exactly_once() {
        let cells = small().cells();
        for n in 1..=5 {
            let mut seen = BTreeMap::new();
            for k in 1..=n {
                for c in shard(
                    &cells,
                    Some(Shard {
                        number: k,
                        count: n,
                    }),
                ) {
                    *seen.entry(c.index).or_insert(0) += 1;
                }
            }
            assert_eq!(seen.len(), cells.len(), "N = {n}");
            assert!(seen.values().all(|&v| v == 1), "N = {n}");
        }
        assert_eq!(shard(&cells, None).len(), cells.len());
    }

    #[test]
    fn shard_arguments_and_slurm_variables() {
        assert_eq!(
            Shard::parse("2/3"),
            Ok(Shard {
                number: 2,
                count: 3
            })
        );
        for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
            assert!(Shard::parse(bad).expect_err(bad).contains("K/N"));
        }
        let env = |vars: &'static [(&'static str, &'static str)]| {
            move |name: &str| {
                vars.iter()
                    .find(|(k, _)| *k == name)
                    .map(|(_, v)| (*v).to_owned())
            }
        };
        assert_eq!(Shard::from_slurm(env(&[])), Ok(None));
        let zero = env(&[
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert_eq!(
            Shard::from_slurm(zero),
            Ok(Some(Shard {
                number: 1,
                count: 4
            }))
        );
        let one = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ]);
        assert_eq!(
            Shard::from_slurm(one),
            Ok(Some(Shard {
                number: 4,
                count: 4
            }))
        );
        let outside = env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        assert!(Shard::from_slurm(outside).is_err());
    }
}
