//! PNG plots of an ATE: the trajectory seen from above (ground truth against the aligned
//! estimate, coloured by error) and the error over time.

use std::path::Path;

use anyhow::Result;
use cnnslam_eval::AteResult;
use cnnslam_plot::{legend_and_save, register_font};
use nalgebra::Vector3;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

/// The two world axes along which the ground truth spreads most: a top view for any world frame.
fn plane(r: &AteResult) -> (usize, usize) {
    let spread = |axis: usize| {
        let (lo, hi) = r
            .gt_positions
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[axis]), hi.max(p[axis]))
            });
        hi - lo
    };
    let mut axes = [0, 1, 2];
    axes.sort_by(|&a, &b| spread(b).total_cmp(&spread(a)));
    (axes[0].min(axes[1]), axes[0].max(axes[1]))
}

fn error_range(r: &AteResult) -> (f64, f64) {
    (r.stats.min, r.stats.max.max(r.stats.min + 1e-9))
}

/// The whole ground truth `gt_path` (black line) and the aligned estimate (points coloured by
/// their error, viridis: dark = small).
pub fn trajectory(r: &AteResult, gt_path: &[Vector3<f64>], path: &Path) -> Result<()> {
    register_font()?;
    let (a, b) = plane(r);
    let names = ["x", "y", "z"];
    let all: Vec<(f64, f64)> = gt_path
        .iter()
        .chain(&r.est_positions)
        .map(|p| (p[a], p[b]))
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = all.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |(a0, a1, b0, b1), &(x, y)| (a0.min(x), a1.max(x), b0.min(y), b1.max(y)),
    );
    // Equal scale on both axes, with a margin.
    let half = 0.55 * (x1 - x0).max(y1 - y0).max(1e-3);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    (x0, x1, y0, y1) = (cx - half, cx + half, cy - half, cy + half);
    let drawing = cnnslam_plot::drawing_file(path);
    let root = BitMapBackend::new(&drawing, (800, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let (lo, hi) = error_range(r);
    let caption = format!(
        "ATE {:?}: rmse {:.4} m, {} pairs (colour: error {:.4}–{:.4} m)",
        r.alignment, r.stats.rmse, r.stats.count, lo, hi
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(format!("{} (m)", names[a]))
        .y_desc(format!("{} (m)", names[b]))
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            gt_path.iter().map(|p| (p[a], p[b])),
            BLACK.stroke_width(2),
        ))?
        .label("ground truth")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .draw_series(r.est_positions.iter().zip(&r.errors).map(|(p, e)| {
            Circle::new(
                (p[a], p[b]),
                3,
                ViridisRGB.get_color_normalized(*e, lo, hi).filled(),
            )
        }))?
        .label("aligned estimate")
        .legend(|(x, y)| Circle::new((x + 10, y), 4, ViridisRGB.get_color(0.6).filled()));
    legend_and_save(&mut chart, &root, path)
}

/// The translation error of every matched pose over time, with its rmse, mean and median.
pub fn error_over_time(r: &AteResult, path: &Path) -> Result<()> {
    register_font()?;
    let t0 = r.stamps.first().copied().unwrap_or(0.0);
    let t1 = r.stamps.last().copied().unwrap_or(1.0).max(t0 + 1e-6);
    let drawing = cnnslam_plot::drawing_file(path);
    let root = BitMapBackend::new(&drawing, (900, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let top = r.stats.max * 1.1 + 1e-9;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("ATE over time ({:?} alignment)", r.alignment),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..(t1 - t0), 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("error (m)")
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            r.stamps.iter().zip(&r.errors).map(|(t, e)| (t - t0, *e)),
            BLUE.stroke_width(2),
        ))?
        .label("error")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    for (name, value, color) in [
        ("rmse", r.stats.rmse, RED),
        ("mean", r.stats.mean, GREEN),
        ("median", r.stats.median, MAGENTA),
    ] {
        chart
            .draw_series(LineSeries::new(
                [(0.0, value), (t1 - t0, value)],
                color.stroke_width(1),
            ))?
            .label(format!("{name} {value:.4} m"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    legend_and_save(&mut chart, &root, path)
}
