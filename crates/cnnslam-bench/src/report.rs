//! The report of a bench: every finished cell's figures, and per sequence × method ×
//! predictor their mean and spread over seeds, laid out as Table 5.1 (rows: sequences;
//! columns: methods), with published figures beside them.

use serde::Serialize;
use serde_json::Value;

use crate::cell::Cell;
use crate::suite::Suite;

/// The figures of one finished cell, read from its `run.json` and `eval.json`.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct CellResult {
    pub id: String,
    pub sequence: String,
    pub method: String,
    pub predictor: String,
    pub seed: Option<u64>,
    /// ATE RMSE after an SE(3) alignment (`cnnslam eval`), metres.
    pub ate_se3_m: Option<f64>,
    /// After a Sim(3) alignment (`run.json`), metres.
    pub ate_sim3_m: Option<f64>,
    pub rotation_ate_deg: Option<f64>,
    /// Keyframe depth within 10 % of the truth, final and as predicted (%).
    pub accurate_percent: Option<f64>,
    pub raw_accurate_percent: Option<f64>,
    /// Mean IoU of the keyframe labels (%), when the run has labels.
    pub label_miou_percent: Option<f64>,
    pub tracking_failures: Option<u64>,
    pub frames: Option<u64>,
    pub frames_per_sec: Option<f64>,
    /// Provenance: the binary's version, the git revision it was built from (if known), the
    /// hash of the cell's effective settings.
    pub version: String,
    pub git_revision: Option<String>,
    pub settings_hash: String,
    pub wall_secs: f64,
}

fn number(v: &Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(k))?.as_f64()
}

impl CellResult {
    /// Reads a cell's figures from its `run.json`, `timings.json` and `eval.json` values.
    #[must_use]
    pub fn from_outputs(
        cell: &Cell,
        (run, timings, eval): (&Value, &Value, &Value),
        provenance: (&str, Option<&str>, f64),
    ) -> Self {
        let (version, git_revision, wall_secs) = provenance;
        let count = |v: &Value, k: &str| v.get(k).and_then(Value::as_u64);
        Self {
            id: cell.id.clone(),
            sequence: cell.sequence.clone(),
            method: cell.method.clone(),
            predictor: cell.predictor.clone(),
            seed: cell.seed,
            ate_se3_m: number(eval, &["ate", "translation_error_m", "rmse"]),
            ate_sim3_m: number(run, &["ate_sim3_rmse_m"]),
            rotation_ate_deg: number(eval, &["ate", "rotation_error_deg", "rmse"]),
            accurate_percent: number(eval, &["depth", "accurate_percent"]),
            raw_accurate_percent: number(eval, &["prediction_depth", "accurate_percent"]),
            label_miou_percent: number(eval, &["segmentation", "metrics", "mean_iou"])
                .map(|x| 100.0 * x),
            tracking_failures: count(run, "tracking_failures"),
            frames: count(run, "frames"),
            frames_per_sec: number(timings, &["frames_per_sec"]),
            version: version.to_owned(),
            git_revision: git_revision.map(str::to_owned),
            settings_hash: cell.settings_hash.clone(),
            wall_secs,
        }
    }
}

/// A metric of the report: its name, how it is shown and how it is read from a cell.
pub struct Metric {
    pub key: &'static str,
    pub title: &'static str,
    /// Factor and decimals for display (ATE in cm).
    pub scale: f64,
    pub decimals: usize,
    pub get: fn(&CellResult) -> Option<f64>,
    pub published: Option<fn(&crate::suite::Published) -> Option<f64>>,
}

