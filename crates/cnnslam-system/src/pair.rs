//! One edge of the pose graph: the relative pose of two keyframes measured by aligning them
//! both ways (each one's image against the other's depth), checked, and weighted by the
//! alignment's Hessian and the two directions' disagreement; in Sim(3) also the ratio of their
//! depth units. Used by the graph thread (and only there).

use cnnslam_core::sim3::Matrix7;
use cnnslam_core::{Pose, Sim3};
use cnnslam_map::{relative_scale, ScaleMeasurement, StoredKeyframe};
use cnnslam_tracking::{rotated_starts, track_from_starts, Brightness, TrackResult};
use nalgebra::{Matrix6, Vector6};

use crate::config::SlamConfig;

/// A relative pose measured between two keyframes.
pub struct Measured {
    /// `S_a⁻¹ S_b` for the edge from `a` to `b` (scale 1 in SE(3)).
    pub a_from_b: Sim3,
    /// In the tangent space `[ρ; ω; σ]`; SE(3) takes the first six rows and columns.
    pub information: Matrix7,
}

/// The pose of keyframe `b` relative to keyframe `a`, `T_a⁻¹ T_b`, by aligning `b`'s image
/// against `a`'s depth and `a`'s against `b`'s, from `a_from_b_guess` (and, with `wide`, the
/// best of the rotated starts around it): `None` unless both alignments pass the tracker's
/// checks and agree ([`directions_agree`]). The pose is halfway between the two directions'
/// ([`midpoint`]); the information is the forward
/// alignment's, scaled by `information_scale`, with the two directions' disagreement and
/// the depth's error over this baseline and under a tilt added to its covariance
/// ([`edge_covariance`]).
///
/// With `similarity` (Sim(3) nodes) the edge also carries the scale of `b`'s depth units in
/// `a`'s, measured at both alignments ([`relative_scale`]); the backward alignment, made in
/// `b`'s units, is compared in `a`'s, and the two scales must agree as well.
pub fn measure(
    config: &SlamConfig,
    ka: &StoredKeyframe,
    kb: &StoredKeyframe,
    a_from_b_guess: Pose,
    wide: bool,
    similarity: bool,
) -> Option<Measured> {
    let settings = &config.graph;
    let align = |reference: &StoredKeyframe, image: &StoredKeyframe, guess: Pose| {
        let mut starts = vec![guess];
        if wide {
            for &degrees in &config.tracking.recovery_rotations_deg {
                starts.extend(rotated_starts(&guess, degrees.to_radians()));
            }
        }
        track_from_starts(
            &reference.keyframe.reference,
            &image.pyramid,
            &starts,
            Brightness::default(),
            // Nothing predicts a keyframe pair's relative pose but the graph's estimate,
            // which the edge is there to correct: no motion prior.
            None,
            &config.tracker,
        )
        .filter(|r: &TrackResult| r.ok)
    };
    // Forward: b's image against a's depth gives b_from_a (in a's units); backward the other
    // way (in b's).
    let forward = align(ka, kb, a_from_b_guess.inverse())?;
    let (scale, log_information) = if similarity {
        let m = depth_scale(config, ka, kb, &forward.pose)?;
        (m.scale, settings.information_scale / m.log_variance)
    } else {
        (1.0, 0.0)
    };
    let in_b_units = |pose: Pose, factor: f64| {
        let mut p = pose;
        p.translation.vector *= factor;
        p
    };
    let backward = align(kb, ka, in_b_units(forward.pose.inverse(), 1.0 / scale))?;
    if similarity {
        let back = depth_scale(config, kb, ka, &backward.pose)?;
        if (scale * back.scale).ln().abs() > settings.similarity.max_disagreement {
            return None;
        }
    }
    let loop_error = forward.pose * in_b_units(backward.pose, scale);
    let depth = mean_depth(ka);
    if !directions_agree(settings, &loop_error, &forward.pose, depth) {
        return None;
    }
    let rigid = forward.information * settings.information_scale;
    let a_from_b = midpoint(&forward.pose.inverse(), &loop_error);
    let added = edge_covariance(
        config,
        ka,
        kb,
        &a_from_b,
        &forward.pose,
        &disagreement_covariance(&loop_error),
    );
    Some(Measured {
        a_from_b: Sim3::new(a_from_b, scale),
        information: similarity_information(
            with_covariance(&rigid, &added),
            scale,
            log_information,
        ),
    })
}

