//! Reading and writing sequences: TUM RGB-D, ICL-NUIM (TUM-compatible release) and plain image
//! folders, calibration files in YAML or TOML, and TUM trajectory files.
//!
//! Frames stream from disk through [`Sequence`]; nothing loads a whole sequence into memory.
//! Every error names the file (and, for text files, the line) and what was expected.

mod calibration;
mod error;
mod files;
mod images;
mod ply;
mod readers;
mod sequence;
mod text;
mod writer;

pub use calibration::{
    calibration_yaml, find_calibration_file, read_calibration, tum_camera_from_name,
};
pub use cnnslam_core::{ICL_NUIM, TUM_DEFAULT, TUM_FR1, TUM_FR2, TUM_FR3};
pub use error::{DatasetError, Result};
pub use files::{is_partial_name, partial_name, partial_name_keeping_extension, write_atomic};
pub use images::{depth_from_metres, depth_to_metres, load_depth_raw, load_labels, load_rgb, save};
pub use ply::{read_ply, write_ply, PlyCloud};
pub use readers::{
    detect_format, flip_y_convention, image_files, open, OpenOptions, UNKNOWN_TUM_CAMERA,
};
pub use sequence::{frame_name, FileSequence, Format, Load, Sequence, SequenceInfo};
pub use text::{
    parse_trajectory, read_list, read_trajectory, trajectory_line, write_trajectory, ListEntry,
};
pub use writer::{Layout, SequenceWriter};
