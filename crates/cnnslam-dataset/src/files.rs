//! Writing files so that an interrupt or a failure never leaves a half file under the final
//! name: the bytes go to a temporary name beside it, which is renamed when complete (a rename
//! within one folder is atomic on POSIX file systems).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{DatasetError, Result};

/// The temporary name beside `path` that [`write_atomic`] writes first
/// (`NAME.partial-PID`, so that two processes never share one).
#[must_use]
pub fn partial_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(Default::default, |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!("{name}.partial-{}", std::process::id()))
}

/// Whether a file name is one of [`partial_name`]'s or [`partial_name_keeping_extension`]'s:
/// a temporary file an interrupted write left behind.
#[must_use]
pub fn is_partial_name(name: &str) -> bool {
    name.contains(".partial-")
}

/// A temporary name beside `path` that keeps its extension (`NAME.partial-PID.EXT`), for
/// writers that choose the format by the extension (image encoders, burn's stores).
#[must_use]
pub fn partial_name_keeping_extension(path: &Path) -> PathBuf {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let name = match path.extension() {
        Some(ext) => format!(
            "{stem}.partial-{}.{}",
            std::process::id(),
            ext.to_string_lossy()
        ),
        None => format!("{stem}.partial-{}", std::process::id()),
    };
    path.with_file_name(name)
}

/// Writes `bytes` to `path` (replacing it if it exists) through [`partial_name`].
///
/// # Errors
/// When the file cannot be written or renamed; the error names `path` and the temporary file
/// is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let partial = partial_name(path);
    let written = std::fs::File::create(&partial)
        .and_then(|mut f| f.write_all(bytes))
        .and_then(|()| std::fs::rename(&partial, path));
    written.map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        DatasetError::io(path, e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_file_appears_complete_and_no_partial_is_left() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("run.json");
        write_atomic(&path, b"first").expect("write");
        write_atomic(&path, b"second").expect("replace");
        assert_eq!(std::fs::read(&path).expect("read"), b"second");
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("ls")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("run.json")]);
    }

    #[test]
    fn a_failed_write_names_the_file_and_leaves_nothing() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("missing-folder").join("x.txt");
        let e = write_atomic(&path, b"x").expect_err("no folder");
        assert!(e.to_string().contains("missing-folder"), "{e}");
    }
}