/// What an edge from `ka` to `kb` adds to the covariance of its alignment's Hessian: the
/// `disagreement` of its two directions along the diagonal (zeros for an edge the tracker
/// placed alone), what the depth's error gives a pose over the baseline of `a_from_b`
/// ([`baseline_covariance`]), and how far the alignment from `b_from_a` moves against a
/// tilted depth ([`tilt_covariance`]).
pub fn edge_covariance(
    config: &SlamConfig,
    ka: &StoredKeyframe,
    kb: &StoredKeyframe,
    a_from_b: &Pose,
    b_from_a: &Pose,
    disagreement: &Vector6<f64>,
) -> Matrix6<f64> {
    let baseline = baseline_covariance(a_from_b, mean_depth(ka), config.graph.baseline_error);
    Matrix6::from_diagonal(&(disagreement + baseline)) + tilt_covariance(config, ka, kb, b_from_a)
}

/// How far the alignment of `b`'s image against `a`'s depth moves when that depth is tilted
/// by `[graph] depth_tilt` per unit of normalised image coordinate, left-right and up-down
/// (`d ← d (1 + τ x/z)`, then `y/z`), as a covariance: `Σ_k δ_k δ_kᵀ` with `δ_k` the moved
/// pose as a left perturbation of `b_from_a` (the tangent space of the tracker's
/// information). A network's depth errs by such smooth fields; where the scene cannot tell a
/// turn from a sideways step (a bare wall) the tilt moves the pose along exactly that
/// direction, which the Hessian, computed as if the depth were exact, does not see.
fn tilt_covariance(
    config: &SlamConfig,
    ka: &StoredKeyframe,
    kb: &StoredKeyframe,
    b_from_a: &Pose,
) -> Matrix6<f64> {
    #[expect(clippy::cast_possible_truncation)]
    let tilt = config.graph.depth_tilt as f32;
    let mut covariance = Matrix6::zeros();
    if tilt == 0.0 {
        return covariance;
    }
    for axis in 0..2 {
        let tilted = ka.keyframe.reference.with_depth_scaled(|x, y| {
            let along = if axis == 0 { x } else { y };
            (1.0 + tilt * along).max(0.1)
        });
        let moved = track_from_starts(
            &tilted,
            &kb.pyramid,
            &[*b_from_a],
            Brightness::default(),
            None,
            &config.tracker,
        );
        if let Some(m) = moved {
            let delta = cnnslam_core::se3::log(&(m.pose * b_from_a.inverse()));
            covariance += delta * delta.transpose();
        }
    }
    covariance
}

/// The mean depth of a keyframe's tracking points (the inverse of their mean inverse depth).
fn mean_depth(keyframe: &StoredKeyframe) -> f64 {
    1.0 / keyframe.keyframe.reference.mean_inverse_depth.max(1e-6)
}

/// The relative pose halfway between the two directions' estimates: `a_from_b` as the forward
/// alignment measured it, moved by half of `loop_error` (the backward estimate as a right
/// perturbation of it, [`disagreement_covariance`]). Each direction measures the translation in the
/// scale of the depth it aligns against; halfway, in the mean of the two keyframes' scales,
/// so a keyframe whose depth is further off pulls its edges less off.
fn midpoint(a_from_b: &Pose, loop_error: &Pose) -> Pose {
    use cnnslam_core::se3::{exp, log};
    *a_from_b * exp(&(log(loop_error) * 0.5))
}

