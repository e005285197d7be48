//! Indexing of the three on-disk layouts into a [`FileSequence`].

use std::fs;
use std::path::{Path, PathBuf};

use cnnslam_core::{associate, Calibration, Pose};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

use crate::calibration::{find_calibration_file, read_calibration, tum_camera_from_name};
use crate::error::{DatasetError, Result};
use crate::sequence::{FileSequence, Format, FrameFiles, SequenceInfo};
use crate::text::{read_list, read_text, read_trajectory, ListEntry};
use cnnslam_core::{ICL_NUIM, TUM_DEFAULT};

/// How to open a sequence.
#[derive(Clone, Debug)]
pub struct OpenOptions {
    /// The layout; detected from the folder's files when `None`.
    pub format: Option<Format>,
    /// An explicit calibration file; overrides the folder's own and any preset.
    pub calibration: Option<PathBuf>,
    /// Largest stamp difference for RGB–depth and RGB–pose association (TUM: 0.02 s).
    pub max_dt: f64,
    /// Frame rate assumed for image folders whose file names are not timestamps.
    pub folder_fps: f64,
    /// Image files that the index names and that do not exist are errors of their frames
    /// (when they are read) instead of the whole sequence's (when it is opened).
    pub allow_missing: bool,
}

impl Default for OpenOptions {
    fn default() -> Self {
        Self {
            format: None,
            calibration: None,
            max_dt: 0.02,
            folder_fps: 30.0,
            allow_missing: false,
        }
    }
}

/// Which layout a folder is in, from the files it holds.
pub fn detect_format(root: &Path) -> Result<Format> {
    if !root.is_dir() {
        return Err(DatasetError::sequence(root, "no such folder"));
    }
    if root.join("rgb.txt").is_file() {
        Ok(Format::Tum)
    } else if root.join("associations.txt").is_file() {
        Ok(Format::Icl)
    } else if image_files(root).is_ok_and(|f| !f.is_empty()) {
        Ok(Format::Folder)
    } else {
        Err(DatasetError::sequence(root, "not a dataset: expected rgb.txt (TUM RGB-D), associations.txt (ICL-NUIM) or image files"))
    }
}

/// Opens the sequence in `root`.
pub fn open(root: &Path, options: &OpenOptions) -> Result<FileSequence> {
    let format = match options.format {
        Some(f) => f,
        None => detect_format(root)?,
    };
    match format {
        Format::Tum => open_tum(root, options),
        Format::Icl => open_icl(root, options),
        Format::Folder => open_folder(root, options),
        Format::RosBag => Err(DatasetError::sequence(
            root,
            "a ROS 2 bag is opened with --mcap-in, not as a dataset folder",
        )),
    }
}

/// The calibration: an explicit file, else the folder's own file, else `fallback`.
fn resolve_calibration(
    root: &Path,
    options: &OpenOptions,
    fallback: Option<(String, Calibration)>,
) -> Result<(Calibration, String)> {
    if let Some(p) = &options.calibration {
        return Ok((read_calibration(p)?, format!("file {}", p.display())));
    }
    if let Some(p) = find_calibration_file(root) {
        return Ok((read_calibration(&p)?, format!("file {}", p.display())));
    }
    fallback.map(|(source, c)| (c, source)).ok_or_else(|| {
        DatasetError::sequence(root, "no calibration: pass --calib FILE or put calibration.yaml (fx, fy, cx, cy, width, height) in the folder")
    })
}

fn info(format: Format, root: &Path, calibration: Calibration, source: String) -> SequenceInfo {
    SequenceInfo {
        format,
        root: root.to_owned(),
        frame_count: 0,
        duration_secs: 0.0,
        calibration,
        calibration_source: source,
        undistorting: false,
        has_depth: false,
        has_poses: false,
        has_labels: false,
        depth_frames: 0,
        pose_frames: 0,
        label_frames: 0,
        notes: Vec::new(),
    }
}

