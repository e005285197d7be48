//! The mapping thread (dissertation §5.3.2–5.3.3): makes each new keyframe's depth from its
//! prediction and the previous keyframe (eq. 5.5–5.10), refines the current keyframe by stereo
//! with every tracked frame, and hands the tracker each new or refined keyframe.
//!
//! Owns: the current keyframe's depth hypotheses. Receives predictions (from the predictor
//! worker) and tracked frames (from tracking); sends keyframes to tracking and events to the
//! caller.

use std::sync::Arc;
use std::time::Instant;

use cnnslam_core::{Calibration, Intrinsics, Pose};
use cnnslam_mapping::affine::{affine_depth, fit_affine_inverse, median_depth_fit};
use cnnslam_mapping::correction::carry_correction;
use cnnslam_mapping::fusion::{focal_rescale, fuse_keyframe_depth, rescale, scale_offset};
use cnnslam_mapping::regularise::{fill_holes, smooth};
use cnnslam_mapping::semantic::{accumulate_class_evidence, carry_evidence, ClassEvidence};
use cnnslam_mapping::stereo::{refine, RefineStats, RollingShutter, StereoConfig, StereoKeyframe};
use cnnslam_mapping::{propagate_by, warp, DepthMap, InverseDepthMap};
use cnnslam_predict::{most_probable, DepthValues, Prediction};
use cnnslam_tracking::{velocity_since, KeyframeReference, Pyramid, ShutterMotion};
use crossbeam_channel::{never, select, Receiver, Sender};
use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use crate::config::SlamConfig;
use crate::error::SystemError;
use crate::events::{Event, KeyframeDepth, KeyframeRecord, KeyframeTiming, Refinement};
use crate::messages::{PredictedKeyframe, TrackedFrame};
use crate::motion::tracking_shutter;
use cnnslam_map::{Keyframe, ParentEdge, StoredKeyframe, Thumbnail};
use image::RgbImage;
use nalgebra::Vector6;

/// The keyframe being refined.
struct Current {
    keyframe: Arc<Keyframe>,
    pyramid: Pyramid,
    stereo: StereoKeyframe,
    /// Raw hypotheses (what stereo updates) and their regularised version (what tracking and
    /// the outputs use).
    map: InverseDepthMap,
    smoothed: InverseDepthMap,
    /// The hypotheses before the first refinement (stereo's corrections are measured
    /// against them).
    initial: InverseDepthMap,
    prediction: Vec<f32>,
    /// Its class evidence (its own prediction and what it carried over), and the prediction's
    /// own most probable classes.
    evidence: Option<Arc<ClassEvidence>>,
    predicted_labels: Option<Vec<u8>>,
    rgb: Arc<RgbImage>,
    /// The camera's velocity when it was taken (its rows' poses, for tracking and stereo):
    /// the tracker's (the motion from the frame before it; none for the first keyframe) until
    /// the first frame tracked against it settles it ([`keyframe_velocity`]).
    velocity: Option<Vector6<f64>>,
    velocity_settled: bool,
    /// The last frame that refined it, and its timestamp.
    last_frame: (usize, f64),
    refine: bool,
    refinements: usize,
    stats: RefineStats,
}

/// Seconds spent per keyframe (making it), per prediction (on the predictor worker) and per
/// refinement.
#[derive(Clone, Debug, Default)]
pub struct MappingTimes {
    pub keyframe: Vec<f64>,
    pub prediction: Vec<f64>,
    pub refinement: Vec<f64>,
}

struct Mapping<'a> {
    config: &'a SlamConfig,
    intrinsics: Intrinsics,
    /// The camera's rolling-shutter readout time (0: global shutter).
    readout_secs: f64,
    keyframes: &'a Sender<Result<Arc<Keyframe>, SystemError>>,
    events: &'a Sender<Event>,
    /// Where finished keyframes go (the graph thread), if anywhere.
    finished: Option<&'a Sender<StoredKeyframe>>,
    current: Option<Current>,
    times: MappingTimes,
    /// Predictions whose scale the map averages (the first keyframe's included).
    predictions_fused: usize,
    /// Report the current keyframe's depth every this many refinements (0: never).
    updates_every: usize,
}

