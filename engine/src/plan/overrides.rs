//! `--set KEY=VALUE` overrides, applied to the parsed pipeline file before anything is
//! resolved: a shared param, a stage's param (or a key inside a mapping param), a matrix axis
//! or the seed.

use crate::base::names::{did_you_mean, is_identifier};
use crate::file::{Entry, PipelineError, RawPipeline, RawStage, parse_override_value};
use serde_json::Value;

/// Applies `--set` overrides; returns the (stage, param) pairs they touched (errors about
/// those params say that the value came from `--set`).
pub(super) fn apply_overrides(
    raw: &mut RawPipeline,
    overrides: &[String],
    file: &str,
) -> Result<Vec<(String, String)>, PipelineError> {
    let mut added = Vec::new();
    for o in overrides {
        apply(raw, o, &mut added)
            .map_err(|m| PipelineError::new(file, None, format!("--set {o}: {m}")))?;
    }
    Ok(added)
}

/// One override `KEY=VALUE`; the error says what is wrong with it.
fn apply(raw: &mut RawPipeline, o: &str, added: &mut Vec<(String, String)>) -> Result<(), String> {
    let Some((key, value)) = o.split_once('=') else {
        return Err(
            "expected KEY=VALUE, e.g. --set params.eta=10 or --set learn.eta=10".to_string(),
        );
    };
    let value = parse_override_value(value)?;
    let parts: Vec<&str> = key.split('.').collect();
    match parts.as_slice() {
        ["seed"] => {
            if value.as_u64().is_none() {
                return Err("seed must be a non-negative integer".to_string());
            }
            raw.seed.value = value;
            Ok(())
        }
        ["params", name, rest @ ..] => {
            set_shared(raw, name, rest, value)?;
            // `params` is no stage's name: the pair marks a shared param set by `--set`.
            added.push(("params".to_string(), name.to_string()));
            Ok(())
        }
        [stage, param, rest @ ..] => {
            let stages: Vec<String> = raw.stages.keys().map(str::to_string).collect();
            let Some(st) = raw.stages.0.iter_mut().find(|e| e.key == *stage) else {
                let hint = did_you_mean(stage, stages.iter().map(String::as_str));
                return Err(format!(
                    "no stage `{stage}`{hint}; use params.NAME for shared params, STAGE.PARAM for a stage's"
                ));
            };
            if *param == "matrix" {
                return set_axis(st, rest, value);
            }
            set_stage_param(st, param, rest, value)?;
            added.push((stage.to_string(), param.to_string()));
            Ok(())
        }
        [name] if raw.params.keys().any(|k| k == *name) => Err(format!(
            "`{name}` is a shared param: write --set params.{name}={}",
            o.split_once('=').map_or("", |(_, v)| v)
        )),
        [name] if raw.stages.keys().any(|k| k == *name) => Err(format!(
            "`{name}` is a stage: write --set {name}.PARAM=VALUE for one of its params"
        )),
        _ => Err("key must be params.NAME, STAGE.PARAM, STAGE.matrix.AXIS or seed".to_string()),
    }
}

/// `params.NAME[.KEY...]=VALUE`: a shared param, or a key inside one.
fn set_shared(
    raw: &mut RawPipeline,
    name: &str,
    rest: &[&str],
    value: Value,
) -> Result<(), String> {
    let valid: Vec<String> = raw.params.keys().map(|k| format!("`{k}`")).collect();
    let e = raw
        .params
        .0
        .iter_mut()
        .find(|e| e.key == name)
        .ok_or_else(|| {
            format!(
                "no shared param `{name}` (shared params: {})",
                if valid.is_empty() {
                    "none".into()
                } else {
                    valid.join(", ")
                }
            )
        })?;
    set_path(&mut e.value, rest, value)
}

