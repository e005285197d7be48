//! Suite files (`configs/bench/*.toml`): what to run, checked before anything runs.

use std::collections::BTreeSet;

use serde::Deserialize;

/// Why a suite file cannot be used; the message names the file and, for TOML errors, the line.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

/// A whole suite.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Suite {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(rename = "sequence")]
    pub sequences: Vec<Sequence>,
    #[serde(rename = "method")]
    pub methods: Vec<Method>,
    #[serde(rename = "predictor")]
    pub predictors: Vec<Predictor>,
    /// Overrides of `configs/slam.toml` for every cell (any of its tables).
    #[serde(default)]
    pub settings: toml::Table,
    /// Published figures to print beside the suite's own.
    #[serde(default)]
    pub published: Vec<Published>,
}

/// One sequence: a synthetic preset rendered on demand, or a recording under `--data`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sequence {
    pub name: String,
    /// A `cnnslam synth` preset.
    pub preset: Option<String>,
    /// A dataset folder or `.mcap` bag, relative to `--data` (or absolute).
    pub path: Option<String>,
    /// Render options of a preset (its own when absent).
    pub seed: Option<u64>,
    pub frames: Option<usize>,
    pub width: Option<u32>,
    pub height: Option<u32>,
    /// Also render what a real camera does (`synth --realistic`).
    #[serde(default)]
    pub realistic: bool,
    /// Input arguments that `cnnslam run` and `cnnslam eval` both take, given to both for this
    /// recording: a bag's topics (`["--image-topic", "/camera/rgb/image_color"]`), `--calib
    /// FILE`.
    #[serde(default)]
    pub arguments: Vec<String>,
}

/// Where a sequence comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SequenceSource<'a> {
    Preset(&'a str),
    Path(&'a str),
}

impl Sequence {
    /// The preset or the path (the suite's check makes sure it is exactly one).
    #[must_use]
    pub fn source(&self) -> SequenceSource<'_> {
        match (&self.preset, &self.path) {
            (Some(p), _) => SequenceSource::Preset(p),
            (None, Some(p)) => SequenceSource::Path(p),
            (None, None) => SequenceSource::Path(""),
        }
    }

    /// `cnnslam synth` arguments after `--preset NAME` (render options).
    #[must_use]
    pub fn synth_arguments(&self) -> Vec<String> {
        let mut args = Vec::new();
        let mut push = |flag: &str, value: Option<String>| {
            if let Some(v) = value {
                args.extend([flag.to_owned(), v]);
            }
        };
        push("--seed", self.seed.map(|v| v.to_string()));
        push("--frames", self.frames.map(|v| v.to_string()));
        push("--width", self.width.map(|v| v.to_string()));
        push("--height", self.height.map(|v| v.to_string()));
        if self.realistic {
            args.push("--realistic".into());
        }
        args
    }
}

/// One method: `cnnslam run` flags (CNN-SLAM itself has none; `--no-refine` is FCRN alone,
/// `--no-cnn` LSD-SLAM with its bootstrap).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Method {
    pub name: String,
    #[serde(default)]
    pub flags: Vec<String>,
    /// Only with these predictors (by name); all when absent. `--no-cnn` uses no predictor,
    /// so one is enough for it.
    pub predictors: Option<Vec<String>>,
}

impl Method {
    /// Whether its runs take keyframe depth from the cell's predictor (all but `--no-cnn`).
    #[must_use]
    pub fn uses_predictor(&self) -> bool {
        !self.flags.iter().any(|f| f == "--no-cnn")
    }
}

/// One depth and label source (`cnnslam run --depth`), with the seeds of its error model.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Predictor {
    pub name: String,
    /// The `--depth` argument: `degraded-gt`, `cnn`, `onnx:FILE`, `affine:SOURCE`, ….
    pub depth: String,
    /// Each seed is one cell, run with `[degraded_gt] seed = S` (the degraded ground truth's
    /// and the affine stand-in's draws); none: one cell with the configured seed.
    #[serde(default)]
    pub seeds: Vec<u64>,
}

/// A published figure for one sequence and method (Table 5.1 of the dissertation).
#[derive(Clone, Debug, Deserialize, PartialEq, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Published {
    pub sequence: String,
    pub method: String,
    /// Absolute trajectory error, metres.
    pub ate_m: Option<f64>,
    /// Percentage of accurate keyframe depth (within 10 %).
    pub accurate_percent: Option<f64>,
    #[serde(default)]
    pub source: String,
}

/// Names become folder names and cell ids: letters, digits, `.`, `_`, `-` only.
fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
}