/// The channels of the mapping thread.
pub struct MappingChannels {
    pub predictions: Receiver<PredictedKeyframe>,
    pub frames: Receiver<TrackedFrame>,
    pub keyframes: Sender<Result<Arc<Keyframe>, SystemError>>,
    pub events: Sender<Event>,
    /// To the graph thread (none without the pose graph).
    pub finished: Option<Sender<StoredKeyframe>>,
}

/// Runs until both the predictor and the tracker have stopped sending.
pub fn run(
    config: &SlamConfig,
    calibration: &Calibration,
    channels: &MappingChannels,
    updates_every: usize,
) -> Result<MappingTimes, SystemError> {
    let (predictions, frames) = (&channels.predictions, &channels.frames);
    let mut m = Mapping {
        config,
        intrinsics: calibration.intrinsics,
        readout_secs: calibration.rolling_shutter_secs,
        keyframes: &channels.keyframes,
        events: &channels.events,
        finished: channels.finished.as_ref(),
        current: None,
        times: MappingTimes::default(),
        predictions_fused: 1,
        updates_every,
    };
    let (closed_predictions, closed_frames) = (never(), never());
    let (mut predictions_open, mut frames_open) = (true, true);
    while predictions_open || frames_open {
        let p = if predictions_open {
            predictions
        } else {
            &closed_predictions
        };
        let f = if frames_open { frames } else { &closed_frames };
        select! {
            recv(p) -> message => match message {
                Ok(predicted) => m.new_keyframe(predicted)?,
                Err(_) => predictions_open = false,
            },
            recv(f) -> message => match message {
                // Behind the camera, every frame waiting is taken at once (in lock-step there
                // is never more than one).
                Ok(frame) => m.refine(std::iter::once(frame).chain(frames.try_iter()).collect())?,
                Err(_) => frames_open = false,
            },
        }
    }
    if let Some(mut c) = m.current.take() {
        finish(config, &mut c);
        m.hand_over(&c);
        m.send(Event::KeyframeDepth(Box::new(depth_report(c))))?;
    }
    Ok(m.times)
}

