//! The depth and segmentation network of CNN-SLAM (dissertation Chapter 4, ALGORITHM.md §7):
//! an FCRN-style encoder-decoder, trained with burn on the CPU.

pub mod camera;
pub mod checkpoint;
pub mod data;
pub mod efficientnet;
pub mod evaluate;
#[cfg(feature = "onnx")]
pub mod export;
pub mod loss;
pub mod model;
pub mod plot;
pub mod pretrained;
pub mod resume;
pub mod train;
pub mod upprojection;
