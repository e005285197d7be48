//! `losses.png` of a training run: the training losses per step (a moving mean) and the
//! held-out scores per epoch, redrawn after every epoch.

use std::path::Path;

use anyhow::Result;
use cnnslam_plot::{legend, register_font, save};
use plotters::prelude::*;

/// Held-out scores after one epoch.
#[derive(Clone, Copy, Debug)]
pub struct EpochScores {
    pub epoch: usize,
    pub rel: f64,
    pub delta1: f64,
    pub pixel_accuracy: f64,
    pub mean_iou: f64,
}

/// What `losses.csv` holds, for redrawing.
#[derive(Clone, Debug, Default)]
pub struct LossLog {
    pub depth: Vec<f32>,
    pub classes: Vec<f32>,
    pub steps_per_epoch: usize,
    pub scores: Vec<EpochScores>,
}

/// Reads a `losses.csv` (`epoch,step,depth_loss,class_loss,rel,δ1,rmse,accurate,pixel
/// accuracy,mean IoU`: step rows have the losses, held-out rows the scores); errors name the line.
pub fn parse_log(text: &str) -> Result<LossLog, String> {
    let mut log = LossLog::default();
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || {
            format!(
                "line {}: expected 10 comma-separated fields, got `{line}`",
                n + 1
            )
        };
        if f.len() != 10 {
            return Err(bad());
        }
        let int = |s: &str| s.parse::<usize>().map_err(|_| bad());
        let real = |s: &str| s.parse::<f64>().map_err(|_| bad());
        let (epoch, step) = (int(f[0])?, int(f[1])?);
        if f[2].is_empty() {
            log.scores.push(EpochScores {
                epoch,
                rel: real(f[4])?,
                delta1: real(f[5])?,
                pixel_accuracy: real(f[8])?,
                mean_iou: real(f[9])?,
            });
        } else {
            #[expect(clippy::cast_possible_truncation)]
            {
                log.depth.push(real(f[2])? as f32);
                log.classes.push(real(f[3])? as f32);
            }
            if epoch == 1 {
                log.steps_per_epoch = step;
            }
        }
    }
    if log.depth.is_empty() {
        return Err("no training steps".into());
    }
    log.steps_per_epoch = log.steps_per_epoch.max(1);
    Ok(log)
}

/// One of the scores of an epoch.
type Score = fn(&EpochScores) -> f64;

/// The mean of each window of `n` values ending at each value.
fn moving_mean(values: &[f32], n: usize) -> Vec<f64> {
    let mut sum = 0.0f64;
    (0..values.len())
        .map(|i| {
            sum += f64::from(values[i]);
            if i >= n {
                sum -= f64::from(values[i - n]);
            }
            #[expect(clippy::cast_precision_loss)]
            let mean = sum / (i + 1).min(n) as f64;
            mean
        })
        .collect()
}

/// Draws `depth` and `classes` (one loss per step, `steps_per_epoch` steps an epoch) and
/// `scores` to `path`.
pub fn loss_curves(
    depth: &[f32],
    classes: &[f32],
    steps_per_epoch: usize,
    scores: &[EpochScores],
    path: &Path,
) -> Result<()> {
    register_font()?;
    let drawing = cnnslam_plot::drawing_file(path);
    let root = BitMapBackend::new(&drawing, (900, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(360);
    #[expect(clippy::cast_precision_loss)]
    let epoch_of = |step: usize| (step + 1) as f64 / steps_per_epoch.max(1) as f64;
    #[expect(clippy::cast_precision_loss)]
    let last_epoch = (epoch_of(depth.len().max(1) - 1))
        .max(scores.len() as f64)
        .max(1.0);

    let window = 25;
    let (d, c) = (moving_mean(depth, window), moving_mean(classes, window));
    let highest = d.iter().chain(&c).copied().fold(1e-6, f64::max) * 1.05;
    let mut chart = ChartBuilder::on(&top)
        .caption(
            format!("training losses (mean of {window} steps)"),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..last_epoch, 0.0..highest)?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc("loss")
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    for (name, values, color) in [
        ("depth (BerHu)", &d, BLUE),
        ("classes (cross-entropy)", &c, RED),
    ] {
        chart
            .draw_series(LineSeries::new(
                values.iter().enumerate().map(|(i, v)| (epoch_of(i), *v)),
                color.stroke_width(2),
            ))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    legend(&mut chart)?;

    let mut chart = ChartBuilder::on(&bottom)
        .caption("held-out scores", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..last_epoch, 0.0..1.0)?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .label_style(("sans-serif", 14))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    let series: [(&str, Score, RGBColor); 4] = [
        ("rel", |s| s.rel, BLUE),
        ("δ1", |s| s.delta1, GREEN),
        ("pixel accuracy", |s| s.pixel_accuracy, RED),
        ("mean IoU", |s| s.mean_iou, MAGENTA),
    ];
    for (name, value, color) in series {
        #[expect(clippy::cast_precision_loss)]
        let points: Vec<(f64, f64)> = scores.iter().map(|s| (s.epoch as f64, value(s))).collect();
        chart
            .draw_series(LineSeries::new(points.clone(), color.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart.draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 3, color.filled())),
        )?;
    }
    legend(&mut chart)?;
    save(&root, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loss_log_reads_back_and_bad_lines_are_named() {
        let text = "header\n1,1,0.5,1.5,,,,,,\n1,2,0.4,1.4,,,,,,\n1,2,,,0.3,0.6,0.7,20,0.8,0.4\n2,3,0.3,1.2,,,,,,\n";
        let log = parse_log(text).expect("log");
        assert_eq!(log.depth, vec![0.5, 0.4, 0.3]);
        assert_eq!(log.steps_per_epoch, 2);
        assert_eq!(log.scores.len(), 1);
        assert!((log.scores[0].pixel_accuracy - 0.8).abs() < 1e-12);
        let e = parse_log("header\n1,x,0.5,1.5,,,,,,\n").expect_err("bad");
        assert!(e.starts_with("line 2"), "{e}");
    }

    #[test]
    fn the_moving_mean_averages_what_it_has() {
        let m = moving_mean(&[1.0, 3.0, 5.0, 7.0], 2);
        assert_eq!(m, vec![1.0, 2.0, 4.0, 6.0]);
    }
}