/// Whether a pair's two alignments agree: their `loop_error` (`b_from_a · a_from_b`) within
/// `max_disagreement_deg` of rotation, and its translation within `max_disagreement_ratio` of
/// the mean `depth` across the measured translation (`b_from_a`'s) and that plus
/// `max_scale_disagreement` of the translation's length along it. Each keyframe's depth has
/// its own scale error (a network's prediction is a few per cent off, each one differently),
/// and each direction measures the translation in the scale of the depth it aligns against,
/// so a true pair's directions differ along the translation by the difference of the two
/// scales times its length; a wrong pair's differ across it and in rotation.
fn directions_agree(
    settings: &crate::config::GraphConfig,
    loop_error: &Pose,
    b_from_a: &Pose,
    depth: f64,
) -> bool {
    let error = loop_error.translation.vector;
    let translation = b_from_a.translation.vector;
    let length = translation.norm();
    let along = if length > 0.0 {
        error.dot(&translation) / length
    } else {
        0.0
    };
    let across = (error.norm_squared() - along * along).max(0.0).sqrt();
    let bar = settings.max_disagreement_ratio * depth;
    loop_error.rotation.angle().to_degrees() <= settings.max_disagreement_deg
        && across <= bar
        && along.abs() <= bar + settings.max_scale_disagreement * length
}

/// The covariance of a two-way measurement whose directions disagree by `loop_error`
/// (`b_from_a · a_from_b`, the backward estimate as a right perturbation `exp(δ)` of the
/// forward one): the disagreement's components squared, `diag(δ²)`, to be added to the
/// Hessian's, so an edge the two alignments do not pin down pulls less.
fn disagreement_covariance(loop_error: &Pose) -> Vector6<f64> {
    let delta = cnnslam_core::se3::log(loop_error);
    delta.component_mul(&delta)
}

/// The covariance that an error of `share` in the keyframes' depth gives a relative pose
/// `a_from_b` seen at mean `depth`: `(share |t|)²` on each translation component and
/// `(share |t| / depth)²` on each rotation component (radians). An alignment against depth
/// that is off by a smooth field of relative error ε trades translation for rotation in
/// proportion to the baseline (a point at depth `d` moves by `|t| ε / d` of the view more
/// or less than the depth says), which the Hessian, computed as if the depth were exact, does
/// not see: without this a long edge across a bare wall, wrong by degrees, held as firmly as
/// a short one, and a loop's correction went into the short ones. Odometry's error grows
/// with the distance travelled in the same way.
fn baseline_covariance(a_from_b: &Pose, depth: f64, share: f64) -> Vector6<f64> {
    let translation = share * a_from_b.translation.vector.norm();
    let rotation = translation / depth.max(1e-6);
    let (t2, r2) = (translation * translation, rotation * rotation);
    Vector6::new(t2, t2, t2, r2, r2, r2)
}

/// The information `Ω = (Ω_H⁻¹ + added)⁻¹`: `added` (in the tangent space `[ρ; ω]`)
/// joined to the covariance of the alignment's information.
pub fn with_covariance(information: &Matrix6<f64>, added: &Matrix6<f64>) -> Matrix6<f64> {
    if added.iter().all(|&a| a == 0.0) {
        return *information;
    }
    let Some(covariance) = information.try_inverse() else {
        return *information;
    };
    let inflated = covariance + added;
    let symmetric = (inflated + inflated.transpose()) * 0.5;
    symmetric
        .try_inverse()
        .map_or(*information, |m| (m + m.transpose()) * 0.5)
}

/// [`relative_scale`] of `b`'s depth to `a`'s with `b_from_a` (in `a`'s units), at the
/// configured level.
pub fn depth_scale(
    config: &SlamConfig,
    ka: &StoredKeyframe,
    kb: &StoredKeyframe,
    b_from_a: &Pose,
) -> Option<ScaleMeasurement> {
    let s = &config.graph.similarity;
    let level = s.level.min(kb.pyramid.levels.len().saturating_sub(1));
    relative_scale(
        &ka.keyframe.reference,
        &kb.keyframe.reference,
        kb.pyramid.levels.get(level)?,
        level,
        b_from_a,
        s.min_points,
    )
}