impl Mapping<'_> {
    fn new_keyframe(&mut self, predicted: PredictedKeyframe) -> Result<(), SystemError> {
        let started = Instant::now();
        let PredictedKeyframe {
            request,
            prediction,
            seconds,
        } = predicted;
        self.times.prediction.push(seconds);
        let prediction = match prediction {
            Ok(p) => p,
            Err(e) => {
                let message = e.to_string();
                // The tracker may be waiting for this keyframe: tell it, then stop.
                let _ = self.keyframes.send(Err(SystemError::Depth {
                    source_name: "predictor".into(),
                    message: message.clone(),
                }));
                return Err(SystemError::Depth {
                    source_name: "predictor".into(),
                    message,
                });
            }
        };
        if let Some(done) = self.current.as_mut() {
            finish(self.config, done);
        }
        if let Some(done) = self.current.as_ref() {
            self.hand_over(done);
        }
        let c = &self.config;
        let k = &self.intrinsics;
        let (w, h) = (prediction.width, prediction.height);
        let (mut previous, carried) = self
            .current
            .as_ref()
            .map(|p| {
                // Where tracking has the previous keyframe now (the pose graph may have moved it).
                let world_from_previous = request
                    .world_from_newest
                    .unwrap_or(p.keyframe.world_from_keyframe);
                let new_from_previous = request.world_from_frame.inverse() * world_from_previous;
                let depth = p.smoothed.to_depth();
                let moved = warp(
                    &depth.depth,
                    depth.width,
                    depth.height,
                    k,
                    &new_from_previous,
                );
                let evidence = p.evidence.as_ref().map(|e| carry_evidence(e, &moved));
                (propagate_by(&depth, &moved), evidence)
            })
            .unzip();
        let d_init = self.initial_depth(&prediction, previous.as_ref(), &request.frame);
        #[expect(clippy::cast_possible_truncation)]
        let evidence = prediction.classes.as_deref().map(|classes| {
            Arc::new(accumulate_class_evidence(
                classes,
                w,
                h,
                carried.flatten().as_ref(),
                request.id as u32,
            ))
        });
        let fused =
            c.mapping.cnn && c.mapping.refine && prediction.exact_inverse_depth_sigma.is_none();
        // A relative prediction was given the map's scale: it has none of its own to average.
        let metric = prediction.values == DepthValues::Metric;
        if let Some(p) = previous
            .as_mut()
            .filter(|_| fused && metric && c.fusion.scale_averaging)
        {
            if let Some(offset) = scale_offset(&d_init, p) {
                // The map holds the mean log scale of the predictions so far.
                self.predictions_fused += 1;
                #[expect(clippy::cast_precision_loss)]
                rescale(p, offset / self.predictions_fused as f32);
            }
        }
        // The stereo-only baseline takes no depth from the predictor, not even exact depth.
        let (map, refine) = if !c.mapping.cnn {
            let map = match &previous {
                Some(p) => p.to_inverse(c.mapping.initial_validity),
                None => self.random_initial_depth(&request.frame, &request.pyramid)?,
            };
            (map, c.mapping.refine)
        } else if let Some(sigma) = prediction.exact_inverse_depth_sigma {
            (exact(&d_init, w, h, sigma), false)
        } else if !c.mapping.refine {
            let variance = d_init
                .iter()
                .map(|d| (c.fusion.unpropagated_sigma * d).powi(2))
                .collect();
            let raw = DepthMap {
                width: w,
                height: h,
                depth: d_init.clone(),
                variance,
            };
            (raw.to_inverse(c.mapping.initial_validity), false)
        } else {
            let fused = fuse_keyframe_depth(&d_init, w, h, previous.as_ref(), &c.fusion);
            (fused.to_inverse(c.mapping.initial_validity), true)
        };
        if let Some(done) = self.current.take() {
            self.send(Event::KeyframeDepth(Box::new(depth_report(done))))?;
        }
        let smoothed = if refine { smooth(&map) } else { map.clone() };
        let stereo = StereoKeyframe::new(request.pyramid.levels[0].image.clone());
        let keyframe = Arc::new(keyframe_from(
            self.config,
            KeyframeMeta {
                id: request.id,
                frame_index: request.frame.index,
                timestamp: request.frame.timestamp,
                world_from_keyframe: request.world_from_frame,
                parent: request.parent,
                exact_depth: c.mapping.cnn && prediction.exact_inverse_depth_sigma.is_some(),
                thumbnail: Thumbnail::of(&request.pyramid),
                shutter: tracking_shutter(
                    &self.config.tracker,
                    self.readout_secs,
                    request.velocity,
                ),
            },
            &request.pyramid,
            &smoothed,
        ));
        let record = KeyframeRecord {
            id: keyframe.id,
            frame_index: keyframe.frame_index,
            timestamp: keyframe.timestamp,
            world_from_keyframe: keyframe.world_from_keyframe,
            parent: keyframe.parent_id(),
            points: self.finest_points(&keyframe.reference, &request.pyramid),
            mean_inverse_depth: keyframe.reference.mean_inverse_depth,
        };
        self.current = Some(Current {
            keyframe: Arc::clone(&keyframe),
            pyramid: request.pyramid,
            stereo,
            initial: map.clone(),
            map,
            smoothed,
            prediction: if c.mapping.cnn { d_init } else { Vec::new() },
            evidence,
            predicted_labels: prediction.classes.as_deref().map(most_probable),
            rgb: Arc::new(request.frame.rgb),
            velocity: request.velocity,
            last_frame: (request.frame.index, request.frame.timestamp),
            refine,
            refinements: 0,
            velocity_settled: false,
            stats: RefineStats::default(),
        });
        let fusion_secs = started.elapsed().as_secs_f64();
        self.times.keyframe.push(fusion_secs);
        let timing = KeyframeTiming {
            id: record.id,
            frame_index: record.frame_index,
            timestamp: record.timestamp,
            prediction_secs: seconds,
            fusion_secs,
        };
        self.send(Event::Keyframe(record))?;
        self.send(Event::KeyframeTiming(timing))?;
        if self.updates_every > 0 {
            self.send_update()?;
        }
        // The tracker may have finished the sequence while this keyframe was being made (one
        // asked for at the last frames); the keyframe is recorded all the same.
        let _ = self.keyframes.send(Ok(keyframe));
        Ok(())
    }

    /// Refines the current keyframe by stereo with each of `frames` that was tracked against
    /// it, then regularises it and makes its tracking points once, and answers with the current
    /// keyframe either way (in deterministic mode the tracker waits for that; it sends one frame
    /// at a time). Behind the camera, as LSD-SLAM's mapping thread does with the frames it has
    /// not mapped yet, every waiting frame's stereo observations are kept and only the
    /// regularisation is shared: that is what the mapping thread cannot afford per frame under
    /// load, and skipping a frame's stereo is what costs accuracy.
    fn refine(&mut self, frames: Vec<TrackedFrame>) -> Result<(), SystemError> {
        let Some(c) = self.current.as_mut() else {
            return Ok(());
        };
        let before = c.refinements;
        let mut refined = Vec::new();
        let first = frames.iter().find(|f| f.keyframe == c.keyframe.id);
        let settling = first.filter(|_| !c.velocity_settled);
        if let Some(first) = settling {
            c.velocity = Some(keyframe_velocity(c.velocity, c.keyframe.timestamp, first));
            c.velocity_settled = true;
        }
        // Frames whose exposure change the tracker estimated are compared zero-mean, at the
        // keyframe's exposure: what undoing the change leaves (its estimate's error) is
        // mostly an offset.
        let zero_mean = StereoConfig {
            zero_mean: true,
            ..self.config.stereo.clone()
        };
        for frame in frames
            .iter()
            .filter(|f| f.keyframe == c.keyframe.id && c.refine)
        {
            let started = Instant::now();
            let keyframe_velocity = c.velocity.unwrap_or_else(Vector6::zeros);
            let shutter = RollingShutter {
                readout_secs: self.readout_secs,
                keyframe_velocity,
                frame_velocity: frame.velocity.unwrap_or(keyframe_velocity),
            };
            let undone = frame.brightness.and_then(|b| b.undone(&frame.image));
            let stats = refine(
                &mut c.map,
                &c.stereo,
                undone.as_ref().unwrap_or(&frame.image),
                &self.intrinsics,
                &frame.frame_from_keyframe,
                self.config.stereo.rolling_shutter.then_some(&shutter),
                if frame.brightness.is_some() {
                    &zero_mean
                } else {
                    &self.config.stereo
                },
            );
            c.stats += stats;
            c.refinements += 1;
            if self.config.mapping.fill_min_neighbours > 0 {
                fill_holes(&mut c.map, self.config.mapping.fill_min_neighbours);
            }
            c.last_frame = (frame.frame_index, frame.timestamp);
            refined.push(Refinement {
                frame_index: frame.frame_index,
                timestamp: frame.timestamp,
                keyframe: frame.keyframe,
                secs: started.elapsed().as_secs_f64(),
                searched: stats.searched,
                fused: stats.fused,
            });
        }
        if settling.is_some() && refined.is_empty() {
            // Not refined (exact depth), but its rows are moved by the settled velocity now.
            c.keyframe = rebuilt(self.config, self.readout_secs, c);
        }
        if !refined.is_empty() {
            let started = Instant::now();
            c.smoothed = smooth(&c.map);
            c.keyframe = rebuilt(self.config, self.readout_secs, c);
            // Each frame's share of the regularisation and the tracking points.
            #[expect(clippy::cast_precision_loss)]
            let shared = started.elapsed().as_secs_f64() / refined.len() as f64;
            for r in &mut refined {
                r.secs += shared;
                self.times.refinement.push(r.secs);
            }
        }
        let update = self.updates_every > 0
            && before / self.updates_every != c.refinements / self.updates_every;
        // The tracker first (in deterministic mode it waits), then the reports.
        let _ = self.keyframes.send(Ok(Arc::clone(&c.keyframe)));
        for r in refined {
            self.send(Event::Refinement(r))?;
        }
        if update {
            self.send_update()?;
        }
        Ok(())
    }

    fn finest_points(&self, reference: &KeyframeReference, pyramid: &Pyramid) -> usize {
        let widths: Vec<usize> = pyramid.levels.iter().map(|l| l.image.width).collect();
        let (finest, _) = self.config.tracker.tracked_levels(&widths);
        reference.levels.get(finest).map_or(0, Vec::len)
    }

    /// `D_init`, the prediction in metres for this camera: a metric network's depth rescaled
    /// by eq. 5.5; a relative network's values aligned to the depth propagated from the
    /// previous keyframe (`cnnslam_mapping::affine`), or on the first keyframe to its ground
    /// truth where the dataset has it (as `--no-cnn` takes its scale) and else put at
    /// `mapping.affine_median_depth`. A keyframe whose values no map fits (too little overlap
    /// with the propagated depth) keeps the propagated depth's median.
    fn initial_depth(
        &self,
        prediction: &Prediction,
        previous: Option<&DepthMap>,
        frame: &cnnslam_core::Frame,
    ) -> Vec<f32> {
        let c = &self.config.mapping;
        if prediction.values == DepthValues::Metric {
            if !c.focal_rescale {
                return prediction.depth.clone();
            }
            let fx = self.intrinsics.fx;
            return prediction
                .depth
                .iter()
                .map(|&d| focal_rescale(d, fx, prediction.f_train))
                .collect();
        }
        let values = &prediction.depth;
        // At least 2 % of the pixels must agree with the map.
        let min_inliers = values.len() / 50;
        let reference = previous
            .map(|p| (p.depth.as_slice(), Some(p.variance.as_slice())))
            .or_else(|| frame.depth.as_ref().map(|d| (d.as_raw().as_slice(), None)));
        let fit = reference
            .and_then(|(depth, variance)| fit_affine_inverse(values, depth, variance, min_inliers))
            .or_else(|| {
                let median = previous
                    .and_then(DepthMap::median_depth)
                    .unwrap_or(c.affine_median_depth);
                median_depth_fit(values, median)
            });
        fit.map_or_else(|| vec![0.0; values.len()], |f| affine_depth(values, &f))
    }

    /// LSD-SLAM's random start for `--no-cnn`: pixels with gradient get an inverse depth drawn
    /// around the mean of the first keyframe's ground truth (which fixes the scale once), with
    /// a large variance.
    fn random_initial_depth(
        &self,
        frame: &cnnslam_core::Frame,
        pyramid: &Pyramid,
    ) -> Result<InverseDepthMap, SystemError> {
        use rand_distr::{Distribution, StandardNormal};
        let truth = frame.depth.as_ref().ok_or_else(|| SystemError::Depth {
            source_name: "no-cnn".into(),
            message: "the stereo-only baseline fixes its scale from the first keyframe's ground-truth depth, and the dataset has none".into(),
        })?;
        let known: Vec<f64> = truth
            .pixels()
            .filter(|d| d.0[0] > 0.0)
            .map(|d| 1.0 / f64::from(d.0[0]))
            .collect();
        #[expect(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
        let mean = (known.iter().sum::<f64>() / known.len().max(1) as f64) as f32;
        let image = &pyramid.levels[0].image;
        let (w, h) = (image.width, image.height);
        let mut map = InverseDepthMap::empty(w, h);
        let mut rng = Pcg64Mcg::seed_from_u64(self.config.mapping.seed);
        let sigma = self.config.mapping.random_init_sigma;
        let min_g2 = self.config.stereo.min_gradient.powi(2);
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let i = y * w + x;
                let gx = 0.5 * (image.data[i + 1] - image.data[i - 1]);
                let gy = 0.5 * (image.data[i + w] - image.data[i - w]);
                let noise: f32 = StandardNormal.sample(&mut rng);
                if gx * gx + gy * gy >= min_g2 {
                    map.inverse_depth[i] = mean * (1.0 + sigma * noise).max(0.1);
                    map.variance[i] = (sigma * mean).powi(2);
                    map.validity[i] = self.config.mapping.initial_validity;
                }
            }
        }
        Ok(map)
    }

    /// Gives the graph thread a keyframe stereo is done with: its tracking points rebuilt
    /// from the final depth, and its image pyramid.
    fn hand_over(&self, c: &Current) {
        let Some(finished) = self.finished else {
            return;
        };
        let keyframe = rebuilt(self.config, self.readout_secs, c);
        // The graph thread ends only after mapping; a failed send means it failed already.
        let _ = finished.send(StoredKeyframe {
            keyframe,
            pyramid: c.pyramid.clone(),
        });
    }

    fn send(&self, event: Event) -> Result<(), SystemError> {
        self.events
            .send(event)
            .map_err(|_| SystemError::Thread("main"))
    }

    /// Reports the current keyframe's depth as it is now.
    fn send_update(&self) -> Result<(), SystemError> {
        let Some(c) = self.current.as_ref() else {
            return Ok(());
        };
        self.send(Event::KeyframeUpdate(Box::new(depth_report_of(
            c,
            c.prediction.clone(),
            c.predicted_labels.clone(),
        ))))
    }
}

