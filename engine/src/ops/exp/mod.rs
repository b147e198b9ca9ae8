//! `pipeline exp ...` below the command line: the rows of `exp list` / `exp show`
//! ([`rows`]), the comparison of `exp diff` ([`diff`], of the sides [`named`] loads: the
//! baseline, experiments run, sweep members the baseline computed) and the data that `exp
//! plot` draws ([`plot`]), each as a typed report, and removing experiments ([`remove`]).
//! Running a sweep is [`crate::ops::sweep`], promoting an experiment
//! [`crate::ops::promote`].

pub mod diff;
pub mod members;
pub mod named;
pub mod plot;
pub mod rows;

pub use named::ExpError;

use crate::kind::registry::Registry;
use crate::plan::PlanOptions;
use crate::store::error::EngineError;
use crate::store::workspace::Workspace;
use crate::store::wslock::lock_workspace;
use serde_json::Value;
use std::collections::BTreeMap;

/// `exp rm NAMES`: removes the experiments (a sweep with its members) under the workspace
/// lock, so that a run of one of them finishes first instead of recreating it afterwards;
/// an interrupted promote is settled first. Returns the names removed.
pub fn remove(
    ws: &Workspace,
    registry: &Registry,
    names: &[String],
    options: PlanOptions,
    notice: &mut dyn FnMut(&str),
) -> Result<Vec<String>, EngineError> {
    let _lock = lock_workspace(ws, notice)?;
    crate::ops::pending::settle_locked(ws, registry, options, notice)?;
    let mut removed = Vec::new();
    for n in names {
        removed.extend(crate::record::experiment::remove(ws, n)?);
    }
    Ok(removed)
}

/// Overrides `KEY=VALUE` as key → value (the value parsed as YAML, else kept as text).
pub fn override_map(overrides: &[String]) -> BTreeMap<String, Value> {
    overrides
        .iter()
        .filter_map(|o| {
            let (k, v) = o.split_once('=')?;
            Some((
                k.trim().to_string(),
                crate::file::parse_override_value(v)
                    .unwrap_or_else(|_| Value::String(v.to_string())),
            ))
        })
        .collect()
}