/// A Sim(3) edge's information from the rigid alignment's (in the tangent space of the
/// rigid `a_from_b` perturbed on the right, translation in `a`'s units) and the scale's: a
/// right perturbation `ρ` of the similarity of scale `s` moves its translation by `s R ρ`,
/// the rigid one's by `R ρ`, so the translation rows and columns take a factor `s`.
pub fn similarity_information(rigid: Matrix6<f64>, scale: f64, log_information: f64) -> Matrix7 {
    let mut j = Matrix6::identity();
    for k in 0..3 {
        j[(k, k)] = scale;
    }
    let mut information = Matrix7::zeros();
    information
        .fixed_view_mut::<6, 6>(0, 0)
        .copy_from(&(j * rigid * j));
    information[(6, 6)] = log_information;
    information
}

#[cfg(test)]
mod tests {
    use super::*;
    use cnnslam_map::Keyframe;
    use cnnslam_synth::{preset, Synthesizer};
    use cnnslam_tracking::{KeyframeReference, Plane, Pyramid};
    use std::sync::Arc;

    /// The 300-frame path of `name` at 320×240.
    fn render(name: &str) -> Synthesizer {
        let mut synth = preset(name).expect("preset");
        synth.frames = 300;
        synth.width = Some(320);
        synth.height = Some(240);
        Synthesizer::new(synth, None).expect("synth")
    }

    /// Frame `i` of the render as a finished keyframe with exact depth.
    fn stored(s: &Synthesizer, i: usize, config: &SlamConfig) -> StoredKeyframe {
        stored_in_units(s, i, config, 1.0)
    }

    /// The same with its depth in units `units` times the metre (as a stereo-only map's
    /// keyframe whose scale has drifted).
    fn stored_in_units(
        s: &Synthesizer,
        i: usize,
        config: &SlamConfig,
        units: f32,
    ) -> StoredKeyframe {
        let f = s.render_frame(i);
        let pyramid = Pyramid::new(
            Plane::from_rgb(&f.rgb),
            &s.intrinsics(),
            config.tracker.pyramid_levels,
        );
        let rho: Vec<f32> = f
            .depth
            .pixels()
            .map(|d| if d.0[0] > 0.0 { units / d.0[0] } else { 0.0 })
            .collect();
        let variance = rho.iter().map(|r| (0.01 * r).powi(2)).collect::<Vec<_>>();
        let reference = KeyframeReference::new(&pyramid, &rho, &variance, &config.tracker);
        let keyframe = Keyframe {
            id: i,
            frame_index: i,
            timestamp: s.timestamp(i),
            world_from_keyframe: s.poses()[i],
            parent: None,
            reference,
            exact_depth: true,
            thumbnail: None,
        };
        StoredKeyframe {
            keyframe: Arc::new(keyframe),
            pyramid,
        }
    }

    /// A place seen again turned by 14.6° (the `rotation` preset, a camera turning about its
    /// centre): the thumbnails match at a shift whose rotation is within 3° of the truth, and
    /// the pair is measured from it; from the unturned pose (with the rotated starts) it is
    /// not.
    #[test]
    fn a_place_seen_again_turned_is_measured_from_the_thumbnails_shift() {
        let config = SlamConfig::defaults().expect("defaults");
        let s = render("rotation");
        let (a, b) = (stored(&s, 0, &config), stored(&s, 13, &config));
        let truth = s.poses()[0].inverse() * s.poses()[13];
        let turned = truth.rotation.angle().to_degrees();
        assert!((13.0..17.0).contains(&turned), "{turned}");
        let thumbnail =
            |k: &StoredKeyframe| cnnslam_map::Thumbnail::of(&k.pyramid).expect("thumbnail");
        let (ta, tb) = (thumbnail(&a), thumbnail(&b));
        let m = ta.best_match(&tb);
        assert!(m.similarity > ta.similarity(&tb) + 0.1, "{m:?}");
        let guess = ta.rotation_for(m.shift);
        let off = (guess.rotation.inverse() * truth.rotation)
            .angle()
            .to_degrees();
        assert!(off < 3.0, "the shift's rotation is {off}° off");
        let measured = measure(&config, &a, &b, guess, true, false).expect("from the shift");
        let error = measured.a_from_b.rigid.inverse() * truth;
        assert!(error.rotation.angle().to_degrees() < 0.3, "{error:?}");
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        let unturned = measure(&config, &a, &b, Pose::identity(), true, false);
        assert!(
            unturned
                .is_none_or(|m| (m.a_from_b.rigid.inverse() * truth).rotation.angle()
                    > 0.3_f64.to_radians()),
            "measured without the shift's guess too"
        );
    }

