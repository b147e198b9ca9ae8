//! The files a run reads: the file inputs of a plan, the digests the lock recorded for them,
//! and re-pointing them at other copies. Run archives use this to carry a pipeline's input
//! files along and to re-execute the archived pipeline against restored copies elsewhere.
//!
//! File inputs are confined to the workspace ([`check_confined`]): a pipeline file, which
//! may come from someone else, cannot make a run read (and an archive embed) `/etc/passwd`
//! or `~/.ssh/id_rsa` unless the pipeline declares the place under `allow_paths:` or the
//! user passes `--allow-outside`. A `command` stage's program is confined the same way, or
//! must be a system program, which an archive never embeds.

use super::{Plan, Source};
use crate::base::canonical::Digest;
use crate::kind::program::{SYSTEM_PATH, is_system_program};
use crate::store::Store;
use crate::store::lock::Lock;
use crate::store::locks::old_records;
use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

/// `path` made absolute with `.` and `..` resolved and, as far as it exists, symlinks
/// followed: where reading it really reads.
pub(crate) fn real_path(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    // The longest existing ancestor, resolved, then the rest as written.
    let mut rest = Vec::new();
    let mut head = out.as_path();
    while let Some(parent) = head.parent() {
        if let Ok(real) = head.canonicalize() {
            let mut p = real;
            p.extend(rest.iter().rev());
            return p;
        }
        rest.push(head.file_name().map(PathBuf::from).unwrap_or_default());
        head = parent;
    }
    out
}

/// Refuses file inputs outside the workspace (`plan.base`), after resolving `..` and
/// symlinks, unless they lie under an `allow_paths:` entry or `plan.options.allow_outside` is set.
/// An input its kind declares as its program (`InputSpec::program`: the interpreter a
/// `command` stage runs) is checked too, and may also be a system program (one named in a
/// directory of the command kind's fixed `PATH`, see [`is_system_program`]). The message
/// names the stage, the input and the path, never the file's content.
pub fn check_confined(plan: &Plan) -> Result<(), String> {
    if plan.options.allow_outside {
        return Ok(());
    }
    let base = real_path(&plan.base);
    let allowed: Vec<PathBuf> = plan.allow_paths.iter().map(|p| real_path(p)).collect();
    let mut checked = std::collections::BTreeSet::new();
    for inst in &plan.instances {
        let kind = plan.stages[inst.stage].kind;
        for input in &inst.inputs {
            let program = is_program(kind, &input.name);
            for src in &input.sources {
                let Source::File { text, path } = src else {
                    continue;
                };
                if !checked.insert(path.clone()) || (program && is_system_program(path)) {
                    continue;
                }
                let real = real_path(path);
                if real.starts_with(&base) || allowed.iter().any(|a| real.starts_with(a)) {
                    continue;
                }
                if program && linked_executable(path, &base, &allowed, &real) {
                    continue;
                }
                if program {
                    return Err(format!(
                        "stage `{}`: the program `{text}` ({}) is outside the workspace {} and \
                         not in a system directory of PATH ({SYSTEM_PATH}); a pipeline file runs \
                         only programs from those places unless it lists the place under \
                         `allow_paths:` in {} or you pass --allow-outside",
                        inst.label,
                        real.display(),
                        base.display(),
                        plan.file
                    ));
                }
                return Err(format!(
                    "stage `{}` input `{}`: file `{text}` ({}) is outside the workspace {}; a \
                     pipeline file reads only files inside its own directory unless it lists \
                     the place under `allow_paths:` in {} or you pass --allow-outside",
                    inst.label,
                    input.name,
                    real.display(),
                    base.display(),
                    plan.file
                ));
            }
        }
    }
    Ok(())
}

/// Whether a program named inside the workspace (or an allowed place) is a symbolic link to
/// an executable file elsewhere: the interpreter of a Python virtual environment
/// (`.venv/bin/python` links to the base interpreter) is one. Its link lies where the user put
/// it, and what it links to is only run, never read as data: a link to a file that is not
/// executable (a key, a document) is still refused.
fn linked_executable(path: &Path, base: &Path, allowed: &[PathBuf], real: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    let Some(dir) = path.parent() else {
        return false;
    };
    let link_dir = real_path(dir);
    let inside = link_dir.starts_with(base) || allowed.iter().any(|a| link_dir.starts_with(a));
    let executable =
        std::fs::metadata(real).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0);
    inside && executable && std::fs::symlink_metadata(path).is_ok_and(|m| m.is_symlink())
}

/// One file a plan reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileInput {
    /// The path as the pipeline names it, after `${...}` substitution (relative to the
    /// pipeline file's directory, or absolute).
    pub text: String,
    /// Where the plan reads it.
    pub path: PathBuf,
}

/// Whether input `name` of `kind` is the program it runs.
fn is_program(kind: &dyn crate::kind::StageKind, name: &str) -> bool {
    kind.inputs().iter().any(|s| s.name == name && s.program)
}

/// Every file input of the given stages (indices into `plan.stages`), once per path text, in
/// the order the plan first reads them (stage order, instance order, input order). A system
/// program ([`is_system_program`]) is not among them: it belongs to the machine, and a run
/// archive neither carries it nor restores it.
pub fn file_inputs(plan: &Plan, stages: &[usize]) -> Vec<FileInput> {
    let mut seen = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for &s in stages {
        let kind = plan.stages[s].kind;
        for inst in &plan.instances[plan.stages[s].instances.clone()] {
            let sources = inst
                .inputs
                .iter()
                .flat_map(|i| i.sources.iter().map(move |src| (i, src)));
            for (input, src) in sources {
                if let Source::File { text, path } = src
                    && !(is_program(kind, &input.name) && is_system_program(path))
                    && seen.insert(text.clone())
                {
                    out.push(FileInput {
                        text: text.clone(),
                        path: path.clone(),
                    });
                }
            }
        }
    }
    out
}

/// The content digest the lock records for each file input of the given stages, where it
/// records one: an input wired to exactly one file. Plain stages are read from their lock
/// block, matrix stages from their items object in `store` (skipped when it is missing).
/// Keyed by the path text; when instances disagree, the first one in plan order wins (the
/// caller compares with the file, so any disagreement is reported anyway).
pub fn locked_file_digests(
    plan: &Plan,
    lock: &Lock,
    store: &Store,
    stages: &[usize],
) -> BTreeMap<String, Digest> {
    let mut out = BTreeMap::new();
    for &s in stages {
        let st = &plan.stages[s];
        let (_, records) = old_records(Some(lock), &st.name, store);
        for inst in &plan.instances[st.instances.clone()] {
            let Some(rec) = records.get(&inst.label) else {
                continue;
            };
            for input in &inst.inputs {
                if let [Source::File { text, .. }] = input.sources.as_slice()
                    && let Some(d) = rec.inputs.get(&input.name)
                {
                    out.entry(text.clone()).or_insert(*d);
                }
            }
        }
    }
    out
}

/// Points every file input whose path text is a key of `paths` at the mapped path instead;
/// returns how many sources were changed. Cache keys depend on file contents, not paths, so
/// a plan re-pointed at identical copies computes the same keys and outputs.
pub fn remap_file_inputs(plan: &mut Plan, paths: &BTreeMap<String, PathBuf>) -> usize {
    let mut changed = 0;
    for inst in &mut plan.instances {
        for src in inst.inputs.iter_mut().flat_map(|i| i.sources.iter_mut()) {
            if let Source::File { text, path } = src
                && let Some(p) = paths.get(text.as_str())
            {
                *path = p.clone();
                changed += 1;
            }
        }
    }
    changed
}
