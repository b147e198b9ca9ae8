//! Where an archive may be written: never over one of the workspace's own files, and over
//! another existing file only when asked (or when it is the previous archive at the default
//! path).

use crate::error::{RunArchiveError, usage};
use archive::RunArchive;
use engine::Workspace;
use std::path::{Path, PathBuf};

/// The default archive path of a workspace view: `<pipeline stem>.mcap` beside its lock (an
/// experiment's lies in its directory).
pub fn default_path(ws: &Workspace) -> PathBuf {
    ws.lock_file
        .parent()
        .unwrap_or(&ws.dir)
        .join(format!("{}.mcap", ws.stem()))
}

/// Refuses an archive path that would destroy something: any of the workspace's own files
/// (its pipeline files and locks, the run's declared input files, anything under results/,
/// experiments/ or the store), even with `force`; and any other existing file unless `force`
/// or it is the previous archive at the default path (a file there that is not an MCAP
/// archive is refused too).
pub fn check_output(
    ws: &Workspace,
    run: &RunArchive,
    path: &Path,
    force: bool,
    default: bool,
) -> Result<(), RunArchiveError> {
    let shown = path.display().to_string();
    let target = resolved(path);
    let base = ws.for_baseline();
    let ws_dir = resolved(&ws.dir);
    let mut own: Vec<PathBuf> = vec![
        resolved(&ws.pipeline_file),
        resolved(&ws.lock_file),
        resolved(&base.lock_file),
    ];
    for i in &run.inputs {
        own.push(resolved(&ws.dir.join(&i.path)));
    }
    // Every pipeline file and lock beside this one (other pipelines sharing the workspace).
    for e in std::fs::read_dir(&ws.dir).into_iter().flatten().flatten() {
        let p = e.path();
        if matches!(
            p.extension().and_then(|x| x.to_str()),
            Some("yaml" | "yml" | "lock")
        ) {
            own.push(resolved(&p));
        }
    }
    let own_dirs = [
        resolved(&ws.store_dir),
        resolved(&base.results_dir),
        resolved(&ws.results_dir),
        resolved(&base.experiments_dir()),
    ];
    // The default path is the archive's own place (an experiment's lies in its directory).
    if !default && (own.contains(&target) || own_dirs.iter().any(|d| target.starts_with(d))) {
        let what = if target.parent() == Some(ws_dir.as_path()) || own.contains(&target) {
            "one of the workspace's own files (pipeline file, lock or input of the run)"
        } else {
            "inside the workspace's store, results/ or experiments/"
        };
        return Err(usage(format!(
            "{shown}: refusing to write the archive there: it is {what}, which --force never \
             replaces; choose another path with -o"
        )));
    }
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(_) => return Ok(()),
    };
    if meta.is_dir() {
        return Err(usage(format!(
            "{shown}: is a directory; give a file name with -o"
        )));
    }
    let is_archive = || {
        let mut head = [0u8; 8];
        std::fs::File::open(path)
            .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
            .is_ok()
            && &head == b"\x89MCAP0\r\n"
    };
    let replaceable = force || (default && meta.is_file() && is_archive());
    if !replaceable {
        let what = if default {
            "exists and is not a previous run archive"
        } else {
            "exists"
        };
        return Err(usage(format!(
            "{shown}: the file {what}; refusing to overwrite it (add --force to replace it, or \
             choose another path with -o)"
        )));
    }
    Ok(())
}

/// `path` with its directory resolved (symlinks, `..`), and itself resolved when it exists:
/// two names of one file compare equal.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    };
    match (abs.parent(), abs.file_name()) {
        (Some(dir), Some(name)) => dir
            .canonicalize()
            .map(|d| d.join(name))
            .unwrap_or_else(|_| abs.clone()),
        _ => abs,
    }
}
