//! The global semantic map of a run (`RUN_DIR/map.ply`), made from the keyframe maps of
//! `RUN_DIR/keyframes/` and their final poses (`index.json`): by `cnnslam run` when it ends, and
//! again with other settings by `cnnslam map` without re-running SLAM.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use cnnslam_core::{Intrinsics, SemanticClass, LABEL_NONE};
use cnnslam_dataset::{depth_to_metres, load_depth_raw, load_rgb, write_ply, PlyCloud};
use cnnslam_map::{ExportOptions, KeyframeSurface, MapPoint, PointMap, RevisitOptions};

use crate::keyframe_maps::{load_evidence, KeyframeIndex, DEPTH_SCALE};

/// Default edge of the map's voxel filter (m): a 300-frame room run gives a few hundred
/// thousand points, which any viewer opens at once.
pub const DEFAULT_VOXEL: f64 = 0.01;

/// Every this many-th keyframe pixel in x and y becomes a map point (and is scored by
/// `cnnslam eval`).
pub const DEFAULT_STRIDE: usize = 2;

/// How the points of the map file are coloured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Colour {
    /// The keyframe images' colour.
    #[default]
    Rgb,
    /// The class colours of the label images.
    Class,
}

/// What goes into a map file.
#[derive(Args, Clone, Debug)]
pub struct MapSettings {
    /// Voxel filter edge in metres: one point per occupied cube (0: every point).
    #[arg(long = "voxel", default_value_t = DEFAULT_VOXEL, value_parser = parse_voxel, allow_hyphen_values = true)]
    pub voxel: f64,
    /// Leave out points whose label is less probable than this (0–1).
    #[arg(long, default_value_t = 0.0, value_parser = parse_confidence, allow_hyphen_values = true)]
    pub min_confidence: f32,
    /// Leave out pixels whose depth is less certain than this (σ / depth, above 0).
    #[arg(
        long,
        default_value_t = ExportOptions::default().max_relative_sigma,
        value_parser = parse_relative_sigma
    )]
    pub max_relative_sigma: f32,
    /// Every this many-th pixel of a keyframe in x and y becomes a point.
    #[arg(long, default_value_t = DEFAULT_STRIDE)]
    pub stride: usize,
    /// Point colours.
    #[arg(long, value_enum, default_value_t = Colour::Rgb)]
    pub colour: Colour,
}

impl Default for MapSettings {
    fn default() -> Self {
        Self {
            voxel: DEFAULT_VOXEL,
            min_confidence: 0.0,
            max_relative_sigma: ExportOptions::default().max_relative_sigma,
            stride: DEFAULT_STRIDE,
            colour: Colour::Rgb,
        }
    }
}

/// `cnnslam map`: the map of a finished run, again, with other settings.
#[derive(Args, Debug)]
pub struct MapArgs {
    /// A finished run folder (`cnnslam run --out`).
    #[arg(long)]
    pub run: PathBuf,
    /// The PLY file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace `--out` if it exists.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub settings: MapSettings,
}

/// `--voxel` / `--map-voxel`: an edge in metres, 0 (no filter) or more.
pub fn parse_voxel(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v >= 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("`{s}`: expected a size in metres, 0 or more")),
    }
}

/// `--min-confidence`: a probability, 0 to 1.
fn parse_confidence(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if (0.0..=1.0).contains(&v) => Ok(v),
        _ => Err(format!("`{s}`: expected a probability from 0 to 1")),
    }
}

/// `--max-relative-sigma`: a share of the depth, above 0.
fn parse_relative_sigma(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!(
            "`{s}`: expected a share of the depth above 0 (0.1: 10 %)"
        )),
    }
}

/// What a map export did.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct MapSummary {
    pub keyframes: usize,
    /// Keyframe samples that took evidence from an older keyframe seeing the same point.
    pub revisited_samples: usize,
    pub points: usize,
    pub labelled: bool,
    /// Points per class (floor, wall, large structure, small structure), when labelled.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub class_points: Option<[usize; 4]>,
    pub voxel_m: f64,
}