impl Suite {
    /// Parses and checks a suite file's text; `file` names it in errors.
    ///
    /// # Errors
    /// TOML errors (with the line), unknown keys, empty lists, bad or duplicate names, a
    /// sequence with both or neither of `preset` and `path`, a method restricted to an unknown
    /// predictor, a published figure for a sequence the suite does not have.
    pub fn from_toml(text: &str, file: &str) -> Result<Self, SuiteError> {
        let suite: Suite = toml::from_str(text).map_err(|e| SuiteError::Parse {
            file: file.to_owned(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        suite.check().map_err(|message| SuiteError::Invalid {
            file: file.to_owned(),
            message,
        })?;
        Ok(suite)
    }

    fn check(&self) -> Result<(), String> {
        if !valid_name(&self.name) {
            return Err(format!(
                "suite name {:?}: use letters, digits, '.', '_', '-'",
                self.name
            ));
        }
        let sequences = unique("sequence", self.sequences.iter().map(|s| s.name.as_str()))?;
        unique("method", self.methods.iter().map(|m| m.name.as_str()))?;
        let predictors = unique("predictor", self.predictors.iter().map(|p| p.name.as_str()))?;
        for s in &self.sequences {
            if s.preset.is_some() == s.path.is_some() {
                return Err(format!(
                    "sequence {:?}: give exactly one of `preset` and `path`",
                    s.name
                ));
            }
            let render_options = s.seed.is_some()
                || s.frames.is_some()
                || s.width.is_some()
                || s.height.is_some()
                || s.realistic;
            if s.path.is_some() && render_options {
                return Err(format!(
                    "sequence {:?}: seed, frames, width, height and realistic are render options of a `preset`",
                    s.name
                ));
            }
        }
        for m in &self.methods {
            for p in m.predictors.iter().flatten() {
                if !predictors.contains(p.as_str()) {
                    return Err(format!(
                        "method {:?}: no predictor {p:?} in the suite",
                        m.name
                    ));
                }
            }
        }
        for p in &self.predictors {
            let mut seen = BTreeSet::new();
            if let Some(s) = p.seeds.iter().find(|s| !seen.insert(**s)) {
                return Err(format!("predictor {:?}: seed {s} given twice", p.name));
            }
        }
        // A published method need not be one the suite runs (ORB-SLAM, REMODE); its sequence
        // must be one of the suite's.
        for p in &self.published {
            if !sequences.contains(p.sequence.as_str()) {
                return Err(format!(
                    "published figure for {:?} / {:?}: no sequence {:?} in the suite",
                    p.sequence, p.method, p.sequence
                ));
            }
        }
        Ok(())
    }
}

/// The set of names, or an error for an empty list, a bad name or one given twice.
fn unique<'a>(
    kind: &str,
    names: impl Iterator<Item = &'a str>,
) -> Result<BTreeSet<&'a str>, String> {
    let mut set = BTreeSet::new();
    for name in names {
        if !valid_name(name) {
            return Err(format!(
                "{kind} name {name:?}: use letters, digits, '.', '_', '-'"
            ));
        }
        if !set.insert(name) {
            return Err(format!("{kind} {name:?} is given twice"));
        }
    }
    if set.is_empty() {
        return Err(format!("no [[{kind}]] given"));
    }
    Ok(set)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const SMALL: &str = r#"
name = "small"
[[sequence]]
name = "office0"
preset = "office0"
frames = 20
[[sequence]]
name = "rpy"
path = "rgbd_dataset_freiburg1_rpy"
arguments = ["--calib", "cam.yaml"]
[[method]]
name = "cnn-slam"
[[method]]
name = "lsd-bs"
flags = ["--no-cnn"]
predictors = ["degraded-gt"]
[[predictor]]
name = "degraded-gt"
depth = "degraded-gt"
seeds = [7, 8]
[[predictor]]
name = "cnn"
depth = "cnn"
[settings.graph]
enabled = false
"#;

    #[test]
    fn a_suite_parses_with_its_settings() {
        let s = Suite::from_toml(SMALL, "small.toml").expect("suite");
        assert_eq!(s.sequences.len(), 2);
        assert_eq!(s.sequences[0].source(), SequenceSource::Preset("office0"));
        assert_eq!(s.sequences[0].synth_arguments(), ["--frames", "20"]);
        assert_eq!(s.sequences[1].arguments, ["--calib", "cam.yaml"]);
        assert_eq!(s.settings["graph"]["enabled"].as_bool(), Some(false));
    }

    fn error(text: &str) -> String {
        Suite::from_toml(text, "s.toml")
            .expect_err("must fail")
            .to_string()
    }

    #[test]
    fn bad_suites_are_clear_errors() {
        let unknown = SMALL.replace("frames = 20", "frames = 20\nframe_rate = 30");
        let e = error(&unknown);
        assert!(
            e.starts_with("s.toml:") && e.contains("frame_rate") && e.contains("line"),
            "{e}"
        );
        let twice = SMALL.replace("name = \"rpy\"", "name = \"office0\"");
        assert!(error(&twice).contains("sequence \"office0\" is given twice"));
        let both = SMALL.replace("path = \"rgbd", "preset = \"x\"\npath = \"rgbd");
        assert!(error(&both).contains("exactly one of"));
        let method = SMALL.replace("predictors = [\"degraded-gt\"]", "predictors = [\"nope\"]");
        assert!(error(&method).contains("no predictor \"nope\""));
        let seeds = SMALL.replace("seeds = [7, 8]", "seeds = [7, 7]");
        assert!(error(&seeds).contains("seed 7 given twice"));
        let name = SMALL.replace("name = \"cnn\"", "name = \"a b\"");
        assert!(error(&name).contains("\"a b\""));
        let none = "name = \"x\"\nsequence = []\nmethod = []\npredictor = []\n";
        assert!(error(none).contains("no [[sequence]] given"));
        let published =
            format!("{SMALL}\n[[published]]\nsequence = \"nope\"\nmethod = \"cnn-slam\"\n");
        assert!(error(&published).contains("no sequence \"nope\" in the suite"));
        let render = SMALL.replace(
            "path = \"rgbd_dataset_freiburg1_rpy\"",
            "path = \"x\"\nframes = 3",
        );
        assert!(error(&render).contains("render options"));
    }
}
