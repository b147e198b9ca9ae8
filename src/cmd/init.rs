//! `pipeline init [DIR] [--force] [--template paper|python]`: writes the paper's pipeline
//! (`pipeline.yaml`) and the datasets it reads into DIR, from copies embedded in the binary,
//! so that `pipeline run` reproduces the paper anywhere — no checkout needed; or, with
//! `--template python`, a small Python lab project ([`super::init_python`]). Existing files are never overwritten
//! without `--force`, and a file that already has the embedded content is left untouched. It
//! also writes (or completes) the workspace's `.gitignore` (see `cmd::init_gitignore`).

use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use engine::Registry;
use std::path::{Path, PathBuf};

/// The paper's pipeline and every file it reads, as (path relative to the workspace, text).
pub const EMBEDDED: &[(&str, &str)] = &[
    ("pipeline.yaml", include_str!("../../pipeline.yaml")),
    ("pipeline.lock", include_str!("../../pipeline.lock")),
    (
        "datasets/world.yaml",
        include_str!("../../datasets/world.yaml"),
    ),
    (
        "datasets/recycling/task.yaml",
        include_str!("../../datasets/recycling/task.yaml"),
    ),
    (
        "datasets/recycling/demos.yaml",
        include_str!("../../datasets/recycling/demos.yaml"),
    ),
    (
        "datasets/recycling/task-displaced-stays.yaml",
        include_str!("../../datasets/recycling/task-displaced-stays.yaml"),
    ),
    (
        "datasets/recycling/task-ball-put-back.yaml",
        include_str!("../../datasets/recycling/task-ball-put-back.yaml"),
    ),
    (
        "datasets/three-slots/task.yaml",
        include_str!("../../datasets/three-slots/task.yaml"),
    ),
    (
        "datasets/three-slots/demos.yaml",
        include_str!("../../datasets/three-slots/demos.yaml"),
    ),
    (
        "datasets/paper/results.yaml",
        include_str!("../../datasets/paper/results.yaml"),
    ),
];

#[derive(clap::Args)]
pub struct Args {
    /// The directory to write into (created if missing).
    #[arg(default_value = ".")]
    pub dir: PathBuf,
    /// Overwrite files that exist with other content.
    #[arg(long)]
    pub force: bool,
    /// What to write: `paper` (the paper's pipeline) or `python` (a small Python project: a
    /// venv-backed training stage on a data directory, a model directory, metrics, a sweep).
    #[arg(long, value_enum, default_value_t = Template::Paper)]
    pub template: Template,
}

/// The projects `init` can write.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Template {
    // The paper's pipeline and its datasets (plain comments: doc comments would switch
    // `--help` to its long layout).
    Paper,
    // A small Python lab project (see docs/guide/lab.md).
    Python,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let files = match a.template {
        Template::Paper => EMBEDDED,
        Template::Python => super::init_python::FILES,
    };
    let conflicts: Vec<&str> = files
        .iter()
        .filter(|(rel, text)| differs(&a.dir.join(rel), text))
        .map(|(rel, _)| *rel)
        .collect();
    if !conflicts.is_empty() && !a.force {
        return Err(CliError::usage(format!(
            "{} already has {} with other content; nothing written (use --force to overwrite)",
            a.dir.display(),
            conflicts.join(", ")
        )));
    }
    for (rel, text) in files {
        let path = a.dir.join(rel);
        if !differs(&path, text) && path.exists() {
            continue;
        }
        write_atomic(&path, text)
            .map_err(|e| CliError::usage(format!("cannot write {}: {e}", path.display())))?;
        if !g.quiet {
            eprintln!("wrote {}", path.display());
        }
    }
    write_schema(g, reg, &a.dir)?;
    let ignore = super::init_gitignore::write(&a.dir).map_err(|e| {
        CliError::usage(format!(
            "cannot write {}: {e}",
            a.dir.join(".gitignore").display()
        ))
    })?;
    if ignore && !g.quiet {
        eprintln!(
            "wrote {} (the store and experiments stay out of git)",
            a.dir.join(".gitignore").display()
        );
    }
    if !g.quiet {
        let cd = if a.dir == Path::new(".") {
            String::new()
        } else {
            format!("cd {} && ", a.dir.display())
        };
        if a.template == Template::Python {
            eprintln!("{}", super::init_python::next_steps(&cd));
        } else {
            eprintln!("next: {cd}pipeline run   (then read results/report/report.md)");
        }
    }
    Ok(Outcome::Success)
}

/// `pipeline.schema.json` beside the pipeline file, which its first line names for editors:
/// written by every `init` (this binary's kinds), left alone when already the same.
fn write_schema(g: &Global, reg: &Registry, dir: &Path) -> Result<(), CliError> {
    let path = dir.join(engine::ops::schema::PUBLISHED_AT);
    let text = super::schema::schema_text(reg)?;
    if std::fs::read(&path).ok().as_deref() == Some(text.as_bytes()) {
        return Ok(());
    }
    write_atomic(&path, &text)
        .map_err(|e| CliError::usage(format!("cannot write {}: {e}", path.display())))?;
    if !g.quiet {
        eprintln!(
            "wrote {} (the pipeline file's schema, for editors)",
            path.display()
        );
    }
    Ok(())
}

/// Whether `path` exists with content other than `text`.
fn differs(path: &Path, text: &str) -> bool {
    match std::fs::read(path) {
        Ok(bytes) => bytes != text.as_bytes(),
        Err(_) => false,
    }
}

/// Temp file in the same directory, then rename: a reader never sees half a file (the
/// temp file is removed when the write fails).
pub(crate) fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("file");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::write(&tmp, text).and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}
