//! The pipeline file's `allow_paths:` section: directories (or files) outside the workspace
//! that file inputs may read, relative to the pipeline file's directory or absolute (see
//! `plan::inputs::check_confined`). Never part of a cache key.

use crate::base::pos::Pos;
use crate::file::{PipelineError, RawPipeline};
use std::path::{Path, PathBuf};

/// The `allow_paths:` entries of a pipeline file, resolved against `base`.
pub fn allow_paths(
    raw: &RawPipeline,
    file: &str,
    base: &Path,
) -> Result<Vec<PathBuf>, PipelineError> {
    let mut out = Vec::new();
    for p in &raw.allow_paths {
        if p.value.trim().is_empty() || p.value.contains('\0') {
            let pos = Pos::of(p);
            return Err(PipelineError::new(
                file,
                Some(pos),
                "allow_paths: an empty path; give a directory or file that inputs outside the \
                 workspace may read (relative to the pipeline file's directory, or absolute)",
            ));
        }
        out.push(base.join(&p.value));
    }
    Ok(out)
}