/// Resolves list entries to paths, checking that each file exists unless `allow_missing`.
fn entry_paths(
    root: &Path,
    list: &Path,
    entries: &[ListEntry],
    allow_missing: bool,
) -> Result<Vec<PathBuf>> {
    entries
        .iter()
        .map(|e| {
            let p = root.join(&e.path);
            if allow_missing || p.is_file() {
                Ok(p)
            } else {
                Err(DatasetError::line(
                    list,
                    e.line,
                    format!("{} does not exist", p.display()),
                ))
            }
        })
        .collect()
}

/// For each of `stamps`, the index it was associated with in `other`, if any.
fn associated(stamps: &[f64], other: &[f64], max_dt: f64) -> Vec<Option<usize>> {
    let mut out = vec![None; stamps.len()];
    for m in associate(stamps, other, max_dt, 0.0) {
        out[m.first] = Some(m.second);
    }
    out
}

/// [`associated`], and then each stamp the one-to-one rule left without a match takes the
/// nearest of `other` within `max_dt`, even if another stamp has it: a colour frame whose depth
/// frame went to its neighbour still gets depth (the same image twice), as long as one is near.
fn associated_or_nearest(stamps: &[f64], other: &[f64], max_dt: f64) -> Vec<Option<usize>> {
    let mut out = associated(stamps, other, max_dt);
    for (i, m) in out.iter_mut().enumerate().filter(|(_, m)| m.is_none()) {
        *m = other
            .iter()
            .enumerate()
            .map(|(j, &t)| (j, (t - stamps[i]).abs()))
            .filter(|&(_, dt)| dt < max_dt)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(j, _)| j);
    }
    out
}

/// `SequenceInfo::calibration_source` of a TUM folder whose camera is not known: no calibration
/// file, and a folder name that names no TUM camera (renamed or cut copies). The fr1 and fr2
/// cameras then lose their intrinsics and undistortion, which costs tracking (`cnnslam run`
/// warns).
pub const UNKNOWN_TUM_CAMERA: &str = "TUM default 525/525/319.5/239.5 (camera unknown)";

fn open_tum(root: &Path, options: &OpenOptions) -> Result<FileSequence> {
    let rgb_list = root.join("rgb.txt");
    if !rgb_list.is_file() {
        return Err(DatasetError::sequence(
            root,
            "not a TUM RGB-D folder: rgb.txt is missing",
        ));
    }
    let fallback = tum_camera_from_name(root)
        .map(|(name, c)| (format!("TUM {name} (from the folder name)"), c))
        .unwrap_or_else(|| (UNKNOWN_TUM_CAMERA.into(), TUM_DEFAULT));
    let (raw, source) = resolve_calibration(root, options, Some(fallback))?;
    let rgb = read_list(&rgb_list)?;
    let rgb_paths = entry_paths(root, &rgb_list, &rgb, options.allow_missing)?;
    let stamps: Vec<f64> = rgb.iter().map(|e| e.timestamp).collect();

    let optional_list = |name: &str| -> Result<Option<(Vec<f64>, Vec<PathBuf>)>> {
        let list = root.join(name);
        if !list.is_file() {
            return Ok(None);
        }
        let entries = read_list(&list)?;
        let paths = entry_paths(root, &list, &entries, options.allow_missing)?;
        let matched = associated_or_nearest(
            &stamps,
            &entries.iter().map(|e| e.timestamp).collect::<Vec<_>>(),
            options.max_dt,
        );
        if !entries.is_empty() && matched.iter().all(Option::is_none) {
            return Err(DatasetError::sequence(
                &list,
                format!("no entry matches any frame of rgb.txt within {} s (RGB–{} association by timestamp)", options.max_dt, name.trim_end_matches(".txt")),
            ));
        }
        Ok(Some((
            stamps.clone(),
            matched
                .into_iter()
                .map(|m| m.map_or_else(PathBuf::new, |j| paths[j].clone()))
                .collect(),
        )))
    };
    let depth = optional_list("depth.txt")?;
    let labels = optional_list("labels.txt")?;

    let gt_path = root.join("groundtruth.txt");
    let mut warnings = Vec::new();
    let poses: Vec<Option<Pose>> = if gt_path.is_file() {
        let gt = read_trajectory(&gt_path, &mut warnings)?;
        let gt_stamps: Vec<f64> = gt.iter().map(|p| p.0).collect();
        associated(&stamps, &gt_stamps, options.max_dt)
            .into_iter()
            .map(|m| m.map(|j| gt[j].1))
            .collect()
    } else {
        vec![None; stamps.len()]
    };
    let pick = |list: &Option<(Vec<f64>, Vec<PathBuf>)>, i: usize| {
        list.as_ref()
            .and_then(|(_, p)| Some(p[i].clone()).filter(|p| !p.as_os_str().is_empty()))
    };
    let frames = (0..stamps.len())
        .map(|i| FrameFiles {
            timestamp: stamps[i],
            rgb: rgb_paths[i].clone(),
            depth: pick(&depth, i),
            labels: pick(&labels, i),
            pose: poses[i],
        })
        .collect();
    let mut info = info(Format::Tum, root, raw, source);
    info.notes = warnings;
    FileSequence::new(info, frames, raw)
}

