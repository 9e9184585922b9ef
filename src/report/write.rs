//! Writing a report to disk: the page and its figures in one directory.
//!
//! Contract ([`write_report`]): the files are `index.html` and, per available figure,
//! `<stem>.svg` and `<stem>.png` ([`Figure::stem`]). The directory is created when missing.
//! Unless `force`, an existing file of that list is refused before anything is written
//! ([`ReportError::Exists`]); with `force` those files are replaced. No other file is
//! touched or removed.

use std::path::{Path, PathBuf};

use plotters::prelude::{BitMapBackend, IntoDrawingArea};

use super::error::ReportError;
use super::figures::Figure;
use super::html::page;
use super::model::ReportModel;

/// The page's file name.
pub const INDEX: &str = "index.html";

/// The default output directory of a recording: `<stem>_report` beside it
/// (`flights/run.mcap` → `flights/run_report`).
pub fn default_out_dir(recording: &Path) -> PathBuf {
    let stem = recording
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    recording.with_file_name(format!("{stem}_report"))
}

/// The files a report of `model` consists of, page first.
pub fn report_files(model: &ReportModel) -> Vec<String> {
    let mut files = vec![INDEX.to_string()];
    for f in Figure::ALL.into_iter().filter(|f| f.available(model)) {
        files.push(format!("{}.svg", f.stem()));
        files.push(format!("{}.png", f.stem()));
    }
    files
}

/// Write the report of `model` into `out` (see the module docs); `recording_name` names
/// the recording on the page. Returns the paths written, page first.
pub fn write_report(
    model: &ReportModel,
    recording_name: &str,
    out: &Path,
    force: bool,
) -> Result<Vec<PathBuf>, ReportError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let paths: Vec<PathBuf> = report_files(model).iter().map(|f| out.join(f)).collect();
    if !force {
        if let Some(p) = paths.iter().find(|p| p.exists()) {
            return Err(ReportError::Exists { path: p.clone() });
        }
    }
    let figures: Vec<Figure> = Figure::ALL
        .into_iter()
        .filter(|f| f.available(model))
        .collect();
    for f in &figures {
        let plot = |path: &Path| {
            let path = path.to_path_buf();
            move |source| ReportError::Plot { path, source }
        };
        let svg_path = out.join(format!("{}.svg", f.stem()));
        let svg = f.svg(model).map_err(plot(&svg_path))?;
        std::fs::write(&svg_path, svg).map_err(io(&svg_path))?;
        let png_path = out.join(format!("{}.png", f.stem()));
        let root = BitMapBackend::new(&png_path, f.size(model)).into_drawing_area();
        f.draw(&root, model).map_err(plot(&png_path))?;
    }
    let index = out.join(INDEX);
    std::fs::write(&index, page(model, &figures, recording_name)).map_err(io(&index))?;
    Ok(paths)
}
