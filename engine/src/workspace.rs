//! The workspace: the pipeline file's directory, and the rules that keep every write inside it.
//!
//! Layout: `<ws>/artifacts/` (the store, git-ignored), `<ws>/results/<stage>/<file>`
//! (published outputs) and `<ws>/<stem>.lock` (the lock of `<stem>.yaml`).

use std::path::{Component, Path, PathBuf};

/// Whether `s` matches `[a-z][a-z0-9_]*` (stage names, kind names, param and matrix keys).
pub fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some('a'..='z'))
        && chars.all(|c| matches!(c, 'a'..='z' | '0'..='9' | '_'))
}

/// Whether `s` is a plain file name that cannot leave its directory.
pub fn is_plain_file_name(s: &str) -> bool {
    !s.is_empty()
        && s != "."
        && s != ".."
        && !s.contains(['/', '\\', '\0'])
        && Path::new(s).components().count() == 1
        && matches!(Path::new(s).components().next(), Some(Component::Normal(_)))
}

/// Where a pipeline file's state lives.
#[derive(Debug, Clone)]
pub struct Workspace {
    /// The pipeline file's directory.
    pub dir: PathBuf,
    /// The pipeline file.
    pub pipeline_file: PathBuf,
    /// `<dir>/<stem>.lock`.
    pub lock_file: PathBuf,
    /// `<dir>/artifacts`.
    pub store_dir: PathBuf,
    /// `<dir>/results`.
    pub results_dir: PathBuf,
}

impl Workspace {
    /// The workspace of `pipeline_file` (which need not exist yet).
    pub fn for_pipeline_file(pipeline_file: &Path) -> Workspace {
        let pipeline_file = if pipeline_file.is_absolute() {
            pipeline_file.to_path_buf()
        } else {
            std::env::current_dir()
                .map(|d| d.join(pipeline_file))
                .unwrap_or_else(|_| pipeline_file.to_path_buf())
        };
        let dir = pipeline_file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let stem = pipeline_file
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("pipeline");
        Workspace {
            lock_file: dir.join(format!("{stem}.lock")),
            store_dir: dir.join("artifacts"),
            results_dir: dir.join("results"),
            pipeline_file,
            dir,
        }
    }

    /// The pipeline file's name relative to the workspace (for messages and the lock).
    pub fn pipeline_file_name(&self) -> String {
        self.pipeline_file
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// The stem of the pipeline file ("pipeline" for pipeline.yaml).
    pub fn stem(&self) -> String {
        self.pipeline_file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// `results/<stage>/<file>`, or None if either part could escape the results directory.
    pub fn result_path(&self, stage: &str, file: &str) -> Option<PathBuf> {
        (is_identifier(stage) && is_plain_file_name(file))
            .then(|| self.results_dir.join(stage).join(file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers() {
        assert!(is_identifier("fig9_trial"));
        assert!(is_identifier("a"));
        for bad in ["", "9a", "A", "a-b", "a.b", "_a", "a b", "é"] {
            assert!(!is_identifier(bad), "{bad}");
        }
    }

    #[test]
    fn file_names_cannot_escape() {
        assert!(is_plain_file_name("table1.md"));
        for bad in ["", ".", "..", "../x", "a/b", "/etc/passwd", "a\\b"] {
            assert!(!is_plain_file_name(bad), "{bad}");
        }
    }

    #[test]
    fn lock_follows_the_pipeline_file_stem() {
        let ws = Workspace::for_pipeline_file(Path::new("/tmp/x/other.yaml"));
        assert_eq!(ws.lock_file, Path::new("/tmp/x/other.lock"));
        assert_eq!(ws.store_dir, Path::new("/tmp/x/artifacts"));
        assert_eq!(
            ws.result_path("fig9", "table.md").unwrap(),
            Path::new("/tmp/x/results/fig9/table.md")
        );
        assert!(ws.result_path("..", "x").is_none());
    }
}
