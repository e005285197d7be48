//! Output folders: created when missing, refused when they hold anything, unless `--force`
//! asks to replace what an earlier run of the same command wrote there (and only that: a
//! file the command does not write is never removed).

use std::path::Path;

use anyhow::{bail, Context, Result};

/// Makes `out` an empty folder for a command whose outputs `ours` recognises by name.
/// Without `force` a folder with anything in it is refused; with it, the earlier outputs (and
/// the temporary files of interrupted writes) are removed first, and a folder holding
/// anything else is refused, naming it.
pub fn prepare_folder(out: &Path, force: bool, ours: fn(&str) -> bool) -> Result<()> {
    if out.exists() && !out.is_dir() {
        bail!("{}: exists and is not a folder", out.display());
    }
    let entries: Vec<_> = match std::fs::read_dir(out) {
        Ok(list) => list
            .collect::<std::io::Result<_>>()
            .with_context(|| format!("cannot read {}", out.display()))?,
        Err(_) if !out.exists() => Vec::new(),
        Err(e) => bail!("cannot read {}: {e}", out.display()),
    };
    if !entries.is_empty() && !force {
        bail!(
            "{}: the output folder is not empty; choose a new folder, or pass --force to replace \
             what an earlier run wrote there (nothing was overwritten)",
            out.display()
        );
    }
    if let Some(other) = entries.iter().find(|e| {
        let name = e.file_name().to_string_lossy().into_owned();
        !ours(&name) && !cnnslam_dataset::is_partial_name(&name)
    }) {
        bail!(
            "{}: not replaced with --force: it holds {}, which this command does not write \
             (nothing was removed)",
            out.display(),
            other.file_name().to_string_lossy()
        );
    }
    for e in &entries {
        let path = e.path();
        let removed = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
        removed.with_context(|| format!("cannot remove {}", path.display()))?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))
}

/// Refuses an output file that exists, unless `force` (then it is removed, to be written again).
pub fn prepare_file(path: &Path, force: bool) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    if !force || path.is_dir() {
        bail!(
            "{} exists; choose another file, or pass --force to replace it (nothing was overwritten)",
            path.display()
        );
    }
    std::fs::remove_file(path).with_context(|| format!("cannot remove {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn txt(name: &str) -> bool {
        name.ends_with(".txt")
    }

    #[test]
    fn a_full_folder_is_refused_and_force_replaces_only_our_files() {
        let tmp = tempfile::tempdir().expect("tmp");
        let out = tmp.path().join("out");
        prepare_folder(&out, false, txt).expect("created");
        std::fs::write(out.join("a.txt"), "old").expect("write");
        std::fs::write(out.join("b.json.partial-77"), "half").expect("write");
        let e = prepare_folder(&out, false, txt).expect_err("not empty");
        assert!(e.to_string().contains("--force"), "{e}");
        prepare_folder(&out, true, txt).expect("replaced");
        assert_eq!(std::fs::read_dir(&out).expect("ls").count(), 0);

        std::fs::write(out.join("a.txt"), "old").expect("write");
        std::fs::write(out.join("notes.md"), "mine").expect("write");
        let e = prepare_folder(&out, true, txt).expect_err("a foreign file");
        assert!(e.to_string().contains("notes.md"), "{e}");
        assert!(out.join("a.txt").exists() && out.join("notes.md").exists());
    }

    #[test]
    fn an_existing_file_needs_force() {
        let tmp = tempfile::tempdir().expect("tmp");
        let path = tmp.path().join("run.rrd");
        prepare_file(&path, false).expect("absent");
        std::fs::write(&path, "old").expect("write");
        assert!(prepare_file(&path, false).is_err());
        prepare_file(&path, true).expect("removed");
        assert!(!path.exists());
    }
}