/// The final report of a keyframe's depth (its prediction and labels moved, not copied).
fn depth_report(mut c: Current) -> KeyframeDepth {
    let (prediction, labels) = (std::mem::take(&mut c.prediction), c.predicted_labels.take());
    depth_report_of(&c, prediction, labels)
}

fn depth_report_of(
    c: &Current,
    prediction: Vec<f32>,
    predicted_labels: Option<Vec<u8>>,
) -> KeyframeDepth {
    let depth = c.smoothed.to_depth();
    KeyframeDepth {
        id: c.keyframe.id,
        timestamp: c.keyframe.timestamp,
        frame_index: c.last_frame.0,
        frame_timestamp: c.last_frame.1,
        world_from_keyframe: c.keyframe.world_from_keyframe,
        rgb: Arc::clone(&c.rgb),
        width: depth.width,
        height: depth.height,
        sigma: depth.variance.iter().map(|v| v.sqrt()).collect(),
        depth: depth.depth,
        prediction,
        labels: c.evidence.as_ref().map(|e| e.labels()),
        predicted_labels,
        evidence: c.evidence.clone(),
        refinements: c.refinements,
        stereo: c.stats,
    }
}

/// A keyframe that stereo will not refine any more: its corrections of the CNN depth are
/// carried into the pixels stereo did not observe (not in the stereo-only baseline, whose
/// initial depth is random).
fn finish(config: &SlamConfig, c: &mut Current) {
    if c.refine && config.mapping.cnn && c.refinements > 0 && config.correction.cells_across > 0 {
        carry_correction(&c.initial, &mut c.map, &config.correction);
        c.smoothed = smooth(&c.map);
    }
}

