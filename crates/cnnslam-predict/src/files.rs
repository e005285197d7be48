//! `--depth files:DIR`: precomputed predictions, the way researchers feed a Python network's
//! output in.
//!
//! A depth map per keyframe, named like the colour image (`1305031102.175304.png`, `42.npy`) or
//! by the timestamp, optionally with a `_depth` suffix: 16-bit PNG (`depth_scale` units per
//! metre, 0 = none), `.npy` (float32/float64 metres or uint16 with the scale; shape H×W or
//! H×W×1) or `.tif`/`.tiff` (32/64-bit float metres or 16-bit with the scale). Labels
//! optionally beside it: `<name>_labels.png` (class ids 0–3, 255 unknown) or
//! `<name>_probs.npy` (H×W×4 float probabilities). `DIR/prediction.toml` may set
//! `depth_scale` (default 5000) and `f_train` (pixels at the images' resolution; default the
//! dataset camera's, i.e. no rescale). Maps smaller than the frame with the same aspect ratio
//! are upsampled bilinearly (depth) or by nearest neighbour (labels).

use std::collections::HashMap;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use cnnslam_core::{Frame, Intrinsics};
use serde::Deserialize;

use crate::{one_hot, ClassProbabilities, DepthPredictor, DepthValues, PredictError, Prediction};

/// `DIR/prediction.toml`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSettings {
    /// 16-bit depth units per metre.
    #[serde(default = "default_scale")]
    pub depth_scale: f64,
    /// Focal length of the network's training camera, pixels.
    #[serde(default)]
    pub f_train: Option<f64>,
}

fn default_scale() -> f64 {
    5000.0
}

#[derive(Clone, Debug, Default)]
struct Entry {
    depth: Option<PathBuf>,
    labels: Option<PathBuf>,
    probabilities: Option<PathBuf>,
}

/// Predictions read from a folder.
#[derive(Clone, Debug)]
pub struct FilePredictor {
    dir: PathBuf,
    settings: FileSettings,
    entries: HashMap<String, Entry>,
    /// Keys that are timestamps, sorted.
    stamps: Vec<(f64, String)>,
}

const DEPTH_EXTENSIONS: [&str; 4] = ["png", "npy", "tif", "tiff"];

impl FilePredictor {
    /// Indexes `dir` (and reads `dir/prediction.toml` if present).
    pub fn open(dir: &Path) -> Result<Self, PredictError> {
        let listing = std::fs::read_dir(dir)
            .map_err(|e| PredictError::file(dir, format!("cannot read the folder: {e}")))?;
        let settings_path = dir.join("prediction.toml");
        let settings = if settings_path.exists() {
            let text = std::fs::read_to_string(&settings_path)
                .map_err(|e| PredictError::file(&settings_path, e.to_string()))?;
            let s: FileSettings = toml::from_str(&text)
                .map_err(|e| PredictError::file(&settings_path, e.to_string()))?;
            let positive = |v: f64| v.is_finite() && v > 0.0;
            if !positive(s.depth_scale) || s.f_train.is_some_and(|f| !positive(f)) {
                return Err(PredictError::file(
                    &settings_path,
                    "depth_scale and f_train must be positive",
                ));
            }
            s
        } else {
            FileSettings {
                depth_scale: default_scale(),
                f_train: None,
            }
        };
        let mut entries: HashMap<String, Entry> = HashMap::new();
        for item in listing.flatten() {
            let path = item.path();
            let (Some(stem), Some(ext)) = (
                path.file_stem().and_then(|s| s.to_str()),
                path.extension().and_then(|s| s.to_str()),
            ) else {
                continue;
            };
            let ext = ext.to_ascii_lowercase();
            if let Some(key) = stem.strip_suffix("_labels").filter(|_| ext == "png") {
                entries.entry(key.to_owned()).or_default().labels = Some(path.clone());
            } else if let Some(key) = stem.strip_suffix("_probs").filter(|_| ext == "npy") {
                entries.entry(key.to_owned()).or_default().probabilities = Some(path.clone());
            } else if DEPTH_EXTENSIONS.contains(&ext.as_str()) {
                let key = stem.strip_suffix("_depth").unwrap_or(stem);
                entries.entry(key.to_owned()).or_default().depth = Some(path.clone());
            }
        }
        let mut stamps: Vec<(f64, String)> = entries
            .keys()
            .filter_map(|k| k.parse::<f64>().ok().map(|t| (t, k.clone())))
            .collect();
        stamps.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Self {
            dir: dir.to_owned(),
            settings,
            entries,
            stamps,
        })
    }

    /// The entry for `frame`: by name, else by a timestamp within half a millisecond.
    fn entry(&self, frame: &Frame) -> Option<&Entry> {
        if let Some(e) = self.entries.get(&frame.name).filter(|e| e.depth.is_some()) {
            return Some(e);
        }
        let i = self.stamps.partition_point(|(t, _)| *t < frame.timestamp);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter_map(|j| self.stamps.get(j))
            .filter(|(t, _)| (t - frame.timestamp).abs() < 5e-4)
            .filter_map(|(_, k)| self.entries.get(k))
            .find(|e| e.depth.is_some())
    }
}

