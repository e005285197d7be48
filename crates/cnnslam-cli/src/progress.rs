//! The progress of `run` (frames) and `predict` (images): a bar on a terminal; on a log
//! (stderr not a terminal: a batch job, a pipe) a line every `--progress-every` seconds
//! instead, which the bar would not give.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

pub struct Progress {
    bar: ProgressBar,
    log: Option<LogLines>,
    /// What is counted: `frame`, `image`.
    unit: &'static str,
    total: usize,
    done: usize,
}

/// When the last line was written, and at which frame.
struct LogLines {
    every: Duration,
    since: Instant,
    done_then: usize,
}

impl Progress {
    /// `total` of `unit`s (`frame`, `image`); `every_secs` 0: no lines. Nothing at all when
    /// `quiet`.
    pub fn new(total: usize, unit: &'static str, quiet: bool, every_secs: f64) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = if quiet || !terminal {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(total as u64)
        };
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{bar:30}} {{pos}}/{{len}} {unit}s  {{per_sec}}  {{msg}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let log = Duration::try_from_secs_f64(every_secs)
            .ok()
            .filter(|every| !quiet && !terminal && !every.is_zero())
            .map(|every| LogLines {
                every,
                since: Instant::now(),
                done_then: 0,
            });
        Self {
            bar,
            log,
            unit,
            total,
            done: 0,
        }
    }

    /// One more done; `status` (`12 keyframes, quality 0.83`) beside the count, if any.
    pub fn step(&mut self, status: &str) {
        self.done += 1;
        self.bar.inc(1);
        self.bar.set_message(status.to_owned());
        let Some(log) = self.log.as_mut() else {
            return;
        };
        let elapsed = log.since.elapsed();
        if elapsed < log.every {
            return;
        }
        #[expect(clippy::cast_precision_loss)]
        let rate = (self.done - log.done_then) as f64 / elapsed.as_secs_f64();
        let unit = self.unit;
        let status = if status.is_empty() {
            String::new()
        } else {
            format!(", {status}")
        };
        eprintln!(
            "progress: {unit} {}/{}, {rate:.1} {unit}s/s{status}",
            self.done, self.total
        );
        log.since = Instant::now();
        log.done_then = self.done;
    }

    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// `--progress-every`: seconds, 0 or more.
pub fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("'{s}': expected seconds, 0 or more")),
    }
}
