//! The viewer's default layout for a run: the map in 3D beside the camera, the current
//! keyframe, its uncertainty and the plots. A user's own layout in the viewer takes precedence
//! (it is sent as the default, not as the active blueprint).

use re_sdk::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial2DView, Spatial3DView, TimeSeriesView, Vertical,
};

#[must_use]
pub fn run_layout() -> Blueprint {
    let row = |views: Vec<ContainerLike>| ContainerLike::from(Horizontal::new(views));
    let images = row(vec![
        Spatial2DView::new("camera")
            .with_origin("world/camera/image")
            .into(),
        Spatial2DView::new("keyframe: image, depth, classes")
            .with_origin("world/keyframe/image")
            .into(),
        Spatial2DView::new("keyframe depth σ")
            .with_origin("keyframe")
            .into(),
    ]);
    let plots = row(vec![
        TimeSeriesView::new("tracking")
            .with_origin("plots/tracking")
            .into(),
        TimeSeriesView::new("time per frame (ms)")
            .with_origin("plots/time")
            .into(),
        TimeSeriesView::new("stereo observations fused")
            .with_origin("plots/stereo")
            .into(),
        TimeSeriesView::new("running ATE (m)")
            .with_origin("plots/ate")
            .into(),
    ]);
    let side = Vertical::new([images, plots]);
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("map").with_origin("world").into(),
            side.into(),
        ])
        .with_column_shares(vec![0.5, 0.5]),
    )
}