    /// Sim(3): the second keyframe's depth in units 1.2 times the first's. The edge measures
    /// the scale (1.2 within 1 %) and the relative pose in the first's units; the two-way
    /// check compares the backward alignment (in the second's units) in the first's. A wrong
    /// candidate is refused as in SE(3).
    #[test]
    fn similarity_edges_measure_the_scale_between_keyframes() {
        let mut config = SlamConfig::defaults().expect("defaults");
        config.mapping.cnn = false;
        let s = render("loop");
        let a = stored(&s, 0, &config);
        let b = stored_in_units(&s, 8, &config, 1.2);
        let far = stored_in_units(&s, 150, &config, 1.2);
        let truth = s.poses()[0].inverse() * s.poses()[8];
        let m = measure(&config, &a, &b, truth, false, true).expect("a true pair");
        assert!(
            (m.a_from_b.scale / 1.2 - 1.0).abs() < 0.01,
            "{m:?}",
            m = m.a_from_b
        );
        let error = m.a_from_b.rigid.inverse() * truth;
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        assert!(error.rotation.angle().to_degrees() < 0.2, "{error:?}");
        assert!(m.information[(6, 6)] > 0.0);
        for wide in [false, true] {
            assert!(measure(&config, &a, &far, Pose::identity(), wide, true).is_none());
        }
    }

    /// A true pair 1 m apart (the `loop` preset's start and frame 255, where the lap comes
    /// back), the second keyframe's depth 8 % too near (each prediction has its own scale
    /// error): the two directions differ along the translation by about that share of it, and
    /// the pair is accepted, its direction right and its length halfway between the two
    /// depths' scales (1 and 1 / 1.08); without the allowance for scale it is refused, as
    /// `loop`'s true loop pair was with degraded-gt seed 8.
    #[test]
    fn a_true_pair_whose_depths_differ_in_scale_is_accepted() {
        let mut config = SlamConfig::defaults().expect("defaults");
        let s = render("loop");
        let a = stored(&s, 0, &config);
        let b = stored_in_units(&s, 255, &config, 1.08);
        let truth = s.poses()[0].inverse() * s.poses()[255];
        let length = truth.translation.vector.norm();
        assert!(length > 0.8, "{length}");
        let m = measure(&config, &a, &b, truth, true, false).expect("a true pair");
        let t = m.a_from_b.rigid.translation.vector;
        let turned = t.angle(&truth.translation.vector).to_degrees();
        assert!(turned < 1.0, "{turned}°");
        let halfway = (1.0 + 1.0 / 1.08) / 2.0;
        assert!(
            (t.norm() / length / halfway - 1.0).abs() < 0.01,
            "{} m",
            t.norm()
        );
        config.graph.max_scale_disagreement = 0.0;
        assert!(measure(&config, &a, &b, truth, true, false).is_none());
    }

