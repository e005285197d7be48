//! `BENCH_DIR/charts/METRIC.png`: per metric a bar chart, sequences along x, one bar per
//! method and predictor, the spread over seeds as a whisker.

use std::path::Path;

use anyhow::{Context, Result};
use cnnslam_bench::{report::METRICS, Report};
use cnnslam_plot::{legend_and_save, register_font};
use plotters::prelude::*;

pub fn write(report: &Report, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    register_font()?;
    let (sequences, series) = (report.sequences(), report.columns());
    for m in &METRICS {
        let values: Vec<(usize, usize, f64, f64)> = report
            .rows
            .iter()
            .filter_map(|r| {
                let s = r.metrics.get(m.key)?;
                let x = sequences.iter().position(|q| *q == r.sequence)?;
                let k = series
                    .iter()
                    .position(|p| *p == (r.method.as_str(), r.predictor.as_str()))?;
                Some((x, k, s.mean * m.scale, s.std * m.scale))
            })
            .collect();
        if values.is_empty() {
            continue;
        }
        let top = values
            .iter()
            .map(|v| v.2 + v.3)
            .fold(0.0, f64::max)
            .max(1e-9)
            * 1.15;
        let path = dir.join(format!("{}.png", m.key));
        let width = (160 + 70 * sequences.len() * series.len().max(1)).clamp(640, 2400);
        let drawing = cnnslam_plot::drawing_file(&path);
        let width = u32::try_from(width).unwrap_or(2400);
        let root = BitMapBackend::new(&drawing, (width, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        #[expect(clippy::cast_precision_loss)]
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("{} — {}", report.suite, m.title),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(sequences.len() as f64 - 0.5), 0.0..top)?;
        let names = sequences.clone();
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        chart
            .configure_mesh()
            .x_labels(sequences.len())
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    names
                        .get(i as usize)
                        .map_or_else(String::new, |s| (*s).to_owned())
                } else {
                    String::new()
                }
            })
            .y_desc(m.title)
            .label_style(("sans-serif", 13))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()?;
        #[expect(clippy::cast_precision_loss)]
        let bar = 0.8 / series.len().max(1) as f64;
        for (k, (method, predictor)) in series.iter().enumerate() {
            let colour = Palette99::pick(k).to_rgba();
            #[expect(clippy::cast_precision_loss)]
            let left = |x: usize| x as f64 - 0.4 + bar * k as f64;
            let mine: Vec<_> = values.iter().filter(|v| v.1 == k).collect();
            chart
                .draw_series(mine.iter().map(|v| {
                    Rectangle::new(
                        [(left(v.0), 0.0), (left(v.0) + bar * 0.9, v.2)],
                        colour.filled(),
                    )
                }))?
                .label(format!("{method} / {predictor}"))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
            chart.draw_series(mine.iter().filter(|v| v.3 > 0.0).map(|v| {
                let centre = left(v.0) + bar * 0.45;
                PathElement::new(
                    vec![(centre, v.2 - v.3), (centre, v.2 + v.3)],
                    BLACK.stroke_width(1),
                )
            }))?;
        }
        legend_and_save(&mut chart, &root, &path)?;
    }
    Ok(())
}
