//! `cnnslam eval --run`: the run's semantic point map against the truth — each keyframe's map
//! points (before the voxel filter of `map.ply`) against the true depth and labels of their
//! own pixels.

use cnnslam_core::{Frame, LABEL_NONE};
use cnnslam_eval::MapSample;
use cnnslam_map::{ExportOptions, KeyframeSurface};
use cnnslam_mapping::semantic::most_probable_class;

/// The map samples of `surface` against `frame`'s ground truth, or why they cannot be compared.
pub fn samples(
    surface: &KeyframeSurface,
    frame: &Frame,
    stride: usize,
) -> Result<Vec<MapSample>, String> {
    let Some(truth) = &frame.depth else {
        return Err("no ground-truth depth".into());
    };
    let k = &surface.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let (tw, th) = (truth.width() as usize, truth.height() as usize);
    if tw.div_ceil(stride) != w || th.div_ceil(stride) != h {
        return Err(format!(
            "its map is sampled from {}×{} pixels, the ground truth is {tw}×{th}",
            w * stride,
            h * stride
        ));
    }
    let trusted = ExportOptions::default().max_relative_sigma;
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let d = surface.depth[i];
            let point_depth =
                (d > 0.0 && d.is_finite() && surface.sigma[i] <= trusted * d).then_some(d);
            let point_label = surface
                .evidence
                .as_ref()
                .and_then(|e| most_probable_class(&e.sums[i]))
                .map(|(c, _)| c);
            #[allow(clippy::cast_possible_truncation)]
            let (u, v) = ((x * stride) as u32, (y * stride) as u32);
            #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
            let ray = k.unproject(x as f64, y as f64, 1.0).norm() as f32;
            out.push(MapSample {
                point_depth,
                point_label,
                truth_depth: truth.get_pixel(u, v).0[0],
                truth_label: frame
                    .labels
                    .as_ref()
                    .map_or(LABEL_NONE, |l| l.get_pixel(u, v).0[0]),
                ray,
            });
        }
    }
    Ok(out)
}
