//! `pipeline exp promote NAME`: an experiment becomes the baseline.
//!
//! Its overrides are written into the pipeline file by replacing, in place, the text of each
//! overridden value (comments, order and layout stay as they are); then the rewritten file,
//! planned without overrides, must give exactly the experiment's plan (every instance's
//! label, params, seed and inputs), or nothing is written. Only then are `results/`, the lock
//! and the pipeline file replaced (the lock is the experiment's, which describes that plan),
//! under the workspace lock and between a marker's write and its removal, so that an
//! interrupted promote is finished or rolled back by the next command
//! ([`crate::ops::pending`]).
//!
//! An override that cannot be written exactly is refused with the reason: a key inside a
//! mapping param (`affordances.mcmc.steps`), a param that the file does not write (it was
//! added by `--set`), a value written over several lines.

use crate::base::atomic::write_beside;
use crate::base::pos::Pos;
use crate::file::{PipelineError, RawPipeline, parse_override_value, parse_yaml};
use crate::kind::registry::Registry;
use crate::ops::pending;
use crate::plan::{Plan, PlanOptions, plan_from_text};
use crate::record::experiment::ExperimentMeta;
use crate::record::publish::{Publishing, publish_stage};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::{Lock, is_group};
use crate::store::locks::read_lock;
use crate::store::workspace::Workspace;
use crate::store::wslock::lock_workspace;
use serde::Serialize;
use std::path::Path;

#[derive(Debug, Clone, Serialize)]
pub struct PromoteReport {
    /// What was written into the pipeline file, e.g. "params.eta: 3 → 5".
    pub edits: Vec<String>,
    /// The results/ files written.
    pub published: Vec<String>,
}

/// One replacement in the pipeline file's text.
struct Edit {
    key: String,
    line: usize,
    /// Byte range of the old value within the line.
    start: usize,
    end: usize,
    new: String,
}

fn refuse(msg: String) -> EngineError {
    EngineError::Usage(format!("cannot promote: {msg}; nothing was written"))
}

/// Where the value of override `key` is written in the file.
fn value_pos(raw: &RawPipeline, key: &str) -> Result<Pos, String> {
    let parts: Vec<&str> = key.split('.').collect();
    match parts.as_slice() {
        ["seed"] => Ok(Pos::of(&raw.seed)),
        ["params", name] => raw
            .params
            .get(name)
            .map(|e| e.pos)
            .ok_or_else(|| format!("`{key}`: the file has no shared param `{name}`")),
        [stage, "matrix", axis] => raw
            .stages
            .get(stage)
            .and_then(|s| s.value.matrix.get(axis))
            .map(|e| e.pos)
            .ok_or_else(|| format!("`{key}`: the file has no matrix axis `{axis}` in stage `{stage}`")),
        ["params", ..] | [_, _, _, ..] => Err(format!(
            "`{key}` sets a key inside a mapping, which cannot be rewritten in place exactly; write it into the file by hand"
        )),
        [stage, param] => raw
            .stages
            .get(stage)
            .and_then(|s| s.value.params.get(param))
            .map(|e| e.pos)
            .ok_or_else(|| {
                format!(
                    "`{key}`: stage `{stage}` does not write param `{param}` in the file (the experiment added it with --set); add `{param}:` to the stage by hand"
                )
            }),
        _ => Err(format!("`{key}` is not an override key")),
    }
}