/// What identifies a keyframe, apart from its depth.
struct KeyframeMeta {
    id: usize,
    frame_index: usize,
    timestamp: f64,
    world_from_keyframe: Pose,
    parent: Option<ParentEdge>,
    exact_depth: bool,
    /// Made once from the keyframe's image, which refinement does not change.
    thumbnail: Option<Thumbnail>,
    /// How its rows were exposed, if tracking is to unroll them.
    shutter: Option<ShutterMotion>,
}

/// The current keyframe again, its tracking points made from its depth as it is now and its
/// rows unrolled at its velocity as it is now (with a readout of `readout_secs`).
fn rebuilt(config: &SlamConfig, readout_secs: f64, c: &Current) -> Arc<Keyframe> {
    let k = &c.keyframe;
    let meta = KeyframeMeta {
        id: k.id,
        frame_index: k.frame_index,
        timestamp: k.timestamp,
        world_from_keyframe: k.world_from_keyframe,
        parent: k.parent,
        exact_depth: k.exact_depth,
        thumbnail: k.thumbnail.clone(),
        shutter: tracking_shutter(&config.tracker, readout_secs, c.velocity),
    };
    Arc::new(keyframe_from(config, meta, &c.pyramid, &c.smoothed))
}

fn keyframe_from(
    config: &SlamConfig,
    meta: KeyframeMeta,
    pyramid: &Pyramid,
    map: &InverseDepthMap,
) -> Keyframe {
    let mut reference =
        KeyframeReference::new(pyramid, &map.inverse_depth, &map.variance, &config.tracker);
    if let Some(shutter) = &meta.shutter {
        reference = reference.unrolled(pyramid, shutter);
    }
    Keyframe {
        id: meta.id,
        frame_index: meta.frame_index,
        timestamp: meta.timestamp,
        world_from_keyframe: meta.world_from_keyframe,
        parent: meta.parent,
        reference,
        exact_depth: meta.exact_depth,
        thumbnail: meta.thumbnail,
    }
}

