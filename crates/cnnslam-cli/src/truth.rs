//! What `cnnslam eval` scores a run against: a dataset folder, whose frames are read where
//! they are needed, or a ROS 2 bag, which is streamed once.

use std::collections::BTreeSet;

use anyhow::Result;
use cnnslam_bag::BagSequence;
use cnnslam_core::{Frame, Pose};
use cnnslam_dataset::{FileSequence, Load, Sequence, SequenceInfo};

pub enum Truth {
    Folder(Box<FileSequence>),
    Bag(Box<BagSequence>),
}

impl Truth {
    pub fn info(&self) -> &SequenceInfo {
        match self {
            Self::Folder(s) => s.info(),
            Self::Bag(s) => s.info(),
        }
    }

    pub fn poses(&self) -> Vec<(f64, Pose)> {
        match self {
            Self::Folder(s) => s.ground_truth(),
            Self::Bag(s) => Sequence::ground_truth(s.as_ref()),
        }
    }

    pub fn timestamps(&self) -> Vec<f64> {
        match self {
            Self::Folder(s) => s.timestamps(),
            Self::Bag(s) => s.timestamps(),
        }
    }

    /// Hands each frame of `wanted` (indices), in order, with the ground-truth images `load`
    /// asks for, to `visit`.
    pub fn visit(
        &mut self,
        wanted: &BTreeSet<usize>,
        load: Load,
        mut visit: impl FnMut(&Frame) -> Result<()>,
    ) -> Result<()> {
        let Some(&last) = wanted.last() else {
            return Ok(());
        };
        match self {
            Self::Folder(s) => {
                s.set_load(load);
                for &i in wanted {
                    visit(&s.frame(i)?)?;
                }
            }
            Self::Bag(s) => {
                s.set_load(load);
                while let Some(frame) = s.next_frame() {
                    let frame = frame?;
                    if wanted.contains(&frame.index) {
                        visit(&frame)?;
                    }
                    if frame.index >= last {
                        break;
                    }
                }
            }
        }
        Ok(())
    }
}