/// The run's keyframes as map surfaces, sampled every `stride` pixels, with their class
/// evidence merged across revisits.
pub fn load_point_map(run: &Path, stride: usize) -> Result<(PointMap, usize)> {
    let dir = run.join("keyframes");
    let index_path = dir.join("index.json");
    let text = std::fs::read_to_string(&index_path).with_context(|| {
        format!(
            "cannot read {} (is {} a finished cnnslam run folder?)",
            index_path.display(),
            run.display()
        )
    })?;
    let index: KeyframeIndex = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a keyframe index", index_path.display()))?;
    let stride = stride.max(1);
    let mut surfaces = Vec::with_capacity(index.keyframes.len());
    for k in &index.keyframes {
        let file = |suffix: &str| dir.join(format!("{}_{suffix}", k.stem));
        let depth = depth_to_metres(&load_depth_raw(&file("depth.png"))?, DEPTH_SCALE);
        let sigma = depth_to_metres(&load_depth_raw(&file("uncertainty.png"))?, DEPTH_SCALE);
        let rgb = load_rgb(&file("rgb.jpg"))?;
        let (w, h) = (depth.width() as usize, depth.height() as usize);
        for (path, (iw, ih)) in [
            (file("uncertainty.png"), sigma.dimensions()),
            (file("rgb.jpg"), rgb.dimensions()),
        ] {
            if (iw as usize, ih as usize) != (w, h) {
                bail!(
                    "{}: {iw}×{ih}, but its depth map is {w}×{h}",
                    path.display()
                );
            }
        }
        let evidence_path = file("evidence.png");
        let evidence = if evidence_path.is_file() {
            Some(load_evidence(&evidence_path, &file("oldest.png"))?)
        } else {
            None
        };
        if let Some(e) = &evidence {
            if (e.width, e.height) != (w, h) {
                bail!(
                    "{}: {}×{}, but its depth map is {w}×{h}",
                    evidence_path.display(),
                    e.width,
                    e.height
                );
            }
        }
        let samples: Vec<usize> = (0..h)
            .step_by(stride)
            .flat_map(|y| (0..w).step_by(stride).map(move |x| y * w + x))
            .collect();
        #[expect(clippy::cast_possible_truncation)]
        let scale = k.scale as f32;
        let pick =
            |values: &[f32]| -> Vec<f32> { samples.iter().map(|&i| values[i] * scale).collect() };
        surfaces.push(KeyframeSurface {
            id: k.id,
            timestamp: k.timestamp,
            intrinsics: sampled(&index.camera, w, h, stride),
            world_from_keyframe: k.pose(),
            depth: pick(depth.as_raw()),
            sigma: pick(sigma.as_raw()),
            colour: samples
                .iter()
                .map(|&i| rgb.as_raw()[3 * i..3 * i + 3].try_into().unwrap_or([0; 3]))
                .collect(),
            evidence: evidence.map(|e| cnnslam_mapping::semantic::ClassEvidence {
                width: sampled_len(w, stride),
                height: sampled_len(h, stride),
                sums: samples.iter().map(|&i| e.sums[i]).collect(),
                oldest: samples.iter().map(|&i| e.oldest[i]).collect(),
            }),
        });
    }
    let mut map = PointMap::new(surfaces);
    let merged = map.merge_revisits(&RevisitOptions::default());
    Ok((map, merged))
}

fn sampled_len(n: usize, stride: usize) -> usize {
    n.div_ceil(stride)
}

/// The camera of a `w`×`h` keyframe map sampled every `stride` pixels: sample `(x, y)` is
/// pixel `(stride·x, stride·y)`, so the focal lengths and principal point divide by the stride.
fn sampled(camera: &Intrinsics, w: usize, h: usize, stride: usize) -> Intrinsics {
    #[expect(clippy::cast_possible_truncation)]
    let k = if camera.width as usize == w && camera.height as usize == h {
        *camera
    } else {
        camera.resized(w as u32, h as u32)
    };
    #[expect(clippy::cast_precision_loss)]
    let s = stride as f64;
    #[expect(clippy::cast_possible_truncation)]
    Intrinsics {
        fx: k.fx / s,
        fy: k.fy / s,
        cx: k.cx / s,
        cy: k.cy / s,
        width: sampled_len(w, stride) as u32,
        height: sampled_len(h, stride) as u32,
    }
}

/// Writes the map of `run` to `out` as PLY; returns what it did and the points.
pub fn export(
    run: &Path,
    out: &Path,
    settings: &MapSettings,
) -> Result<(MapSummary, Vec<MapPoint>)> {
    let (map, revisited) = load_point_map(run, settings.stride)?;
    let options = ExportOptions {
        voxel: settings.voxel,
        max_relative_sigma: settings.max_relative_sigma,
        min_confidence: settings.min_confidence,
    };
    let points = map.points(&options);
    let labelled = map.has_labels();
    let cloud = cloud_of(&points, labelled, settings.colour);
    let comments = [
        // No paths: the same run gives the same bytes wherever its folder is.
        format!("cnnslam {} semantic point map", env!("CARGO_PKG_VERSION")),
        format!(
            "voxel {} m, stride {}, max relative sigma {}, min confidence {}",
            settings.voxel, settings.stride, settings.max_relative_sigma, settings.min_confidence
        ),
        "label: 0 floor, 1 wall, 2 large structure, 3 small structure, 255 none".to_owned(),
    ];
    write_ply(out, &cloud, &comments)?;
    let summary = MapSummary {
        keyframes: map.keyframes.len(),
        revisited_samples: revisited,
        points: cloud.len(),
        labelled,
        class_points: labelled.then(|| {
            let mut counts = [0; 4];
            for p in &points {
                if let Some(c) = counts.get_mut(usize::from(p.label)) {
                    *c += 1;
                }
            }
            counts
        }),
        voxel_m: settings.voxel,
    };
    Ok((summary, points))
}

fn cloud_of(points: &[MapPoint], labelled: bool, colour: Colour) -> PlyCloud {
    PlyCloud {
        positions: points.iter().map(|p| p.position).collect(),
        colours: points
            .iter()
            .map(|p| match (colour, SemanticClass::from_id(p.label)) {
                (Colour::Class, Some(c)) => c.color(),
                (Colour::Class, None) => [128, 128, 128],
                (Colour::Rgb, _) => p.colour,
            })
            .collect(),
        labels: labelled.then(|| {
            points
                .iter()
                .map(|p| {
                    (
                        p.label,
                        if p.label == LABEL_NONE {
                            0.0
                        } else {
                            p.confidence
                        },
                    )
                })
                .collect()
        }),
    }
}

/// `cnnslam map`.
pub fn run(args: &MapArgs) -> Result<()> {
    if args.out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it", args.out.display());
    }
    let (summary, _) = export(&args.run, &args.out, &args.settings)?;
    crate::say!(
        "{} points from {} keyframes ({} keyframe samples merged across revisits{}); wrote {}",
        summary.points,
        summary.keyframes,
        summary.revisited_samples,
        if summary.labelled {
            ", labelled"
        } else {
            ", no labels"
        },
        args.out.display()
    );
    Ok(())
}
