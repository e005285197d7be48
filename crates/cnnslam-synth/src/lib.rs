//! Procedural, ray-traced indoor sequences with exact ground truth: RGB, depth along the optical
//! axis, 4-class labels and camera-to-world poses, deterministic from a seed.
//!
//! A [`Synthesizer`] turns a [`SynthConfig`] (one of the presets in `configs/synth/`) into a
//! room, a camera path and then frames, one at a time. No file I/O happens here.

mod bvh;
mod furniture;
mod geometry;
mod layout;
mod preset;
mod render;
mod scene;
mod sensor;
mod texture;
mod trajectory;

pub use geometry::{Aabb, Ray, Shape, Vec3};
pub use layout::{RoomConfig, RoomKind};
pub use preset::{
    embedded_trajectory, preset, CameraModel, SynthConfig, SynthError, Synthesizer, ViewSpread,
    PRESETS,
};
pub use render::{
    check_daylight, check_surface_detail, gaussian_blur, render, render_moving, srgb_encode,
    RenderConfig, RenderedFrame, Shutter,
};
pub use scene::{Decal, Light, Object, Scene, ShellSurface};
pub use sensor::{
    auto_exposure, jpeg_round_trip, kinect_depth, srgb_decode, AutoExposure, KinectDepth,
};
pub use texture::Material;
pub use trajectory::{interpolate, look_at, PathKind, TrajectoryConfig};