/// The byte range of the flow or plain scalar value starting at byte `start` of `line`, if
/// it ends on that line.
fn value_span(line: &str, start: usize) -> Option<usize> {
    let bytes = line.as_bytes();
    let first = *bytes.get(start)?;
    match first {
        b'{' | b'[' => {
            let mut depth = 0i32;
            let mut quote: Option<u8> = None;
            let mut i = start;
            while i < bytes.len() {
                let c = bytes[i];
                match quote {
                    Some(q) => {
                        if c == b'\\' && q == b'"' {
                            i += 1;
                        } else if c == q {
                            quote = None;
                        }
                    }
                    None => match c {
                        b'"' | b'\'' => quote = Some(c),
                        b'{' | b'[' => depth += 1,
                        b'}' | b']' => {
                            depth -= 1;
                            if depth == 0 {
                                return Some(i + 1);
                            }
                        }
                        _ => {}
                    },
                }
                i += 1;
            }
            None
        }
        b'"' | b'\'' => {
            let mut i = start + 1;
            while i < bytes.len() {
                if bytes[i] == b'\\' && first == b'"' {
                    i += 2;
                    continue;
                }
                if bytes[i] == first {
                    return Some(i + 1);
                }
                i += 1;
            }
            None
        }
        b'|' | b'>' | b'&' | b'*' | b'!' => None,
        _ => {
            let rest = &line[start..];
            let mut end = rest.find(" #").unwrap_or(rest.len());
            // Inside `{…}` or `[…]` (`params: {ms: 2500}`), a plain scalar ends at the
            // first `,`, `]` or `}`, which YAML does not allow in it there.
            if in_flow(&line[..start]) {
                end = rest[..end].find([',', ']', '}']).unwrap_or(end);
            }
            Some(start + rest[..end].trim_end().len())
        }
    }
}

/// Whether the end of `before` (a line up to a value) stands inside a flow collection
/// opened on that line: more `{`/`[` than `}`/`]` outside quotes.
fn in_flow(before: &str) -> bool {
    let mut depth = 0i32;
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for c in before.chars() {
        match quote {
            Some('"') if escaped => escaped = false,
            Some('"') if c == '\\' => escaped = true,
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None => match c {
                '"' | '\'' => quote = Some(c),
                '{' | '[' => depth += 1,
                '}' | ']' => depth -= 1,
                _ => {}
            },
        }
    }
    depth > 0
}

fn edits(text: &str, raw: &RawPipeline, overrides: &[String]) -> Result<Vec<Edit>, String> {
    let lines: Vec<&str> = text.split('\n').collect();
    let mut out: Vec<Edit> = Vec::new();
    for o in overrides {
        let (key, value) = o
            .split_once('=')
            .ok_or_else(|| format!("`{o}` is not KEY=VALUE"))?;
        let key = key.trim();
        let pos = value_pos(raw, key)?;
        let line_no = pos.line as usize;
        let line = lines
            .get(line_no.wrapping_sub(1))
            .ok_or_else(|| format!("`{key}`: line {line_no} is not in the file"))?;
        // Columns count characters from 1.
        let start = line
            .char_indices()
            .nth(pos.col.saturating_sub(1) as usize)
            .map(|(b, _)| b)
            .ok_or_else(|| format!("`{key}`: its value is not on line {line_no}"))?;
        let end = value_span(line, start).ok_or_else(|| {
            format!(
                "`{key}`: its value (line {line_no}) is not a one-line scalar or flow value, so it cannot be rewritten in place exactly"
            )
        })?;
        let new = serde_json::to_string(
            &parse_override_value(value).map_err(|e| format!("`{key}`: {e}"))?,
        )
        .map_err(|e| format!("`{key}`: {e}"))?;
        out.retain(|e| e.key != key);
        out.push(Edit {
            key: key.to_string(),
            line: line_no,
            start,
            end,
            new,
        });
    }
    Ok(out)
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.split('\n').map(str::to_string).collect();
    // Right to left within a line, so earlier byte ranges stay valid.
    let mut order: Vec<&Edit> = edits.iter().collect();
    order.sort_by(|a, b| (a.line, b.start).cmp(&(b.line, a.start)));
    for e in order {
        let l = &mut lines[e.line - 1];
        l.replace_range(e.start..e.end, &e.new);
    }
    lines.join("\n")
}

