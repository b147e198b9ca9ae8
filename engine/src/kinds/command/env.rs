//! A `command` stage's environment beyond the fixed one: a Python environment and variables
//! passed through.
//!
//! `params: {venv: PATH}` names a Python virtual environment (made by `python3 -m venv`) or
//! a conda prefix, relative to the pipeline file's directory or absolute. Planning checks
//! that it is one, and replaces the param by `{path, packages}`: `packages` is a digest of
//! its installed distributions (`NAME==VERSION` read from each `*.dist-info/METADATA` under
//! `lib*/python*/site-packages/`, lower-cased, sorted), so installing, removing or upgrading
//! a package reruns exactly the stages that name this environment. The environment's
//! `bin/python` is an implicit input (`venv`), so a new interpreter reruns as well; at run
//! time its `bin/` comes first on `PATH`, `VIRTUAL_ENV` names it, and the program is looked
//! up there first. The path as written (not where it lies) is part of the key, so the same
//! project on another machine hits the same cache.
//!
//! `params: {pass_env: [VAR, ...]}` passes each variable, when set, with its value as it is
//! when the command runs; unlike `env:`, the values never enter the cache key (device
//! selection, thread counts, credentials). The names are part of the params, so adding one
//! reruns the stage once.

use super::CommandParams;
use crate::base::canonical::Digest;
use crate::kind::ParamError;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};

/// The implicit input holding the environment's interpreter (`bin/python`).
pub const VENV_INPUT: &str = "venv";

/// Variables the engine sets itself, which neither `env:` nor `pass_env:` may name.
pub const ENGINE_VARS: [&str; 4] = ["PATH", "HOME", "PIPELINE_SEED", "VIRTUAL_ENV"];

/// `venv` as planned: the path as written and the digest of its distributions.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VenvParam {
    pub path: String,
    pub packages: String,
}

