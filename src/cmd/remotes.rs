//! What `push`, `pull` and `run --remote` share: choosing and opening the remote
//! (`engine::remote::config`), and choosing the locks whose references move.

use engine::EngineError;
use engine::Workspace;
use engine::plan::Plan;
use engine::remote::Remote;
use engine::remote::config::{Chosen, choose, load_config};
use engine::store::lock::Lock;
use std::path::PathBuf;

/// The remote of this command: `--remote`, else `PIPELINE_REMOTE`, else a default declared in
/// `.pipeline/config.yaml` or the pipeline file. `None` when there is none.
pub fn chosen(
    ws: &Workspace,
    plan: &Plan,
    flag: Option<&str>,
) -> Result<Option<Chosen>, EngineError> {
    let config = load_config(&ws.dir)?;
    let env = std::env::var("PIPELINE_REMOTE").ok();
    choose(flag, env.as_deref(), config.as_ref(), &plan.remotes).map_err(EngineError::Usage)
}

/// Opens the chosen remote (nothing is contacted yet).
pub fn open(c: &Chosen) -> Result<Remote, EngineError> {
    open_url(&c.url).map_err(|e| EngineError::Usage(format!("{e} (from {})", c.from)))
}

#[cfg(feature = "remote")]
fn open_url(url: &str) -> Result<Remote, String> {
    ::remote::open(url).map_err(|e| e.to_string())
}

#[cfg(not(feature = "remote"))]
fn open_url(url: &str) -> Result<Remote, String> {
    Err(format!(
        "cannot use remote {}: this pipeline was built without remote caches (cargo feature \
         `remote`, on by default); rebuild with `cargo install --path . --features remote`",
        engine::base::url::redact_url(url)
    ))
}

/// The remote a transfer needs; none chosen is a usage error that says how to name one.
pub fn required(ws: &Workspace, plan: &Plan, flag: Option<&str>) -> Result<Remote, EngineError> {
    match chosen(ws, plan, flag)? {
        Some(c) => open(&c),
        None => Err(EngineError::Usage(
            "no remote: name one with --remote URL|NAME or PIPELINE_REMOTE, or declare a \
             default under `remotes:` in the pipeline file or .pipeline/config.yaml"
                .into(),
        )),
    }
}

/// Which locks a transfer covers.
#[derive(clap::Args, Debug, Default)]
pub struct LockSelection {
    /// Every lock of the workspace: `*.lock` beside the pipeline file and
    /// `experiments/*/*.lock`.
    #[arg(long, conflicts_with_all = ["exp", "lock"])]
    pub all: bool,
    /// The locks of experiment NAME (`experiments/NAME/*.lock`; repeatable).
    #[arg(long, value_name = "NAME")]
    pub exp: Vec<String>,
    /// This lock file (repeatable).
    #[arg(long, value_name = "FILE")]
    pub lock: Vec<PathBuf>,
}

/// The lock files selected (default: the pipeline file's own lock), parsed: `--all` takes
/// every lock of the workspace (the baseline's and every experiment's), `--exp NAME` an
/// experiment's lock, or every member's for a sweep.
pub fn selected_locks(
    ws: &Workspace,
    sel: &LockSelection,
) -> Result<Vec<(String, Lock)>, EngineError> {
    if sel.all {
        let mut locks = engine::store::locks::workspace_locks(&ws.for_baseline())?;
        for p in &sel.lock {
            locks.extend(engine::store::locks::read_locks(std::slice::from_ref(p))?);
        }
        if locks.is_empty() {
            return Err(EngineError::Usage(format!(
                "no lock in {}; run `pipeline run` first",
                ws.dir.display()
            )));
        }
        return Ok(locks);
    }
    let mut paths: Vec<PathBuf> = Vec::new();
    for name in &sel.exp {
        let base = ws.for_baseline();
        let members: Vec<String> = engine::record::experiment::list(&base)?
            .into_iter()
            .map(|e| e.meta.name)
            .filter(|n| n == name || n.starts_with(&format!("{name}/")))
            .collect();
        if members.is_empty() {
            engine::record::experiment::read(&base, name)?;
        }
        for m in members {
            if let Some(e) = base.for_experiment(&m)
                && e.lock_file.is_file()
            {
                paths.push(e.lock_file);
            }
        }
    }
    paths.extend(sel.lock.iter().cloned());
    if !sel.all && sel.exp.is_empty() && sel.lock.is_empty() {
        paths.push(ws.lock_file.clone());
    }
    if paths.is_empty() {
        return Err(EngineError::Usage(format!(
            "no lock in {}; run `pipeline run` first",
            ws.dir.display()
        )));
    }
    for p in &paths {
        if !p.is_file() {
            return Err(EngineError::Usage(format!(
                "{}: no such lock; run `pipeline run` first",
                p.display()
            )));
        }
    }
    let mut locks = engine::store::locks::read_locks(&paths)?;
    // Name experiment locks by their path, so that messages tell them apart.
    for ((name, _), path) in locks.iter_mut().zip(&paths) {
        if let Ok(rel) = path.strip_prefix(&ws.dir) {
            *name = rel.display().to_string();
        }
    }
    Ok(locks)
}
