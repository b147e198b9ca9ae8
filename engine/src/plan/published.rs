//! File inputs that name a published result: refused at plan time.
//!
//! `results/` and `experiments/` (`<stem>.experiments/`) hold *copies* a run publishes after
//! it computed them. A stage that reads such a copy as a file is hashed at plan time, before
//! the upstream stage republishes it, and an experiment reads the baseline's copy instead of
//! its own: the stage stays cached on a stale value and nothing says so. The right way is
//! the upstream stage's output (`STAGE.OUTPUT`), which the engine orders, keys and overrides;
//! the message says which one to write. The places checked are the pipeline file's own
//! workspace and every enclosing directory that holds a pipeline (`pipeline.yaml` or
//! `pipeline.lock`), whose results a run of this file cannot bring up to date either.

use super::inputs::real_path;
use crate::file::RawPipeline;
use crate::kind::registry::Registry;
use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;

/// The file input texts one plan has already found to name no published copy, shared by
/// the resolvers of the baseline and of every sweep member. The answer depends only on the
/// workspace and the file system (not on overrides), and [`check_not_published`] resolves
/// every component of both paths (a `readlink` each) and looks for a pipeline in each
/// ancestor: once per text instead of once per instance and input (6,876 instances).
/// Refusals are not kept: their message names the member's own stages.
#[derive(Default)]
pub(super) struct Unpublished(Mutex<BTreeSet<String>>);

impl Unpublished {
    /// [`check_not_published`], remembered for the texts that pass.
    pub(super) fn check(
        &self,
        base: &Path,
        text: &str,
        raw: &RawPipeline,
        registry: &Registry,
    ) -> Result<(), String> {
        let known = |set: &BTreeSet<String>| set.contains(text);
        if self.0.lock().is_ok_and(|set| known(&set)) {
            return Ok(());
        }
        check_not_published(base, text, raw, registry)?;
        if let Ok(mut set) = self.0.lock() {
            set.insert(text.to_string());
        }
        Ok(())
    }
}

/// Where a published copy lives: the workspace directory holding it, and the path below it.
struct Published {
    workspace: PathBuf,
    /// `results`, `experiments` or `<stem>.experiments`.
    top: String,
    /// The components below `top` (`fig9`, `fig9.csv` for `results/fig9/fig9.csv`).
    rest: Vec<String>,
}

/// Refuses a file input that lies under a published directory (see the module doc): the
/// error names the input as written and, where the file is one of this pipeline's own
/// published outputs, the `STAGE.OUTPUT` to write instead.
fn check_not_published(
    base: &Path,
    text: &str,
    raw: &RawPipeline,
    registry: &Registry,
) -> Result<(), String> {
    let Some(p) = published_place(base, &base.join(text)) else {
        return Ok(());
    };
    let real_base = real_path(base);
    let ours = p.workspace == real_base;
    let why = "a run reads it before the upstream stage republishes it, and an experiment \
               would read the baseline's copy";
    if !ours {
        let dir = relative_dir(&real_base, &p.workspace);
        return Err(format!(
            "`{text}` is a result published by the pipeline in `{dir}`, not data: a run of this \
             file cannot bring it up to date ({why}); declare the stages that compute it in \
             this file and write the input as STAGE.OUTPUT, or copy the file out of `{}/` and \
             read the copy",
            p.top
        ));
    }
    let suggestion = match (p.top.as_str(), p.rest.as_slice()) {
        ("results", [stage, file]) => stage_output(raw, registry, stage, file)
            .map(|o| format!("write it as `{stage}.{o}`"))
            .unwrap_or_else(|| {
                format!("write it as STAGE.OUTPUT (`pipeline show {stage}` lists the outputs)")
            }),
        _ => "write it as STAGE.OUTPUT, the output of the stage that computes it".to_string(),
    };
    Err(format!(
        "`{text}` is a published copy under `{}/`, not data ({why}); {suggestion}",
        p.top
    ))
}

