//! The frames `cnnslam run` hands the system: at most `--max-frames`, none after an interrupt,
//! and frames that cannot be read either ending the sequence there (the default: the run
//! keeps what it did and reports the frame) or skipped and listed (`--skip-bad-frames`).

use std::sync::{Arc, Mutex, PoisonError};

use cnnslam_core::Frame;
use cnnslam_dataset::{DatasetError, Sequence, SequenceInfo};
use cnnslam_viz::Visualiser;
use serde::Serialize;

/// A frame that could not be read and was skipped (`run.json`'s `skipped_frames`).
#[derive(Clone, Debug, Serialize)]
pub struct SkippedFrame {
    /// Its position in the sequence (0 for the first frame).
    pub index: usize,
    pub error: String,
}

/// How the feed ended, for the command to read after the run.
#[derive(Debug, Default)]
pub struct FeedEnd {
    /// An interrupt ended the sequence early.
    pub interrupted: bool,
    /// The frame that could not be read and ended the sequence, with why.
    pub error: Option<(usize, DatasetError)>,
    pub skipped: Vec<SkippedFrame>,
}

/// A sequence as the run reads it; shows each frame's image to the viewers as it is read.
pub struct Feed {
    inner: Box<dyn Sequence>,
    left: usize,
    tap: Option<Visualiser>,
    skip_bad_frames: bool,
    position: usize,
    end: Arc<Mutex<FeedEnd>>,
}

impl Feed {
    /// `inner`'s first `left` frames; the returned handle says how the feed ended.
    pub fn new(
        inner: Box<dyn Sequence>,
        left: usize,
        tap: Option<Visualiser>,
        skip_bad_frames: bool,
    ) -> (Self, Arc<Mutex<FeedEnd>>) {
        let end = Arc::new(Mutex::new(FeedEnd::default()));
        let feed = Self {
            inner,
            left,
            tap,
            skip_bad_frames,
            position: 0,
            end: end.clone(),
        };
        (feed, end)
    }

    fn end(&self) -> std::sync::MutexGuard<'_, FeedEnd> {
        self.end.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl Sequence for Feed {
    fn info(&self) -> &SequenceInfo {
        self.inner.info()
    }

    fn next_frame(&mut self) -> Option<cnnslam_dataset::Result<Frame>> {
        loop {
            if self.left == 0 {
                return None;
            }
            if cnnslam_interrupt::requested() {
                self.end().interrupted = true;
                return None;
            }
            self.left -= 1;
            let index = self.position;
            self.position += 1;
            match self.inner.next_frame()? {
                Ok(f) => {
                    if let Some(tap) = &self.tap {
                        tap.image(f.index, f.timestamp, Arc::new(f.rgb.clone()));
                    }
                    return Some(Ok(f));
                }
                Err(e) if self.skip_bad_frames => {
                    eprintln!("warning: frame {index} skipped: {e}");
                    self.end().skipped.push(SkippedFrame {
                        index,
                        error: e.to_string(),
                    });
                }
                Err(e) => {
                    self.end().error = Some((index, e));
                    return None;
                }
            }
        }
    }
}

#[cfg(test)]
// Test arithmetic on small, known numbers: the casts cannot lose anything.
#[allow(
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_precision_loss,
    clippy::cast_sign_loss
)]
mod tests {
    use super::*;

    /// Frames 0..n, frame `bad` unreadable.
    struct WithBadFrame {
        info: SequenceInfo,
        next: usize,
        n: usize,
        bad: usize,
    }

    impl Sequence for WithBadFrame {
        fn info(&self) -> &SequenceInfo {
            &self.info
        }

        fn next_frame(&mut self) -> Option<cnnslam_dataset::Result<Frame>> {
            if self.next == self.n {
                return None;
            }
            self.next += 1;
            let i = self.next - 1;
            if i == self.bad {
                let path = std::path::Path::new("rgb/3.png");
                return Some(cnnslam_dataset::load_rgb(path).map(|_| unreachable!()));
            }
            Some(Ok(Frame {
                index: i,
                timestamp: i as f64,
                name: String::new(),
                rgb: image::RgbImage::new(4, 3),
                depth: None,
                labels: None,
                world_from_camera: None,
            }))
        }
    }

    fn sequence() -> Box<dyn Sequence> {
        let calibration = cnnslam_core::TUM_DEFAULT;
        Box::new(WithBadFrame {
            info: SequenceInfo {
                format: cnnslam_dataset::Format::Folder,
                root: "memory".into(),
                frame_count: 5,
                duration_secs: 4.0,
                calibration,
                calibration_source: "test".into(),
                undistorting: false,
                has_depth: false,
                has_poses: false,
                has_labels: false,
                depth_frames: 0,
                pose_frames: 0,
                label_frames: 0,
                notes: Vec::new(),
            },
            next: 0,
            n: 5,
            bad: 3,
        })
    }

    fn indices(feed: &mut Feed) -> Vec<usize> {
        std::iter::from_fn(|| feed.next_frame())
            .map(|f| f.expect("only good frames come out").index)
            .collect()
    }

    #[test]
    fn an_unreadable_frame_ends_the_feed_and_is_reported() {
        let (mut feed, end) = Feed::new(sequence(), usize::MAX, None, false);
        assert_eq!(indices(&mut feed), vec![0, 1, 2]);
        let end = end.lock().expect("lock");
        let (index, e) = end.error.as_ref().expect("the bad frame");
        assert_eq!(*index, 3);
        assert!(e.to_string().contains("rgb/3.png"), "{e}");
        assert!(!end.interrupted);
    }

    #[test]
    fn skipping_goes_on_and_lists_the_frame() {
        let (mut feed, end) = Feed::new(sequence(), usize::MAX, None, true);
        assert_eq!(indices(&mut feed), vec![0, 1, 2, 4]);
        let end = end.lock().expect("lock");
        assert!(end.error.is_none());
        assert_eq!(end.skipped.len(), 1);
        assert_eq!(end.skipped[0].index, 3);
    }

    #[test]
    fn the_frame_limit_counts_skipped_frames() {
        let (mut feed, _) = Feed::new(sequence(), 4, None, true);
        assert_eq!(indices(&mut feed), vec![0, 1, 2]);
    }
}