/// `STAGE.matrix.AXIS=VALUES`: a matrix axis is replaced as a whole.
fn set_axis(st: &mut Entry<RawStage>, rest: &[&str], value: Value) -> Result<(), String> {
    let stage = &st.key;
    let axes: Vec<String> = st.value.matrix.keys().map(|k| format!("`{k}`")).collect();
    let [axis] = rest else {
        return Err(format!(
            "write STAGE.matrix.AXIS=VALUES, e.g. --set '{stage}.matrix.{}=[0.1, 0.2]'",
            st.value.matrix.keys().next().unwrap_or("AXIS")
        ));
    };
    let Some(e) = st.value.matrix.0.iter_mut().find(|e| e.key == *axis) else {
        return Err(format!(
            "stage `{stage}` has no matrix axis `{axis}` ({})",
            if axes.is_empty() {
                "it has no matrix".to_string()
            } else {
                format!("axes: {}", axes.join(", "))
            }
        ));
    };
    e.value = value;
    Ok(())
}

/// `STAGE.PARAM[.KEY...]=VALUE`: a stage's param (added if the file does not write it; the
/// kind's typed check then decides whether it exists), or a key inside a mapping param. A
/// param bound to the stage's matrix cannot be set alone.
fn set_stage_param(
    st: &mut Entry<RawStage>,
    param: &str,
    rest: &[&str],
    value: Value,
) -> Result<(), String> {
    let stage = st.key.clone();
    if let Some(e) = st.value.params.0.iter().find(|e| e.key == param)
        && let Some(reference) = matrix_binding(&e.value, rest)
    {
        let axis = reference
            .split("${matrix.")
            .nth(1)
            .and_then(|r| r.split('}').next())
            .unwrap_or("AXIS")
            .trim()
            .to_string();
        return Err(format!(
            "param `{}` of stage `{stage}` is bound to its matrix (`{reference}`), so one value would run under every matrix label; change the matrix axis instead, e.g. --set '{stage}.matrix.{axis}=[{}]'",
            std::iter::once(param)
                .chain(rest.iter().copied())
                .collect::<Vec<_>>()
                .join("."),
            serde_json::to_string(&value).unwrap_or_default()
        ));
    }
    match st.value.params.0.iter_mut().find(|e| e.key == param) {
        Some(e) => set_path(&mut e.value, rest, value),
        None if !rest.is_empty() => Err(format!(
            "stage `{stage}` has no param `{param}` in the pipeline file to set `{}` inside",
            rest.join(".")
        )),
        None => {
            if !is_identifier(param) {
                return Err(format!("`{param}` is not a param name"));
            }
            let pos = st.key_pos;
            st.value.params.0.push(Entry {
                key: param.to_string(),
                key_pos: pos,
                value,
                pos,
            });
            Ok(())
        }
    }
}

/// The `${matrix.…}` reference that the value at `path` inside `v` is (or lies under), if
/// any: such a param takes each instance's matrix value and cannot be overridden alone.
fn matrix_binding(v: &Value, path: &[&str]) -> Option<String> {
    match v {
        Value::String(s) if s.contains("${matrix.") => Some(s.clone()),
        Value::Object(m) => match path.split_first() {
            Some((first, rest)) => m.get(*first).and_then(|x| matrix_binding(x, rest)),
            // The whole mapping is replaced: refuse if anything inside it is bound.
            None => m.values().find_map(|x| matrix_binding(x, &[])),
        },
        Value::Array(a) if path.is_empty() => a.iter().find_map(|x| matrix_binding(x, &[])),
        _ => None,
    }
}

/// Sets `value` at the dotted `path` inside `target` (`mcmc.steps`); missing keys of an
/// existing mapping are added (the kind's typed check then decides whether they exist).
fn set_path(target: &mut Value, path: &[&str], value: Value) -> Result<(), String> {
    let Some((first, rest)) = path.split_first() else {
        *target = value;
        return Ok(());
    };
    match target {
        Value::Object(m) => {
            if !m.contains_key(*first) && !rest.is_empty() {
                let valid: Vec<String> = m.keys().map(|k| format!("`{k}`")).collect();
                return Err(format!(
                    "no key `{first}` here (keys: {})",
                    valid.join(", ")
                ));
            }
            set_path(
                m.entry(first.to_string()).or_insert(Value::Null),
                rest,
                value,
            )
        }
        Value::String(s) if s.contains("${") => Err(format!(
            "the value is the reference `{s}`; override what it refers to instead"
        )),
        other => Err(format!(
            "cannot set `{first}` inside {other}: not a mapping"
        )),
    }
}
