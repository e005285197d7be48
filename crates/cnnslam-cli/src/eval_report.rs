//! What `cnnslam eval` reports: every figure (the JSON report), and the same as a table on
//! stdout or as Markdown.

use std::fmt::Write as _;

use cnnslam_core::SemanticClass;
use cnnslam_eval::{
    Alignment, Association, AteOptions, AteResult, ConfusionMatrix, DepthMetrics, MapMetrics,
    RpeResult, SegmentationMetrics, Stats,
};
use serde::Serialize;

/// Every figure of an evaluation (the JSON report).
#[derive(Debug, Default, Serialize)]
pub struct Report {
    pub ground_truth: String,
    pub estimate: String,
    pub ate: Option<AteReport>,
    pub rpe: Vec<RpeResult>,
    /// Final keyframe depth maps of the run.
    pub depth: Option<DepthMetrics>,
    /// The raw predictions beside them.
    pub prediction_depth: Option<DepthMetrics>,
    /// The keyframes' fused labels (with a run) or the predictions' labels.
    pub segmentation: Option<SegmentationReport>,
    /// A run's keyframes' own predicted labels, beside the fused ones.
    pub prediction_segmentation: Option<SegmentationReport>,
    /// A run's point map against the true depth and labels.
    pub map: Option<MapMetrics>,
    pub warnings: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct AteReport {
    pub alignment: Alignment,
    pub association: Association,
    pub max_dt: f64,
    pub offset: f64,
    pub pairs: usize,
    pub scale: f64,
    pub rotation: [[f64; 3]; 3],
    pub translation: [f64; 3],
    pub translation_error_m: Stats,
    /// Rotation error over the same pairs, the estimate's first pose put on the ground truth's
    /// (evo's `--pose_relation angle_deg --align_origin`), degrees.
    pub rotation_error_deg: Option<Stats>,
}

#[derive(Debug, Serialize)]
pub struct SegmentationReport {
    pub metrics: SegmentationMetrics,
    /// Rows: true class (floor, wall, large, small); columns: predicted, then "none".
    pub confusion: ConfusionMatrix,
}

pub fn ate_report(r: &AteResult, options: &AteOptions, rotation: Option<Stats>) -> AteReport {
    let m = r.transform.rotation;
    AteReport {
        alignment: r.alignment,
        association: options.association,
        max_dt: options.max_dt,
        offset: options.offset,
        pairs: r.stats.count,
        scale: r.transform.scale,
        rotation: [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ],
        translation: [
            r.transform.translation.x,
            r.transform.translation.y,
            r.transform.translation.z,
        ],
        translation_error_m: r.stats,
        rotation_error_deg: rotation,
    }
}

/// The human-readable table (also the body of the Markdown report).
pub fn table(report: &Report, markdown: bool) -> String {
    let mut s = String::new();
    let (h, row) = if markdown { ("## ", "| ") } else { ("", "  ") };
    let end = if markdown { " |" } else { "" };
    let sep = if markdown { " | " } else { "  " };
    if markdown {
        let _ = writeln!(
            s,
            "# cnnslam evaluation\n\n- ground truth: `{}`\n- estimate: `{}`\n",
            report.ground_truth, report.estimate
        );
    }
    if let Some(a) = &report.ate {
        let _ = writeln!(s, "{h}ATE ({:?} alignment, {} pairs by the {:?} rule, max Δt {} s, offset {} s, scale {:.6})", a.alignment, a.pairs, a.association, a.max_dt, a.offset, a.scale);
        if markdown {
            s.push_str("\n| statistic | translation error (m) | rotation error, from the first pose (deg) |\n|---|---|---|\n");
        } else {
            let _ = writeln!(
                s,
                "{row}{:<8}{sep}{:<8}{sep}rotation from the first pose (deg)",
                "", "m"
            );
        }
        let st = &a.translation_error_m;
        let rt = a.rotation_error_deg.as_ref();
        for (name, v, r) in [
            ("rmse", st.rmse, rt.map(|r| r.rmse)),
            ("mean", st.mean, rt.map(|r| r.mean)),
            ("median", st.median, rt.map(|r| r.median)),
            ("std", st.std, rt.map(|r| r.std)),
            ("min", st.min, rt.map(|r| r.min)),
            ("max", st.max, rt.map(|r| r.max)),
        ] {
            let r = r.map_or_else(|| "—".to_owned(), |r| format!("{r:.4}"));
            let _ = writeln!(s, "{row}{name:<8}{sep}{v:.6}{sep}{r}{end}");
        }
        s.push('\n');
    }
    if !report.rpe.is_empty() {
        let _ = writeln!(s, "{h}RPE");
        if markdown {
            s.push_str("\n| interval | pairs | translation rmse (m) | rotation rmse (deg) |\n|---|---|---|---|\n");
        }
        for r in &report.rpe {
            let _ = writeln!(
                s,
                "{row}{:<8}{sep}{:>5} pairs{sep}{:.6} m{sep}{:.4} deg{end}",
                r.delta.to_string(),
                r.translation.count,
                r.translation.rmse,
                r.rotation_deg.rmse
            );
        }
        s.push('\n');
    }
    for (name, m) in [
        ("Depth (final keyframes)", &report.depth),
        ("Depth (raw predictions)", &report.prediction_depth),
    ] {
        if let Some(m) = m {
            let _ = writeln!(
                s,
                "{h}{name}: {} images, {} pixels with ground truth",
                m.images, m.gt_pixels
            );
            if markdown {
                s.push_str("\n| metric | value |\n|---|---|\n");
            }
            for (k, v) in [
                ("accurate %", m.accurate_percent),
                ("accurate % (median-scaled)", m.scale_free_accurate_percent),
                ("rel", m.rel),
                ("rmse (m)", m.rmse),
                ("rmse log", m.rmse_log),
                ("log10", m.log10),
                ("δ<1.25", m.delta1),
                ("δ<1.25²", m.delta2),
                ("δ<1.25³", m.delta3),
            ] {
                let _ = writeln!(s, "{row}{k:<26}{sep}{v:.4}{end}");
            }
            s.push('\n');
        }
    }
    let fused_name = if report.prediction_segmentation.is_some() {
        "Segmentation (fused keyframe labels)"
    } else {
        "Segmentation"
    };
    for (name, seg) in [
        (fused_name, &report.segmentation),
        (
            "Segmentation (raw predictions of the same keyframes)",
            &report.prediction_segmentation,
        ),
    ] {
        let Some(seg) = seg else {
            continue;
        };
        let m = &seg.metrics;
        let _ = writeln!(s, "{h}{name}: {} pixels", m.pixels);
        if markdown {
            s.push_str("\n| metric | value |\n|---|---|\n");
        }
        for (k, v) in [
            ("pixel acc", m.pixel_accuracy),
            ("class acc", m.mean_class_accuracy),
            ("mean IoU", m.mean_iou),
            ("fw IoU", m.frequency_weighted_iou),
        ] {
            let _ = writeln!(s, "{row}{k:<10}{sep}{:.2} %{end}", 100.0 * v);
        }
        for (c, iou) in SemanticClass::ALL.iter().zip(&m.class_iou) {
            if let Some(iou) = iou {
                let _ = writeln!(s, "{row}IoU {:<16}{sep}{:.2} %{end}", c.name(), 100.0 * iou);
            }
        }
        let _ = writeln!(
            s,
            "\n{row}confusion (rows true, columns predicted: floor wall large small none){end}"
        );
        for (c, counts) in SemanticClass::ALL.iter().zip(&seg.confusion.counts) {
            let cells: Vec<String> = counts.iter().map(u64::to_string).collect();
            let _ = writeln!(s, "{row}{:<16}{sep}{}{end}", c.name(), cells.join(sep));
        }
        s.push('\n');
    }
    if let Some(m) = &report.map {
        let _ = writeln!(
            s,
            "{h}Point map: {} points of {} keyframes with a true depth",
            m.points, m.keyframes
        );
        if markdown {
            s.push_str("\n| metric | value |\n|---|---|\n");
        }
        let _ = writeln!(s, "{row}median error{sep}{:.4} m{end}", m.median_error_m);
        let _ = writeln!(s, "{row}90th pct error{sep}{:.4} m{end}", m.p90_error_m);
        let _ = writeln!(s, "{row}within 5 cm{sep}{:.2} %{end}", m.within_5cm_percent);
        let _ = writeln!(
            s,
            "{row}median error, scale {:.4} out{sep}{:.4} m{end}",
            m.median_scale, m.median_error_scaled_m
        );
        let _ = writeln!(
            s,
            "{row}within 5 cm, scale out{sep}{:.2} %{end}",
            m.within_5cm_scaled_percent
        );
        let _ = writeln!(
            s,
            "{row}completeness{sep}{:.2} %{end}",
            m.completeness_percent
        );
        if let Some(a) = m.label_accuracy_percent {
            let _ = writeln!(
                s,
                "{row}label accuracy{sep}{a:.2} % of {} points{end}",
                m.labelled_points
            );
        }
        if let Some(a) = m.other_view_label_accuracy_percent {
            let _ = writeln!(
                s,
                "{row}in other views{sep}{a:.2} % of {} points{end}",
                m.other_view_labels
            );
        }
        s.push('\n');
    }
    if markdown && !report.warnings.is_empty() {
        s.push_str("## Warnings\n\n");
        for w in &report.warnings {
            let _ = writeln!(s, "- {w}");
        }
    }
    s
}