/// Conjugation by `F = diag(1, −1, 1)`: turns a pose in ICL-NUIM's y-up convention (the one its
/// negative fy implies) into the usual right-handed y-down camera and world frames, and back
/// (it is its own inverse). `R' = F R F`, `t' = F t`.
#[must_use]
pub fn flip_y_convention(pose: &Pose) -> Pose {
    let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, 1.0));
    let r = f * pose.rotation.to_rotation_matrix().matrix() * f;
    let t = f * pose.translation.vector;
    Pose::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

fn open_icl(root: &Path, options: &OpenOptions) -> Result<FileSequence> {
    let list = root.join("associations.txt");
    let text = read_text(&list)?;
    let (mut stamps, mut rgb, mut depth) = (Vec::new(), Vec::new(), Vec::new());
    let mut previous: Option<f64> = None;
    for (i, line) in text.lines().enumerate() {
        let (n, content) = (i + 1, line.trim());
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        let tokens: Vec<&str> = content.split_whitespace().collect();
        if tokens.len() != 4 {
            return Err(DatasetError::line(
                &list,
                n,
                format!("expected `timestamp depth/N.png timestamp rgb/N.png`, found `{content}`"),
            ));
        }
        let (depth_at, rgb_at) = if tokens[1].contains("depth") {
            (1, 3)
        } else {
            (3, 1)
        };
        let t: f64 = tokens[rgb_at - 1]
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| {
                DatasetError::line(
                    &list,
                    n,
                    format!("expected a timestamp, found `{}`", tokens[rgb_at - 1]),
                )
            })?;
        if previous.is_some_and(|p| t <= p) {
            return Err(DatasetError::line(
                &list,
                n,
                format!(
                    "timestamps out of order: {t} after {}",
                    previous.unwrap_or(t)
                ),
            ));
        }
        previous = Some(t);
        for (at, out) in [(rgb_at, &mut rgb), (depth_at, &mut depth)] {
            let p = root.join(tokens[at]);
            if !options.allow_missing && !p.is_file() {
                return Err(DatasetError::line(
                    &list,
                    n,
                    format!("{} does not exist", p.display()),
                ));
            }
            out.push(p);
        }
        stamps.push(t);
    }
    let (raw, source) = resolve_calibration(
        root,
        options,
        Some(("ICL-NUIM default 481.2/−480.0/319.5/239.5".into(), ICL_NUIM)),
    )?;
    let flip = raw.intrinsics.fy < 0.0;
    let mut calibration = raw;
    calibration.intrinsics.fy = calibration.intrinsics.fy.abs();
    let mut warnings = Vec::new();
    let gt_file = fs::read_dir(root)
        .map_err(|e| DatasetError::io(root, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".gt.freiburg"))
        .min();
    let poses: Vec<Option<Pose>> = match &gt_file {
        Some(p) => {
            let gt = read_trajectory(p, &mut warnings)?;
            let gt_stamps: Vec<f64> = gt.iter().map(|g| g.0).collect();
            associated(&stamps, &gt_stamps, options.max_dt)
                .into_iter()
                .map(|m| {
                    m.map(|j| {
                        if flip {
                            flip_y_convention(&gt[j].1)
                        } else {
                            gt[j].1
                        }
                    })
                })
                .collect()
        }
        None => vec![None; stamps.len()],
    };
    let frames = (0..stamps.len())
        .map(|i| {
            let labels = rgb[i]
                .file_name()
                .map(|n| root.join("labels").join(n))
                .filter(|p| p.is_file());
            FrameFiles {
                timestamp: stamps[i],
                rgb: rgb[i].clone(),
                depth: Some(depth[i].clone()),
                labels,
                pose: poses[i],
            }
        })
        .collect();
    let mut info = info(Format::Icl, root, calibration, source);
    if flip {
        info.notes.push("negative fy: poses converted from ICL-NUIM's y-up frame to the right-handed y-down camera frame (F·T·F, F = diag(1,−1,1)); fy made positive".into());
    }
    info.notes.extend(warnings);
    FileSequence::new(
        info,
        frames,
        Calibration {
            intrinsics: calibration.intrinsics,
            ..raw
        },
    )
}

