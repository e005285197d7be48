//! The four semantic classes of CNN-SLAM (dissertation §4.5.3, NYU 4-class split).

use serde::{Deserialize, Serialize};

/// Label value for "no class" (sky through a window, missing data).
pub const LABEL_NONE: u8 = 255;

/// The class ids written in label PNGs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum SemanticClass {
    /// Floor and ground.
    Floor = 0,
    /// Walls and other vertical structure, including ceiling, doors and windows.
    Wall = 1,
    /// Furniture: tables, shelves, cabinets, sofas, beds, desks.
    LargeStructure = 2,
    /// Props: books, boxes, bottles, balls and other small objects.
    SmallStructure = 3,
}

impl SemanticClass {
    /// All classes in id order.
    pub const ALL: [Self; 4] = [
        Self::Floor,
        Self::Wall,
        Self::LargeStructure,
        Self::SmallStructure,
    ];

    /// The id stored in label images.
    #[must_use]
    pub fn id(self) -> u8 {
        self as u8
    }

    /// The class of a label id, or `None` for 255 and unknown ids.
    #[must_use]
    pub fn from_id(id: u8) -> Option<Self> {
        Self::ALL.get(usize::from(id)).copied()
    }

    /// A short human-readable name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Floor => "floor",
            Self::Wall => "wall",
            Self::LargeStructure => "large structure",
            Self::SmallStructure => "small structure",
        }
    }

    /// A display colour (sRGB) used in label visualisations.
    #[must_use]
    pub fn color(self) -> [u8; 3] {
        match self {
            Self::Floor => [230, 160, 60],
            Self::Wall => [90, 140, 220],
            Self::LargeStructure => [80, 190, 90],
            Self::SmallStructure => [220, 70, 160],
        }
    }
}

/// The index of the largest of four class scores (probabilities, evidence): the first one
/// where several are equal.
#[must_use]
pub fn most_likely(scores: &[f32; 4]) -> usize {
    let mut best = 0;
    for c in 1..4 {
        if scores[c] > scores[best] {
            best = c;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip() {
        for c in SemanticClass::ALL {
            assert_eq!(SemanticClass::from_id(c.id()), Some(c));
        }
        assert_eq!(SemanticClass::from_id(LABEL_NONE), None);
        assert_eq!(SemanticClass::from_id(4), None);
    }

    #[test]
    fn the_largest_score_wins_and_ties_go_to_the_first() {
        assert_eq!(most_likely(&[0.1, 0.2, 0.6, 0.1]), 2);
        assert_eq!(most_likely(&[0.4, 0.4, 0.1, 0.1]), 0);
        assert_eq!(most_likely(&[0.0; 4]), 0);
    }
}