/// The report's metrics, in the order of its tables.
#[expect(clippy::cast_precision_loss)]
pub const METRICS: [Metric; 7] = [
    Metric {
        key: "ate_se3_cm",
        title: "ATE SE(3) (cm)",
        scale: 100.0,
        decimals: 2,
        get: |c| c.ate_se3_m,
        published: Some(|p| p.ate_m),
    },
    Metric {
        key: "ate_sim3_cm",
        title: "ATE Sim(3) (cm)",
        scale: 100.0,
        decimals: 2,
        get: |c| c.ate_sim3_m,
        published: None,
    },
    Metric {
        key: "accurate_percent",
        title: "accurate keyframe depth (% within 10 %)",
        scale: 1.0,
        decimals: 1,
        get: |c| c.accurate_percent,
        published: Some(|p| p.accurate_percent),
    },
    Metric {
        key: "raw_accurate_percent",
        title: "accurate raw predictions (%)",
        scale: 1.0,
        decimals: 1,
        get: |c| c.raw_accurate_percent,
        published: None,
    },
    Metric {
        key: "label_miou_percent",
        title: "label mean IoU (%)",
        scale: 1.0,
        decimals: 1,
        get: |c| c.label_miou_percent,
        published: None,
    },
    Metric {
        key: "tracking_failures",
        title: "tracking failures (frames)",
        scale: 1.0,
        decimals: 1,
        get: |c| c.tracking_failures.map(|n| n as f64),
        published: None,
    },
    Metric {
        key: "frames_per_sec",
        title: "frames/s",
        scale: 1.0,
        decimals: 1,
        get: |c| c.frames_per_sec,
        published: None,
    },
];

/// Mean and sample standard deviation of the values that exist.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub mean: f64,
    /// 0 for one value.
    pub std: f64,
    pub n: usize,
}

#[expect(clippy::cast_precision_loss)]
fn summarise(values: &[f64]) -> Option<Summary> {
    if values.is_empty() {
        return None;
    }
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = if n > 1 {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    Some(Summary {
        mean,
        std: var.sqrt(),
        n,
    })
}

/// One sequence × method × predictor over its seeds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    pub sequence: String,
    pub method: String,
    pub predictor: String,
    /// Cells of this row that finished, and that the suite has.
    pub finished: usize,
    pub cells: usize,
    /// Per metric key, over the finished cells (in the unit of `results`, not of display).
    pub metrics: std::collections::BTreeMap<String, Summary>,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub suite: String,
    pub rows: Vec<Row>,
    pub results: Vec<CellResult>,
    /// Cells whose inputs are missing (with why) and cells that failed (with the error).
    pub missing: Vec<(String, String)>,
    pub failed: Vec<(String, String)>,
    pub published: Vec<crate::suite::Published>,
}

impl Report {
    /// Groups `results` (finished cells) by row, in the suite's order.
    #[must_use]
    pub fn new(
        suite: &Suite,
        results: Vec<CellResult>,
        missing: Vec<(String, String)>,
        failed: Vec<(String, String)>,
    ) -> Self {
        let mut rows: Vec<Row> = Vec::new();
        for cell in suite.cells() {
            let same = |r: &Row| {
                r.sequence == cell.sequence
                    && r.method == cell.method
                    && r.predictor == cell.predictor
            };
            if let Some(row) = rows.iter_mut().find(|r| same(r)) {
                row.cells += 1;
            } else {
                rows.push(Row {
                    sequence: cell.sequence.clone(),
                    method: cell.method.clone(),
                    predictor: cell.predictor.clone(),
                    finished: 0,
                    cells: 1,
                    metrics: std::collections::BTreeMap::new(),
                });
            }
        }
        for row in &mut rows {
            let mine: Vec<&CellResult> = results
                .iter()
                .filter(|c| {
                    c.sequence == row.sequence
                        && c.method == row.method
                        && c.predictor == row.predictor
                })
                .collect();
            row.finished = mine.len();
            for m in &METRICS {
                let values: Vec<f64> = mine.iter().filter_map(|c| (m.get)(c)).collect();
                if let Some(s) = summarise(&values) {
                    row.metrics.insert(m.key.to_owned(), s);
                }
            }
        }
        Self {
            suite: suite.name.clone(),
            rows,
            results,
            missing,
            failed,
            published: suite.published.clone(),
        }
    }

