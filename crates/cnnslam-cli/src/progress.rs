//! `run`'s progress: a bar on a terminal; on a log (stderr not a terminal: a batch job, a
//! pipe) a line every `--progress-every` seconds instead, which the bar would not give.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

pub struct Progress {
    bar: ProgressBar,
    log: Option<LogLines>,
    total: usize,
    frames: usize,
}

/// When the last line was written, and at which frame.
struct LogLines {
    every: Duration,
    since: Instant,
    frames_then: usize,
}

impl Progress {
    /// `every_secs` 0: no lines. Nothing at all when `quiet`.
    pub fn new(total: usize, quiet: bool, every_secs: f64) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = if quiet || !terminal {
            ProgressBar::hidden()
        } else {
            ProgressBar::new(total as u64)
        };
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} frames  {per_sec}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        let log = Duration::try_from_secs_f64(every_secs)
            .ok()
            .filter(|every| !quiet && !terminal && !every.is_zero())
            .map(|every| LogLines {
                every,
                since: Instant::now(),
                frames_then: 0,
            });
        Self {
            bar,
            log,
            total,
            frames: 0,
        }
    }

    /// One more frame tracked.
    pub fn frame(&mut self, keyframes: usize, quality: f64) {
        self.frames += 1;
        self.bar.inc(1);
        self.bar
            .set_message(format!("{keyframes} keyframes, quality {quality:.2}"));
        let Some(log) = self.log.as_mut() else {
            return;
        };
        let elapsed = log.since.elapsed();
        if elapsed < log.every {
            return;
        }
        #[expect(clippy::cast_precision_loss)]
        let rate = (self.frames - log.frames_then) as f64 / elapsed.as_secs_f64();
        eprintln!(
            "progress: frame {}/{}, {rate:.1} frames/s, {keyframes} keyframes, quality {quality:.2}",
            self.frames, self.total
        );
        log.since = Instant::now();
        log.frames_then = self.frames;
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