/// The published place `path` lies in, if any: below `D/results/`, `D/experiments/` or
/// `D/<stem>.experiments/`, where D is `base` or an enclosing directory holding a pipeline.
fn published_place(base: &Path, path: &Path) -> Option<Published> {
    let real = real_path(path);
    let real_base = real_path(base);
    for dir in real_base.ancestors() {
        let Ok(below) = real.strip_prefix(dir) else {
            continue;
        };
        let parts: Vec<String> = below
            .components()
            .filter_map(|c| match c {
                Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
                _ => None,
            })
            .collect();
        let Some((top, rest)) = parts.split_first() else {
            continue;
        };
        let publishes = top == "results" || top == "experiments" || top.ends_with(".experiments");
        let is_workspace = dir == real_base
            || dir.join("pipeline.yaml").is_file()
            || dir.join("pipeline.lock").is_file();
        if publishes && is_workspace && !rest.is_empty() {
            return Some(Published {
                workspace: dir.to_path_buf(),
                top: top.clone(),
                rest: rest.to_vec(),
            });
        }
    }
    None
}

/// The output of stage `stage` whose file is `file`, if the pipeline declares one.
fn stage_output(raw: &RawPipeline, registry: &Registry, stage: &str, file: &str) -> Option<String> {
    let st = raw.stages.0.iter().find(|e| e.key == stage)?;
    if let Some(o) = st.value.outputs.0.iter().find(|o| o.value == file) {
        return Some(o.key.clone());
    }
    let kind = registry.get(&st.value.uses.value)?;
    kind.outputs()
        .iter()
        .find(|o| o.publish && o.file == file)
        .map(|o| o.name.to_string())
}

/// `to` relative to `from` when it encloses it (`..`, `../..`), else `to` itself.
fn relative_dir(from: &Path, to: &Path) -> String {
    match from.strip_prefix(to) {
        Ok(rest) => {
            let ups = rest.components().count();
            vec![".."; ups.max(1)].join("/")
        }
        Err(_) => to.display().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_published_directories_of_a_workspace_count() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("ws");
        std::fs::create_dir_all(base.join("sub")).unwrap();
        let at = |rel: &str| published_place(&base.join("sub"), &base.join("sub").join(rel));
        // The file's own workspace: results/ and experiments/ are published places.
        let p = at("results/fig9/fig9.csv").unwrap();
        assert_eq!((p.top.as_str(), p.rest.len()), ("results", 2));
        assert!(at("experiments/eta=5/results/a/b.csv").is_some());
        assert!(at("other.experiments/x/y").is_some());
        // Data that merely has such a name deeper down, and the directory itself, do not.
        assert!(at("data/results/x.csv").is_none());
        assert!(at("results").is_none());
        // An enclosing directory counts only when it holds a pipeline.
        assert!(at("../results/fig9/fig9.csv").is_none());
        std::fs::write(base.join("pipeline.yaml"), "version: 1\n").unwrap();
        let p = at("../results/fig9/fig9.csv").unwrap();
        assert_eq!(p.workspace, real_path(&base));
        assert_eq!(
            relative_dir(&real_path(&base.join("sub")), &p.workspace),
            ".."
        );
    }

    #[test]
    fn remembered_checks_pass_what_passes_and_refuse_every_time() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path();
        std::fs::create_dir_all(base.join("results/fig9")).unwrap();
        std::fs::create_dir_all(base.join("data")).unwrap();
        let raw =
            crate::file::parse_yaml("version: 1\nseed: 1\nstages: {}\n", "pipeline.yaml").unwrap();
        let registry = Registry::new();
        let checks = Unpublished::default();
        for _ in 0..2 {
            assert_eq!(checks.check(base, "data/x.csv", &raw, &registry), Ok(()));
            let err = checks
                .check(base, "results/fig9/fig9.csv", &raw, &registry)
                .unwrap_err();
            assert!(err.contains("published copy under `results/`"), "{err}");
        }
        // Only the text that passed is remembered.
        let set = checks.0.lock().unwrap();
        assert_eq!(set.iter().collect::<Vec<_>>(), ["data/x.csv"]);
    }
}
