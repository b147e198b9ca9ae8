//! The kind a worker process (a SLURM job's `pipeline worker`) runs a `command` instance
//! with. The planner builds each `command` stage's kind from its declaration
//! ([`CommandKind::for_stage`]); a worker has no pipeline file, only the instance's spec, so
//! it rebuilds the same kind from what the spec carries: the declared outputs (the `outputs`
//! param) and the names of the connected inputs. The registered `command` kind declares
//! neither, and would see no inputs at all.

use super::env::VENV_INPUT;
use super::{CommandKind, PROGRAM_INPUT};
use serde_json::Value;
use std::collections::BTreeMap;

/// The kind of a `command` instance with `params` whose connected inputs are `inputs` (name,
/// number of items), as the planner built it.
pub fn for_instance(params: &Value, inputs: &[(String, usize)]) -> &'static CommandKind {
    let outputs: BTreeMap<String, String> = params
        .get("outputs")
        .and_then(Value::as_object)
        .map(|m| {
            m.iter()
                .filter_map(|(k, v)| Some((k.clone(), v.as_str()?.to_string())))
                .collect()
        })
        .unwrap_or_default();
    let declared: Vec<(String, bool)> = inputs
        .iter()
        .filter(|(n, _)| n != PROGRAM_INPUT && n != VENV_INPUT)
        .map(|(n, items)| (n.clone(), *items != 1))
        .collect();
    CommandKind::for_stage(&declared, &outputs)
}
