//! Where a file input of a plan was written, found again in the pipeline file's text for an
//! error that arises only when the run reads the file: the shared param that set the path
//! (`inputs: {data: "${params.data}"}` → the line of `data:` under `params:`), else the
//! input as written. Only the error path reads this, so the plan carries no positions.

use super::Plan;
use crate::base::pos::Pos;
use crate::file::{InputValue, RawPipeline, parse_yaml};

/// Where a file input's path was written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin {
    pub pos: Pos,
    /// The shared param whose value the path is (`params.NAME`), when it came from one.
    pub param: Option<String>,
}

/// The origin of input `input` of plan stage `stage`; None when the file text cannot be
/// read back (the plan was made from a job file) or names no such input.
pub fn file_input(plan: &Plan, stage: usize, input: &str) -> Option<Origin> {
    let st = plan.stages.get(stage)?;
    let raw: RawPipeline = parse_yaml(&plan.text, &plan.file).ok()?;
    let entry = raw
        .stages
        .get(&st.name[st.prefix.len()..])?
        .value
        .inputs
        .get(input)?;
    let written = match &entry.value {
        InputValue::One(s) => vec![s.as_str()],
        InputValue::Many(v) => v.iter().map(String::as_str).collect(),
    };
    // A sweep member's grid or a `--set` may give the param another value than the file.
    let overridden = |name: &str| {
        st.group.is_some()
            || plan
                .overrides
                .iter()
                .any(|o| o.starts_with(&format!("params.{name}=")))
    };
    let param = written
        .iter()
        .filter_map(|w| w.trim().strip_prefix("${params.")?.strip_suffix('}'))
        .find(|name| !overridden(name))
        .and_then(|name| raw.params.get(name));
    Some(match param {
        Some(p) => Origin {
            pos: p.pos,
            param: Some(p.key.clone()),
        },
        None => Origin {
            pos: entry.pos,
            param: None,
        },
    })
}