/// Whether two plans compute exactly the same instances.
fn same_plan(a: &Plan, b: &Plan) -> Result<(), String> {
    if a.stages.len() != b.stages.len() || a.instances.len() != b.instances.len() {
        return Err(format!(
            "the rewritten file has {} stages and {} instances, the experiment {} and {}",
            b.stages.len(),
            b.instances.len(),
            a.stages.len(),
            a.instances.len()
        ));
    }
    for (x, y) in a.instances.iter().zip(&b.instances) {
        if x.label != y.label
            || x.params != y.params
            || x.seed != y.seed
            || format!("{:?}", x.inputs) != format!("{:?}", y.inputs)
        {
            return Err(format!(
                "instance `{}` would differ from the experiment's `{}`",
                y.label, x.label
            ));
        }
    }
    Ok(())
}

/// Promotes experiment `name` of workspace `ws` (the baseline view), which must be a
/// complete run of the whole pipeline; see [`promote`]. Holds the workspace lock, so that no
/// run rewrites the lock or `results/` under it, and settles an earlier interrupted
/// promote first ([`crate::ops::pending`]).
pub fn promote_named(
    ws: &Workspace,
    registry: &Registry,
    name: &str,
    options: PlanOptions,
    notice: &mut dyn FnMut(&str),
) -> Result<PromoteReport, EngineError> {
    let _lock = lock_workspace(ws, notice)?;
    pending::settle_locked(ws, registry, options, notice)?;
    promote_unlocked(ws, registry, name, options)
}

/// [`promote_named`] for a caller that holds the workspace lock.
pub(crate) fn promote_unlocked(
    ws: &Workspace,
    registry: &Registry,
    name: &str,
    options: PlanOptions,
) -> Result<PromoteReport, EngineError> {
    let e = crate::record::experiment::read(ws, name)?;
    if !e.meta.targets.is_empty() || e.meta.state != crate::record::experiment::RunState::Done {
        return Err(EngineError::Usage(format!(
            "experiment `{}` is {} (targets: {}); promote needs a complete run of the whole pipeline: `pipeline run --exp {}`",
            name,
            e.meta.state.as_str(),
            if e.meta.targets.is_empty() {
                "all".to_string()
            } else {
                e.meta.targets.join(", ")
            },
            name
        )));
    }
    promote(ws, registry, &e.meta, options)
}