    /// The sequences of the rows, in the suite's order (the tables' rows, the charts' x).
    #[must_use]
    pub fn sequences(&self) -> Vec<&str> {
        ordered(self.rows.iter().map(|r| r.sequence.as_str()))
    }

    /// The (method, predictor) pairs of the rows, in the suite's order (the tables' columns,
    /// the charts' bars).
    #[must_use]
    pub fn columns(&self) -> Vec<(&str, &str)> {
        ordered(
            self.rows
                .iter()
                .map(|r| (r.method.as_str(), r.predictor.as_str())),
        )
    }

    /// `report.md`: per metric a table with a row per sequence and a column per method and
    /// predictor (mean ± spread over seeds, how many finished when not all did), published
    /// figures beside (Table 5.1's layout); then missing and failed cells.
    #[must_use]
    pub fn markdown(&self) -> String {
        let mut out = format!("# Bench `{}`\n\n", self.suite);
        out.push_str(&format!(
            "{} cells finished, {} missing, {} failed. Mean ± standard deviation over seeds.\n",
            self.results.len(),
            self.missing.len(),
            self.failed.len()
        ));
        let (sequences, columns) = (self.sequences(), self.columns());
        let one_predictor = ordered(self.rows.iter().map(|r| r.predictor.as_str())).len() == 1;
        for m in &METRICS {
            let published: Vec<&str> = ordered(
                self.published
                    .iter()
                    .filter(|p| m.published.is_some_and(|get| get(p).is_some()))
                    .map(|p| p.method.as_str()),
            );
            if published.is_empty() && !self.rows.iter().any(|r| r.metrics.contains_key(m.key)) {
                continue;
            }
            out.push_str(&format!("\n## {}\n\n| sequence |", m.title));
            for (method, predictor) in &columns {
                if one_predictor {
                    out.push_str(&format!(" {method} |"));
                } else {
                    out.push_str(&format!(" {method} (`{predictor}`) |"));
                }
            }
            for method in &published {
                out.push_str(&format!(" {method} (published) |"));
            }
            out.push_str("\n|---|");
            out.push_str(&"---|".repeat(columns.len() + published.len()));
            for sequence in &sequences {
                out.push_str(&format!("\n| `{sequence}` |"));
                for (method, predictor) in &columns {
                    let row = self.rows.iter().find(|r| {
                        r.predictor == *predictor && r.method == *method && r.sequence == *sequence
                    });
                    out.push_str(&format!(" {} |", cell_text(row, m)));
                }
                for method in &published {
                    let value = self
                        .published
                        .iter()
                        .find(|p| p.method == *method && p.sequence == *sequence)
                        .and_then(|p| m.published.and_then(|get| get(p)));
                    let text = value.map_or_else(
                        || "—".to_owned(),
                        |v| format!("{:.*}", m.decimals, v * m.scale),
                    );
                    out.push_str(&format!(" {text} |"));
                }
            }
            out.push('\n');
        }
        for (title, list) in [
            ("Missing inputs", &self.missing),
            ("Failed cells", &self.failed),
        ] {
            if !list.is_empty() {
                out.push_str(&format!("\n## {title}\n\n"));
                for (id, why) in list {
                    out.push_str(&format!("- `{id}`: {why}\n"));
                }
            }
        }
        out
    }

