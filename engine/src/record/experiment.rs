//! Experiments: runs of the pipeline with overrides, kept beside the baseline.
//!
//! The baseline (`pipeline.lock`, `results/`) belongs to the pipeline file as written. A run
//! with overrides (or `--exp NAME`) is an experiment `NAME`, kept in
//! `experiments/NAME/` (see [`crate::store::workspace::Workspace::for_experiment`]):
//!
//! - `experiment.yaml`: its name, pipeline file, overrides, targets, sweep and grid point,
//!   and the state of its last run (`done`, `partial`, `failed`);
//! - `pipeline.lock`: its lock, in the same format as the baseline's;
//! - `metrics.json`: `STAGE` → metric → value (matrix stages summarised, see
//!   [`crate::record::metrics`]);
//! - `results/<stage>/<file>`: its published outputs (for a sweep member only on request).
//!
//! A sweep keeps its members in `experiments/SWEEP/MEMBER/` and a summary of all of them in
//! `experiments/SWEEP/sweep.json`. Experiments share the store, so whatever they have in
//! common with the baseline or with each other is computed once.

use crate::base::atomic::write_beside;
use crate::file::parse_yaml;
use crate::record::metrics::StageMetrics;
use crate::store::error::EngineError;
use crate::store::workspace::Workspace;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const META_FILE: &str = "experiment.yaml";
pub const METRICS_FILE: &str = "metrics.json";
pub const SWEEP_FILE: &str = "sweep.json";

/// The state of an experiment's last run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    /// Every targeted stage completed.
    Done,
    /// Some targeted stage is not in the lock (the run was interrupted or partly targeted).
    Partial,
    /// A stage failed or was skipped.
    Failed,
}

impl RunState {
    pub fn as_str(self) -> &'static str {
        match self {
            RunState::Done => "done",
            RunState::Partial => "partial",
            RunState::Failed => "failed",
        }
    }
}

/// `experiment.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentMeta {
    pub name: String,
    /// The pipeline file (relative to the workspace).
    pub pipeline: String,
    /// The overrides, in order, as `KEY=VALUE`.
    pub overrides: Vec<String>,
    /// The stages it was run for (empty: all).
    #[serde(default)]
    pub targets: Vec<String>,
    /// The sweep it is a member of, and its grid point.
    #[serde(default)]
    pub sweep: Option<String>,
    #[serde(default)]
    pub point: Option<BTreeMap<String, Value>>,
    pub state: RunState,
}

impl ExperimentMeta {
    /// The YAML text: one JSON flow value per line, so the file diffs well.
    pub fn render(&self) -> String {
        let mut s = String::new();
        s.push_str("# An experiment of this pipeline (`pipeline exp show`); written by the run.\n");
        s.push_str(&format!("name: {}\n", j(&self.name)));
        s.push_str(&format!("pipeline: {}\n", j(&self.pipeline)));
        s.push_str(&format!("overrides: {}\n", j(&self.overrides)));
        s.push_str(&format!("targets: {}\n", j(&self.targets)));
        if let Some(sw) = &self.sweep {
            s.push_str(&format!("sweep: {}\n", j(sw)));
        }
        if let Some(p) = &self.point {
            s.push_str(&format!("point: {}\n", j(p)));
        }
        s.push_str(&format!("state: {}\n", self.state.as_str()));
        s
    }
}

/// Compact JSON of a value (JSON flow values are YAML).
fn j<T: Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "null".into())
}

/// One experiment as found on disk.
#[derive(Debug, Clone, Serialize)]
pub struct Experiment {
    pub meta: ExperimentMeta,
    #[serde(skip)]
    pub dir: PathBuf,
    /// `STAGE` → metric → value, from `metrics.json` (empty if absent).
    pub metrics: StageMetrics,
}

fn read_meta(dir: &Path) -> Result<ExperimentMeta, EngineError> {
    let path = dir.join(META_FILE);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| EngineError::Failed(format!("{}: {e}", path.display())))?;
    parse_yaml(&text, &path.display().to_string()).map_err(EngineError::Pipeline)
}

fn read_metrics(dir: &Path) -> StageMetrics {
    std::fs::read(dir.join(METRICS_FILE))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default()
}

/// Reads experiment `name` of the workspace, or says how to find the valid names.
pub fn read(ws: &Workspace, name: &str) -> Result<Experiment, EngineError> {
    let dir = ws.experiment_dir(name).ok_or_else(|| {
        EngineError::Usage(format!(
            "`{name}` is not an experiment name (letters, digits and ._=,+~- ; `SWEEP/MEMBER` for a sweep member)"
        ))
    })?;
    if !dir.join(META_FILE).is_file() {
        let names: Vec<String> = list(ws)?.into_iter().map(|e| e.meta.name).collect();
        let hint = crate::base::names::nearest(name, names.iter().map(String::as_str))
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        return Err(EngineError::Usage(format!(
            "no experiment `{name}` in {}{hint}; `pipeline exp list` lists them",
            ws.experiments_dir().display()
        )));
    }
    read_found(dir)
}

/// The experiment whose folder `dir` holds its file.
fn read_found(dir: PathBuf) -> Result<Experiment, EngineError> {
    Ok(Experiment {
        meta: read_meta(&dir)?,
        metrics: read_metrics(&dir),
        dir,
    })
}

/// Experiment `name` of the workspace if it is there and readable: what `read(..).ok()`
/// gives, without listing every experiment for the hint a missing one's error would carry
/// (a `--set` of a new value is a new experiment, and the list grows with every one kept).
pub fn read_if_any(ws: &Workspace, name: &str) -> Option<Experiment> {
    let dir = ws.experiment_dir(name)?;
    if !dir.join(META_FILE).is_file() {
        return None;
    }
    read_found(dir).ok()
}