    /// Tilting the depth moves an alignment in proportion to its baseline: a keyframe against
    /// itself does not move (no parallax), one 0.3 m away does, and most along the
    /// translation and the turn about the axis across it; with `depth_tilt = 0` nothing.
    #[test]
    fn a_tilted_depth_moves_a_pair_with_a_baseline() {
        let mut config = SlamConfig::defaults().expect("defaults");
        config.graph.depth_tilt = 0.1;
        let s = render("loop");
        let a = stored(&s, 0, &config);
        let (near, far) = (stored(&s, 1, &config), stored(&s, 30, &config));
        let pose = |i: usize| s.poses()[i].inverse() * s.poses()[0];
        let length = pose(30).translation.vector.norm();
        assert!(length > 0.2, "{length}");
        let same = tilt_covariance(&config, &a, &a, &Pose::identity());
        let short = tilt_covariance(&config, &a, &near, &pose(1));
        let long = tilt_covariance(&config, &a, &far, &pose(30));
        assert!(same.trace() < 1e-8, "{same}");
        assert!(long.trace() > 1e-5, "{long}");
        assert!(long.trace() > 10.0 * short.trace(), "{short} {long}");
        let sideways = long.fixed_view::<3, 3>(0, 0).trace();
        assert!(sideways > 0.2 * length * length * 1e-4, "{long}");
        config.graph.depth_tilt = 0.0;
        assert_eq!(
            tilt_covariance(&config, &a, &far, &pose(30)),
            Matrix6::zeros()
        );
    }

    /// The bar itself: 9 cm of disagreement along a 1 m translation at 2.7 m depth passes (2 %
    /// of the depth plus 10 % of the length); across it, or with no allowance for scale, not.
    #[test]
    fn directions_may_differ_along_the_translation_by_its_scale() {
        let mut settings = SlamConfig::defaults().expect("defaults").graph;
        let b_from_a = Pose::translation(0.0, 0.0, 1.0);
        let along = Pose::translation(0.0, 0.0, 0.09);
        let across = Pose::translation(0.09, 0.0, 0.0);
        assert!(directions_agree(&settings, &along, &b_from_a, 2.7));
        assert!(!directions_agree(&settings, &across, &b_from_a, 2.7));
        assert!(!directions_agree(&settings, &along, &Pose::identity(), 2.7));
        settings.max_scale_disagreement = 0.0;
        assert!(!directions_agree(&settings, &along, &b_from_a, 2.7));
    }

    /// No disagreement leaves the information as it is; a disagreement of 1 cm along x (where
    /// the Hessian alone says 1 mm) makes that direction about as uncertain as 1 cm and leaves
    /// the others nearly unchanged.
    #[test]
    fn disagreement_widens_an_edges_covariance_where_the_directions_differ() {
        let information = Matrix6::from_diagonal(&Vector6::new(1e6, 1e6, 1e6, 1e8, 1e8, 1e8));
        let widen = |loop_error: &Pose| {
            with_covariance(
                &information,
                &Matrix6::from_diagonal(&disagreement_covariance(loop_error)),
            )
        };
        assert_eq!(widen(&Pose::identity()), information);
        let off = Pose::translation(0.01, 0.0, 0.0);
        let widened = widen(&off);
        assert!(
            (1.0 / widened[(0, 0)] - (1e-6 + 1e-4)).abs() < 1e-9,
            "{widened}"
        );
        assert!((widened[(1, 1)] / 1e6 - 1.0).abs() < 1e-9);
        assert!((widened[(3, 3)] / 1e8 - 1.0).abs() < 1e-9);
    }