/// A decoded map: size and values.
struct Map {
    width: usize,
    height: usize,
    channels: usize,
    values: Vec<f32>,
}

/// A `.npy` array as f32, and whether it held integers (depth in scale units, not metres).
fn read_npy(path: &Path) -> Result<(Map, bool), PredictError> {
    let fail = |m: String| PredictError::file(path, m);
    let file = File::open(path).map_err(|e| fail(e.to_string()))?;
    let npy = npyz::NpyFile::new(BufReader::new(file))
        .map_err(|e| fail(format!("not a NumPy .npy file: {e}")))?;
    let shape: Vec<usize> = npy
        .shape()
        .iter()
        .map(|&d| usize::try_from(d).unwrap_or(usize::MAX))
        .collect();
    let (height, width, channels) = match shape.as_slice() {
        [h, w] => (*h, *w, 1),
        [h, w, c] => (*h, *w, *c),
        other => {
            return Err(fail(format!(
                "array of shape {other:?}; expected H×W or H×W×C"
            )))
        }
    };
    if npy.order() != npyz::Order::C {
        return Err(fail(
            "Fortran-ordered array; save it with np.ascontiguousarray".into(),
        ));
    }
    // `descr` is NumPy's type string as a Python literal: `'<f4'`.
    let descr = npy.dtype().descr();
    let kind = descr
        .trim_matches(['\'', '"'])
        .trim_start_matches(['<', '>', '|', '=']);
    let integer = kind == "u2";
    let values: Vec<f32> = match kind {
        "f4" => npy.into_vec::<f32>().map_err(|e| fail(e.to_string()))?,
        #[expect(clippy::cast_possible_truncation)]
        "f8" => npy
            .into_vec::<f64>()
            .map_err(|e| fail(e.to_string()))?
            .into_iter()
            .map(|v| v as f32)
            .collect(),
        "u2" => npy
            .into_vec::<u16>()
            .map_err(|e| fail(e.to_string()))?
            .into_iter()
            .map(f32::from)
            .collect(),
        other => {
            return Err(fail(format!(
                "dtype '{other}'; expected float32, float64 or uint16"
            )))
        }
    };
    if values.len() != width * height * channels {
        return Err(fail(format!(
            "{} values for shape {height}×{width}×{channels}",
            values.len()
        )));
    }
    Ok((
        Map {
            width,
            height,
            channels,
            values,
        },
        integer,
    ))
}