/// Every experiment of the workspace's pipeline file, sorted by name (sweep members under
/// their sweep). Unreadable entries are errors naming the file.
pub fn list(ws: &Workspace) -> Result<Vec<Experiment>, EngineError> {
    let root = ws.experiments_dir();
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(&root) else {
        return Ok(out);
    };
    let mut dirs: Vec<PathBuf> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    for d in dirs {
        if d.join(META_FILE).is_file() {
            out.push(Experiment {
                meta: read_meta(&d)?,
                metrics: read_metrics(&d),
                dir: d.clone(),
            });
        }
        if d.join(SWEEP_FILE).is_file() || !d.join(META_FILE).is_file() {
            let mut members: Vec<PathBuf> = std::fs::read_dir(&d)
                .into_iter()
                .flatten()
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.join(META_FILE).is_file())
                .collect();
            members.sort();
            for m in members {
                out.push(Experiment {
                    meta: read_meta(&m)?,
                    metrics: read_metrics(&m),
                    dir: m,
                });
            }
        }
    }
    out.sort_by(|a, b| a.meta.name.cmp(&b.meta.name));
    Ok(out)
}

/// Writes an experiment's `experiment.yaml` and `metrics.json` (atomically).
pub fn write(
    ws: &Workspace,
    meta: &ExperimentMeta,
    metrics: &StageMetrics,
) -> Result<(), EngineError> {
    let dir = ws
        .experiment_dir(&meta.name)
        .ok_or_else(|| EngineError::Usage(format!("`{}` is not an experiment name", meta.name)))?;
    write_beside(&dir.join(META_FILE), meta.render().as_bytes())?;
    let mut json = serde_json::to_vec_pretty(metrics)
        .map_err(|e| EngineError::Failed(format!("metrics: {e}")))?;
    json.push(b'\n');
    write_beside(&dir.join(METRICS_FILE), &json)?;
    Ok(())
}

/// Before a run writes experiment `name`: refuses if it exists with other overrides (a
/// derived name can collide only through sanitizing; an explicit `--exp` name is the user's
/// choice to keep or remove).
pub fn check_reuse(ws: &Workspace, name: &str, overrides: &[String]) -> Result<(), EngineError> {
    let Some(dir) = ws.experiment_dir(name) else {
        return Err(EngineError::Usage(format!(
            "`{name}` is not an experiment name (letters, digits and ._=,+~- ; at most 100 characters)"
        )));
    };
    if !dir.join(META_FILE).is_file() {
        return Ok(());
    }
    let meta = read_meta(&dir)?;
    if meta.overrides != overrides {
        return Err(EngineError::Usage(format!(
            "experiment `{name}` exists with overrides {:?}, not {:?}; choose another name with --exp NAME, or remove it with `pipeline exp rm {name}`",
            meta.overrides, overrides
        )));
    }
    Ok(())
}

/// Removes experiment `name` (a sweep: all its members) and its run records.
pub fn remove(ws: &Workspace, name: &str) -> Result<Vec<String>, EngineError> {
    let dir = ws
        .experiment_dir(name)
        .filter(|d| d.is_dir())
        .ok_or_else(|| {
            EngineError::Usage(format!(
                "no experiment `{name}` in {}; `pipeline exp list` lists them",
                ws.experiments_dir().display()
            ))
        })?;
    let removed: Vec<String> = list(ws)?
        .into_iter()
        .filter(|e| e.meta.name == name || e.meta.name.starts_with(&format!("{name}/")))
        .map(|e| e.meta.name)
        .collect();
    std::fs::remove_dir_all(&dir)
        .map_err(|e| EngineError::Failed(format!("removing {}: {e}", dir.display())))?;
    for n in &removed {
        if let Some(w) = ws.for_experiment(n) {
            let _ = std::fs::remove_file(&w.record_file);
        }
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_if_any_is_read_ok() {
        let dir = tempfile::tempdir().unwrap();
        let ws = Workspace::for_pipeline_file(&dir.path().join("pipeline.yaml"));
        let meta = |name: &str| ExperimentMeta {
            name: name.into(),
            pipeline: "pipeline.yaml".into(),
            overrides: vec![format!("params.k={name}")],
            targets: Vec::new(),
            sweep: None,
            point: None,
            state: RunState::Done,
        };
        let metrics: StageMetrics = serde_json::from_str(r#"{"agg": {"loss": 0.5}}"#).unwrap();
        for name in ["k=1", "k=2", "sweep/k=3"] {
            write(&ws, &meta(name), &metrics).unwrap();
        }
        // One whose file does not parse, one with a file but no metrics.
        let broken = ws.experiment_dir("broken").unwrap();
        std::fs::create_dir_all(&broken).unwrap();
        std::fs::write(broken.join(META_FILE), "name: [unclosed\n").unwrap();
        write(&ws, &meta("bare"), &metrics).unwrap();
        std::fs::remove_file(ws.experiment_dir("bare").unwrap().join(METRICS_FILE)).unwrap();
        let json = |e: Option<Experiment>| {
            e.map(|e| {
                (
                    serde_json::to_string(&e).unwrap(),
                    serde_json::to_string(&e.metrics).unwrap(),
                    e.dir,
                )
            })
        };
        for name in [
            "k=1",
            "k=2",
            "sweep/k=3",
            "k=4",
            "k=",
            "broken",
            "bare",
            "sweep",
            "",
            "baseline",
            "../x",
            "a b",
        ] {
            let fast = json(read_if_any(&ws, name));
            assert_eq!(fast, json(read(&ws, name).ok()), "{name:?}");
            assert_eq!(
                fast.is_some(),
                ["k=1", "k=2", "sweep/k=3", "bare"].contains(&name),
                "{name:?}"
            );
        }
    }
}