/// Whether `name` can be an environment variable's name.
pub fn is_variable_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with(|c: char| c.is_ascii_digit())
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Checks `pass_env` (variable names the engine does not set) for [`StageKind::check_params`].
///
/// [`StageKind::check_params`]: crate::kind::StageKind::check_params
pub fn check_params(p: &CommandParams) -> Result<(), ParamError> {
    for v in &p.pass_env {
        if !is_variable_name(v) {
            return Err(ParamError::new(
                "pass_env",
                format!("`{v}` is not a variable name"),
            ));
        }
        if ENGINE_VARS.contains(&v.as_str()) {
            return Err(ParamError::new(
                "pass_env",
                format!("`{v}` is set by the engine"),
            ));
        }
    }
    if let Some(m) = &p.metrics
        && !p.outputs.contains_key(m)
    {
        return Err(ParamError::new(
            "metrics",
            format!(
                "`{m}` is not one of the stage's outputs ({}); name the output the program writes its metrics to",
                p.outputs.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    Ok(())
}

/// Where the environment written `text` lies, relative to `base`.
pub fn venv_dir(text: &str, base: &Path) -> PathBuf {
    base.join(text)
}

/// Replaces `params.venv` (a path) by `{path, packages}`; the error says why the path is not
/// an environment.
pub fn plan_venv(params: &mut Map<String, Value>, base: &Path) -> Result<(), String> {
    let Some(v) = params.get("venv") else {
        return Ok(());
    };
    let Some(text) = v.as_str() else {
        return Err(format!(
            "param `venv`: expected the path of a Python environment, found {v}"
        ));
    };
    let dir = venv_dir(text, base);
    let packages = packages_digest(&dir)?;
    params.insert(
        "venv".into(),
        serde_json::json!({"path": text, "packages": packages}),
    );
    Ok(())
}

/// The environment's interpreter, hashed as the implicit input [`VENV_INPUT`].
pub fn interpreter(text: &str, base: &Path) -> Result<PathBuf, String> {
    let dir = venv_dir(text, base);
    for name in ["python", "python3"] {
        let p = dir.join("bin").join(name);
        if p.is_file() {
            return Ok(p);
        }
    }
    Err(format!(
        "venv `{text}` ({}) has no bin/python; make it with `python3 -m venv {text}`",
        dir.display()
    ))
}

/// The digest of an environment's installed distributions (see the module doc); the error
/// says why `dir` is not an environment.
pub fn packages_digest(dir: &Path) -> Result<String, String> {
    let is_env = dir.join("pyvenv.cfg").is_file() || dir.join("conda-meta").is_dir();
    if !dir.join("bin").is_dir() || !is_env {
        return Err(format!(
            "venv `{}` is not a Python environment (no bin/ with pyvenv.cfg or conda-meta/); make one with `python3 -m venv {}`",
            dir.display(),
            dir.display()
        ));
    }
    let mut dists = distributions(dir);
    dists.sort();
    dists.dedup();
    Ok(Digest::of(dists.join("\n").as_bytes()).hex()[..16].to_string())
}

/// `name==version` of every distribution installed in the environment at `dir`.
pub fn distributions(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for lib in children(dir).filter(|p| file_name(p).starts_with("lib")) {
        for py in children(&lib).filter(|p| file_name(p).starts_with("python")) {
            for d in children(&py.join("site-packages")) {
                if file_name(&d).ends_with(".dist-info")
                    && let Ok(text) = std::fs::read_to_string(d.join("METADATA"))
                    && let Some(id) = name_version(&text)
                {
                    out.push(id);
                }
            }
        }
    }
    out
}

fn children(dir: &Path) -> impl Iterator<Item = PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    v.sort();
    v.into_iter()
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// `name==version` from a distribution's METADATA headers (names lower-cased, `_` and `.`
/// as `-`, as Python's packaging normalises them).
fn name_version(metadata: &str) -> Option<String> {
    let header = |key: &str| {
        metadata
            .lines()
            .take_while(|l| !l.is_empty())
            .find_map(|l| l.strip_prefix(key).map(|v| v.trim().to_string()))
    };
    let name = header("Name:")?
        .to_ascii_lowercase()
        .replace(['_', '.'], "-");
    Some(format!("{name}=={}", header("Version:")?))
}

/// What the child's environment gets from the venv: its `bin/` before the fixed `PATH`, and
/// `VIRTUAL_ENV`. `interpreter` is where the plan found the environment's `bin/python`.
pub fn venv_vars(interpreter: &Path, fixed: &str) -> Option<(String, PathBuf)> {
    let bin = interpreter.parent()?;
    let dir = bin.parent()?.to_path_buf();
    Some((format!("{}:{fixed}", bin.display()), dir))
}

/// Sets the child's environment from `venv` and `pass_env`: the venv's `bin/` first on
/// `PATH` and `VIRTUAL_ENV` (after checking that its distributions are still those planned),
/// and each variable of `pass_env` that is set.
pub fn apply(
    ctx: &crate::kind::context::StageContext<'_>,
    p: &CommandParams,
    cmd: &mut crate::base::spawn::ChildSpec,
) -> Result<(), crate::kind::context::StageError> {
    use crate::kind::context::StageError;
    if let Some(v) = &p.venv {
        let python = ctx.input_source(VENV_INPUT).ok_or_else(|| {
            StageError::new(format!(
                "venv `{}`: its interpreter is not an input",
                v.path
            ))
        })?;
        let (path, dir) = venv_vars(Path::new(python), super::FIXED_PATH).ok_or_else(|| {
            StageError::new(format!("venv `{}`: no environment above {python}", v.path))
        })?;
        if packages_digest(&dir).map_err(StageError::new)? != v.packages {
            return Err(StageError::new(format!(
                "the packages installed in venv `{}` changed since the plan was made; run again",
                v.path
            )));
        }
        cmd.env("PATH", path).env("VIRTUAL_ENV", &dir);
    }
    for name in &p.pass_env {
        if let Ok(value) = std::env::var(name) {
            cmd.env(name, value);
        }
    }
    Ok(())
}

/// The venv's interpreter as an implicit input (absolute, so that the run finds it from its
/// scratch directory), when the params name one.
pub fn implicit_input(params: &Value, base: &Path) -> Result<Option<(String, PathBuf)>, String> {
    let Some(text) = params
        .get("venv")
        .and_then(|v| v.get("path"))
        .and_then(Value::as_str)
    else {
        return Ok(None);
    };
    let python = interpreter(text, base)?;
    let abs = std::path::absolute(&python).map_err(|e| format!("venv `{text}`: {e}"))?;
    Ok(Some((VENV_INPUT.to_string(), abs)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distribution_names_are_normalised_and_the_digest_follows_them() {
        assert_eq!(
            name_version("Metadata-Version: 2.1\nName: Typing_Extensions\nVersion: 4.1\n\nName: x"),
            Some("typing-extensions==4.1".into())
        );
        let dir = tempfile::tempdir().unwrap();
        let env = dir.path();
        assert!(
            packages_digest(env)
                .unwrap_err()
                .contains("not a Python environment")
        );
        std::fs::create_dir_all(env.join("bin")).unwrap();
        std::fs::write(env.join("pyvenv.cfg"), "home = /usr/bin\n").unwrap();
        let empty = packages_digest(env).unwrap();
        let site = env.join("lib/python3.12/site-packages/numpy-2.0.dist-info");
        std::fs::create_dir_all(&site).unwrap();
        std::fs::write(site.join("METADATA"), "Name: numpy\nVersion: 2.0\n").unwrap();
        let one = packages_digest(env).unwrap();
        assert_ne!(empty, one);
        assert_eq!(distributions(env), vec!["numpy==2.0".to_string()]);
        std::fs::write(site.join("METADATA"), "Name: numpy\nVersion: 2.1\n").unwrap();
        assert_ne!(packages_digest(env).unwrap(), one);
    }
}