/// Reads a depth map in metres.
fn read_depth(path: &Path, scale: f64) -> Result<Map, PredictError> {
    let fail = |m: String| PredictError::file(path, m);
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or_default()
        .to_ascii_lowercase();
    #[expect(clippy::cast_possible_truncation)]
    let inv_scale = (1.0 / scale) as f32;
    let mut map = match ext.as_str() {
        "png" => {
            let image = image::open(path).map_err(|e| fail(e.to_string()))?;
            let image::DynamicImage::ImageLuma16(d) = image else {
                return Err(fail(format!(
                    "{:?} PNG; a depth PNG must be 16-bit grey",
                    image.color()
                )));
            };
            Map {
                width: d.width() as usize,
                height: d.height() as usize,
                channels: 1,
                values: d.pixels().map(|p| f32::from(p.0[0]) * inv_scale).collect(),
            }
        }
        "npy" => {
            let (mut m, integer) = read_npy(path)?;
            if integer {
                m.values.iter_mut().for_each(|v| *v *= inv_scale);
            }
            m
        }
        _ => read_tiff(path, inv_scale)?,
    };
    if map.channels != 1 {
        return Err(fail(format!(
            "{} channels; a depth map has one",
            map.channels
        )));
    }
    for v in &mut map.values {
        if !(v.is_finite() && *v > 0.0) {
            *v = 0.0;
        }
    }
    Ok(map)
}

fn read_tiff(path: &Path, inv_scale: f32) -> Result<Map, PredictError> {
    let fail = |m: String| PredictError::file(path, m);
    let file = File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut decoder =
        tiff::decoder::Decoder::new(BufReader::new(file)).map_err(|e| fail(e.to_string()))?;
    let (w, h) = decoder.dimensions().map_err(|e| fail(e.to_string()))?;
    #[expect(clippy::cast_possible_truncation)]
    let values: Vec<f32> = match decoder.read_image().map_err(|e| fail(e.to_string()))? {
        tiff::decoder::DecodingResult::F32(v) => v,
        tiff::decoder::DecodingResult::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        tiff::decoder::DecodingResult::U16(v) => {
            v.into_iter().map(|x| f32::from(x) * inv_scale).collect()
        }
        _ => {
            return Err(fail(
                "unsupported sample type; expected 32/64-bit float or 16-bit".into(),
            ))
        }
    };
    let (width, height) = (w as usize, h as usize);
    Ok(Map {
        width,
        height,
        channels: values.len() / (width * height).max(1),
        values,
    })
}

/// Brings `map` to `w` × `h`: as it is, or upsampled when its aspect ratio matches.
fn fit(map: Map, w: usize, h: usize, nearest: bool, path: &Path) -> Result<Map, PredictError> {
    if (map.width, map.height) == (w, h) {
        return Ok(map);
    }
    #[expect(clippy::cast_precision_loss)]
    let (sx, sy) = (map.width as f64 / w as f64, map.height as f64 / h as f64);
    if map.width == 0 || map.height == 0 || (sx / sy - 1.0).abs() > 0.01 {
        return Err(PredictError::file(
            path,
            format!(
                "map is {}×{}, the frame {w}×{h}; it must have the frame's size or its aspect ratio",
                map.width, map.height
            ),
        ));
    }
    let c = map.channels;
    let mut values = vec![0.0; w * h * c];
    for y in 0..h {
        for x in 0..w {
            // Pixel centres: source coordinate of this pixel's centre.
            #[expect(clippy::cast_precision_loss)]
            let (u, v) = (
                ((x as f64 + 0.5) * sx - 0.5).clamp(0.0, (map.width - 1) as f64),
                ((y as f64 + 0.5) * sy - 0.5).clamp(0.0, (map.height - 1) as f64),
            );
            #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
            let (x0, y0) = (u as usize, v as usize);
            let (x1, y1) = ((x0 + 1).min(map.width - 1), (y0 + 1).min(map.height - 1));
            #[expect(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
            let (fx, fy) = ((u - x0 as f64) as f32, (v - y0 as f64) as f32);
            for ch in 0..c {
                let at = |xx: usize, yy: usize| map.values[(yy * map.width + xx) * c + ch];
                values[(y * w + x) * c + ch] = if nearest {
                    at(
                        if fx < 0.5 { x0 } else { x1 },
                        if fy < 0.5 { y0 } else { y1 },
                    )
                } else {
                    let corners = [at(x0, y0), at(x1, y0), at(x0, y1), at(x1, y1)];
                    // A missing corner (0) would drag the depth towards zero: use the others.
                    let weights = [
                        (1.0 - fx) * (1.0 - fy),
                        fx * (1.0 - fy),
                        (1.0 - fx) * fy,
                        fx * fy,
                    ];
                    let (sum, weight) = corners
                        .iter()
                        .zip(weights)
                        .filter(|(v, _)| **v > 0.0)
                        .fold((0.0, 0.0), |(s, t), (v, wt)| (s + v * wt, t + wt));
                    if weight > 0.0 {
                        sum / weight
                    } else {
                        0.0
                    }
                };
            }
        }
    }
    Ok(Map {
        width: w,
        height: h,
        channels: c,
        values,
    })
}