/// Image files of a folder (or of its `rgb/` subfolder), in natural order: by the number a file
/// name is when all are numbers, else by name.
pub fn image_files(root: &Path) -> Result<Vec<PathBuf>> {
    let dir = if root.join("rgb").is_dir() {
        root.join("rgb")
    } else {
        root.to_owned()
    };
    let mut files: Vec<PathBuf> = fs::read_dir(&dir)
        .map_err(|e| DatasetError::io(&dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension().is_some_and(|e| {
                ["png", "jpg", "jpeg"]
                    .iter()
                    .any(|x| e.eq_ignore_ascii_case(x))
            })
        })
        .collect();
    let key = |p: &PathBuf| {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        (stem.parse::<f64>().ok(), stem)
    };
    files.sort_by(|a, b| {
        let (ka, kb) = (key(a), key(b));
        match (ka.0, kb.0) {
            (Some(x), Some(y)) => x.total_cmp(&y),
            _ => ka.1.cmp(&kb.1),
        }
    });
    Ok(files)
}

fn open_folder(root: &Path, options: &OpenOptions) -> Result<FileSequence> {
    let files = image_files(root)?;
    if files.is_empty() {
        return Err(DatasetError::sequence(root, "no .png or .jpg images"));
    }
    let (raw, source) = resolve_calibration(root, options, None)?;
    let stems: Vec<Option<f64>> = files
        .iter()
        .map(|p| {
            p.file_stem()
                .and_then(|s| s.to_string_lossy().parse::<f64>().ok())
        })
        .collect();
    let named_by_time = stems.iter().all(Option::is_some) && stems.windows(2).all(|w| w[0] < w[1]);
    let frames = files
        .iter()
        .enumerate()
        .map(|(i, p)| {
            #[expect(clippy::cast_precision_loss)]
            let t = if named_by_time {
                stems[i].unwrap_or(0.0)
            } else {
                i as f64 / options.folder_fps
            };
            FrameFiles {
                timestamp: t,
                rgb: p.clone(),
                depth: None,
                labels: None,
                pose: None,
            }
        })
        .collect();
    let mut info = info(Format::Folder, root, raw, source);
    if !named_by_time {
        info.notes.push(format!(
            "file names are not timestamps: frames are stamped at {} Hz",
            options.folder_fps
        ));
    }
    FileSequence::new(info, frames, raw)
}
