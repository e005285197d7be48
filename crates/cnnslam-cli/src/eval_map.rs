//! `cnnslam eval run --run`: the run's semantic point map against the truth — each keyframe's map
//! points (before the voxel filter of `map.ply`) against the true depth and labels of their
//! own pixels, and their labels against the true labels of the other keyframes that see them.

use cnnslam_core::{Frame, LABEL_NONE};
use cnnslam_eval::MapSample;
use cnnslam_map::{ExportOptions, KeyframeSurface, RevisitOptions};
use cnnslam_mapping::warp;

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
            let point_depth = surface.trusted_depth(i, trusted);
            let point_label = surface.label(i).map(|(c, _)| c);
            #[expect(clippy::cast_possible_truncation)]
            let (u, v) = ((x * stride) as u32, (y * stride) as u32);
            #[expect(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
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

/// The labels of `surface`'s map points checked in the view of `other`, another keyframe that
/// sees them: each point moved into `other` by the two keyframes' estimated poses, kept where
/// it lands on a pixel whose estimated depth is the same surface (within the revisit merge's
/// tolerance) and that has a true class (`other_truth`, `other`'s sampled true labels).
/// Returns (points checked, labels right).
pub fn labels_in_other_view(
    surface: &KeyframeSurface,
    other: &KeyframeSurface,
    other_truth: &[u8],
) -> (u64, u64) {
    let trusted = ExportOptions::default().max_relative_sigma;
    let tolerance = RevisitOptions::default().depth_tolerance;
    let k = &other.intrinsics;
    let other_from_surface = other.world_from_keyframe.inverse() * surface.world_from_keyframe;
    let moved = warp(
        &surface.depth,
        k.width as usize,
        k.height as usize,
        k,
        &other_from_surface,
    );
    let (mut checked, mut right) = (0, 0);
    for (i, source) in moved.source.iter().enumerate() {
        let Some(j) = source.map(|j| j as usize) else {
            continue;
        };
        let same_surface = other
            .trusted_depth(i, trusted)
            .is_some_and(|d| (moved.depth[i] - d).abs() <= tolerance * d);
        let label = surface
            .label(j)
            .filter(|_| surface.trusted_depth(j, trusted).is_some());
        match (same_surface, label, other_truth.get(i)) {
            (true, Some((c, _)), Some(&t)) if t != LABEL_NONE && t < 4 => {
                checked += 1;
                right += u64::from(c == t);
            }
            _ => {}
        }
    }
    (checked, right)
}