fn read_classes(
    entry: &Entry,
    w: usize,
    h: usize,
) -> Result<Option<Vec<ClassProbabilities>>, PredictError> {
    if let Some(path) = &entry.probabilities {
        let map = fit(read_npy(path)?.0, w, h, false, path)?;
        if map.channels != 4 {
            return Err(PredictError::file(
                path,
                format!(
                    "{} channels; class probabilities have 4 (H×W×4)",
                    map.channels
                ),
            ));
        }
        return Ok(Some(
            map.values
                .chunks_exact(4)
                .map(|p| [p[0], p[1], p[2], p[3]])
                .collect(),
        ));
    }
    if let Some(path) = &entry.labels {
        let image = image::open(path).map_err(|e| PredictError::file(path, e.to_string()))?;
        let image::DynamicImage::ImageLuma8(l) = image else {
            return Err(PredictError::file(
                path,
                "a label PNG must be 8-bit grey class ids",
            ));
        };
        let map = Map {
            width: l.width() as usize,
            height: l.height() as usize,
            channels: 1,
            values: l.pixels().map(|p| f32::from(p.0[0])).collect(),
        };
        let map = fit(map, w, h, true, path)?;
        #[expect(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let labels = cnnslam_core::LabelImage::from_fn(
            u32::try_from(w).unwrap_or(0),
            u32::try_from(h).unwrap_or(0),
            |x, y| image::Luma([map.values[y as usize * w + x as usize] as u8]),
        );
        return Ok(Some(one_hot(&labels)));
    }
    Ok(None)
}

impl DepthPredictor for FilePredictor {
    fn name(&self) -> &str {
        "files"
    }

    fn predict(&self, frame: &Frame, k: &Intrinsics) -> Result<Prediction, PredictError> {
        let entry = self.entry(frame).ok_or_else(|| PredictError::Missing {
            dir: self.dir.clone(),
            index: frame.index,
            name: frame.name.clone(),
            timestamp: frame.timestamp,
        })?;
        let (w, h) = (frame.rgb.width() as usize, frame.rgb.height() as usize);
        let path = entry.depth.as_ref().ok_or_else(|| PredictError::Missing {
            dir: self.dir.clone(),
            index: frame.index,
            name: frame.name.clone(),
            timestamp: frame.timestamp,
        })?;
        let depth = fit(
            read_depth(path, self.settings.depth_scale)?,
            w,
            h,
            false,
            path,
        )?;
        Ok(Prediction {
            width: w,
            height: h,
            depth: depth.values,
            classes: read_classes(entry, w, h)?,
            f_train: self.settings.f_train.unwrap_or(k.fx),
            exact_inverse_depth_sigma: None,
            values: DepthValues::Metric,
        })
    }
}