/// Promotes experiment `meta` of workspace `ws` (the baseline view); both plans are built
/// with `options`.
pub fn promote(
    ws: &Workspace,
    registry: &Registry,
    meta: &ExperimentMeta,
    options: PlanOptions,
) -> Result<PromoteReport, EngineError> {
    let file = ws.pipeline_file_name();
    let text = std::fs::read_to_string(&ws.pipeline_file)
        .map_err(|e| EngineError::Failed(format!("{}: {e}", ws.pipeline_file.display())))?;
    let raw: RawPipeline = parse_yaml(&text, &file)?;
    let edits = edits(&text, &raw, &meta.overrides).map_err(refuse)?;
    let new_text = apply(&text, &edits);
    let base: &Path = &ws.dir;
    let wanted = plan_from_text(&text, &file, base, registry, &meta.overrides, options)?;
    let got = plan_from_text(&new_text, &file, base, registry, &[], options)
        .map_err(|e: PipelineError| refuse(format!("the rewritten file does not load: {e}")))?;
    same_plan(&wanted, &got).map_err(refuse)?;

    let ews = ws
        .for_experiment(&meta.name)
        .ok_or_else(|| EngineError::Usage(format!("`{}` is not an experiment name", meta.name)))?;
    let lock = read_lock(&ews, &mut |_| {}).ok_or_else(|| {
        refuse(format!(
            "experiment `{}` has no readable lock at {}",
            meta.name,
            ews.lock_file.display()
        ))
    })?;
    let store = Store::open(&ws.store_dir);
    // Every stage of the new baseline must be in the lock with its objects in the store.
    let mut blocks = Vec::new();
    for st in got.stages.iter().filter(|s| s.group.is_none()) {
        let b = lock.stage(&st.name).ok_or_else(|| {
            refuse(format!(
                "stage `{}` is not in the experiment's lock; run it again (`pipeline run --exp {}`)",
                st.name, meta.name
            ))
        })?;
        if !st.is_matrix() {
            for d in b.outputs.values() {
                if !store.contains(d) {
                    return Err(refuse(format!(
                        "output {} of stage `{}` is not in the store; run the experiment again",
                        &d.hex()[..12],
                        st.name
                    )));
                }
            }
            blocks.push((st, b.clone()));
        }
    }
    // From here on several files change: the marker makes an interruption visible to the
    // next command (an earlier marker of this promote keeps the state before it began).
    let marker = pending::PromoteMarker {
        experiment: meta.name.clone(),
        pipeline_text: text.clone(),
        lock_text: std::fs::read_to_string(&ws.lock_file).ok(),
    };
    if pending::interrupted_promote(ws).as_deref() != Some(meta.name.as_str()) {
        pending::write_marker(ws, &marker)?;
    }
    let mut published = Vec::new();
    let mut marked = Publishing::new(ws);
    for (st, b) in &blocks {
        published.extend(publish_stage(
            ws,
            &st.name,
            st.kind.outputs(),
            &b.outputs,
            &store,
            &mut marked,
        )?);
    }
    marked.done()?;
    let new_lock = Lock {
        file: file.clone(),
        seed: got.seed,
        overrides: Vec::new(),
        stages: lock
            .stages
            .iter()
            .filter(|(n, _)| is_group(n) || got.stage_index(n).is_some())
            .cloned()
            .collect(),
    };
    write_beside(&ws.lock_file, new_lock.render().as_bytes())?;
    if new_text != text {
        write_beside(&ws.pipeline_file, new_text.as_bytes())?;
    }
    pending::clear_marker(ws)?;
    Ok(PromoteReport {
        edits: edits
            .iter()
            .map(|e| {
                let old = &text.split('\n').nth(e.line - 1).unwrap_or("")[e.start..e.end];
                format!("{}: {old} → {} (line {})", e.key, e.new, e.line)
            })
            .collect(),
        published,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_of_values_on_a_line() {
        assert_eq!(value_span("  eta: 3  # comment", 7), Some(8));
        assert_eq!(value_span("  x: {range: [0, 100]} # c", 5), Some(22));
        assert_eq!(value_span("  x: [0.0, 0.05, \"a]\"]", 5), Some(22));
        assert_eq!(value_span("  s: \"a # b\" # c", 5), Some(12));
        assert_eq!(value_span("  x: [1,", 5), None);
        assert_eq!(value_span("  x: |", 5), None);
        // Inside a flow mapping or sequence, a plain scalar stops at `,`, `}` or `]`.
        assert_eq!(value_span("    params: {ms: 2500}", 17), Some(21));
        assert_eq!(value_span("    params: {ms: 25, n: 4} # c", 17), Some(19));
        assert_eq!(value_span("    params: {s: \"{\", ms: 7}", 25), Some(26));
        assert_eq!(value_span("  x: a,b # c", 5), Some(8));
    }

    #[test]
    fn edits_keep_the_rest_of_the_line() {
        let text = "version: 1\nseed: 7 # the seed\nparams:\n  eta: 3 # confidence\nstages:\n  a:\n    uses: sleep\n    params: {ms: 0}\n    matrix:\n      t: {range: [0, 3]}\n";
        let raw: RawPipeline = parse_yaml(text, "p.yaml").unwrap();
        let e = edits(
            text,
            &raw,
            &[
                "params.eta=5".into(),
                "seed=9".into(),
                "a.matrix.t=[1, 2]".into(),
            ],
        )
        .unwrap();
        let out = apply(text, &e);
        assert!(out.contains("seed: 9 # the seed\n"), "{out}");
        assert!(out.contains("  eta: 5 # confidence\n"), "{out}");
        assert!(out.contains("      t: [1,2]\n"), "{out}");
        let nested = edits(text, &raw, &["params.eta.x=1".into()]);
        assert!(nested.is_err());
        let added = edits(text, &raw, &["a.tag=1".into()]).err().unwrap();
        assert!(added.contains("does not write param `tag`"), "{added}");
    }
}