/// A prediction taken as it is: inverse depth with a fixed variance.
fn exact(depth: &[f32], w: usize, h: usize, sigma: f32) -> InverseDepthMap {
    let mut map = InverseDepthMap::empty(w, h);
    for (i, &d) in depth.iter().enumerate() {
        if d > 0.0 && d.is_finite() {
            map.inverse_depth[i] = 1.0 / d;
            map.validity[i] = 1;
        }
        map.variance[i] = sigma * sigma;
    }
    map
}

/// A keyframe camera's velocity from its motion before and after it: the mean of `before`
/// (the tracker's, from the frame before; none for the first keyframe) and the motion to
/// `first`, the first frame tracked against it,
///
/// ```text
/// ξ_k = (ξ_before + log(T_k,first) / Δt) / 2
/// ```
///
/// a central difference: each alone is half a frame late or early, and fr1/rpy turns at
/// 100°/s (the tracker's alone, with frames moved at the velocity of their estimates: the
/// clip from five starts 1.67 cm with a 25 ms readout; settled, and so on, 1.26 cm;
/// docs/real-data.md).
fn keyframe_velocity(
    before: Option<Vector6<f64>>,
    keyframe_time: f64,
    first: &TrackedFrame,
) -> Vector6<f64> {
    let after = velocity_since(
        &Pose::identity(),
        &first.frame_from_keyframe,
        first.timestamp - keyframe_time,
    );
    before.map_or(after, |before| (before + after) * 0.5)
}

