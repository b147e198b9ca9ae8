//! What `push`, `pull`, `run --remote` and `exp run --remote` share: opening a remote with
//! the `remote` crate (the engine's `RemoteRequest` chooses which), the flags of a transfer
//! and the locks whose references move.

use crate::Global;
use crate::error::CliError;
use engine::remote::Remote;
use engine::remote::config::{RemoteRequest, open_chosen};
use engine::store::lock::Lock;
use engine::{EngineError, Registry, Workspace};
use std::path::PathBuf;

/// Opens a remote by URL with the caches of the `remote` crate (nothing is contacted yet).
#[cfg(feature = "remote")]
pub fn open_url(url: &str) -> Result<Remote, String> {
    ::remote::open(url).map_err(|e| e.to_string())
}

/// Without the `remote` feature, no remote opens: the message says how to get them.
#[cfg(not(feature = "remote"))]
pub fn open_url(url: &str) -> Result<Remote, String> {
    Err(format!(
        "cannot use remote {}: this pipeline was built without remote caches (cargo feature \
         `remote`, on by default); rebuild with `cargo install --path . --features remote`",
        engine::base::url::redact_url(url)
    ))
}

// The doc for rustdoc only: clap takes a flattened type's doc as the command's
// `about`, which with deferred subcommands (src/main.rs) would replace the command's.
#[cfg_attr(doc, doc = "The flags of `push` and `pull`.")]
#[derive(clap::Args)]
pub struct TransferArgs {
    /// The remote: a URL (http(s)://, s3://, gs://, az://, file://) or a name declared under
    /// `remotes:` [default: PIPELINE_REMOTE, else the declared default].
    #[arg(long, value_name = "URL|NAME")]
    pub remote: Option<String>,
    #[command(flatten)]
    pub locks: LockSelection,
}

/// What a transfer moves between.
pub struct TransferSides {
    pub ws: Workspace,
    /// The remote (a transfer requires one).
    pub remote: Remote,
    /// The selected locks, by name.
    pub locks: Vec<(String, Lock)>,
}

/// The workspace, the remote and the selected locks of a transfer.
pub fn transfer_sides(
    g: &Global,
    reg: &Registry,
    a: &TransferArgs,
) -> Result<TransferSides, CliError> {
    let (ws, plan) = super::load(g, reg)?;
    let chosen = RemoteRequest::from_env(a.remote.clone()).chosen(&ws.dir, &plan.remotes)?;
    let remote = match chosen {
        Some(c) => open_chosen(&c, &open_url)?,
        None => {
            return Err(CliError::usage(
                "no remote: name one with --remote URL|NAME or PIPELINE_REMOTE, or declare a \
                 default under `remotes:` in the pipeline file or .pipeline/config.yaml",
            ));
        }
    };
    let locks = selected_locks(&ws, &a.locks)?;
    Ok(TransferSides { ws, remote, locks })
}

// The doc for rustdoc only: clap takes a flattened type's doc as the command's
// `about`, which with deferred subcommands (src/main.rs) would replace the command's.
#[cfg_attr(doc, doc = "Which locks a transfer covers.")]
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