    /// The depth's error widens an edge in proportion to its baseline: none for a pair at the
    /// same place, `(ε |t|)²` in translation and `(ε |t| / d)²` in rotation otherwise, so a
    /// long edge holds less than a short one of the same Hessian.
    #[test]
    fn a_longer_baseline_gives_an_edge_a_wider_covariance() {
        assert_eq!(
            baseline_covariance(&Pose::identity(), 2.0, 0.05),
            Vector6::zeros()
        );
        let long = baseline_covariance(&Pose::translation(0.3, 0.0, 0.4), 2.0, 0.05);
        for k in 0..3 {
            assert!((long[k] - 0.025f64.powi(2)).abs() < 1e-12, "{long}");
            assert!((long[k + 3] - 0.0125f64.powi(2)).abs() < 1e-12, "{long}");
        }
        let information = Matrix6::from_diagonal(&Vector6::new(1e6, 1e6, 1e6, 1e8, 1e8, 1e8));
        let short = baseline_covariance(&Pose::translation(0.05, 0.0, 0.0), 2.0, 0.05);
        let (held_long, held_short) = (
            with_covariance(&information, &Matrix6::from_diagonal(&long)),
            with_covariance(&information, &Matrix6::from_diagonal(&short)),
        );
        for k in 0..6 {
            assert!(held_long[(k, k)] < held_short[(k, k)]);
            assert!(held_short[(k, k)] < information[(k, k)]);
        }
        assert_eq!(
            baseline_covariance(&Pose::translation(0.3, 0.0, 0.4), 2.0, 0.0),
            Vector6::zeros()
        );
    }

    /// Two keyframes of the same view, from a guess 5 cm and 3° off and from the same pose (as a
    /// candidate found by appearance is tried): the two-way alignment measures their true
    /// relative pose, and their thumbnails clear the appearance bar. A keyframe of another part
    /// of the room, claimed to be where the first is (a wrong loop candidate), is refused even
    /// with the wide search, and its thumbnail does not clear the bar.
    #[test]
    fn two_way_alignment_measures_true_pairs_and_refuses_wrong_ones() {
        let config = SlamConfig::defaults().expect("defaults");
        let s = render("loop");
        let (a, b, far) = (
            stored(&s, 0, &config),
            stored(&s, 8, &config),
            stored(&s, 150, &config),
        );
        let truth = s.poses()[0].inverse() * s.poses()[8];
        let off = cnnslam_core::se3::exp(&nalgebra::Vector6::new(0.05, 0.0, 0.0, 0.0, 0.05, 0.0));
        let m = measure(&config, &a, &b, truth * off, false, false).expect("a true pair");
        let error = m.a_from_b.rigid.inverse() * truth;
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        assert!(error.rotation.angle().to_degrees() < 0.2, "{error:?}");
        // The motion prior is for frames tracked on from the last: a pair's alignment has no
        // prediction but the guess that its edge is there to correct, and ignores it.
        let mut held = config.clone();
        held.tracker.motion_prior = 1000.0;
        let same = measure(&held, &a, &b, truth * off, false, false).expect("a true pair");
        assert_eq!(same.a_from_b.rigid, m.a_from_b.rigid);
        let view_change = (s.poses()[0].inverse() * s.poses()[150]).rotation.angle();
        assert!(
            view_change.to_degrees() > 30.0,
            "the far keyframe must look elsewhere"
        );
        for wide in [false, true] {
            assert!(
                measure(&config, &a, &far, Pose::identity(), wide, false).is_none(),
                "a wrong candidate was accepted (wide {wide})"
            );
        }
        // A candidate found by appearance is aligned from the same pose.
        let alike =
            measure(&config, &a, &b, Pose::identity(), true, false).expect("from the same pose");
        let error = alike.a_from_b.rigid.inverse() * truth;
        assert!(error.translation.vector.norm() < 5e-3, "{error:?}");
        let thumbnail =
            |k: &StoredKeyframe| cnnslam_map::Thumbnail::of(&k.pyramid).expect("thumbnail");
        let (ta, tb, tf) = (thumbnail(&a), thumbnail(&b), thumbnail(&far));
        // 0.94 and 0.67 (the shipped bar is 0.8).
        let bar = config.graph.appearance_similarity;
        assert!(
            f64::from(ta.similarity(&tb)) > bar,
            "{}",
            ta.similarity(&tb)
        );
        assert!(
            f64::from(ta.similarity(&tf)) < bar,
            "{}",
            ta.similarity(&tf)
        );
    }
}