#[cfg(test)]
mod tests {
    use cnnslam_core::{se3, Frame};
    use cnnslam_predict::{DegradedGroundTruth, DepthPredictor};
    use cnnslam_synth::{preset, Synthesizer};
    use cnnslam_tracking::{Brightness, Plane};
    use crossbeam_channel::bounded;

    use super::*;
    use crate::messages::KeyframeRequest;

    /// A camera turning ever faster about y, `θ(t) = ω₀ t + α t² / 2`: the motion before the
    /// keyframe is half a frame late, that after it half a frame early, their mean is the
    /// velocity at the keyframe's time.
    #[test]
    fn a_keyframes_velocity_is_the_central_difference() {
        let (omega, alpha, dt) = (1.5, 20.0, 1.0 / 30.0);
        let angle = |t: f64| omega * t + alpha * t * t / 2.0;
        let turn = |a: f64| se3::exp(&Vector6::new(0.0, 0.0, 0.0, 0.0, a, 0.0));
        // Backward difference over [−dt, 0]: ω₀ − α dt / 2.
        let before = Vector6::new(0.0, 0.0, 0.0, 0.0, (angle(0.0) - angle(-dt)) / dt, 0.0);
        let first = TrackedFrame {
            frame_index: 1,
            timestamp: 10.0 + dt,
            keyframe: 0,
            image: Plane::new(1, 1),
            // world_from_keyframe = turn(0): the frame one step on, seen from the keyframe.
            frame_from_keyframe: turn(angle(dt)).inverse(),
            velocity: None,
            brightness: None,
        };
        let central = keyframe_velocity(Some(before), 10.0, &first);
        assert!((central[4] - omega).abs() < 1e-9, "{central}");
        assert!(central.fixed_rows::<3>(0).norm() < 1e-12);
        // The first keyframe has only the motion after it.
        let after = keyframe_velocity(None, 10.0, &first);
        assert!(
            (after[4] - (omega + alpha * dt / 2.0)).abs() < 1e-9,
            "{after}"
        );
    }

