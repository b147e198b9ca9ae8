//! The workspace: the pipeline file's directory, and the rules that keep every write inside it.
//!
//! Layout: `<ws>/artifacts/` (the store, git-ignored), `<ws>/results/<stage>/<file>`
//! (published outputs) and `<ws>/<stem>.lock` (the lock of `<stem>.yaml`): the *baseline*,
//! the pipeline as written. A run with overrides is an *experiment*: it shares the store and
//! keeps its lock and results in `<ws>/experiments/NAME/` (`<ws>/<stem>.experiments/NAME/`
//! for a pipeline file other than `pipeline.yaml`), so it never touches the baseline's.

use crate::base::names::{is_experiment_name, is_identifier, is_plain_file_name};
use std::path::{Path, PathBuf};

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
    /// `<dir>/results`, or the experiment's `results/`.
    pub results_dir: PathBuf,
    /// The latest run record: `artifacts/last-run/<stem>.json`, or
    /// `artifacts/last-run/<stem>.experiments/NAME.json` for an experiment.
    pub record_file: PathBuf,
    /// The experiment this workspace view belongs to (None: the baseline).
    pub experiment: Option<String>,
}

/// The extensions a pipeline file is read with.
const PIPELINE_EXTENSIONS: [&str; 3] = ["yaml", "yml", "json"];

/// Where a pipeline file publishes: `results/` for `pipeline.yaml` (the baseline), and
/// `<stem>.results/` for any other file, beside its `<stem>.lock` and `<stem>.experiments/`,
/// so that running a second pipeline file never rewrites the baseline's results.
pub fn results_dir_name(stem: &str) -> String {
    if stem == "pipeline" {
        "results".to_string()
    } else {
        format!("{stem}.results")
    }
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
            results_dir: dir.join(results_dir_name(stem)),
            record_file: dir
                .join("artifacts")
                .join("last-run")
                .join(format!("{stem}.json")),
            experiment: None,
            pipeline_file,
            dir,
        }
    }

    /// Where the experiments of this pipeline file live: `experiments/` for
    /// `pipeline.yaml`, `<stem>.experiments/` for another file.
    pub fn experiments_dir(&self) -> PathBuf {
        let stem = self.stem();
        if stem == "pipeline" {
            self.dir.join("experiments")
        } else {
            self.dir.join(format!("{stem}.experiments"))
        }
    }

    /// The directory of experiment `name` (`SWEEP/MEMBER` for a sweep member), if the name
    /// is valid (see [`is_experiment_name`]).
    pub fn experiment_dir(&self, name: &str) -> Option<PathBuf> {
        is_experiment_name(name).then(|| self.experiments_dir().join(name))
    }

    /// The view of this workspace for experiment `name`: the same store, its own lock,
    /// results and run record. None if the name is not valid.
    pub fn for_experiment(&self, name: &str) -> Option<Workspace> {
        let dir = self.experiment_dir(name)?;
        let base = self.for_baseline();
        let stem = base.stem();
        Some(Workspace {
            lock_file: dir.join(format!("{stem}.lock")),
            results_dir: dir.join("results"),
            record_file: base
                .store_dir
                .join("last-run")
                .join(format!("{stem}.experiments"))
                .join(format!("{name}.json")),
            experiment: Some(name.to_string()),
            ..base
        })
    }

    /// The baseline view of this workspace.
    pub fn for_baseline(&self) -> Workspace {
        Workspace::for_pipeline_file(&self.pipeline_file)
    }

    /// The pipeline file's name relative to the workspace (for messages and the lock).
    pub fn pipeline_file_name(&self) -> String {
        self.pipeline_file
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// Refuses a pipeline file that would share its lock and results with another pipeline
    /// file beside it (`other.yaml` and `other.yml`, `pipeline.yaml` and `pipeline.json`):
    /// each pipeline file writes only its own `<stem>.lock` and results directory.
    pub fn check_results_owner(&self) -> Result<(), String> {
        let stem = self.stem();
        let me = self.pipeline_file_name();
        for ext in PIPELINE_EXTENSIONS {
            let other = format!("{stem}.{ext}");
            if other != me && self.dir.join(&other).is_file() {
                let results = results_dir_name(&stem);
                return Err(format!(
                    "{me} and {other} would both write {stem}.lock and {results}/; rename one of them (each pipeline file publishes into a directory named after it)"
                ));
            }
        }
        Ok(())
    }

    /// The stem of the pipeline file ("pipeline" for pipeline.yaml).
    pub fn stem(&self) -> String {
        self.pipeline_file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    }

    /// `<results>/<stage>/<file>`, or None if either part could escape the results directory.
    /// A directory output's `NAME/` is the directory `results/<stage>/NAME`.
    pub fn result_path(&self, stage: &str, file: &str) -> Option<PathBuf> {
        let file = file.strip_suffix('/').unwrap_or(file);
        (is_identifier(stage) && is_plain_file_name(file))
            .then(|| self.results_dir.join(stage).join(file))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn experiments_live_beside_the_baseline() {
        let ws = Workspace::for_pipeline_file(Path::new("/tmp/x/pipeline.yaml"));
        let e = ws.for_experiment("eta=5").unwrap();
        assert_eq!(
            e.lock_file,
            Path::new("/tmp/x/experiments/eta=5/pipeline.lock")
        );
        assert_eq!(e.results_dir, Path::new("/tmp/x/experiments/eta=5/results"));
        assert_eq!(e.store_dir, ws.store_dir);
        assert_ne!(e.record_file, ws.record_file);
        let o = Workspace::for_pipeline_file(Path::new("/tmp/x/other.yaml"));
        assert_eq!(
            o.for_experiment("s/m").unwrap().lock_file,
            Path::new("/tmp/x/other.experiments/s/m/other.lock")
        );
        for bad in [
            "", "baseline", "../x", "a/b/c", ".hidden", "a b", "a/", "x\\y",
        ] {
            assert!(ws.for_experiment(bad).is_none(), "{bad}");
        }
        assert!(is_experiment_name("eta=5,refine_map=true"));
        assert!(is_experiment_name("eta_sensitivity/eta=1,seed=3"));
    }

    #[test]
    fn lock_follows_the_pipeline_file_stem() {
        let ws = Workspace::for_pipeline_file(Path::new("/tmp/x/other.yaml"));
        assert_eq!(ws.lock_file, Path::new("/tmp/x/other.lock"));
        assert_eq!(ws.store_dir, Path::new("/tmp/x/artifacts"));
        assert_eq!(
            ws.result_path("fig9", "table.md").unwrap(),
            Path::new("/tmp/x/other.results/fig9/table.md")
        );
        assert!(ws.result_path("..", "x").is_none());
        let base = Workspace::for_pipeline_file(Path::new("/tmp/x/pipeline.yaml"));
        assert_eq!(
            base.result_path("fig9", "model/").unwrap(),
            Path::new("/tmp/x/results/fig9/model")
        );
        let dir = tempfile::tempdir().unwrap();
        for f in ["other.yaml", "other.yml", "third.yaml"] {
            std::fs::write(dir.path().join(f), "version: 1\n").unwrap();
        }
        let other = Workspace::for_pipeline_file(&dir.path().join("other.yaml"));
        let e = other.check_results_owner().unwrap_err();
        assert!(
            e.contains("other.yml") && e.contains("other.results/"),
            "{e}"
        );
        let third = Workspace::for_pipeline_file(&dir.path().join("third.yaml"));
        assert!(third.check_results_owner().is_ok());
    }
}