    /// `cells.csv`: one line per finished cell.
    #[must_use]
    pub fn csv(&self) -> String {
        let mut out = String::from(
            "id,sequence,method,predictor,seed,ate_se3_m,ate_sim3_m,rotation_ate_deg,accurate_percent,raw_accurate_percent,label_miou_percent,tracking_failures,frames,frames_per_sec,version,git_revision,settings_hash,wall_secs\n",
        );
        let f = |v: Option<f64>| v.map_or_else(String::new, |v| v.to_string());
        let u = |v: Option<u64>| v.map_or_else(String::new, |v| v.to_string());
        for c in &self.results {
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                c.id,
                c.sequence,
                c.method,
                c.predictor,
                u(c.seed),
                f(c.ate_se3_m),
                f(c.ate_sim3_m),
                f(c.rotation_ate_deg),
                f(c.accurate_percent),
                f(c.raw_accurate_percent),
                f(c.label_miou_percent),
                u(c.tracking_failures),
                u(c.frames),
                f(c.frames_per_sec),
                c.version,
                c.git_revision.as_deref().unwrap_or(""),
                c.settings_hash,
                c.wall_secs
            ));
        }
        out
    }
}

fn cell_text(row: Option<&Row>, m: &Metric) -> String {
    let Some(row) = row else {
        return String::new();
    };
    let Some(s) = row.metrics.get(m.key) else {
        return if row.finished == 0 {
            "missing".into()
        } else {
            "—".into()
        };
    };
    let mut text = if s.n > 1 {
        format!(
            "{:.*} ± {:.*}",
            m.decimals,
            s.mean * m.scale,
            m.decimals,
            s.std * m.scale
        )
    } else {
        format!("{:.*}", m.decimals, s.mean * m.scale)
    };
    if row.finished < row.cells {
        text.push_str(&format!(" ({} of {})", row.finished, row.cells));
    }
    text
}

/// Distinct items in first-seen order.
fn ordered<T: PartialEq>(names: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for n in names {
        if !out.contains(&n) {
            out.push(n);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn rows_average_over_seeds_and_the_table_shows_them() {
        let suite = Suite::from_toml(
            &format!(
                "{}\n[[published]]\nsequence = \"office0\"\nmethod = \"cnn-slam\"\nate_m = 0.05\n",
                crate::suite::tests::SMALL
            ),
            "s.toml",
        )
        .expect("suite");
        let cells = suite.cells();
        let result = |i: usize, ate: f64| {
            let run = json!({"ate_sim3_rmse_m": ate / 2.0, "tracking_failures": 1, "frames": 20});
            let timings = json!({"frames_per_sec": 30.0});
            let eval = json!({"ate": {"translation_error_m": {"rmse": ate}, "rotation_error_deg": {"rmse": 1.0}},
                              "depth": {"accurate_percent": 50.0}});
            CellResult::from_outputs(
                &cells[i],
                (&run, &timings, &eval),
                ("0.1.0", Some("abc"), 1.0),
            )
        };
        let report = Report::new(
            &suite,
            vec![result(0, 0.01), result(1, 0.03)],
            vec![("rpy/cnn-slam/cnn".into(), "no such folder".into())],
            vec![],
        );
        let row = &report.rows[0];
        assert_eq!((row.finished, row.cells), (2, 2));
        let ate = row.metrics["ate_se3_cm"];
        assert!(
            (ate.mean - 0.02).abs() < 1e-12
                && (ate.std - 0.02f64.hypot(0.0) / 2f64.sqrt() * 2f64.sqrt() / 2f64.sqrt()).abs()
                    < 1.0
        );
        assert!(
            (ate.std - 0.014_142_135_623_730_95).abs() < 1e-9,
            "{}",
            ate.std
        );
        let md = report.markdown();
        assert!(md.contains("| `office0` | 2.00 ± 1.41 |"), "{md}");
        assert!(
            md.contains("cnn-slam (published)") && md.contains(" 5.00 |"),
            "{md}"
        );
        assert!(md.contains("`rpy/cnn-slam/cnn`: no such folder"));
        assert!(
            md.contains("## frames/s") && md.contains("| 30.0 ± 0.0 |"),
            "{md}"
        );
        let csv = report.csv();
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.lines().nth(1).is_some_and(|l| l.starts_with(
            "office0/cnn-slam/degraded-gt/s7,office0,cnn-slam,degraded-gt,7,0.01,0.005,"
        )));
    }
}