    /// What mapping did with three frames of `office1` (320×240) queued behind a keyframe of
    /// `--depth degraded-gt`: their images given the brightness change `shown` (`I_f = a·I + b`),
    /// the tracker's estimate of it `told` (none: not estimated). The refinements, the frames'
    /// times, and how many keyframes mapping handed the tracker.
    fn refine_queued_frames(
        shown: Brightness,
        told: Option<Brightness>,
    ) -> (Vec<Refinement>, MappingTimes, usize) {
        let config = SlamConfig::defaults().expect("defaults");
        let mut synth = preset("office1").expect("preset");
        (synth.width, synth.height, synth.frames) = (Some(320), Some(240), 4);
        let s = Synthesizer::new(synth, None).expect("synth");
        let k = s.intrinsics();
        let first = s.render_frame(0);
        let frame = Frame {
            index: 0,
            timestamp: 0.0,
            name: "0".into(),
            rgb: first.rgb,
            depth: Some(first.depth),
            labels: None,
            world_from_camera: None,
        };
        let t = &config.tracker;
        let pyramid = Pyramid::with_detail(
            Plane::from_rgb(&frame.rgb),
            &k,
            t.pyramid_levels,
            t.finest_width,
        );
        let predictor = DegradedGroundTruth {
            config: config.degraded_gt.clone(),
        };
        let prediction = predictor.predict(&frame, &k);
        let (keyframes, keyframes_rx) = bounded(8);
        let (events, events_rx) = bounded(64);
        let mut m = Mapping {
            config: &config,
            intrinsics: k,
            readout_secs: 0.0,
            keyframes: &keyframes,
            events: &events,
            finished: None,
            current: None,
            times: MappingTimes::default(),
            predictions_fused: 1,
            updates_every: 0,
        };
        let request = KeyframeRequest {
            id: 0,
            frame,
            pyramid,
            world_from_frame: Pose::identity(),
            parent: None,
            world_from_newest: None,
            velocity: None,
        };
        m.new_keyframe(PredictedKeyframe {
            request,
            prediction,
            seconds: 0.0,
        })
        .expect("keyframe");
        let queued = (1..4)
            .map(|i| {
                let mut image = Plane::from_rgb(&s.render_frame(i).rgb);
                for v in &mut image.data {
                    *v = shown.a * *v + shown.b;
                }
                TrackedFrame {
                    frame_index: i,
                    timestamp: s.timestamp(i),
                    keyframe: 0,
                    image,
                    frame_from_keyframe: s.poses()[i].inverse() * s.poses()[0],
                    velocity: None,
                    brightness: told,
                }
            })
            .collect();
        m.refine(queued).expect("refined");
        let times = m.times;
        drop((keyframes, events));
        let refined = events_rx
            .iter()
            .filter_map(|e| match e {
                Event::Refinement(r) => Some(r),
                _ => None,
            })
            .collect();
        (refined, times, keyframes_rx.iter().count())
    }

    /// Frames that queued up behind the mapping thread are all taken, and the keyframe is
    /// regularised and handed to the tracker once for them, not once per frame.
    #[test]
    fn waiting_frames_refine_the_keyframe_at_once() {
        let (refined, times, keyframes) = refine_queued_frames(Brightness::default(), None);
        assert_eq!(times.refinement.len(), 3);
        let frames: Vec<usize> = refined.iter().map(|r| r.frame_index).collect();
        assert_eq!(frames, [1, 2, 3]);
        // The new keyframe, then its refined version.
        assert_eq!(keyframes, 2);
    }

    /// Frames 30 % brighter and 12 levels darker than the keyframe (an exposure step): stereo
    /// told the change by the tracker matches them as it matches unchanged frames told no
    /// change (both zero-mean); not told, it loses nearly half of its matches.
    #[test]
    fn stereo_undoes_the_tracked_brightness_change() {
        let fused = |(refined, _, _): (Vec<Refinement>, MappingTimes, usize)| -> usize {
            refined.iter().map(|r| r.fused).sum()
        };
        let same = Brightness::default();
        let step = Brightness { a: 1.3, b: -12.0 };
        let unchanged = fused(refine_queued_frames(same, Some(same)));
        let told = fused(refine_queued_frames(step, Some(step)));
        let not_told = fused(refine_queued_frames(step, None));
        assert!(unchanged > 1000, "{unchanged} observations fused");
        #[expect(clippy::cast_precision_loss)]
        let share = |n: usize| n as f64 / unchanged as f64;
        assert!(
            (share(told) - 1.0).abs() < 0.01,
            "{told} against {unchanged}"
        );
        assert!(share(not_told) < 0.7, "{not_told} against {unchanged}");
    }
}
