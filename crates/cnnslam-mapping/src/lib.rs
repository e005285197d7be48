//! A keyframe's depth in CNN-SLAM (dissertation §5.3.2–5.3.3, ALGORITHM.md §3–§4).
//!
//! - [`affine`]: relative (affine-invariant inverse depth) predictions aligned to the
//!   propagated depth before the fusion;
//! - [`fusion`]: the CNN prediction rescaled to this camera (eq. 5.5) and fused with the depth
//!   propagated from the previous keyframe (eq. 5.6–5.10);
//! - [`stereo`]: semi-dense small-baseline stereo of every tracked frame against the keyframe
//!   (LSD-SLAM's epipolar search) and the uncertainty-weighted update of the keyframe;
//! - [`regularise`]: smoothing among consistent neighbours and hole filling;
//! - [`semantic`]: the class evidence of each keyframe pixel, accumulated over the keyframes
//!   that see it (§5.3.4).
//!
//! Stereo works in inverse depth, as LSD-SLAM does; the CNN fusion is written in depth in the
//! dissertation and is computed in depth here ([`DepthMap`] converts).

pub mod affine;
pub mod correction;
mod depth_map;
pub mod fusion;
mod propagate;
pub mod regularise;
pub mod semantic;
pub mod stereo;

pub use depth_map::{DepthMap, InverseDepthMap};
pub use propagate::{propagate, propagate_by, warp, Warp};
