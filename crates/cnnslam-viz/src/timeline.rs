//! The `time` timeline: dataset stamps are either seconds since the Unix epoch (TUM, ROS bags)
//! or seconds from the sequence start (ICL-NUIM, synthetic, image folders).

/// A dataset timestamp as the viewers show it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TimeStamp {
    /// Seconds since 1970 (shown as a date and time).
    SinceEpoch(f64),
    /// Seconds from the start of the sequence.
    Relative(f64),
}

/// Stamps after this (1973-03-03) are taken for wall-clock times; relative stamps of real
/// sequences are hours at most.
const EPOCH_THRESHOLD_SECS: f64 = 1e8;

impl TimeStamp {
    #[must_use]
    pub fn classify(seconds: f64) -> Self {
        if seconds >= EPOCH_THRESHOLD_SECS {
            Self::SinceEpoch(seconds)
        } else {
            Self::Relative(seconds)
        }
    }

    /// Nanoseconds on the timeline's own scale.
    #[must_use]
    #[expect(clippy::cast_possible_truncation)]
    pub fn nanos(self) -> i64 {
        match self {
            Self::SinceEpoch(s) | Self::Relative(s) => (s * 1e9).round() as i64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tum_stamps_are_wall_clock_and_synthetic_ones_relative() {
        assert_eq!(
            TimeStamp::classify(1_305_031_102.175_304),
            TimeStamp::SinceEpoch(1_305_031_102.175_304)
        );
        assert_eq!(TimeStamp::classify(3.5), TimeStamp::Relative(3.5));
        assert_eq!(TimeStamp::classify(0.033).nanos(), 33_000_000);
    }
}
