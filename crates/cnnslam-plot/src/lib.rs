//! What cnnslam's PNG plots share (the ATE plots of `cnnslam eval`, the loss curves of
//! `cnnslam-train`): an embedded font, the chart type, and the legend drawn before saving.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use plotters::prelude::*;

/// DejaVu Sans (see `assets/fonts/LICENSE-DejaVu.txt`): plots need a font, and the binaries
/// must not depend on what fonts a machine has.
const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// A chart of numbers against numbers, drawn into a PNG.
pub type Chart<'a> = ChartContext<
    'a,
    BitMapBackend<'a>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Makes the embedded font plotters' `sans-serif`; call before drawing any text.
pub fn register_font() -> Result<()> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| anyhow!("the embedded font is invalid"))
}

/// Draws the legend box in the upper right corner of `chart`.
pub fn legend(chart: &mut Chart<'_>) -> Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// The file a plot of `path` is drawn into: a temporary name that [`save`] renames to `path`
/// when the picture is complete (as every file cnnslam writes; the extension stays, since the
/// encoder goes by it).
#[must_use]
pub fn drawing_file(path: &Path) -> PathBuf {
    cnnslam_dataset::partial_name_keeping_extension(path)
}

/// Writes the picture of `root`, drawn into [`drawing_file`]`(path)`, to `path`.
pub fn save(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
) -> Result<()> {
    root.present()
        .with_context(|| format!("cannot write {}", path.display()))?;
    std::fs::rename(drawing_file(path), path)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Draws the legend of `chart` and writes the picture to `path`.
pub fn legend_and_save(
    chart: &mut Chart<'_>,
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
) -> Result<()> {
    legend(chart)?;
    save(root, path)
}
